"""
One declarative parameter table per node, and everything that comes from it.

A row (``Param``) gives a parameter's name, type, default, unit, range, whether it is
live (settable while the node runs) or read-only, and its description. From the
tables come:

- the ``declare_parameter`` descriptors (``declare``): FloatingPointRange or
  IntegerRange, read-only, the range and the node's own constraints in words;
- the validation of a change (``NodeParameters``, an on-set callback) with a reason
  naming the parameter, the value and what is allowed, and one info line for every
  accepted change;
- the reading of ROS 2 parameter files by the tools (``load_param_file``): a key or a
  section that no node has is refused in one line naming the nearest valid name;
- the parameter tables of docs/ros.md: ``python -m snake_ros.nodes.parameters
  --markdown`` prints them.

Ranges shared by two nodes (the geometry in the ``/**`` section) are one row, used by
both tables. Adding a parameter is adding a row (and, for a live one, what the node
does with a new value). This module imports no rclpy at import time: the tools read
parameter files with it.
"""

from __future__ import annotations

import argparse
import contextlib
from dataclasses import dataclass, field
import difflib
import math
import os
import sys
from typing import Callable, Mapping, Optional

import yaml

from ..control.strategy import STRATEGIES
from ..model.params import default_module_inertia
from ..model.params import DT_MAX
from ..model.params import DT_MIN
from ..model.params import FRICTION_EPS_MAX
from ..model.params import FRICTION_EPS_MIN
from ..model.params import GaitParams
from ..model.params import MU_MAX
from ..model.params import OMEGA_MAX
from ..model.params import OMEGA_START
from ..model.params import RobotParams
from ..model.trajectory import DEFAULT_ACCELERATION_LIMIT
from ..model.trajectory import DEFAULT_JOINT_LIMIT
from ..model.trajectory import DEFAULT_VELOCITY_LIMIT
from ..model.validation import count_reason
from ..model.validation import interval_text
from ..model.validation import range_reason

KINDS = ('double', 'integer', 'bool', 'string', 'double[]', 'string[]')


