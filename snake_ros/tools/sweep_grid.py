"""
The sweep's command-line grids and defaults: comma lists and ``start:stop:count`` ω grids.

Each parser raises ValueError naming the option, the text and what is allowed.  The
defaults are shared by the sweep, the study and the scenarios of snake-adapt.  No rclpy.
"""

from __future__ import annotations

import math

import numpy as np

MAX_GRID_POINTS = 10000          # ω values per μ
DEFAULT_PROTOCOL = 'ramp'        # the paper's: one run per μ, ω raised after each cycle
DEFAULT_MU_K_RATIO = 0.8         # μ_k = 0.8 μ_s, the paper's ratio (RobotParams' 0.48 / 0.6)


def parse_list(text: str, name: str) -> list[float]:
    """'a,b,c' -> [a, b, c] (finite numbers, no empty entries)."""
    items = text.split(',')
    if not text.strip():
        raise ValueError(f'{name} = {text!r} is empty: give at least one value')
    if any(not item.strip() for item in items):
        raise ValueError(f'{name} = {text!r} is not allowed: it has an empty entry')
    try:
        values = [float(item) for item in items]
    except ValueError:
        raise ValueError(f'{name} = {text!r} is not a comma-separated list of numbers') from None
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f'{name} = {text!r} is not allowed: values must be finite')
    return values


def parse_omega_grid(text: str) -> np.ndarray:
    """
    'start:stop:count' (inclusive, linear) or a comma list, in deg/s.

    A comma list is taken in its order (``ramp`` refuses one that is not increasing);
    values must be distinct, > 0, and at most MAX_GRID_POINTS.
    """
    if ':' in text:
        parts = text.split(':')
        if len(parts) != 3:
            raise ValueError(f'--omega-deg = {text!r} is not start:stop:count')
        try:
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise ValueError(f'--omega-deg = {text!r} is not start:stop:count with a whole '
                             'count') from None
        if not 2 <= count <= MAX_GRID_POINTS or not (math.isfinite(start)
                                                     and math.isfinite(stop)) or stop <= start:
            raise ValueError(f'--omega-deg = {text!r} is not allowed: need stop > start and '
                             f'2 <= count <= {MAX_GRID_POINTS}')
        grid = np.linspace(start, stop, count)
    else:
        grid = np.array(parse_list(text, '--omega-deg'))
        if grid.size > MAX_GRID_POINTS:
            raise ValueError(f'--omega-deg has {grid.size} values: at most {MAX_GRID_POINTS}')
        if np.unique(grid).size != grid.size:
            raise ValueError(f'--omega-deg = {text!r} is not allowed: values repeat')
    if np.any(grid <= 0):
        raise ValueError(f'--omega-deg = {text!r} is not allowed: every ω must be > 0 deg/s')
    return grid
