"""
Physical, gait and ground parameters of the snake robot (docs/model.md §5), validated.

Every value is SI (kg, m, s, rad).  A bad value raises ``ValueError`` naming the
parameter, the value and what is allowed, so that nodes can hand the message back
in a ``SetParametersResult`` unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
import math
import os
from typing import Mapping

import yaml

# The range checks live in .validation; they stay importable from here (tools, dynamics).
from .validation import check_count, check_finite, check_range

# Node names whose parameter sections the sweep and the adapt tool merge, in order.
NODE_SECTIONS = ('snake_simulator', 'snake_gait', 'snake_adaptation')

# Ranges the integrator can take (integrator.advance). The stick regime of Eq. 1 is a
# spring of stiffness mu_s m g / eps per wheel inside an implicit step; with mu up to
# MU_MAX and eps down to FRICTION_EPS_MIN the 3x3 system of a step stays well
# conditioned (stiffness / (mass / dt) < 1e8 for any robot the nodes accept), while
# 1e-20 m/s made it singular (ZeroDivisionError) and mu ~ 1e300 overflowed to inf.
# A ground with mu above 10 (ten times rubber on concrete) is not a ground.
MU_MAX = 10.0
FRICTION_EPS_MIN = 1.0e-6        # m/s
FRICTION_EPS_MAX = 1.0           # m/s


def default_module_inertia(mass: float, length: float) -> float:
    """
    Return I_z = m L^2 / 3 of a uniform module about its frame origin (Eq. 25), kg m^2.

    The default of ``RobotParams.module_inertia`` and of the simulator's
    ``module_inertia`` parameter when only the mass or the length is given.
    """
    return mass * length ** 2 / 3.0


@dataclass(frozen=True)
class RobotParams:
    """
    The robot (docs/model.md §1, §5).

    p identical modules on wheels, lateral Coulomb friction.
    """

    num_modules: int = 10                      # p
    module_mass: float = 0.5                   # m, kg
    module_length: float = 0.1                 # L, m
    contact_offset: float = 0.05               # L_c, m (CoM and wheel contact along x_j)
    module_inertia: float = default_module_inertia(0.5, 0.1)  # I_z (Eq. 25), kg m^2
    gravity: float = 9.81                      # g, m/s^2
    mu_s: float = 0.6                          # static lateral friction coefficient
    mu_k: float = 0.48                         # kinetic lateral friction coefficient
    friction_velocity_eps: float = 1.0e-3      # ε of Eq. 1, m/s

    def __post_init__(self):
        check_count('num_modules', self.num_modules, 2)
        check_range('module_mass', self.module_mass, 0.0, low_open=True, units='kg')
        check_range('module_length', self.module_length, 0.0, low_open=True, units='m')
        check_range('contact_offset', self.contact_offset, 0.0, self.module_length,
                    units='m, within the module')
        # The CoM inertia I_z - m L_c^2 must be positive for a physical body.
        inertia_floor = self.module_mass * self.contact_offset ** 2
        check_range('module_inertia', self.module_inertia, inertia_floor, low_open=True,
                    units='kg m^2 about the frame origin, above m*L_c^2')
        check_range('gravity', self.gravity, 0.0, low_open=True, units='m/s^2')
        check_range('mu_s', self.mu_s, 0.0, MU_MAX)
        check_range('mu_k', self.mu_k, 0.0, self.mu_s, units='at most mu_s')
        check_range('friction_velocity_eps', self.friction_velocity_eps, FRICTION_EPS_MIN,
                    FRICTION_EPS_MAX, units='m/s')

    def replace(self, **changes) -> 'RobotParams':
        """Return a validated copy with ``changes`` applied."""
        return replace(self, **changes)

    @property
    def total_length(self) -> float:
        """Return the total length l = p L (m)."""
        return self.num_modules * self.module_length

    @property
    def num_joints(self) -> int:
        return self.num_modules - 1

    @property
    def joint_names(self) -> list[str]:
        return [f'joint_{j}' for j in range(2, self.num_modules + 1)]


@dataclass(frozen=True)
class GaitParams:
    """The serpenoid gait of Eqs. 14-18 with the two corrections of docs/model.md §4."""

    omega: float = math.radians(100.0)          # ω, rad/s
    winding_angle: float = math.radians(30.0)   # α_o, rad
    wave_number: float = 1.0                    # K_n
    direction: int = 1                          # +1 head-first (default), -1 literal Eq. 16

    def __post_init__(self):
        check_range('omega', self.omega, 0.0, low_open=True, units='rad/s')
        check_range('winding_angle', self.winding_angle, 0.0, math.pi / 2, low_open=True,
                    units='rad')
        check_range('wave_number', self.wave_number, 0.0, low_open=True)
        if self.direction not in (1, -1):
            raise ValueError(f'direction = {self.direction!r} is not allowed: must be +1 '
                             '(head-first) or -1 (literal Eq. 16)')

    def replace(self, **changes) -> 'GaitParams':
        return replace(self, **changes)


# Where the paper's sweep (and the adaptation) starts, and its top (rad/s).
OMEGA_START = math.radians(20.0)
OMEGA_MAX = math.radians(3000.0)
# Ranges of the node parameters (rad/s, s, 1, rad, m): the nodes' descriptors and
# on-set checks and the dataclasses below all use these.
OMEGA_LIMIT = 1000.0             # largest omega_max a node accepts
RAMP_TIME_MAX = 10.0             # omega_ramp_time and omega_lead_time
HORIZON_MAX = 60.0               # a joint_trajectory message covers at most this
NUM_POINTS_MAX = 1000            # num_points (the least points per message)
# Smallest max_phase_step (rad): below it the gait's cap on points per message caps
# any horizon anyway (60 s at omega_max = 1000 rad/s needs 12 rad per point), and
# 5e-324 made the point count overflow.
MIN_PHASE_STEP = 1e-3
PUBLISH_PERIOD_MAX = 10.0
WAVE_NUMBER_MAX = 100.0          # the gait node's wave_number
MODULE_LENGTH_MAX = 100.0        # the gait node's module_length, m
GAIT_NUM_MODULES_MAX = 1000      # the gait node's num_modules
GAIT_TIMEOUT_MAX = 60.0          # the adaptation node's gait_timeout


def check_omega_bounds(omega_min: float, omega_max: float) -> None:
    """Raise ValueError unless 0 < omega_min <= omega_max <= OMEGA_LIMIT (rad/s)."""
    check_range('omega_max', omega_max, 0.0, OMEGA_LIMIT, low_open=True, units='rad/s')
    check_range('omega_min', omega_min, 0.0, omega_max, low_open=True,
                units='rad/s, at most omega_max')


@dataclass(frozen=True)
class SimulatorSettings:
    """The simulator node's timing and start settings (node ``snake_simulator``), SI units."""

    dt: float = 1.0e-3                  # integration step, s
    publish_rate: float = 100.0         # state messages and /clock per s of sim time, Hz
    visualization_rate: float = 20.0    # module_poses and markers per s of sim time, Hz
    real_time_factor: float = 1.0       # sim time per wall time; 0 = as fast as possible
    publish_clock: bool = True          # publish the sim time on /clock
    trajectory_wait: float = 1.0        # wall time to wait for a new trajectory, s
    initial_x: float = 0.0              # nose (head_link) x in odom, m
    initial_y: float = 0.0              # nose (head_link) y in odom, m
    initial_yaw: float = math.pi        # head_link yaw in odom, rad