@dataclass(frozen=True)
class Param:
    """
    One row of a node's parameter table.

    ``low``/``high`` bound a number (both or neither); ``low_open`` makes the lower
    bound exclusive (the descriptor, which can only say closed, keeps it and the
    on-set callback refuses it); ``zero_ok`` also allows 0 below ``low`` (e.g. 0 = as
    fast as possible). ``choices`` lists the allowed integers or strings. ``note``
    says in words what the node checks beyond the row (``<= mu_s``).
    """

    name: str
    kind: str
    default: object
    description: str
    unit: str = ''
    low: Optional[float] = None
    high: Optional[float] = None
    low_open: bool = False
    zero_ok: bool = False
    choices: tuple = ()
    live: bool = False
    note: str = ''

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f'{self.name}: type {self.kind!r} is not one of {KINDS}')
        if (self.low is None) != (self.high is None):
            raise ValueError(f'{self.name}: give both low and high, or neither')

    def allowed(self) -> str:
        """Return what is allowed, in words: ``(0, 10] (m)``, ``0 or [0.001, 1000]``."""
        if self.choices:
            return 'one of ' + ', '.join(str(c) for c in self.choices)
        if self.low is None:
            return ''
        if self.kind == 'integer':
            text = f'[{int(self.low)}, {int(self.high)}]'
        else:
            text = interval_text(self.low, self.high, self.low_open)
        return f'0 or {text}' if self.zero_ok else text

    def reason(self, value) -> Optional[str]:
        """Say why ``value`` cannot be this parameter's value, or return None."""
        name, kind = self.name, self.kind
        if kind == 'double':
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f'{name} = {value!r} is not allowed: must be a number'
            if self.zero_ok and value == 0.0:
                return None
            reason = range_reason(name, value, self.low, self.high, low_open=self.low_open,
                                  units=self.unit)
            if reason and self.zero_ok:
                return f'{name} = {value!r} is not allowed: must be {self.allowed()}' + (
                    f' ({self.unit})' if self.unit else '')
            return reason
        if kind == 'integer':
            if self.choices:
                if isinstance(value, bool) or value not in self.choices:
                    return f'{name} = {value!r} is not allowed: must be {self.allowed()}'
                return None
            if self.low is None:
                return count_reason(name, value, -2 ** 63)
            return count_reason(name, value, int(self.low), int(self.high))
        if kind == 'bool':
            if not isinstance(value, bool):
                return f'{name} = {value!r} is not allowed: must be true or false'
            return None
        if kind == 'string':
            if not isinstance(value, str):
                return f'{name} = {value!r} is not allowed: must be a string'
            if self.choices and value not in self.choices:
                return f'{name} = {value!r} is not allowed: must be {self.allowed()}'
            return None
        items = [] if value is None else value
        if isinstance(items, (str, bytes, bool, int, float)) or not hasattr(items, '__iter__'):
            return f'{name} = {value!r} is not allowed: must be an array of ' + (
                'strings' if kind == 'string[]' else 'numbers')
        if kind == 'string[]':
            if not all(isinstance(v, str) for v in items):
                return f'{name} = {value!r} is not allowed: must be an array of strings'
            return None
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in items):
            return f'{name} = {value!r} is not allowed: must be an array of numbers'
        return None

    def descriptor(self, bounds: Optional[tuple] = None):
        """
        Return the rcl_interfaces ParameterDescriptor of this row.

        ``bounds`` (low, high) narrows a double's FloatingPointRange to the range in
        force (the gait's omega: omega_min to omega_max, read-only both).
        """
        from rcl_interfaces.msg import FloatingPointRange
        from rcl_interfaces.msg import IntegerRange
        from rcl_interfaces.msg import ParameterDescriptor
        from rcl_interfaces.msg import ParameterType
        types = {'double': ParameterType.PARAMETER_DOUBLE,
                 'integer': ParameterType.PARAMETER_INTEGER,
                 'bool': ParameterType.PARAMETER_BOOL,
                 'string': ParameterType.PARAMETER_STRING,
                 'double[]': ParameterType.PARAMETER_DOUBLE_ARRAY,
                 'string[]': ParameterType.PARAMETER_STRING_ARRAY}
        description = f'{self.description} [{self.unit}]' if self.unit else self.description
        constraints = '; '.join(text for text in (self.allowed(), self.note) if text)
        descriptor = ParameterDescriptor(
            type=types[self.kind], description=description, read_only=not self.live,
            additional_constraints=constraints)
        if self.kind.endswith('[]') and not self.default:
            # Dynamic typing: rclpy cannot type an empty default, and `ros2 param set`
            # sends [] as a bool array and [0, 1] as an integer array; the row's check
            # accepts any list of the row's kind, or an empty one, and refuses the rest.
            descriptor.type = ParameterType.PARAMETER_NOT_SET
            descriptor.dynamic_typing = True
        elif self.kind == 'double' and self.low is not None:
            low, high = bounds or (0.0 if self.zero_ok else self.low, self.high)
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(low), to_value=float(high), step=0.0)]
        elif self.kind == 'integer' and self.choices:
            low, high = min(self.choices), max(self.choices)
            step = high - low if len(self.choices) == 2 else 1
            descriptor.integer_range = [IntegerRange(from_value=low, to_value=high, step=step)]
        elif self.kind == 'integer' and self.low is not None:
            descriptor.integer_range = [IntegerRange(
                from_value=int(self.low), to_value=int(self.high), step=1)]
        return descriptor

    def declared_default(self):
        """Return the default as declare_parameter takes it (None for a dynamic array)."""
        if self.kind.endswith('[]'):
            return list(self.default) if self.default else None
        return self.default


