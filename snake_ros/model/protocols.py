"""
The three ways to measure one (μ, ω) cell of the sweep: ``ramp``, ``steady`` and ``rest``.

- ``ramp``: the paper's protocol (section 5, "the celerity is changed after one cycle of
  undulation").  One continuous simulation from rest per μ.  ω takes the grid values in
  ascending order, each held ``settle_cycles`` + 1 complete cycles; the last of them is
  measured.  ω changes only at a cycle boundary φ = 2πn, as a step: the phase φ and the
  joint angles q stay continuous, the joint rates q̇ jump with ω.
- ``steady``: each cell from rest, cycle after cycle, until the cycle-mean V_1x of two
  consecutive cycles differs by at most ``STEADY_TOLERANCE`` (relative), or until
  ``max_cycles``; the last cycle is measured and a cell that did not get there is flagged.
- ``rest``: each cell from rest, ``settle_cycles`` cycles, then one measured cycle (the
  start-up transient is still in it).

Each protocol steps the model through ``runner.GaitRunner``; the measures of a cycle are
its ``CycleMeasure``: v1x = |cycle mean of V_1x| (m/s, trapezoidal over the cycle's steps),
the slip factor of Eq. 21 (%) and the CoM speed D/T of Eqs. 29-30 (m/s).  No rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable, Sequence

import numpy as np

from .params import GaitParams, RobotParams
from .runner import CycleMeasure, GaitRunner

PROTOCOLS = ('ramp', 'steady', 'rest')
DEFAULT_SETTLE = {'ramp': 0, 'steady': None, 'rest': 1}
DEFAULT_MAX_CYCLES = 40
STEADY_TOLERANCE = 1e-4          # relative change of the cycle-mean V_1x that counts as steady

# The default ω grid of the sweep and the study, deg/s: 20, 40, ..., 3000 (steps of 20°/s).
DEFAULT_OMEGA_DEG = '20:3000:150'
# Bounds that keep one cell's work and memory finite (a cycle at 1°/s is 360 s of
# simulated time, 180,000 steps).
OMEGA_DEG_MIN = 1.0              # deg/s
OMEGA_DEG_MAX = 36000.0          # deg/s (100 Hz)
MAX_SETTLE_CYCLES = 1000
MAX_CYCLES_LIMIT = 1000


@dataclass(frozen=True)
class CellResult:
    """
    The measured cycle of one cell (SI units, ω also in deg/s).

    ``cycles`` is the number of cycles simulated for this cell (for ``ramp``, the cycles
    at this ω).  ``converged`` is False only for a ``steady`` cell that reached
    ``max_cycles`` before its cycle-mean V_1x settled; ``ramp`` and ``rest`` run a fixed
    number of cycles and always report True.
    """

    omega_deg_s: float
    omega_rad_s: float
    celerity_m_s: float
    v1x_m_s: float
    slip_percent: float
    com_speed_m_s: float
    cycles: int
    converged: bool


def _result(omega_deg: float, measure: CycleMeasure, cycles: int, converged: bool) -> CellResult:
    return CellResult(float(omega_deg), measure.omega, measure.celerity, measure.v1x,
                      measure.slip_percent, measure.com_speed, int(cycles), bool(converged))


def is_steady(previous_mean: float, mean: float, tolerance: float = STEADY_TOLERANCE) -> bool:
    """Two consecutive cycle means of V_1x (m/s) within ``tolerance`` of each other, relative."""
    return abs(mean - previous_mean) <= tolerance * max(abs(mean), abs(previous_mean))


# --------------------------------------------------------------------- validation


def _check_count(name: str, value, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or \
            not low <= value <= high:
        raise ValueError(f'{name} = {value!r} is not allowed: must be an integer in '
                         f'[{low}, {high}]')
    return int(value)


def validate_protocol_options(protocol, omega_deg, settle_cycles, max_cycles) -> None:
    """
    Refuse a protocol, ω grid (deg/s) or cycle count that cannot be run.

    ``settle_cycles`` / ``max_cycles`` of None mean "the protocol's default".  Raises
    ValueError with a one-line reason naming the option, the value and what is allowed:
    an unknown protocol; ω outside [OMEGA_DEG_MIN, OMEGA_DEG_MAX] deg/s or not finite;
    repeated ω; a grid that is not strictly ascending for ``ramp``; ``--settle-cycles``
    with ``steady`` (it stops on convergence); ``--max-cycles`` with ``ramp`` or ``rest``
    (they run a fixed number of cycles); counts out of range.
    """
    if protocol not in PROTOCOLS:
        raise ValueError(f'--protocol = {protocol!r} is not allowed: must be one of '
                         f"{', '.join(PROTOCOLS)}")
    grid = np.atleast_1d(np.asarray(omega_deg, dtype=float))
    if grid.size == 0:
        raise ValueError('--omega-deg is empty: give at least one value')
    if grid.ndim != 1 or not np.all(np.isfinite(grid)) or \
            np.any(grid < OMEGA_DEG_MIN) or np.any(grid > OMEGA_DEG_MAX):
        bad = next((float(w) for w in grid.ravel()
                    if not (math.isfinite(w) and OMEGA_DEG_MIN <= w <= OMEGA_DEG_MAX)),
                   grid.ravel().tolist())
        raise ValueError(f'--omega-deg value {bad!r} is not allowed: every ω must be in '
                         f'[{OMEGA_DEG_MIN:g}, {OMEGA_DEG_MAX:g}] deg/s')
    if np.unique(grid).size != grid.size:
        raise ValueError(f'--omega-deg = {grid.tolist()} is not allowed: values repeat')
    if protocol == 'ramp' and np.any(np.diff(grid) <= 0):
        raise ValueError(f'--omega-deg = {grid.tolist()} is not allowed with --protocol ramp: '
                         'ω must be strictly increasing (one continuous run, raised cycle by '
                         'cycle)')
    if protocol == 'steady':
        if settle_cycles is not None:
            raise ValueError(f'--settle-cycles = {settle_cycles!r} is not allowed with '
                             '--protocol steady: it runs until the cycle-mean V_1x is steady '
                             '(bound it with --max-cycles)')
        if max_cycles is not None:
            _check_count('--max-cycles', max_cycles, 2, MAX_CYCLES_LIMIT)
    else:
        if max_cycles is not None:
            raise ValueError(f'--max-cycles = {max_cycles!r} is not allowed with --protocol '
                             f'{protocol}: it runs a fixed number of cycles (use '
                             '--settle-cycles)')
        if settle_cycles is not None:
            _check_count('--settle-cycles', settle_cycles, 0, MAX_SETTLE_CYCLES)


# ------------------------------------------------------------------------ protocols


def run_cell(robot: RobotParams, gait: GaitParams, protocol: str, omega_deg: float,
             settle_cycles: int | None = None, max_cycles: int | None = None) -> CellResult:
    """
    One ``steady`` or ``rest`` cell at ω = ``omega_deg`` (deg/s), from rest.

    ``robot`` carries μ_s and μ_k.  ``rest``: ``settle_cycles`` (default 1) cycles, then
    the measured one; bit for bit ``measures.run_gait``.  ``steady``: up to
    ``max_cycles`` (default DEFAULT_MAX_CYCLES) cycles, stopping after the first cycle
    whose mean V_1x is within STEADY_TOLERANCE of the previous one.  Raises ValueError as
    ``validate_protocol_options`` (``ramp`` needs a grid: use ``run_ramp``).
    """
    if protocol == 'ramp':
        raise ValueError("--protocol = 'ramp' is not a single cell: use run_ramp over the "
                         'whole grid')
    validate_protocol_options(protocol, [omega_deg], settle_cycles, max_cycles)
    run = GaitRunner(robot, gait)
    run.hold(math.radians(omega_deg))
    if protocol == 'rest':
        settle = DEFAULT_SETTLE['rest'] if settle_cycles is None else settle_cycles
        for _ in range(settle):
            run.cycle()
        return _result(omega_deg, run.cycle(), settle + 1, True)
    limit = DEFAULT_MAX_CYCLES if max_cycles is None else max_cycles
    previous = run.cycle()
    for count in range(2, limit + 1):
        measure = run.cycle()
        if is_steady(previous.mean_v1x, measure.mean_v1x):
            return _result(omega_deg, measure, count, True)
        previous = measure
    return _result(omega_deg, previous, limit, False)


def run_ramp(robot: RobotParams, gait: GaitParams, omega_deg: Sequence[float],
             settle_cycles: int = 0,
             progress: Callable[[int], None] | None = None,
             until: Callable[[list], bool] | None = None) -> list[CellResult]:
    """
    Run the paper's protocol for one μ (carried by ``robot``): one continuous run from rest.

    ω takes the values of ``omega_deg`` (deg/s, strictly ascending), each held
    ``settle_cycles`` + 1 complete cycles, the last of which is measured.  Returns one
    CellResult per grid value, in grid order.  ``progress(n)`` is called with the number
    of cycles completed since the previous call (1 each cycle).  ``until(cells)``, called
    after each cell with the cells so far, ends the run early when it returns True.
    Raises ValueError as ``validate_protocol_options``.
    """
    settle = DEFAULT_SETTLE['ramp'] if settle_cycles is None else settle_cycles
    validate_protocol_options('ramp', omega_deg, settle, None)
    run = GaitRunner(robot, gait)
    results = []
    for value in omega_deg:
        run.hold(math.radians(value))
        for _ in range(settle + 1):
            measure = run.cycle()
            if progress is not None:
                progress(1)
        results.append(_result(value, measure, settle + 1, True))
        if until is not None and until(results):
            break
    return results
