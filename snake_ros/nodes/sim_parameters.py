"""
Parameters of ``snake_simulator``: declaration, validation and application.

Names, defaults and ranges are the table ``parameters.SIMULATOR``. Changes are
completed in the pre-set callback (a lone mu_s or friction_zones.* set), refused in
the on-set callback with the table's or the model's own reason, and put in force in
the post-set callback.
"""

import math
import re
from typing import NamedTuple

from rclpy.parameter import Parameter

from snake_ros.model.params import FrictionZones
from snake_ros.model.params import RobotParams
from snake_ros.model.params import zone_array
from snake_ros.nodes.pacing import head_pose
from snake_ros.nodes.param_table import NodeParameters
from snake_ros.nodes.parameters import FRAME_PREFIX_ALLOWED
from snake_ros.nodes.parameters import SIMULATOR
from snake_ros.nodes.parameters import SIMULATOR_DEFAULTS

# Physical parameters (docs/model.md §5) -> live (True) or read-only (False).
ROBOT_PARAMETERS = {
    'num_modules': False, 'module_mass': False, 'module_length': False,
    'contact_offset': False, 'module_inertia': False, 'gravity': False,
    'mu_s': True, 'mu_k': True, 'friction_velocity_eps': True,
}
ZONE_PARAMETERS = ('friction_zones.x_bounds', 'friction_zones.mu_s', 'friction_zones.mu_k')
INITIAL_POSE = ('initial_x', 'initial_y', 'initial_yaw')
FRAME_PREFIX_PATTERN = re.compile(r'[A-Za-z0-9_./-]*')


class JointLimits(NamedTuple):
    """Largest |position| (rad), |velocity| (rad/s), |acceleration| (rad/s^2) commanded."""

    position: float
    velocity: float
    acceleration: float


def zones_from_values(values: dict) -> FrictionZones:
    """
    Build FrictionZones from friction_zones.* parameter values.

    A ValueError says what is wrong.
    """
    return FrictionZones(**{name.split('.', 1)[1]: zone_array(name, values.get(name))
                            for name in ZONE_PARAMETERS})


def visualization_every(rate: float, period: float) -> int:
    """Publish periods of ``period`` s between two module_poses/markers at ``rate`` Hz."""
    return max(1, int(round(1.0 / (rate * period))))


def visualization_reason(rate, period: float):
    """
    Why ``rate`` (Hz) cannot be the visualization_rate in effect, or None.

    In effect are the publish rate divided by a whole number, so that the value read
    back is the rate the topics go out at.
    """
    publish_rate = 1.0 / period
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0.0):
        return f'visualization_rate = {rate!r} Hz is not allowed: must be a number > 0'
    every = visualization_every(rate, period)
    if rate > publish_rate * (1.0 + 1e-9):
        return (f'visualization_rate = {rate!r} Hz is not allowed: must be at most the '
                f'publish rate in effect, {publish_rate:g} Hz')
    if abs(publish_rate / every - rate) > 1e-6 * rate:
        lower, higher = publish_rate / (every + 1), publish_rate / max(1, every - 1)
        nearest = sorted({publish_rate / every, lower, higher}, key=lambda r: abs(r - rate))
        return (f'visualization_rate = {rate!r} Hz is not allowed: must be the publish '
                f'rate {publish_rate:g} Hz divided by a whole number, e.g. '
                + ' or '.join(f'{r:.10g}' for r in nearest[:2]) + ' Hz')
    return None


def declare_parameters(node) -> dict:
    """Declare every parameter of the simulator's table on ``node``; return the values."""
    return SIMULATOR.declare(node, SIMULATOR_DEFAULTS)


def frame_prefix_of(node) -> str:
    """
    Return the frame_prefix parameter, checked: it must make valid tf frame ids.

    Raises ValueError (one line naming the value and what is allowed).
    """
    prefix = node.get_parameter('frame_prefix').value
    if prefix and (prefix.startswith('/') or not FRAME_PREFIX_PATTERN.fullmatch(prefix)):
        raise ValueError(f'frame_prefix={prefix!r} is not allowed: {FRAME_PREFIX_ALLOWED}')
    return prefix