@dataclass(frozen=True)
class Table:
    """The parameter table of one node: rows in declaration order and cross-checks."""

    node: str
    rows: tuple
    # Each check takes the full set of values (defaults, then what is given) and says
    # what is wrong with their combination, or returns None.
    checks: tuple = ()
    bounds: Mapping = field(default_factory=dict)

    def __post_init__(self):
        names = [row.name for row in self.rows]
        if len(set(names)) != len(names):
            raise ValueError(f'{self.node}: a parameter is listed twice')

    @property
    def names(self) -> tuple:
        return tuple(row.name for row in self.rows)

    def row(self, name: str) -> Optional[Param]:
        return next((row for row in self.rows if row.name == name), None)

    def defaults(self) -> dict:
        return {row.name: row.default for row in self.rows}

    def reason(self, changes: Mapping, current: Optional[Mapping] = None) -> Optional[str]:
        """
        Say why ``changes`` cannot be set over ``current`` (default: the defaults).

        Each changed value is checked against its row, then the checks run on the
        combined values. Names of no row (use_sim_time, ...) are left alone.
        """
        for name, value in changes.items():
            row = self.row(name)
            if row is not None:
                reason = row.reason(value)
                if reason:
                    return reason
        values = dict(self.defaults() if current is None else current)
        values.update(changes)
        for check in self.checks:
            reason = check(values)
            if reason:
                return reason
        return None

    def declare(self, node, defaults: Optional[Mapping[str, Callable]] = None) -> dict:
        """
        Declare every row on ``node``; return the values in force.

        ``defaults`` maps a name to a function of the values declared so far that
        gives its default (module_inertia follows the mass and length); the table's
        ``bounds`` map a name to a function of them that gives its descriptor's range.
        """
        values = {}
        for row in self.rows:
            default = row.declared_default()
            if defaults and row.name in defaults:
                default = defaults[row.name](values)
            bounds = self.bounds[row.name](values) if row.name in self.bounds else None
            values[row.name] = node.declare_parameter(
                row.name, default, row.descriptor(bounds)).value
        return values

    def markdown(self) -> str:
        """Return the table as a Markdown table (the docs' copy is generated from this)."""
        lines = [f'### {self.node}', '',
                 '| name | type | default | unit | range | live | description |',
                 '|---|---|---|---|---|---|---|']
        for row in self.rows:
            allowed = '; '.join(text for text in (row.allowed(), row.note) if text)
            cells = (f'`{row.name}`', row.kind, _markdown_value(row.default), row.unit,
                     allowed, 'live' if row.live else 'read-only', row.description)
            lines.append('| ' + ' | '.join(str(c).replace('|', '\\|') for c in cells) + ' |')
        return '\n'.join(lines) + '\n'


def _markdown_value(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:.10g}'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_markdown_value(v) for v in value) + ']'
    if isinstance(value, str):
        return f"'{value}'" if value else "''"
    return str(value)


# ----------------------------------------------------------------- shared ranges

# Smallest and largest ω a node accepts (rad/s). Below OMEGA_LOW a cycle takes over
# ten minutes: the robot is as good as stopped, and a cycle would never end.
OMEGA_LOW = 0.01
OMEGA_HIGH = 1000.0
# 0, or at least this: the simulator's timer period (publish period / factor) stays
# finite and representable (1e-300 gave a period of 1e298 s that rclpy cannot take).
REAL_TIME_FACTOR_MIN = 1.0e-3
REAL_TIME_FACTOR_MAX = 1000.0

ROBOT = RobotParams()
SERPENOID = GaitParams()

# The geometry the simulator and the gait both read from the `/**` section.
NUM_MODULES = Param(
    'num_modules', 'integer', ROBOT.num_modules,
    'number of modules p (joints joint_2..joint_p)', 'modules', 2, 200)
MODULE_LENGTH = Param(
    'module_length', 'double', ROBOT.module_length,
    'length L of one module, joint to joint (the gait: k = 2 pi K_n / (p L))', 'm',
    1e-4, 10.0)


def _omega_row(name, default, description, live):
    return Param(name, 'double', default, description, 'rad/s', OMEGA_LOW, OMEGA_HIGH,
                 live=live)


# ----------------------------------------------------------------- snake_simulator

