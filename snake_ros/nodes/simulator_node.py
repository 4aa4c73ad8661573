"""Node ``snake_simulator``: the snake's dynamics (snake_ros.model.dynamics) on the ROS graph.

It plays the joint motion received on ``joint_trajectory`` (interpolated as
joint_trajectory_controller does, snake_ros.model.trajectory), advances the model and
publishes ``joint_states``, ``odom``, ``com`` and ``/clock`` at ``publish_rate`` of
sim time (docs/model.md §8), and the visualization, ``module_poses`` and ``markers``, at
``visualization_rate`` (default 20 Hz of sim time, at most ``publish_rate``): they
are ten times bigger than odom and meant for eyes (RViz, plots), so by default they
go out every fifth publish period only.

Speed. Outputs are written into serialized templates and published as bytes
(ros_common.SerializedTemplate), a topic without subscribers costs nothing, and
the trajectory is sampled MOTION_BLOCK_PERIODS publish periods at a time.

Time. The simulator is the clock source: every stamp and every ``/clock`` message
is its own sim time, and its physics timer runs on the steady (wall) clock, so it
never waits for a ``/clock``. With ``use_sim_time`` true its node clock follows
its own ``/clock``, which changes nothing here.

Pacing. Each tick of the wall timer advances sim time by whole publish periods
(1/publish_rate, several ``dt`` substeps; up to MOTION_BLOCK_PERIODS periods in one
call of SnakeSimulation.advance) and publishes the state of each; /clock goes out
at most every CLOCK_MIN_WALL_S (5 ms) of wall time. With real_time_factor > 0 the
timer fires every period/real_time_factor of wall time and catches up at most a few
periods when it falls behind; with 0 it fires back to back, and each tick first
takes the trajectories already waiting, then runs periods for up to TICK_BUDGET_S
(5 ms) of wall time or MAX_TICK_SIM_S (1 s) of sim time, and ends with a /clock of
the time reached; the executor serves subscriptions, services and parameters
between ticks.

Waiting for commands. Sim time can run far ahead of a command source that is
slow to follow it (a gait on a loaded machine at real_time_factor 0). When the
trajectory in force would run out within the next period, the physics waits for a
new one, for at most ``trajectory_wait`` s of wall time (default 1 s, 0 = never),
then holds the joints as docs/model.md §8 says. Before the first trajectory it never waits
(the joints hold q = 0, straight).
"""

from snake_ros.nodes import ros_common  # noqa: I100

import math  # noqa: I100
import threading
import time

from geometry_msgs.msg import Point
from geometry_msgs.msg import PointStamped
from geometry_msgs.msg import Pose
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.clock import Clock
from rclpy.clock import ClockType
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Empty
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import Marker
from visualization_msgs.msg import MarkerArray

from snake_ros.model.dynamics import joint_torques
from snake_ros.model.dynamics import module_frames
from snake_ros.model.dynamics import NonFiniteStep
from snake_ros.model.dynamics import SnakeSimulation
from snake_ros.model.params import FRICTION_EPS_MAX
from snake_ros.model.params import FRICTION_EPS_MIN
from snake_ros.model.params import FrictionZones
from snake_ros.model.params import MU_MAX
from snake_ros.model.params import RobotParams
from snake_ros.model.params import zone_array
from snake_ros.nodes.qos import CLOCK_QOS
from snake_ros.nodes.qos import DESCRIPTION_QOS
from snake_ros.nodes.qos import STATE_HISTORY_DEPTH
from snake_ros.nodes.qos import STATE_QOS
from snake_ros.nodes.qos import TRAJECTORY_QOS
from snake_ros.nodes.ros_common import SerializedTemplate
from snake_ros.nodes import sim_interface
from snake_ros.model.trajectory import check_not_stale
from snake_ros.model.trajectory import DEFAULT_ACCELERATION_LIMIT
from snake_ros.model.trajectory import DEFAULT_JOINT_LIMIT
from snake_ros.model.trajectory import DEFAULT_VELOCITY_LIMIT
from snake_ros.model.trajectory import hold
from snake_ros.model.trajectory import resolve_start_time
from snake_ros.model.trajectory import Trajectory
from snake_ros.model.trajectory import validate_trajectory
from snake_ros.model.urdf import robot_urdf

NODE_NAME = 'snake_simulator'
ODOM_FRAME = 'odom'
HEAD_FRAME = 'head_link'