@dataclass(frozen=True)
class GaitNodeParams:
    """
    The gait node's own settings (node ``snake_gait``): ω bounds, ramps, messages.

    The serpenoid itself is ``GaitParams``, the geometry ``RobotParams``.  Times in s of
    the node clock.
    """

    # Smallest ω: a cycle of 2π/0.01 s ≈ 10.5 min; below it the robot is as good as
    # stopped, and a cycle (what the adaptation measures) would never end.
    omega_min: float = 0.01                     # rad/s
    omega_max: float = OMEGA_MAX                # rad/s
    omega_ramp_time: float = 0.1                # smoothstep ramp to a new ω
    omega_lead_time: float = 0.2                # from an ω command to its ramp
    amplitude_ramp_time: float = 0.5            # smoothstep ramp to a new winding angle
    horizon: float = 3.0                        # time covered by each message
    num_points: int = 11                        # least points per message
    max_phase_step: float = 0.5                 # rad between two points
    time_grid: bool = False
    publish_period: float = 0.1

    def __post_init__(self):
        check_omega_bounds(self.omega_min, self.omega_max)
        check_range('omega_ramp_time', self.omega_ramp_time, 0.0, RAMP_TIME_MAX, units='s')
        check_range('omega_lead_time', self.omega_lead_time, 0.0, RAMP_TIME_MAX, units='s')
        check_range('amplitude_ramp_time', self.amplitude_ramp_time, 0.0, RAMP_TIME_MAX,
                    units='s')
        check_range('publish_period', self.publish_period, 0.0, PUBLISH_PERIOD_MAX,
                    low_open=True, units='s')
        check_range('horizon', self.horizon, self.publish_period, HORIZON_MAX, low_open=True,
                    units='s, above publish_period')
        check_count('num_points', self.num_points, 2, NUM_POINTS_MAX)
        check_range('max_phase_step', self.max_phase_step, MIN_PHASE_STEP, math.pi,
                    units='rad')

    def check_omega(self, omega: float) -> float:
        """Return ``omega`` (the parameter or a command) if in [omega_min, omega_max]."""
        return check_range('omega', omega, self.omega_min, self.omega_max, units='rad/s')

    def replace(self, **changes) -> 'GaitNodeParams':
        return replace(self, **changes)