SIMULATOR = Table('snake_simulator', (
    NUM_MODULES,
    Param('module_mass', 'double', ROBOT.module_mass, 'mass m of one module', 'kg',
          1e-6, 1e3),
    MODULE_LENGTH,
    Param('contact_offset', 'double', ROBOT.contact_offset,
          'offset L_c of the module CoM and wheel contact along x_j', 'm', 0.0, 10.0,
          note='<= module_length'),
    Param('module_inertia', 'double', ROBOT.module_inertia,
          'module inertia I_z about its frame origin (Eq. 25); default m L^2 / 3 of the '
          'mass and length given', 'kg m^2', 0.0, 1e3, low_open=True,
          note='> module_mass * contact_offset^2'),
    Param('gravity', 'double', ROBOT.gravity,
          'gravitational acceleration g (normal load m g per wheel)', 'm/s^2', 1e-3, 100.0),
    Param('mu_s', 'double', ROBOT.mu_s,
          'static lateral friction coefficient (Eq. 1); set alone below mu_k, mu_k is '
          'scaled with it (mu_k/mu_s kept)', '', 0.0, MU_MAX, live=True, note='>= mu_k'),
    Param('mu_k', 'double', ROBOT.mu_k, 'kinetic lateral friction coefficient (Eq. 1)', '',
          0.0, MU_MAX, live=True, note='<= mu_s'),
    Param('friction_velocity_eps', 'double', ROBOT.friction_velocity_eps,
          'lateral speed below which a wheel sticks (epsilon of Eq. 1)', 'm/s',
          FRICTION_EPS_MIN, FRICTION_EPS_MAX, live=True),
    Param('friction_zones.x_bounds', 'double[]', (),
          'world-x boundaries of the friction zones, strictly increasing; empty = uniform '
          'mu_s/mu_k; zone i covers x_bounds[i-1] <= x < x_bounds[i] (wheel contact x)',
          'm', live=True),
    Param('friction_zones.mu_s', 'double[]', (),
          'static friction of each zone, one more entry than x_bounds', '', live=True,
          note=f'each in [0, {MU_MAX:g}]'),
    Param('friction_zones.mu_k', 'double[]', (),
          'kinetic friction of each zone, one more entry than x_bounds', '', live=True,
          note='each <= its friction_zones.mu_s'),
    Param('dt', 'double', 1.0e-3, 'integration step of the dynamics', 's', DT_MIN, DT_MAX),
    Param('publish_rate', 'double', 100.0,
          'rate of joint_states, odom, com, module_poses, markers and /clock, in sim time; '
          'rounded to a whole number of dt', 'Hz', 1.0, 1000.0),
    Param('visualization_rate', 'double', 20.0,
          'rate of module_poses and markers, in sim time (joint_states, odom, com and '
          '/clock go out at publish_rate)', 'Hz', 0.1, 1000.0, live=True,
          note='the publish rate divided by a whole number'),
    Param('real_time_factor', 'double', 1.0,
          'sim time per wall time; 0 = as fast as the machine allows', '',
          REAL_TIME_FACTOR_MIN, REAL_TIME_FACTOR_MAX, zero_ok=True, live=True),
    Param('publish_clock', 'bool', True,
          'publish the sim time on /clock (rosgraph_msgs/Clock)', live=True),
    Param('trajectory_wait', 'double', 1.0,
          'when the joint_trajectory in force is about to run out, wait this long (wall '
          'time) for a new one before the joints hold; 0 = never wait', 's', 0.0, 60.0,
          live=True),
    Param('joint_limit', 'double', DEFAULT_JOINT_LIMIT,
          'largest |position| a joint_trajectory may command; larger ones are rejected',
          'rad', 1e-3, math.pi, live=True),
    Param('max_joint_velocity', 'double', DEFAULT_VELOCITY_LIMIT,
          'largest |velocity| a joint_trajectory point may command (and 1.5 times it '
          'between points); larger ones are rejected', 'rad/s', 1e-3, 1e3, live=True),
    Param('max_joint_acceleration', 'double', DEFAULT_ACCELERATION_LIMIT,
          'largest |acceleration| a joint_trajectory point may command (and 1.5 times it '
          'between points); larger ones are rejected', 'rad/s^2', 1e-3, 1e6, live=True),
    Param('initial_x', 'double', 0.0,
          'nose (head_link) x in odom after start and reset_simulation', 'm', -1e6, 1e6,
          live=True),
    Param('initial_y', 'double', 0.0,
          'nose (head_link) y in odom after start and reset_simulation', 'm', -1e6, 1e6,
          live=True),
    Param('initial_yaw', 'double', math.pi,
          'head_link yaw in odom after start and reset_simulation (pi = frame F_1 at '
          'theta 0, as the model tools start)', 'rad', -2.0 * math.pi, 2.0 * math.pi,
          live=True),
    Param('start_paused', 'bool', False,
          'start with the physics paused (PAUSED: nothing moves until play, '
          'unpause_physics or a step)'),
))

# The simulator's module_inertia defaults to m L^2 / 3 of the mass and length in force.
SIMULATOR_DEFAULTS = {'module_inertia': lambda values: default_module_inertia(
    values['module_mass'], values['module_length'])}


# ----------------------------------------------------------------- snake_gait

def _omega_bounds_reason(values) -> Optional[str]:
    return range_reason('omega_min', values['omega_min'], OMEGA_LOW, values['omega_max'],
                        units='rad/s, at most omega_max')


