"""
Physical, gait and ground parameters of the snake robot (docs/model.md §5), validated.

Every value is SI (kg, m, s, rad).  A bad value raises ``ValueError`` naming the
parameter, the value and what is allowed, so that nodes can hand the message back
in a ``SetParametersResult`` unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
import math
from typing import Mapping

from .validation import check_count, check_finite, check_range

# Ranges the integrator can take (integrator.advance). The stick regime of Eq. 1 is a
# spring of stiffness mu_s m g / eps per wheel inside an implicit step; with mu up to
# MU_MAX and eps down to FRICTION_EPS_MIN the 3x3 system of a step stays well
# conditioned (stiffness / (mass / dt) < 1e8 for any robot the nodes accept), while
# 1e-20 m/s made it singular (ZeroDivisionError) and mu ~ 1e300 overflowed to inf.
# A ground with mu above 10 (ten times rubber on concrete) is not a ground.
MU_MAX = 10.0
FRICTION_EPS_MIN = 1.0e-6        # m/s
FRICTION_EPS_MAX = 1.0           # m/s
# The integration step SnakeSimulation and the simulator node take (s).
DT_MIN = 1.0e-6
DT_MAX = 0.01


def check_mu(name: str, value) -> float:
    """Return a friction coefficient ``value`` as a float if in [0, MU_MAX], else ValueError."""
    return check_range(name, value, 0.0, MU_MAX)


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
        check_mu('mu_s', self.mu_s)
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
            check_mu(f'friction_zones.mu_s[{i}]', mu_s)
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