def initial_pose_of(node) -> tuple:
    """Model pose (x, y, theta_1) of the initial_x/initial_y/initial_yaw parameters."""
    return head_pose(*(node.get_parameter(name).value for name in INITIAL_POSE))


def joint_limits_of(node) -> JointLimits:
    """Return the joint_limit, max_joint_velocity, max_joint_acceleration parameters in force."""
    return JointLimits(*(node.get_parameter(name).value for name in (
        'joint_limit', 'max_joint_velocity', 'max_joint_acceleration')))


def robot_and_zones_of(node):
    """
    (RobotParams, FrictionZones) of the node's parameters.

    Raises ValueError naming the parameter when the values are not a valid robot.
    """
    values = {name: node.get_parameter(name).value
              for name in list(ROBOT_PARAMETERS) + list(ZONE_PARAMETERS)}
    robot = RobotParams(**{name: values[name] for name in ROBOT_PARAMETERS})
    return robot, zones_from_values(values)


class SimulatorParameters:
    """
    The parameter callbacks of a running simulator.

    It keeps ``limits`` (JointLimits) up to date and puts accepted changes in force on
    the pacer (robot, zones, pacing, initial pose) and the outputs (rates, description).
    """

    def __init__(self, node, pacer, outputs):
        self._node = node
        self._pacer = pacer
        self._outputs = outputs
        self.limits = joint_limits_of(node)
        self._fit_visualization_rate()
        node.add_pre_set_parameters_callback(self.complete)
        self.table = NodeParameters(node, SIMULATOR, check=self.validate, declare=False)
        node.add_post_set_parameters_callback(self.apply)

    def _value(self, name):
        return self._node.get_parameter(name).value

    def _fit_visualization_rate(self):
        """At start: put the visualization_rate in effect into the parameter (warned)."""
        period = self._pacer.period
        reason = visualization_reason(self._value('visualization_rate'), period)
        if reason is None:
            return
        effective = 1.0 / (period * self._outputs.visualization_every)
        self._node.set_parameters([Parameter('visualization_rate', value=effective)])
        self._node.get_logger().warning(f'{reason}; using {effective:.10g} Hz')

    def complete(self, parameters):
        """
        Pre-set callback: complete a lone mu_s or friction_zones.* set so it can be valid.

        (``ros2 param set`` sends one parameter per request.)
        - mu_s alone below the mu_k in force: mu_k is scaled with it, keeping the ratio
          mu_k/mu_s in force (0.6/0.48 -> 0.3/0.24).
        - friction_zones.x_bounds alone: zone lists that no longer have one more entry
          are refitted (empty ones take the uniform mu_s/mu_k, longer ones are cut,
          shorter ones repeat their last entry); x_bounds [] empties them.
        - friction_zones.mu_s alone: each zone's mu_k above its new mu_s is scaled
          with it, and a mu_k list of the wrong length becomes mu_s times the robot's
          mu_k/mu_s.
        Anything invalid is left as it is, for the on-set callback to refuse.
        """
        names = {p.name for p in parameters}
        extra = []
        robot = self._pacer.sim.robot
        ratio = robot.mu_k / robot.mu_s if robot.mu_s > 0.0 else 0.0
        if 'mu_s' in names and 'mu_k' not in names:
            new = next(p.value for p in parameters if p.name == 'mu_s')
            if isinstance(new, (int, float)) and not isinstance(new, bool) \
                    and math.isfinite(new) and 0.0 <= new < robot.mu_k:
                extra.append(Parameter('mu_k', value=float(new) * ratio))
        zone_names = names & set(ZONE_PARAMETERS)
        try:
            current = {n: zone_array(n, self._value(n)) for n in ZONE_PARAMETERS}
            given = {p.name: zone_array(p.name, p.value) for p in parameters
                     if p.name in ZONE_PARAMETERS and p.type_ != Parameter.Type.NOT_SET}
        except ValueError:
            given = None
        if given is not None and zone_names == {'friction_zones.x_bounds'} and given:
            extra += self._refit_zones(given, current, robot)
        elif given is not None and zone_names == {'friction_zones.mu_s'} and given:
            mu_s = given['friction_zones.mu_s']
            old_s, old_k = current['friction_zones.mu_s'], current['friction_zones.mu_k']
            if len(old_k) != len(mu_s):
                new_k = [v * ratio for v in mu_s]
            else:
                new_k = [k if k <= s else (s * k / o if len(old_s) == len(mu_s) and o > 0.0
                                           else s * ratio)
                         for s, k, o in zip(mu_s, old_k, old_s + (0.0,) * len(mu_s))]
            if tuple(new_k) != old_k:
                extra.append(Parameter('friction_zones.mu_k', Parameter.Type.DOUBLE_ARRAY,
                                       new_k))
        if not extra:
            return parameters
        return list(parameters) + extra

    @staticmethod
    def _refit_zones(given, current, robot):
        """Return the zone lists refitted to a lone friction_zones.x_bounds set (see complete)."""
        bounds = given['friction_zones.x_bounds']
        count = len(bounds) + 1 if bounds else 0
        extra = []
        for name, uniform in (('friction_zones.mu_s', robot.mu_s),
                              ('friction_zones.mu_k', robot.mu_k)):
            values = list(current[name])
            if len(values) == count:
                continue
            if count == 0:
                values = []
            elif not values:
                values = [uniform] * count
            else:
                values = (values + [values[-1]] * count)[:count]
            extra.append(Parameter(name, Parameter.Type.DOUBLE_ARRAY, values))
        return extra

    def validate(self, changes, current):
        """Say why the checked ``changes`` cannot be, by the model's reason, or return None."""
        if 'visualization_rate' in changes:
            reason = visualization_reason(changes['visualization_rate'], self._pacer.period)
            if reason:
                return reason
        robot_changes = {n: v for n, v in changes.items() if n in ROBOT_PARAMETERS}
        if robot_changes:
            try:
                self._pacer.sim.robot.replace(**robot_changes)
            except (TypeError, ValueError) as error:
                return str(error)
        if any(name in ZONE_PARAMETERS for name in changes):
            for name in ZONE_PARAMETERS:
                if name in changes and changes[name] is None:
                    return f'{name} cannot be unset: set it to [] for uniform friction'
            values = {name: current[name] for name in ZONE_PARAMETERS}
            values.update({n: v for n, v in changes.items() if n in ZONE_PARAMETERS})
            try:
                zones_from_values(values)
            except (TypeError, ValueError) as error:
                return str(error)
        return None

    def apply(self, parameters):
        """Post-set callback: put accepted values in force."""
        names = {p.name for p in parameters}
        get = self._value
        pacer, outputs = self._pacer, self._outputs
        with pacer.lock:
            sim = pacer.sim
            if names & set(ROBOT_PARAMETERS):
                sim.set_robot(sim.robot.replace(
                    **{n: get(n) for n in ROBOT_PARAMETERS if ROBOT_PARAMETERS[n]}))
            if names & set(ZONE_PARAMETERS):
                sim.set_zones(zones_from_values({name: get(name) for name in ZONE_PARAMETERS}))
            if 'visualization_rate' in names:
                outputs.visualization_every = visualization_every(
                    get('visualization_rate'), pacer.period)
            if 'trajectory_wait' in names:
                pacer.trajectory_wait = get('trajectory_wait')
            if names & {'joint_limit', 'max_joint_velocity', 'max_joint_acceleration'}:
                self.limits = joint_limits_of(self._node)
            if 'joint_limit' in names:
                outputs.publish_description(self.limits.position)
            if 'publish_clock' in names:
                outputs.publish_clock_enabled = get('publish_clock')
            if names & set(INITIAL_POSE):
                pacer.initial_pose = initial_pose_of(self._node)
            if 'real_time_factor' in names:
                pacer.set_real_time_factor(get('real_time_factor'))
