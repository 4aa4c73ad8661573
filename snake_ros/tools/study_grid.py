"""
The grid of a parameter study: axes, their validation, and the cells they span.

A study varies any robot or gait parameter, plus ``mu_s``, ``mu_k_ratio`` (μ_k = ratio·μ_s)
and ``omega_deg`` (ω in deg/s).  Each axis is ``start:stop:count`` (inclusive, linear) or
a comma list.  Cells are numbered in row-major order over the axes in the order given,
with ``omega_deg`` always last (fastest), so that one *group* (every non-ω value fixed)
is a contiguous run of cells in ascending ω.  No rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math

import numpy as np

from .output import format_float
from ..model.params import GaitParams, RobotParams
from ..model.protocols import DEFAULT_OMEGA_DEG, OMEGA_DEG_MAX, OMEGA_DEG_MIN
from ..model.validation import check_range

OMEGA_AXIS = 'omega_deg'
# Parameters that are not plain RobotParams/GaitParams fields.
DERIVED_AXES = {
    'mu_k_ratio': 'mu_k = mu_k_ratio * mu_s, in [0, 1]',
    OMEGA_AXIS: 'gait frequency in deg/s, strictly increasing',
    'winding_angle_deg': 'winding angle alpha_o in degrees, in (0, 90]',
}
# Fields that a grid cannot name directly, and what to use instead.
REPLACED = {'mu_k': 'mu_k_ratio', 'omega': OMEGA_AXIS}
INTEGER_AXES = ('num_modules', 'direction')
ROBOT_AXES = tuple(f.name for f in fields(RobotParams) if f.name not in REPLACED)
GAIT_AXES = tuple(f.name for f in fields(GaitParams) if f.name not in REPLACED)
AXIS_NAMES = ROBOT_AXES + GAIT_AXES + tuple(DERIVED_AXES)


def clean(value: float) -> float:
    """
    Return ``value`` rounded to the 12 significant digits it is written with.

    No float noise, so that the number simulated is the number in the CSV.
    """
    return float(format_float(value))


@dataclass(frozen=True)
class Axis:
    """One grid axis: its name and values (int for integer parameters, else float)."""

    name: str
    values: tuple

    def __len__(self) -> int:
        return len(self.values)


def parse_spec(name: str, text) -> tuple:
    """
    Return the axis values of a ``--grid NAME`` spec.

    ``text`` is ``start:stop:count`` (inclusive) or a comma list (str, or a YAML list /
    number).  Raises ValueError naming ``--grid NAME``, the value and the form.
    """
    label = f'--grid {name}'
    if isinstance(text, (list, tuple)):
        items = list(text)
    elif isinstance(text, (int, float)) and not isinstance(text, bool):
        items = [text]
    elif isinstance(text, str) and text.count(':') == 2:
        start, stop, count = text.split(':')
        try:
            start, stop, count = float(start), float(stop), int(count)
        except ValueError:
            raise ValueError(f'{label} = {text!r} is not start:stop:count with numbers and a '
                             'whole count') from None
        if not (math.isfinite(start) and math.isfinite(stop)) or count < 1 or \
                (count == 1 and stop != start) or (count > 1 and stop <= start):
            raise ValueError(f'{label} = {text!r} is not allowed: need stop > start and count '
                             '>= 2 (or count 1 with start = stop)')
        items = list(np.linspace(start, stop, count))
    elif isinstance(text, str):
        items = [item for item in text.split(',') if item.strip()]
    else:
        raise ValueError(f'{label} = {text!r} is not start:stop:count or a comma list')
    values = []
    for item in items:
        try:
            number = float(item)
        except (TypeError, ValueError):
            raise ValueError(f'{label} = {text!r} is not allowed: {item!r} is not a '
                             'number') from None
        if not math.isfinite(number):
            raise ValueError(f'{label} = {text!r} is not allowed: values must be finite')
        values.append(number)
    if not values:
        raise ValueError(f'{label} = {text!r} is empty: give at least one value')
    if name in INTEGER_AXES:
        if any(v != round(v) for v in values):
            raise ValueError(f'{label} = {text!r} is not allowed: {name} takes whole numbers')
        values = [int(round(v)) for v in values]
    else:
        values = [clean(v) for v in values]
    if len(set(values)) != len(values):
        raise ValueError(f'{label} = {text!r} is not allowed: values must be distinct')
    if name == OMEGA_AXIS and any(b <= a for a, b in zip(values, values[1:])):
        raise ValueError(f'{label} = {text!r} is not allowed: must be strictly increasing')
    return tuple(values)


def check_axis_name(name: str) -> None:
    """Raise ValueError unless ``name`` is a parameter a grid can vary."""
    if name in REPLACED:
        raise ValueError(f'--grid {name} is not allowed: vary {REPLACED[name]} instead')
    if name not in AXIS_NAMES:
        raise ValueError(f'--grid {name} is not a study parameter: use one of '
                         f"{', '.join(AXIS_NAMES)}")


def check_axis_values(axis: Axis, robot: RobotParams, gait: GaitParams) -> None:
    """
    Check each value of ``axis`` alone on the base robot/gait.

    Raises ValueError naming the grid axis, the value and the allowed range (the message of
    the parameter's own check).
    """
    for value in axis.values:
        try:
            if axis.name == 'mu_k_ratio':
                check_range('mu_k_ratio', value, 0.0, 1.0, units='mu_k = mu_k_ratio * mu_s')
            elif axis.name == OMEGA_AXIS:
                check_range(OMEGA_AXIS, value, OMEGA_DEG_MIN, OMEGA_DEG_MAX, units='deg/s')
            elif axis.name == 'winding_angle_deg':
                check_range('winding_angle_deg', value, 0.0, 90.0, low_open=True, units='deg')
            elif axis.name in ROBOT_AXES:
                scaled_robot(robot, {axis.name: value}, ())
            else:
                gait.replace(**{axis.name: value})
        except (TypeError, ValueError) as error:
            raise ValueError(f'--grid {axis.name}: {error}') from None


def scaled_robot(base: RobotParams, values: dict, grid_names,
                 mu_k_ratio: float | None = None) -> RobotParams:
    """
    Return the base robot with the grid's robot ``values`` applied (validated).

    A module that is made heavier or longer keeps its shape: unless they are grid axes
    themselves, ``module_inertia`` scales with m·L² and ``contact_offset`` with L.
    μ_k is ratio·μ_s rounded to 12 digits, or, with ``mu_k_ratio`` (the sweep's rule),
    μ_s·mu_k_ratio as computed.
    """
    changes = {k: v for k, v in values.items() if k in ROBOT_AXES}
    mass = changes.get('module_mass', base.module_mass)
    length = changes.get('module_length', base.module_length)
    if 'module_inertia' not in grid_names and 'module_inertia' not in changes and \
            (mass, length) != (base.module_mass, base.module_length):
        changes['module_inertia'] = base.module_inertia * (mass / base.module_mass) * \
            (length / base.module_length) ** 2
    if 'contact_offset' not in grid_names and 'contact_offset' not in changes and \
            length != base.module_length:
        changes['contact_offset'] = base.contact_offset * length / base.module_length
    mu_s = changes.get('mu_s', base.mu_s)
    if mu_k_ratio is not None:
        changes['mu_k'] = mu_s * mu_k_ratio
    else:
        changes['mu_k'] = clean(values.get('mu_k_ratio', base_ratio(base)) * mu_s)
    return base.replace(**changes)


def base_ratio(robot: RobotParams) -> float:
    """μ_k/μ_s of the base robot (0.8 with the defaults; 1 when μ_s = 0)."""
    return robot.mu_k / robot.mu_s if robot.mu_s > 0 else 1.0


def scaled_gait(base: GaitParams, values: dict) -> GaitParams:
    """Return the base gait with the grid's gait ``values`` applied (validated); ω per cell."""
    changes = {k: v for k, v in values.items() if k in GAIT_AXES}
    if 'winding_angle_deg' in values:
        changes['winding_angle'] = math.radians(values['winding_angle_deg'])
    return base.replace(**changes)


@dataclass(frozen=True)
class Group:
    """Every non-ω grid value fixed: the robot and gait its cells run, and its ω axis."""

    index: int
    values: dict            # grid name -> value (non-ω axes, in grid order)
    robot: RobotParams
    gait: GaitParams


class StudyGrid:
    """
    Axes of one study on a base robot and gait; cells and groups in a fixed order.

    ``mu_k_ratio`` (the sweep's preset) sets μ_k = μ_s·mu_k_ratio, unrounded, in every
    group; by default μ_k follows the ``mu_k_ratio`` axis or the base robot's ratio.
    """

    def __init__(self, axes: list[Axis], robot: RobotParams, gait: GaitParams,
                 mu_k_ratio: float | None = None):
        names = [axis.name for axis in axes]
        for name in names:
            check_axis_name(name)
        if len(set(names)) != len(names):
            twice = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f'--grid {twice[0]} is given twice: give each parameter once')
        if 'winding_angle' in names and 'winding_angle_deg' in names:
            raise ValueError('--grid winding_angle and winding_angle_deg are both given: '
                             'give one')
        if OMEGA_AXIS not in names:
            axes = list(axes) + [Axis(OMEGA_AXIS, parse_spec(OMEGA_AXIS, DEFAULT_OMEGA_DEG))]
        for axis in axes:
            check_axis_values(axis, robot, gait)
        self.axes = [a for a in axes if a.name != OMEGA_AXIS] + \
            [a for a in axes if a.name == OMEGA_AXIS]
        self.names = [a.name for a in self.axes]
        self.group_axes = self.axes[:-1]
        self.omega_deg = self.axes[-1].values
        self.base_robot = robot
        self.base_gait = gait
        self.mu_k_ratio = mu_k_ratio
        self.groups = self._groups()

    def _groups(self) -> list[Group]:
        """Every combination of the non-ω values, validated as a whole robot and gait."""
        shape = [len(a) for a in self.group_axes]
        groups = []
        names = set(self.names)
        for index, multi in enumerate(np.ndindex(*shape) if shape else [()]):
            values = {a.name: a.values[i] for a, i in zip(self.group_axes, multi)}
            try:
                robot = scaled_robot(self.base_robot, values, names, self.mu_k_ratio)
                gait = scaled_gait(self.base_gait, values)
            except ValueError as error:
                where = ', '.join(f'{k} = {format_value(v)}' for k, v in values.items())
                raise ValueError(f'--grid cell ({where}): {error}') from None
            groups.append(Group(index, values, robot, gait))
        return groups

    @property
    def num_cells(self) -> int:
        return len(self.groups) * len(self.omega_deg)

    def cell(self, index: int) -> tuple[Group, float]:
        """(group, ω in deg/s) of cell ``index``."""
        group, k = divmod(index, len(self.omega_deg))
        return self.groups[group], self.omega_deg[k]

    def group_cells(self, group: int) -> range:
        """Cell indices of one group, in ascending ω."""
        n = len(self.omega_deg)
        return range(group * n, (group + 1) * n)

    def describe(self) -> list:
        """Return the axes as [[name, [values]]] (JSON-able, exact) a resumed study must match."""
        return [[a.name, list(a.values)] for a in self.axes]


def format_value(value) -> str:
    """Return a grid value as it is written in the CSVs."""
    if isinstance(value, (bool, np.bool_)):
        return 'true' if value else 'false'
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return format_float(value)