@dataclass(frozen=True)
class AdaptationParams:
    """
    The adaptation node's settings (node ``snake_adaptation``), ω in rad/s.

    ``strategy`` names one of ``snake_ros.control.strategy.STRATEGIES`` (checked
    there); config/snake.yaml selects 'ground_adaptive'.
    """

    enabled: bool = False
    strategy: str = 'ramp_and_hold'
    omega_start: float = OMEGA_START
    omega_min: float = OMEGA_START      # the ramp starts at the bottom of its range
    omega_max: float = OMEGA_MAX
    # s of the node clock without gait/omega: the gait is gone.  At real_time_factor 0
    # one simulator tick covers up to 1 s of sim time and the gait answers each tick's
    # /clock, so two gait/omega can be more than 1 s of sim time apart; 0.5 s dropped
    # ~70 % of the cycles in some runs.  The simulator cannot run more than the gait's
    # horizon (3 s) past its last trajectory without waiting.
    gait_timeout: float = 5.0

    def __post_init__(self):
        check_omega_bounds(self.omega_min, self.omega_max)
        check_range('omega_start', self.omega_start, self.omega_min, self.omega_max,
                    units='rad/s, from omega_min to omega_max')
        check_range('gait_timeout', self.gait_timeout, 0.0, GAIT_TIMEOUT_MAX, low_open=True,
                    units='s')

    def replace(self, **changes) -> 'AdaptationParams':
        return replace(self, **changes)


@dataclass(frozen=True)
class FrictionZones:
    """
    Friction that varies along world x: zone i covers x_bounds[i-1] <= x < x_bounds[i].

    Empty tuples mean "use the robot's uniform mu_s/mu_k".
    """

    x_bounds: tuple = field(default_factory=tuple)
    mu_s: tuple = field(default_factory=tuple)
    mu_k: tuple = field(default_factory=tuple)

    def __post_init__(self):
        for name in ('x_bounds', 'mu_s', 'mu_k'):
            object.__setattr__(self, name, zone_array(f'friction_zones.{name}',
                                                      getattr(self, name)))
        if not (self.x_bounds or self.mu_s or self.mu_k):
            return
        zones = len(self.x_bounds) + 1
        for name, values in (('friction_zones.mu_s', self.mu_s),
                             ('friction_zones.mu_k', self.mu_k)):
            if len(values) != zones:
                raise ValueError(f'{name} has {len(values)} entries {list(values)}: must have '
                                 f'one more than friction_zones.x_bounds ({zones})')
        for i, x in enumerate(self.x_bounds):
            check_finite(f'friction_zones.x_bounds[{i}]', x, 'm')
            if i and x <= self.x_bounds[i - 1]:
                raise ValueError(f'friction_zones.x_bounds = {list(self.x_bounds)} is not '
                                 'allowed: must be strictly increasing (m)')
        for i, (mu_s, mu_k) in enumerate(zip(self.mu_s, self.mu_k)):
            check_range(f'friction_zones.mu_s[{i}]', mu_s, 0.0, MU_MAX)
            check_range(f'friction_zones.mu_k[{i}]', mu_k, 0.0, mu_s,
                        units=f'at most friction_zones.mu_s[{i}]')

    @property
    def is_uniform(self) -> bool:
        return not self.mu_s

    def lookup(self, x: float) -> tuple[float, float]:
        """(mu_s, mu_k) of the zone containing world x; only for non-uniform zones."""
        if self.is_uniform:
            raise ValueError("friction_zones is empty: the robot's uniform mu_s/mu_k apply")
        index = sum(1 for bound in self.x_bounds if x >= bound)
        return self.mu_s[index], self.mu_k[index]