# Physical parameters (docs/model.md §5) -> live (True) or read-only (False).
ROBOT_PARAMETERS = {
    'num_modules': False, 'module_mass': False, 'module_length': False,
    'contact_offset': False, 'module_inertia': False, 'gravity': False,
    'mu_s': True, 'mu_k': True, 'friction_velocity_eps': True,
}
ZONE_PARAMETERS = ('friction_zones.x_bounds', 'friction_zones.mu_s', 'friction_zones.mu_k')
# At most this many publish periods are run in one tick to catch up with the wall
# clock; a longer lag is dropped (the real-time factor falls below the target).
MAX_CATCH_UP_PERIODS = 5
WARN_THROTTLE_S = 1.0
# With real_time_factor 0, one tick runs publish periods for this much wall time, and
# at most MAX_TICK_SIM_S of sim time, before it yields to the executor. A turn of
# the executor costs ~0.1 ms in rclpy, and in bringup each turn also brings a new
# trajectory from the gait (~0.6 ms for both nodes), so a turn per 5 ms keeps that
# overhead near 10 %. The sim-time cap keeps the command source's lag (one tick) well
# inside its horizon (the gait's is 3 s), and a tick's odom (100 per s of sim time)
# inside the adaptation's queue.
TICK_BUDGET_S = 0.005
MAX_TICK_SIM_S = 1.0
# ... and at most this many publish periods, so that one tick's burst of state
# messages fits four times in the state topics' history (qos.STATE_HISTORY_DEPTH)
# whatever publish_rate is: a reliable subscriber that keeps up loses nothing.
MAX_TICK_PERIODS = STATE_HISTORY_DEPTH // 4
# Wall period of the physics timer while it waits for a joint_trajectory.
WAIT_POLL_S = 0.001
# /clock goes out with every publish period, but no more often than this in wall
# time (200 Hz), and at the end of every tick at real_time_factor 0: every
# use_sim_time node handles each /clock in Python (and the gait publishes a new
# trajectory on most of them at a high real-time factor), so one per period would
# cost them more than the physics (measured: 5 ms instead of 2 ms gave the three
# separate processes ~20 % more sim time).
CLOCK_MIN_WALL_S = 0.005
# The joint motion is sampled from the trajectory for this many publish periods at
# once (0.1 s of sim time at 100 Hz, the gait's default publish period).
MOTION_BLOCK_PERIODS = 10
# A trajectory that starts more than its own duration, and at least this long (s),
# after the simulator's clock gets a warning: it was probably stamped with another
# clock (a publisher without use_sim_time stamps wall time, ~1.7e9 s).
FUTURE_WARN_MIN_S = 1.0


def _zone_array(name: str, value) -> tuple:
    """A friction_zones.* parameter value as floats; unset or any empty array -> ()."""
    return zone_array(name, value)


def _zones_from_values(values: dict) -> FrictionZones:
    """FrictionZones from friction_zones.* parameter values (ValueError says what is wrong)."""
    return FrictionZones(**{name.split('.', 1)[1]: _zone_array(name, values.get(name))
                            for name in ZONE_PARAMETERS})