def _gait_reason(values) -> Optional[str]:
    return (_omega_bounds_reason(values)
            or range_reason('omega', values['omega'], values['omega_min'],
                            values['omega_max'], units='rad/s, from omega_min to omega_max')
            or range_reason('horizon', values['horizon'], values['publish_period'],
                            low_open=True, units='s, above publish_period'))


GAIT = Table('snake_gait', (
    _omega_row('omega_max', OMEGA_MAX,
               'largest omega accepted by parameter or gait/omega_cmd', False),
    _omega_row('omega_min', OMEGA_LOW,
               'smallest omega accepted by parameter or gait/omega_cmd (one cycle then '
               'takes 2 pi / omega_min of time)', False),
    Param('omega', 'double', SERPENOID.omega,
          'temporal frequency of the serpenoid wave; read back: the omega the gait is at '
          'or ramping to', 'rad/s', OMEGA_LOW, OMEGA_HIGH, live=True,
          note='from omega_min to omega_max'),
    Param('omega_ramp_time', 'double', 0.1,
          'time of the smoothstep ramp to a new omega; 0 steps omega', 's', 0.0, 10.0,
          live=True),
    Param('omega_lead_time', 'double', 0.2,
          'delay from an omega command to the start of its ramp: the trajectory already '
          'published stays valid until then', 's', 0.0, 10.0, live=True),
    Param('winding_angle', 'double', SERPENOID.winding_angle,
          'winding angle alpha_o of the serpenoid', 'rad', 0.0, math.pi / 2, low_open=True),
    Param('wave_number', 'double', SERPENOID.wave_number,
          'number of waves K_n along the body', '',
          0.0, 100.0, low_open=True),
    Param('direction', 'integer', SERPENOID.direction,
          '+1: wave head to tail, robot head-first; -1: literal Eq. 16', '',
          choices=(-1, 1)),
    NUM_MODULES,
    MODULE_LENGTH,
    Param('horizon', 'double', 3.0, 'time span covered by each joint_trajectory message',
          's', 0.0, 60.0, low_open=True, live=True, note='> publish_period'),
    Param('num_points', 'integer', 11,
          'least number of points per joint_trajectory message', '', 2, 1000, live=True),
    # Below 1e-3 rad the cap on points per message caps any horizon anyway (60 s at
    # 1000 rad/s needs 12 rad per point), and 5e-324 made the point count overflow.
    Param('max_phase_step', 'double', 0.5,
          'largest phase advance between two trajectory points', 'rad', 1e-3, math.pi,
          live=True),
    Param('time_grid', 'bool', False,
          'points on a fixed grid of clock times and the phase origin at clock time 0, so '
          'that every trajectory agrees with every other where they overlap (the '
          'simulated motion does not depend on when a trajectory arrives)'),
    Param('publish_period', 'double', 0.1,
          'period of joint_trajectory, gait/omega and gait/celerity, in the node clock',
          's', 0.0, 10.0, low_open=True),
), checks=(_gait_reason,), bounds={
    # omega_min and omega_max are declared first, and read-only.
    'omega': lambda values: (min(values['omega_min'], values['omega_max']),
                             values['omega_max'])})


# ----------------------------------------------------------------- snake_adaptation

def _adaptation_reason(values) -> Optional[str]:
    return (_omega_bounds_reason(values)
            or range_reason('omega_start', values['omega_start'], values['omega_min'],
                            values['omega_max'], units='rad/s, from omega_min to omega_max'))


ADAPTATION = Table('snake_adaptation', (
    Param('enabled', 'bool', False,
          "true: send the strategy's omega on gait/omega_cmd; false: only measure",
          live=True),
    Param('strategy', 'string', 'ramp_and_hold',
          'adaptation strategy; a change restarts it from omega_start', live=True,
          choices=tuple(STRATEGIES)),
    _omega_row('omega_max', OMEGA_MAX, 'largest omega the strategy may command', True),
    _omega_row('omega_start', OMEGA_START, 'omega the strategy starts from when enabled',
               True),
    # The ramp starts at the bottom of its range.
    _omega_row('omega_min', OMEGA_START, 'smallest omega the strategy may command', True),
    # At real_time_factor 0 one simulator tick covers up to 1 s of sim time and the
    # gait answers each tick's /clock, so two gait/omega can be more than 1 s of sim
    # time apart; 0.5 s dropped ~70 % of the cycles in some runs.
    Param('gait_timeout', 'double', 5.0,
          'without gait/omega for this long (node clock), the cycle in progress is dropped '
          'and measuring pauses; keep it above the sim time between two gait/omega: the '
          "gait's publish_period, and at real_time_factor 0 one simulator tick (up to 1 s) "
          "plus the gait's reaction", 's', 0.0, 60.0, low_open=True, live=True),
), checks=(_adaptation_reason,))