def zone_array(name: str, value) -> tuple:
    """
    Return a friction_zones.* value as a tuple of floats; None or any empty array -> ().

    The one check of what a zone array may be, used by the simulator node (parameter
    values), the parameter files of the sweep and adapt tools and FrictionZones
    itself: a list or tuple of numbers (integers count as numbers); a string, a bool
    or a scalar is refused with a ValueError naming the parameter.
    """
    if value is None:
        return ()
    if isinstance(value, (str, bytes, bool, int, float)) or not hasattr(value, '__len__'):
        raise ValueError(f'{name} = {value!r} is not allowed: must be an array of numbers')
    items = list(value)
    if not items:
        return ()
    if any(isinstance(v, (bool, str, bytes)) or not isinstance(v, (int, float))
           and not hasattr(v, '__float__') for v in items):
        raise ValueError(f'{name} = {items!r} is not allowed: must be an array of numbers')
    numbers = tuple(float(v) for v in items)
    for i, number in enumerate(numbers):
        if not math.isfinite(number):
            raise ValueError(f'{name}[{i}] = {number!r} is not allowed: must be a finite number')
    return numbers


def _from_dict(cls, values: Mapping, prefix: str = ''):
    known = {f.name for f in fields(cls)}
    kwargs = {}
    for key, value in values.items():
        if key.startswith(prefix) and key[len(prefix):] in known:
            kwargs[key[len(prefix):]] = value
    if cls is RobotParams and 'num_modules' in kwargs:
        kwargs['num_modules'] = int(kwargs['num_modules'])
    if cls is GaitParams and 'direction' in kwargs:
        kwargs['direction'] = int(kwargs['direction'])
    for key, value in list(kwargs.items()):
        if cls is not FrictionZones and isinstance(value, int) and key not in (
                'num_modules', 'direction'):
            kwargs[key] = float(value)
    return cls(**kwargs)


def robot_params_from(values: Mapping) -> RobotParams:
    """Build RobotParams from a flat parameter dict (unknown keys ignored)."""
    values = dict(values)
    if 'module_inertia' not in values and ('module_mass' in values or 'module_length' in values):
        mass = float(values.get('module_mass', RobotParams.module_mass))
        length = float(values.get('module_length', RobotParams.module_length))
        values['module_inertia'] = default_module_inertia(mass, length)
    return _from_dict(RobotParams, values)


def gait_params_from(values: Mapping) -> GaitParams:
    """Build GaitParams from a flat parameter dict (unknown keys ignored)."""
    return _from_dict(GaitParams, values)


def zones_from(values: Mapping) -> FrictionZones:
    """Build FrictionZones from the ``friction_zones.*`` keys of a flat parameter dict."""
    return _from_dict(FrictionZones, values, prefix='friction_zones.')


def _flatten(tree: Mapping, prefix: str = '') -> dict:
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(_flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def read_yaml(path: str, what: str):
    """
    Return the YAML document in ``path`` ({} when empty).

    Raises ValueError naming ``what`` (e.g. "params file") and the path when the file
    cannot be read or is not valid YAML.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            return yaml.safe_load(stream) or {}
    except OSError as error:
        raise ValueError(f'{what} {path!r} cannot be read: {error.strerror}') from None
    except yaml.YAMLError as error:
        raise ValueError(f'{what} {path!r} is not valid YAML: '
                         f'{str(error).splitlines()[0]}') from None


def load_param_file(path: str) -> dict:
    """
    Merge the ``ros__parameters`` of a ROS 2 parameter file into one flat dict.

    The ``/**`` section is read first, then the sections of NODE_SECTIONS in order
    (with or without a leading ``/``); later sections win.
    """
    document = read_yaml(path, 'params file')
    if not isinstance(document, Mapping):
        raise ValueError(f'params file {path!r} must map node names to ros__parameters')
    merged = {}
    for section in ('/**',) + NODE_SECTIONS:
        for key in (section, '/' + section):
            node = document.get(key)
            if isinstance(node, Mapping) and isinstance(node.get('ros__parameters'), Mapping):
                merged.update(_flatten(node['ros__parameters']))
    if any(key.startswith('friction_zones.') for key in merged):
        try:   # the simulator's own check, so a file it would refuse is refused here too
            zones_from(merged)
        except ValueError as error:
            raise ValueError(f'params file {path!r}: {error}') from None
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