class SimulatorNode(ros_common.SnakeNode):
    """Wheeled snake simulator: joint_trajectory in, robot state and /clock out."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._lock = threading.RLock()
        self._declare_parameters()
        values = {name: self.get_parameter(name).value
                  for name in list(ROBOT_PARAMETERS) + list(ZONE_PARAMETERS)}
        # Bad values from a parameter file raise ValueError here: the exit code says so.
        robot = RobotParams(**{name: values[name] for name in ROBOT_PARAMETERS})
        zones = _zones_from_values(values)
        get = self._value
        self._sim = SnakeSimulation(robot, zones, dt=get('dt'))
        self._substeps = max(1, int(round(1.0 / (get('publish_rate') * self._sim.dt))))
        self._period = self._substeps * self._sim.dt
        self._block_offsets = self._sim.dt * np.arange(
            1, MOTION_BLOCK_PERIODS * self._substeps + 1)
        self._zero_motion = np.zeros((MOTION_BLOCK_PERIODS * self._substeps, robot.num_joints))
        self._motion_block = None        # (trajectory, t0, q, qd, qdd) sampled ahead
        self._periods_published = 0
        self._visualization_every = self._visualization_every_from(get('visualization_rate'))
        self._joint_names = robot.joint_names
        self._joint_limit = get('joint_limit')
        self._velocity_limit = get('max_joint_velocity')
        self._acceleration_limit = get('max_joint_acceleration')
        self._refusing = False           # the last advance was refused as non-finite
        self._real_time_factor = get('real_time_factor')
        self._publish_clock = get('publish_clock')
        self._trajectory_wait = get('trajectory_wait')
        self._initial_pose = self._initial_pose_from(get)
        self._trajectory = None          # None: hold q = 0 (straight) at rest
        self._paused = False
        self._wait_started = None        # wall time the physics began to wait, or None
        self._waited_out = None          # trajectory that already used up its wait
        self._last_clock_wall = -math.inf
        self._last_clock_stamp = None
        self.rejected_trajectories = 0
        self.accepted_trajectories = 0
        self._sim.reset(np.zeros(robot.num_joints), np.zeros(robot.num_joints),
                        pose=self._initial_pose, t=0.0)

        self._clock_pub = self.create_publisher(ClockMsg, '/clock', CLOCK_QOS)
        self._joint_pub = self.create_publisher(JointState, 'joint_states', STATE_QOS)
        self._odom_pub = self.create_publisher(Odometry, 'odom', STATE_QOS)
        self._com_pub = self.create_publisher(PointStamped, 'com', STATE_QOS)
        self._poses_pub = self.create_publisher(PoseArray, 'module_poses', STATE_QOS)
        self._marker_pub = self.create_publisher(MarkerArray, 'markers', STATE_QOS)
        # The URDF (snake_ros.model.urdf), latched, as robot_state_publisher offers it.
        self._description_pub = self.create_publisher(String, 'robot_description',
                                                      DESCRIPTION_QOS)
        self._publish_description()
        self._trajectory_sub = self.create_subscription(
            JointTrajectory, 'joint_trajectory', self._on_trajectory, TRAJECTORY_QOS)
        self.create_service(Empty, 'reset_simulation', self._on_reset)
        self.create_service(Empty, 'pause_physics', self._on_pause)
        self.create_service(Empty, 'unpause_physics', self._on_unpause)
        self._standard = None            # sim_interface.SimInterface, made below
        self._build_messages()
        self._refresh_subscribers()

        self._fit_visualization_rate()
        self.add_pre_set_parameters_callback(self._complete_parameters)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(self._timer_period(), self._tick, clock=self._steady)
        self._restart_pacing()
        # The standard simulation services (simulation_interfaces) and /tf.
        self._standard = sim_interface.attach(self, ODOM_FRAME, HEAD_FRAME)
        self._standard.refresh()
        if self.get_parameter('use_sim_time').value:
            self.get_logger().info(
                'use_sim_time is true: this node is the clock source; stamps and /clock come '
                'from its own sim time and its physics timer runs on the steady clock')
        self.get_logger().info(
            f'simulating {robot.num_modules} modules, dt={self._sim.dt:g} s, '
            f'{self._substeps} steps per publish period ({1.0 / self._period:g} Hz of sim '
            f'time), real_time_factor={self._real_time_factor:g}')

    # ------------------------------------------------------------ parameters

    def _value(self, name):
        return self.get_parameter(name).value

    def _declare_parameters(self):
        d = RobotParams()
        fd, idesc = ros_common.float_descriptor, ros_common.int_descriptor
        geometry = 'read-only; the robot geometry is fixed at start'
        self.declare_parameter('num_modules', d.num_modules, idesc(
            'number of modules p (p-1 joints joint_2..joint_p)', 'modules',
            from_value=2, to_value=200, read_only=True, constraints=geometry))
        self.declare_parameter('module_mass', d.module_mass, fd(
            'mass m of one module', 'kg', from_value=1e-6, to_value=1e3, read_only=True))
        self.declare_parameter('module_length', d.module_length, fd(
            'length L of one module, joint to joint', 'm', from_value=1e-4, to_value=10.0,
            read_only=True))
        self.declare_parameter('contact_offset', d.contact_offset, fd(
            'offset L_c of the module CoM and wheel contact along x_j', 'm',
            from_value=0.0, to_value=10.0, read_only=True, constraints='<= module_length'))
        # Default I_z = m L^2 / 3 from the mass and length in force (docs/model.md §5), as
        # params.robot_params_from does when a file gives no module_inertia.
        inertia = self._value('module_mass') * self._value('module_length') ** 2 / 3.0
        self.declare_parameter('module_inertia', inertia, fd(
            'module inertia I_z about its frame origin (Eq. 25); default m L^2 / 3',
            'kg m^2', from_value=0.0, to_value=1e3, read_only=True,
            constraints='> module_mass * contact_offset^2'))
        self.declare_parameter('gravity', d.gravity, fd(
            'gravitational acceleration g (normal load m g per wheel)', 'm/s^2',
            from_value=1e-3, to_value=100.0, read_only=True))
        self.declare_parameter('mu_s', d.mu_s, fd(
            'static lateral friction coefficient (Eq. 1), live; set alone below mu_k, '
            'mu_k is scaled with it (mu_k/mu_s kept)', '-',
            from_value=0.0, to_value=MU_MAX, constraints='>= mu_k'))
        self.declare_parameter('mu_k', d.mu_k, fd(
            'kinetic lateral friction coefficient (Eq. 1), live', '-',
            from_value=0.0, to_value=MU_MAX, constraints='<= mu_s'))
        self.declare_parameter('friction_velocity_eps', d.friction_velocity_eps, fd(
            'lateral speed below which a wheel sticks (epsilon of Eq. 1), live', 'm/s',
            from_value=FRICTION_EPS_MIN, to_value=FRICTION_EPS_MAX))
        zone_text = {
            'friction_zones.x_bounds': ('world-x boundaries of the friction zones, strictly '
                                        'increasing; empty = uniform mu_s/mu_k', 'm'),
            'friction_zones.mu_s': ('static friction of each zone, one more entry than '
                                    'x_bounds', '-'),
            'friction_zones.mu_k': ('kinetic friction of each zone, <= friction_zones.mu_s, '
                                    'one more entry than x_bounds', '-'),
        }
        for name, (text, units) in zone_text.items():
            # Dynamic typing: rclpy cannot type an empty default, and `ros2 param set`
            # sends [] as a bool array and [0, 1] as an integer array. The on-set
            # callback accepts any numeric or empty array and refuses the rest.
            descriptor = ros_common.double_array_descriptor(
                f'{text}; zone i covers x_bounds[i-1] <= x < x_bounds[i] (wheel contact x)',
                units)
            descriptor.type = 0
            descriptor.dynamic_typing = True
            self.declare_parameter(name, None, descriptor)
        self.declare_parameter('dt', 1.0e-3, fd(
            'integration step of the dynamics', 's', from_value=1e-6, to_value=0.01,
            read_only=True))
        self.declare_parameter('publish_rate', 100.0, fd(
            'rate of joint_states, odom, com, module_poses, markers and /clock, in sim time; '
            'rounded to a whole number of dt', 'Hz', from_value=1.0, to_value=1000.0,
            read_only=True))
        self.declare_parameter('visualization_rate', 20.0, fd(
            'rate of module_poses and markers, in sim time, rounded to a whole number of '
            'publish periods (at most publish_rate: joint_states, odom, com and /clock go '
            'out at publish_rate), live', 'Hz', from_value=0.1, to_value=1000.0))
        self.declare_parameter('real_time_factor', 1.0, fd(
            'sim time per wall time; 0 = as fast as the machine allows, live', '-',
            from_value=0.0, to_value=1000.0))
        self.declare_parameter('publish_clock', True, ros_common.bool_descriptor(
            'publish the sim time on /clock (rosgraph_msgs/Clock), live'))
        self.declare_parameter('trajectory_wait', 1.0, fd(
            'when the joint_trajectory in force is about to run out, wait this long (wall '
            'time) for a new one before the joints hold; 0 = never wait, live', 's',
            from_value=0.0, to_value=60.0))
        self.declare_parameter('joint_limit', DEFAULT_JOINT_LIMIT, fd(
            'largest |position| a joint_trajectory may command; larger ones are rejected, '
            'live', 'rad', from_value=1e-3, to_value=math.pi))
        self.declare_parameter('max_joint_velocity', DEFAULT_VELOCITY_LIMIT, fd(
            'largest |velocity| a joint_trajectory point may command (and 1.5 times it '
            'between points); larger ones are rejected, live', 'rad/s',
            from_value=1e-3, to_value=1e3))
        self.declare_parameter('max_joint_acceleration', DEFAULT_ACCELERATION_LIMIT, fd(
            'largest |acceleration| a joint_trajectory point may command (and 1.5 times '
            'it between points); larger ones are rejected, live', 'rad/s^2',
            from_value=1e-3, to_value=1e6))
        self.declare_parameter('initial_x', 0.0, fd(
            'nose (head_link) x in odom after start and reset_simulation, live', 'm',
            from_value=-1e6, to_value=1e6))
        self.declare_parameter('initial_y', 0.0, fd(
            'nose (head_link) y in odom after start and reset_simulation, live', 'm',
            from_value=-1e6, to_value=1e6))
        self.declare_parameter('initial_yaw', math.pi, fd(
            'head_link yaw in odom after start and reset_simulation (pi = frame F_1 at '
            'theta 0, as the model tools start), live', 'rad',
            from_value=-2.0 * math.pi, to_value=2.0 * math.pi))

    def _visualization_every_from(self, rate: float) -> int:
        """Publish periods between two module_poses/markers messages."""
        return max(1, int(round(1.0 / (rate * self._period))))

    def _visualization_reason(self, rate):
        """Why ``rate`` (Hz) cannot be the visualization_rate in effect, or None.

        In effect are the publish rate divided by a whole number, so that the value
        read back is the rate the topics go out at.
        """
        publish_rate = 1.0 / self._period
        if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0.0):
            return f'visualization_rate = {rate!r} Hz is not allowed: must be a number > 0'
        every = self._visualization_every_from(rate)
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

    def _fit_visualization_rate(self):
        """At start: put the visualization_rate in effect into the parameter (warned)."""
        rate = self._value('visualization_rate')
        reason = self._visualization_reason(rate)
        if reason is None:
            return
        effective = 1.0 / (self._period * self._visualization_every)
        self.set_parameters([Parameter('visualization_rate', value=effective)])
        self.get_logger().warning(f'{reason}; using {effective:.10g} Hz')

    def _complete_parameters(self, parameters):
        """Pre-set callback: complete a lone mu_s or friction_zones.* set so that it can
        be valid (``ros2 param set`` sends one parameter per request).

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
        robot = self._sim.robot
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
            count = len(given['friction_zones.x_bounds']) + 1 \
                if given['friction_zones.x_bounds'] else 0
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
    def _initial_pose_from(get):
        # head_link is F_1 turned by pi about z: theta_1 = yaw - pi.
        return (get('initial_x'), get('initial_y'), get('initial_yaw') - math.pi)

    def _validate_parameters(self, parameters):
        """On-set callback: refuse a change that the model would refuse, with its reason."""
        changes = {p.name: p.value for p in parameters}
        if 'visualization_rate' in changes:
            reason = self._visualization_reason(changes['visualization_rate'])
            if reason:
                return ros_common.reject(reason)
        robot_changes = {n: v for n, v in changes.items() if n in ROBOT_PARAMETERS}
        if robot_changes:
            try:
                self._sim.robot.replace(**robot_changes)
            except (TypeError, ValueError) as error:
                return ros_common.reject(str(error))
        if any(name in ZONE_PARAMETERS for name in changes):
            for p in parameters:
                if p.name in ZONE_PARAMETERS and p.type_ == Parameter.Type.NOT_SET:
                    return ros_common.reject(
                        f'{p.name} cannot be unset: set it to [] for uniform friction')
            values = {name: self.get_parameter(name).value for name in ZONE_PARAMETERS}
            values.update({n: v for n, v in changes.items() if n in ZONE_PARAMETERS})
            try:
                _zones_from_values(values)
            except (TypeError, ValueError) as error:
                return ros_common.reject(str(error))
        return ros_common.accept()

    def _apply_parameters(self, parameters):
        """Post-set callback: put accepted values in force."""
        names = {p.name for p in parameters}
        get = self._value
        with self._lock:
            if names & set(ROBOT_PARAMETERS):
                self._sim.set_robot(self._sim.robot.replace(
                    **{n: get(n) for n in ROBOT_PARAMETERS if ROBOT_PARAMETERS[n]}))
            if names & set(ZONE_PARAMETERS):
                self._sim.set_zones(_zones_from_values(
                    {name: get(name) for name in ZONE_PARAMETERS}))
            if 'visualization_rate' in names:
                self._visualization_every = self._visualization_every_from(
                    get('visualization_rate'))
            if 'trajectory_wait' in names:
                self._trajectory_wait = get('trajectory_wait')
            if 'joint_limit' in names:
                self._joint_limit = get('joint_limit')
                self._publish_description()
            if 'max_joint_velocity' in names:
                self._velocity_limit = get('max_joint_velocity')
            if 'max_joint_acceleration' in names:
                self._acceleration_limit = get('max_joint_acceleration')
            if 'publish_clock' in names:
                self._publish_clock = get('publish_clock')
            if names & {'initial_x', 'initial_y', 'initial_yaw'}:
                self._initial_pose = self._initial_pose_from(get)
            if 'real_time_factor' in names:
                self._real_time_factor = get('real_time_factor')
                self._timer.timer_period_ns = int(self._timer_period() * 1e9)
                self._restart_pacing()

    def _publish_description(self):
        """robot_description: the URDF of the robot in force, joint limits ±joint_limit."""
        self._description_pub.publish(String(data=robot_urdf(self._sim.robot,
                                                             self._joint_limit)))

    # ------------------------------------------------------------ commands

    def _on_trajectory(self, msg: JointTrajectory):
        with self._lock:
            now = self._sim.t
            try:
                points = validate_trajectory(
                    msg.joint_names, msg.points, self._joint_names, self._joint_limit,
                    self._velocity_limit, self._acceleration_limit)
                stamp = ros_common.to_seconds(msg.header.stamp)
                start = resolve_start_time(stamp, now)
                if stamp != 0.0:
                    check_not_stale(points, start, now)
                self._warn_if_far_ahead(start, points.duration, now)
                trajectory = Trajectory(points, start, state_time=now,
                                        state=(self._sim.q, self._sim.qd, self._sim.qdd))
                trajectory.check_interpolated(self._joint_limit, self._velocity_limit,
                                              self._acceleration_limit)
            except ValueError as error:
                self.rejected_trajectories += 1
                self.get_logger().warning(
                    f'joint_trajectory rejected ({self.rejected_trajectories} so far): {error}; '
                    'the last valid trajectory stays in force',
                    throttle_duration_sec=WARN_THROTTLE_S)
                return
            self._trajectory = trajectory
            if trajectory.end_time < now + self._period - 1e-9:
                # No horizon (e.g. one point at time_from_start 0): nothing to wait for;
                # waiting would let a stream of such messages stall the physics.
                self._waited_out = trajectory
            self.accepted_trajectories += 1

    def _warn_if_far_ahead(self, start, duration, now):
        ahead = start - now
        if ahead > max(duration, FUTURE_WARN_MIN_S):
            self.get_logger().warning(
                f'joint_trajectory starts {ahead:.6g} s after the simulator clock ({now:.3f} s '
                f'of sim time), more than its own {duration:g} s: the joints wait until then. '
                'Probable cause: its publisher does not use sim time (set use_sim_time true '
                'on it; the simulator publishes /clock)', throttle_duration_sec=WARN_THROTTLE_S)

    def _on_reset(self, request, response):
        """Robot back to its initial pose at rest; sim time goes on (monotonic)."""
        with self._lock:
            now = self._sim.t
            if self._trajectory is None:
                q = qd = np.zeros(len(self._joint_names))
            else:   # the joints stay on the commanded motion, as Gazebo's controllers do
                q, qd, _ = self._trajectory.sample(now)
            self._sim.reset(q, qd, pose=self._initial_pose, t=now)
        self.get_logger().info(f'reset_simulation at sim time {now:.3f} s')
        return response

    def _on_pause(self, request, response):
        with self._lock:
            self._paused = True
            self._timer.timer_period_ns = int(self._timer_period() * 1e9)
        return response

    def _on_unpause(self, request, response):
        with self._lock:
            if self._paused:
                self._paused = False
                self._timer.timer_period_ns = int(self._timer_period() * 1e9)
                self._restart_pacing()
        return response

    # ------------------------------------------------------------ physics loop

    def _timer_period(self) -> float:
        """Wall period of the physics timer (s); 0 fires back to back."""
        if self._paused:
            return self._period        # /clock at publish_rate of wall time while paused
        if self._real_time_factor <= 0.0:
            return WAIT_POLL_S if self._wait_started is not None else 0.0
        return self._period / self._real_time_factor

    def _restart_pacing(self):
        self._wall_reference = time.monotonic()
        self._periods_done = 0

    def _tick(self):
        with self._lock:
            self._refresh_subscribers()
            if self._paused:
                self._publish_clock_msg()
                return
            if self._real_time_factor <= 0.0:
                # As fast as possible: run periods for up to TICK_BUDGET_S of wall time,
                # then return to the executor so that callbacks run.
                self._take_trajectories()
                deadline = time.monotonic() + TICK_BUDGET_S
                sim_deadline = self._sim.t + MAX_TICK_SIM_S - 1e-9
                periods = 0
                while self._ready_to_step():
                    done = self._run_periods(min(MOTION_BLOCK_PERIODS, MAX_TICK_PERIODS - periods))
                    periods += done
                    if not done or periods >= MAX_TICK_PERIODS:
                        break
                    if time.monotonic() >= deadline or self._sim.t >= sim_deadline:
                        break
                # The time reached goes out now, so that the command source, which runs
                # next, stamps its trajectory with it (the thinned /clock may lag).
                self._publish_clock_msg()
                return
            elapsed = (time.monotonic() - self._wall_reference) * self._real_time_factor
            periods = int(elapsed / self._period + 1e-6) - self._periods_done
            lagging = periods > MAX_CATCH_UP_PERIODS
            due = min(periods, MAX_CATCH_UP_PERIODS)
            while due > 0:
                if not self._ready_to_step():
                    return
                done = self._run_periods(due)
                if not done:          # refused (non-finite): try again next tick
                    self._restart_pacing()
                    return
                self._periods_done += done
                due -= done
            if lagging:       # drop the rest of the lag: the real-time factor falls short
                self._restart_pacing()

    def _take_trajectories(self):
        """Handle every joint_trajectory that is already waiting, before stepping.

        At real_time_factor 0 a tick covers many publish periods; a trajectory that
        the executor would only hand over after the next tick would lag sim time by
        two ticks (it is stamped with the command source's clock, one tick behind),
        and at a few hundred times real time that is more than a gait's horizon.
        The timer and the subscription share the node's mutually exclusive callback
        group, so the two never take messages at the same time.
        """
        handle = self._trajectory_sub.handle
        with handle:
            while True:
                taken = handle.take_message(JointTrajectory, False)
                if taken is None:
                    return
                self._on_trajectory(taken[0])

    def _ready_to_step(self) -> bool:
        """False while the physics waits for a joint_trajectory (``trajectory_wait``).

        It waits when the trajectory in force ends within the next publish period,
        for at most ``trajectory_wait`` s of wall time; then it holds the joints and
        goes on (and does not wait again for the same trajectory). So a command
        source that lags (sim time faster than it can follow) never makes the joints
        hold, and a dead one stalls the simulation for only that long.
        """
        trajectory = self._trajectory
        if (trajectory is None or self._trajectory_wait <= 0.0
                or trajectory is self._waited_out
                or trajectory.end_time >= self._sim.t + self._period - 1e-9):
            if self._wait_started is not None:
                self._end_wait()
            return True
        now = time.monotonic()
        if self._wait_started is None:
            self._wait_started = now
            self._timer.timer_period_ns = int(self._timer_period() * 1e9)
            self._publish_clock_msg()      # the command source must see the latest time
            return False
        if now - self._wait_started < self._trajectory_wait:
            return False
        self._waited_out = trajectory
        self._end_wait()
        self.get_logger().warning(
            f'no new joint_trajectory within trajectory_wait={self._trajectory_wait:g} s '
            f'(wall) at sim time {self._sim.t:.3f} s: the joints hold their last position',
            throttle_duration_sec=WARN_THROTTLE_S)
        return True

    def _end_wait(self):
        self._wait_started = None
        self._timer.timer_period_ns = int(self._timer_period() * 1e9)
        self._restart_pacing()

    def _run_periods(self, wanted: int) -> int:
        """Advance up to ``wanted`` publish periods in one call of the model, publishing
        the state at the end of each; returns how many (at least one).

        One call of SnakeSimulation.advance for several periods gives exactly the
        same states as one call per period (the steps are the same), and costs
        ~20 us less per period.  It stops where the trajectory in force would make
        the physics wait (see _ready_to_step), and runs one period at a time when
        joint_states is wanted and the friction varies along x: the torques of the
        periods before the last need the state of a period, which only the
        simulation's own joint_torques() handles with friction zones.
        """
        count = min(wanted, self._block_periods_left(), self._periods_covered())
        if self._subscribers[1] and not self._sim.zones.is_uniform:
            count = 1
        count = max(1, count)
        q, qd, qdd = self._joint_motion(count)
        try:
            record = self._sim.advance(q, qd, qdd)
        except NonFiniteStep as error:
            self._on_refused_step(error)
            return 0
        if self._refusing:
            self._refusing = False
            self.get_logger().info(
                f'stepping again at sim time {self._sim.t:.3f} s '
                f'({self._sim.refused_steps} steps refused in all)')
        substeps = self._substeps
        for index in range(count):
            last = (index + 1) * substeps - 1
            self._publish_state(record.t[last], record.pose[last], record.eta[last],
                                q[last], qd[last], qdd[last], current=index == count - 1)
        return count

    def _on_refused_step(self, error):
        """A step would have made the state non-finite: keep the state, hold the joints
        at their last finite position, log once (until stepping works again)."""
        self._trajectory = hold(self._sim.q, self._sim.t)
        self._waited_out = self._trajectory
        self._motion_block = None
        if not self._refusing:
            self._refusing = True
            self.get_logger().error(
                f'{error}. The joints hold at their last finite position; the state steps '
                'again once the inputs allow it (check mu_s, mu_k, friction_zones, '
                'friction_velocity_eps and the joint_trajectory)')

    @property
    def refused_steps(self) -> int:
        """Integration steps refused because they would have made the state non-finite."""
        return self._sim.refused_steps

    def _step_period(self):
        """Advance one publish period and publish its state."""
        self._run_periods(1)

    def _periods_covered(self) -> int:
        """Whole publish periods from now that need no wait for a new trajectory."""
        trajectory = self._trajectory
        if (trajectory is None or self._trajectory_wait <= 0.0
                or trajectory is self._waited_out):
            return MOTION_BLOCK_PERIODS
        return int((trajectory.end_time - self._sim.t + 1e-9) // self._period)

    def _joint_motion(self, count: int):
        """(q, q̇, q̈), arrays (count * substeps, p-1), of the next ``count`` periods.

        The trajectory in force is sampled for MOTION_BLOCK_PERIODS periods at once
        (one vectorised call costs about as much as one period's); the block is kept
        until the trajectory changes or sim time leaves it. Samples are the same as
        period by period, since Trajectory.sample is pointwise in time.
        """
        rows = count * self._substeps
        trajectory = self._trajectory
        if trajectory is None:
            zeros = self._zero_motion[:rows]
            return zeros, zeros, zeros
        t = self._sim.t
        block = self._motion_block
        k = self._block_index(trajectory, t)
        if k is None or k + count > MOTION_BLOCK_PERIODS:
            times = t + self._block_offsets
            # A step that _ready_to_step lets run up to the trajectory's end (1e-9 s of
            # tolerance) samples its last point, not the hold after it (q̇ = 0).
            end = trajectory.end_time
            np.copyto(times, end, where=(times > end) & (times <= end + 1e-9))
            self._motion_block = (trajectory, t) + trajectory.sample(times)
            k = 0
        block = self._motion_block
        window = slice(k * self._substeps, k * self._substeps + rows)
        return block[2][window], block[3][window], block[4][window]

    def _block_index(self, trajectory, t):
        """Period index of time ``t`` in the sampled block of ``trajectory``, or None."""
        block = self._motion_block
        if block is None or block[0] is not trajectory:
            return None
        index = (t - block[1]) / self._period
        k = int(round(index))
        if abs(index - k) > 1e-6 or not 0 <= k < MOTION_BLOCK_PERIODS:
            return None
        return k

    def _block_periods_left(self) -> int:
        """Periods of the sampled block still ahead (a whole block when there is none)."""
        k = self._block_index(self._trajectory, self._sim.t)
        return MOTION_BLOCK_PERIODS if k is None else MOTION_BLOCK_PERIODS - k

    # ------------------------------------------------------------ output

    def _build_messages(self):
        """Serialized templates of every output (ros_common.SerializedTemplate)."""
        p = self._sim.robot.num_modules
        n = p - 1
        length = self._sim.robot.module_length
        stamp = ('<i4', ['header.stamp.sec', 'header.stamp.nanosec'])

        def xy(prefix):
            return ('<f8', [f'{prefix}.x', f'{prefix}.y'])

        self._clock_out = SerializedTemplate(
            ClockMsg(), {'stamp': ('<i4', ['clock.sec', 'clock.nanosec'])})

        joints = JointState(name=list(self._joint_names), position=[0.0] * n,
                            velocity=[0.0] * n, effort=[0.0] * n)
        self._joint_out = SerializedTemplate(joints, {
            'stamp': stamp,
            'position': ('<f8', [f'position[{i}]' for i in range(n)]),
            'velocity': ('<f8', [f'velocity[{i}]' for i in range(n)]),
            'effort': ('<f8', [f'effort[{i}]' for i in range(n)]),
        })

        odom = Odometry(child_frame_id=HEAD_FRAME)
        odom.header.frame_id = ODOM_FRAME
        self._odom_out = SerializedTemplate(odom, {
            'stamp': stamp,
            'position': xy('pose.pose.position'),
            'orientation': ('<f8', ['pose.pose.orientation.z', 'pose.pose.orientation.w']),
            'linear': xy('twist.twist.linear'),
            'angular': ('<f8', ['twist.twist.angular.z']),
        })

        com = PointStamped()
        com.header.frame_id = ODOM_FRAME
        self._com_out = SerializedTemplate(com, {'stamp': stamp, 'point': xy('point')})

        poses = PoseArray(poses=[Pose() for _ in range(p)])
        poses.header.frame_id = ODOM_FRAME
        pose_fields = ('position.x', 'position.y', 'position.z', 'orientation.x',
                       'orientation.y', 'orientation.z', 'orientation.w')
        self._poses_out = SerializedTemplate(poses, {
            'stamp': stamp,
            'poses': ('<f8', [f'poses[{j}].{f}' for j in range(p) for f in pose_fields]),
        })

        body = Marker(ns='snake', id=0, type=Marker.LINE_STRIP, action=Marker.ADD)
        body.header.frame_id = ODOM_FRAME
        body.pose.orientation.w = 1.0
        body.scale.x = 0.2 * length
        body.color.r, body.color.g, body.color.b, body.color.a = 0.1, 0.6, 0.2, 1.0
        body.points = [Point() for _ in range(p + 1)]
        wheels = Marker(ns='snake', id=1, type=Marker.SPHERE_LIST, action=Marker.ADD)
        wheels.header.frame_id = ODOM_FRAME
        wheels.pose.orientation.w = 1.0
        wheels.scale.x = wheels.scale.y = wheels.scale.z = 0.3 * length
        wheels.color.r, wheels.color.g, wheels.color.b, wheels.color.a = 0.2, 0.2, 0.2, 1.0
        wheels.points = [Point() for _ in range(p)]
        self._markers_out = SerializedTemplate(MarkerArray(markers=[body, wheels]), {
            'body_stamp': ('<i4', ['markers[0].header.stamp.sec',
                                   'markers[0].header.stamp.nanosec']),
            'wheels_stamp': ('<i4', ['markers[1].header.stamp.sec',
                                     'markers[1].header.stamp.nanosec']),
            'body': ('<f8', [f'markers[0].points[{j}].{c}' for j in range(p + 1)
                             for c in 'xyz']),
            'wheels': ('<f8', [f'markers[1].points[{j}].{c}' for j in range(p)
                               for c in 'xyz']),
        })
        # Fixed parts: z = 0 and the module poses' orientation x = y = 0.
        self._poses_view = self._poses_out.view('poses').reshape(p, 7)
        self._body_view = self._markers_out.view('body').reshape(p + 1, 3)
        self._wheels_view = self._markers_out.view('wheels').reshape(p, 3)
        templates = (self._clock_out, self._joint_out, self._odom_out, self._com_out,
                     self._poses_out, self._markers_out)
        for template in templates:
            if not template.serialized:
                self.get_logger().warning(
                    f'{template.msg_type.__name__} is published as a message, not from a '
                    f'serialized template ({template.fallback_reason}); it is slower')

    def _refresh_subscribers(self):
        """Which outputs have subscribers (checked once per tick, ~1 us per topic)."""
        self._subscribers = (
            self._clock_pub.get_subscription_count() > 0,
            self._joint_pub.get_subscription_count() > 0,
            self._odom_pub.get_subscription_count() > 0,
            self._com_pub.get_subscription_count() > 0,
            self._poses_pub.get_subscription_count() > 0,
            self._marker_pub.get_subscription_count() > 0,
        )
        if self._standard is not None:
            self._standard.refresh()

    def _stamp(self, t=None):
        """(sec, nanosec) of sim time ``t`` (default: now) on the microsecond grid.

        The model's time is t_reset + n dt; rounding to 1 us (dt >= 1 us) keeps
        1e-9 s of floating-point noise out of the stamps.
        """
        t = self._sim.t if t is None else float(t)
        seconds, microseconds = divmod(round(t * 1e6), 1_000_000)
        return seconds, microseconds * 1000

    def _publish_clock_msg(self, stamp=None, force=True):
        """Publish the sim time on /clock; unless ``force``, at most every CLOCK_MIN_WALL_S."""
        if not self._publish_clock:
            return
        if force:
            self._refresh_subscribers()
        if not self._subscribers[0]:
            return
        now = time.monotonic()
        if not force and now - self._last_clock_wall < CLOCK_MIN_WALL_S:
            return
        stamp = stamp or self._stamp()
        if stamp == self._last_clock_stamp and not self._paused:
            return                          # this time is out already
        self._last_clock_wall = now
        self._last_clock_stamp = stamp
        self._clock_out.view('stamp')[:] = stamp
        self._clock_pub.publish(self._clock_out.data())

    def _publish_state(self, t, pose, eta, q, qd, qdd, current):
        """Publish the state at sim time ``t`` on every topic that has a subscriber.

        ``pose``, ``eta`` (model state) and ``q``, ``q̇``, ``q̈`` (joint motion applied)
        are those at ``t``; ``current`` says that ``t`` is the simulation's time now.

        A topic nobody listens to costs nothing (its message is not even filled), so
        the speed does not depend on how many outputs are unused. module_poses and
        markers go out every ``visualization_rate`` of sim time only.
        """
        sim = self._sim
        robot = sim.robot
        stamp = self._stamp(t)
        self._periods_published += 1
        want_clock, want_joints, want_odom, want_com, want_poses, want_markers = \
            self._subscribers
        # /clock first, so that a use_sim_time subscriber's clock has reached this stamp
        # (when /clock is thinned, it may lag the stamps by < CLOCK_MIN_WALL_S of wall time).
        if want_clock:
            self._publish_clock_msg(stamp, force=False)

        if want_joints:
            joints = self._joint_out
            joints.view('stamp')[:] = stamp
            joints.view('position')[:] = q
            joints.view('velocity')[:] = qd
            # The simulation's own torques at its current state (friction zones and
            # all); for an earlier period of a multi-period step (uniform friction
            # only, see _run_periods) the same Eq. from that period's state.
            joints.view('effort')[:] = (sim.joint_torques() if current else
                                        joint_torques(robot, eta, q, qd, qdd))
            self._joint_pub.publish(joints.data())

        if want_odom:
            # head_link = F_1 turned by pi about z: x forward out of the nose (contract).
            x, y, theta = pose.tolist()
            v_x, v_y, omega_z = eta.tolist()
            yaw = theta + math.pi
            odom = self._odom_out
            odom.view('stamp')[:] = stamp
            odom.view('position')[:] = (x, y)
            odom.view('orientation')[:] = (math.sin(0.5 * yaw), math.cos(0.5 * yaw))
            odom.view('linear')[:] = (-v_x, -v_y)
            odom.view('angular')[0] = omega_z
            self._odom_pub.publish(odom.data())

        if self._standard is not None:
            self._standard.publish_tf(stamp, pose)

        visualize = (self._periods_published - 1) % self._visualization_every == 0
        want_poses = want_poses and visualize
        want_markers = want_markers and visualize
        if not (want_com or want_poses or want_markers):
            return
        origins, headings, centres = module_frames(
            pose, q, robot.module_length, robot.contact_offset)

        if want_com:
            com = self._com_out
            com.view('stamp')[:] = stamp
            com.view('point')[:] = centres.mean(axis=0)    # Eq. 28
            self._com_pub.publish(com.data())

        if want_poses:
            # Module centres G_j, oriented like head_link (x toward the nose).
            poses = self._poses_view
            self._poses_out.view('stamp')[:] = stamp
            poses[:, 0:2] = centres
            half_yaw = 0.5 * (headings + math.pi)
            poses[:, 5] = np.sin(half_yaw)
            poses[:, 6] = np.cos(half_yaw)
            self._poses_pub.publish(self._poses_out.data())

        if want_markers:
            markers = self._markers_out
            markers.view('body_stamp')[:] = stamp
            markers.view('wheels_stamp')[:] = stamp
            self._body_view[:-1, 0:2] = origins
            self._body_view[-1, 0] = origins[-1, 0] + robot.module_length * math.cos(headings[-1])
            self._body_view[-1, 1] = origins[-1, 1] + robot.module_length * math.sin(headings[-1])
            self._wheels_view[:, 0:2] = centres
            self._marker_pub.publish(markers.data())

    # ------------------------------------------------------------ introspection

    @property
    def simulation(self) -> SnakeSimulation:
        """The model being run (for in-process tests)."""
        return self._sim

    @property
    def paused(self) -> bool:
        return self._paused


def main(args=None):
    ros_common.spin_node(SimulatorNode, args, node_name=NODE_NAME,
                         description=__doc__.split('\n\n')[0])


if __name__ == '__main__':
    main()