# ----------------------------------------------------------------- snake_recorder

RECORDER = Table('snake_recorder', (
    Param('output', 'string', '', 'bag directory to create (must not exist)'),
    Param('topics', 'string[]', (),
          'topics to record, relative to the namespace; empty: all of the package'),
    Param('custom_data', 'string[]', (),
          'KEY=VALUE entries for custom_data of metadata.yaml'),
))

TABLES = {table.node: table for table in (SIMULATOR, GAIT, ADAPTATION, RECORDER)}
# Parameters every rclpy node has.
BUILT_IN = ('use_sim_time',)
# Node names whose parameter sections the tools merge, in this order (later ones win).
NODE_SECTIONS = ('snake_simulator', 'snake_gait', 'snake_adaptation')


# ----------------------------------------------------------------- in a node

class NodeParameters:
    """
    A node's parameters from its table: declared, checked on every set, changes logged.

    ``check(changes, current)`` may add the node's own reasons (what needs the running
    node: the publish period in force, the robot model). With ``declare`` false the
    node has declared the table already (``Table.declare``). Every accepted change is
    logged once, at info, except those the node makes itself inside ``quiet()``.
    """

    def __init__(self, node, table: Table, check: Optional[Callable] = None,
                 defaults: Optional[Mapping[str, Callable]] = None, declare: bool = True):
        self._node = node
        self._table = table
        self._check = check
        self._quiet = False
        self.values = table.declare(node, defaults) if declare else self.current()
        reason = table.reason({}, self.values)
        if reason:
            raise ValueError(reason)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._log)

    def current(self) -> dict:
        return {name: self._node.get_parameter(name).value for name in self._table.names}

    @contextlib.contextmanager
    def quiet(self):
        """Set parameters without the info line (a command the node turns into one)."""
        self._quiet = True
        try:
            yield
        finally:
            self._quiet = False

    def _validate(self, parameters):
        from rcl_interfaces.msg import SetParametersResult
        changes = {p.name: p.value for p in parameters if self._table.row(p.name)}
        current = self.current()
        reason = self._table.reason(changes, current) if changes else None
        if reason is None and self._check is not None:
            reason = self._check(changes, current)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _log(self, parameters):
        if self._quiet:
            return
        for parameter in parameters:
            row = self._table.row(parameter.name)
            unit = f' {row.unit}' if row is not None and row.unit else ''
            self._node.get_logger().info(
                f'parameter {parameter.name} = {_markdown_value(parameter.value)}{unit}')


# ----------------------------------------------------------------- parameter files

def read_yaml(path: str, what: str):
    """
    Return the YAML document in ``path`` (None when empty).

    Raises ValueError naming ``what`` (e.g. "params file") and the path when the file
    cannot be read or is not valid YAML.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            return yaml.safe_load(stream)
    except OSError as error:
        raise ValueError(f'{what} {path!r} cannot be read: {error.strerror}') from None
    except yaml.YAMLError as error:
        raise ValueError(f'{what} {path!r} is not valid YAML: '
                         f'{str(error).splitlines()[0]}') from None


def _flatten(tree: Mapping, prefix: str = '') -> dict:
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(_flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def _nearest(name, choices) -> str:
    return difflib.get_close_matches(str(name), list(choices), n=1, cutoff=0.0)[0]


def _known(section: str) -> tuple:
    if section == '/**':
        names = [n for table in TABLES.values() for n in table.names]
    else:
        names = list(TABLES[section].names)
    return tuple(dict.fromkeys(names + list(BUILT_IN)))


def section_values(section: str, values: Mapping, where: str) -> dict:
    """
    Check the flat ``values`` of ``section`` ('/**' or a node name); return them.

    A name no node of the section has, or a value its row refuses, raises ValueError
    naming ``where``, the section and the nearest valid name.
    """
    known = _known(section)
    for key, value in values.items():
        if key not in known:
            owner = 'any node' if section == '/**' else section
            raise ValueError(f'{where}: {section}: {key!r} is not a parameter of {owner}; '
                             f'did you mean {_nearest(key, known)!r}?')
        for table in (TABLES.values() if section == '/**' else (TABLES[section],)):
            row = table.row(key)
            reason = row.reason(value) if row is not None else None
            if reason:
                raise ValueError(f'{where}: {section}: {reason}')
    return dict(values)


def param_file_values(document, where: str) -> dict:
    """
    Merge the ``ros__parameters`` of a parameter-file document into one flat dict.

    The ``/**`` section first, then NODE_SECTIONS in order (with or without a leading
    ``/``); later sections win. Every section and key is checked (section_values).
    """
    if not isinstance(document, Mapping):
        raise ValueError(f'{where} must map node names to ros__parameters')
    sections = ('/**',) + tuple(TABLES)
    found = {}
    for key, node in document.items():
        section = str(key)[1:] if str(key).startswith('/') and key != '/**' else str(key)
        if section not in sections:
            raise ValueError(f'{where}: section {key!r} is not a node of snake_ros; did '
                             f'you mean {_nearest(section, sections)!r}?')
        if not isinstance(node, Mapping) or set(node) != {'ros__parameters'} \
                or not isinstance(node['ros__parameters'], Mapping):
            wrong = next((k for k in node if k != 'ros__parameters'), None) \
                if isinstance(node, Mapping) else None
            hint = f"; {wrong!r} is not allowed, did you mean 'ros__parameters'?" \
                if wrong is not None else ''
            raise ValueError(f'{where}: section {key!r} must hold only a mapping '
                             f'ros__parameters{hint}')
        found[section] = section_values(section, _flatten(node['ros__parameters']), where)
    merged = {}
    for section in ('/**',) + NODE_SECTIONS:
        merged.update(found.get(section, {}))
    return merged


def load_param_file(source, what: str = 'params file') -> dict:
    """
    Return the flat parameters of a ROS 2 parameter file, checked against the tables.

    ``source`` is a path or, from a study file's ``params:`` entry, a mapping: in the
    parameter-file form (node names to ``ros__parameters``) or flat (parameter names
    to values, as the ``/**`` section). An empty file warns on stderr and gives {}.
    Raises ValueError with one line naming the unknown section or key and the nearest
    valid name, or the refused value.
    """
    from ..model.params import zones_from
    if isinstance(source, Mapping):
        where = f'{what} {dict(source)!r}'
        if any(isinstance(v, Mapping) and 'ros__parameters' in v for v in source.values()):
            merged = param_file_values(source, where)
        else:
            merged = section_values('/**', _flatten(source), where)
    else:
        where = f'{what} {source!r}'
        document = read_yaml(source, what)
        if document is None:
            print(f'warning: {where} is empty: the defaults apply', file=sys.stderr)
            return {}
        merged = param_file_values(document, where)
    if any(key.startswith('friction_zones.') for key in merged):
        try:   # the simulator's own check, so a file it would refuse is refused here too
            zones_from(merged)
        except ValueError as error:
            raise ValueError(f'{where}: {error}') from None
    return merged


def default_config_path() -> str:
    """config/snake.yaml: the installed share directory if the package is installed."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = os.path.join(get_package_share_directory('snake_ros'), 'config', 'snake.yaml')
        if os.path.exists(path):
            return path
    except (ImportError, LookupError, OSError):  # no ament index, or package not installed
        pass
    source_root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return os.path.join(source_root, 'config', 'snake.yaml')


# ----------------------------------------------------------------- docs

DOCS_BEGIN = '<!-- parameter tables: generated by python -m snake_ros.nodes.parameters ' \
    '--markdown; do not edit -->'
DOCS_END = '<!-- end of the generated parameter tables -->'


def markdown() -> str:
    """Return the parameter tables of every node, as docs/ros.md holds them."""
    return '\n'.join(table.markdown() for table in TABLES.values())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog='python -m snake_ros.nodes.parameters',
        description="Print the nodes' parameter tables.")
    parser.add_argument('--markdown', action='store_true', required=True,
                        help='as the Markdown tables of docs/ros.md')
    parser.parse_args(argv)
    sys.stdout.write(markdown())
    return 0


if __name__ == '__main__':
    sys.exit(main())
