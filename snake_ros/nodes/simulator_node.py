"""
Node ``snake_simulator``: the snake's dynamics (snake_ros.model.dynamics) on the ROS graph.

It plays the joint motion received on ``joint_trajectory`` (interpolated as
joint_trajectory_controller does, snake_ros.model.trajectory), advances the model and
publishes ``joint_states``, ``odom``, ``com`` and ``/clock`` at ``publish_rate`` of
sim time (docs/model.md §8), and the visualization, ``module_poses`` and ``markers``, at
``visualization_rate`` (default 20 Hz of sim time, at most ``publish_rate``): they
are ten times bigger than odom and meant for eyes (RViz, plots), so by default they
go out every fifth publish period only.

Speed. Outputs are written into serialized templates and published as bytes
(snake_ros.nodes.sim_outputs), a topic without subscribers costs nothing, and
the trajectory is sampled MOTION_BLOCK_PERIODS publish periods at a time.

Time. The simulator is the clock source: every stamp and every ``/clock`` message
is its own sim time, and its physics timer runs on the steady (wall) clock, so it
never waits for a ``/clock``. With ``use_sim_time`` true its node clock follows
its own ``/clock``, which changes nothing here.

Pacing and waiting for commands (snake_ros.nodes.pacing). Each tick of the wall timer
advances sim time by whole publish periods and publishes the state of each; /clock
goes out at most every CLOCK_MIN_WALL_S (5 ms) of wall time. With real_time_factor > 0
the timer fires every period/real_time_factor of wall time and catches up at most a
few periods when it falls behind; with 0 it fires back to back, and each tick runs
periods for up to TICK_BUDGET_S (5 ms) of wall time or MAX_TICK_SIM_S (1 s) of sim
time; the executor serves subscriptions, services and parameters between ticks. When
the trajectory in force would run out within the next period, the physics waits for a
new one, for at most ``trajectory_wait`` s of wall time (default 1 s, 0 = never), then
holds the joints as docs/model.md §8 says. Before the first trajectory it never waits
(the joints hold q = 0, straight).
"""

from rclpy.clock import Clock
from rclpy.clock import ClockType
from snake_ros.model.dynamics import SnakeSimulation
from snake_ros.model.trajectory import check_not_stale
from snake_ros.model.trajectory import resolve_start_time
from snake_ros.model.trajectory import Trajectory
from snake_ros.model.trajectory import validate_trajectory
from snake_ros.nodes import diagnostics
from snake_ros.nodes import ros_common
from snake_ros.nodes import sharing
from snake_ros.nodes import sim_interface
from snake_ros.nodes import sim_parameters
from snake_ros.nodes.pacing import Pacer
from snake_ros.nodes.pacing import PacingHooks
from snake_ros.nodes.pacing import WARN_THROTTLE_S
from snake_ros.nodes.qos import STATE_HISTORY_DEPTH
from snake_ros.nodes.qos import TRAJECTORY_QOS
from snake_ros.nodes.rclpy_compat import take_messages
from snake_ros.nodes.sim_outputs import SimOutputs
from std_srvs.srv import Empty
from trajectory_msgs.msg import JointTrajectory

NODE_NAME = 'snake_simulator'
ODOM_FRAME = 'odom'
HEAD_FRAME = 'head_link'
# At most this many publish periods in one tick at real_time_factor 0, so that one
# tick's burst of state messages fits four times in the state topics' history
# (qos.STATE_HISTORY_DEPTH) whatever publish_rate is: a reliable subscriber that keeps
# up loses nothing.
MAX_TICK_PERIODS = STATE_HISTORY_DEPTH // 4
# A trajectory that starts more than its own duration, and at least this long (s),
# after the simulator's clock gets a warning: it was probably stamped with another
# clock (a publisher without use_sim_time stamps wall time, ~1.7e9 s).
FUTURE_WARN_MIN_S = 1.0


class _NodeHooks(PacingHooks):
    """The pacer's hooks on a SimulatorNode: its outputs, timer, logger and subscription."""

    def __init__(self, node):
        self._node = node

    def take_trajectories(self):
        self._node._take_trajectories()

    def refresh_outputs(self):
        self._node.outputs.refresh()

    def wants_joint_states(self):
        return self._node.outputs.subscribers.joint_states

    def publish_state(self, state):
        node = self._node
        node.outputs.publish_state(state, repeat_clock=node.pacer.paused)

    def publish_clock(self, jumped=False):
        node = self._node
        node.outputs.publish_clock(node.pacer.sim.t, repeat=node.pacer.paused, jumped=jumped)

    def timer_period_changed(self, period):
        self._node._timer.timer_period_ns = int(period * 1e9)

    def log(self, level, text, throttle=False):
        extra = {'throttle_duration_sec': WARN_THROTTLE_S} if throttle else {}
        getattr(self._node.get_logger(), level)(text, **extra)


class SimulatorNode(ros_common.SnakeNode):
    """Wheeled snake simulator: joint_trajectory in, robot state and /clock out."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        sim_parameters.declare_parameters(self)
        # Bad values from a parameter file raise ValueError here: the exit code says so.
        robot, zones = sim_parameters.robot_and_zones_of(self)
        get = self._value
        sim = SnakeSimulation(robot, zones, dt=get('dt'))
        self.rejected_trajectories = 0
        self.accepted_trajectories = 0
        self._joint_names = robot.joint_names
        self.pacer = Pacer(
            sim, _NodeHooks(self), get('publish_rate'),
            real_time_factor=get('real_time_factor'), trajectory_wait=get('trajectory_wait'),
            initial_pose=sim_parameters.initial_pose_of(self),
            max_tick_periods=MAX_TICK_PERIODS)
        prefix = sim_parameters.frame_prefix_of(self)
        self.odom_frame, self.head_frame = prefix + ODOM_FRAME, prefix + HEAD_FRAME
        self.outputs = SimOutputs(
            self, sim, self.odom_frame, self.head_frame, publish_clock=get('publish_clock'),
            visualization_every=sim_parameters.visualization_every(
                get('visualization_rate'), self.pacer.period), frame_prefix=prefix)
        self.outputs.publish_description(get('joint_limit'))
        self._trajectory_sub = self.create_subscription(
            JointTrajectory, 'joint_trajectory', self.receive_trajectory, TRAJECTORY_QOS)
        self.create_service(Empty, 'reset_simulation', self._on_reset)
        self.create_service(Empty, 'pause_physics', self._on_pause)
        self.create_service(Empty, 'unpause_physics', self._on_unpause)
        self.outputs.build(self._joint_names)
        self.outputs.refresh()
        self.parameters = sim_parameters.SimulatorParameters(self, self.pacer, self.outputs)

        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(self.pacer.timer_period(), self.pacer.tick,
                                        clock=self._steady)
        self.pacer.restart()
        # The standard simulation services (simulation_interfaces) and /tf.
        self.sim_interface = sim_interface.attach(self, self.odom_frame, self.head_frame)
        self.outputs.tf = self.sim_interface.tf
        self.outputs.refresh()
        # Another simulator (or clock source) on this graph: one warning each.
        self.conflicts = sharing.ConflictWatch(
            self, ('joint_states', 'odom'), lambda: self.outputs.publish_clock_enabled)
        self.diagnostics = diagnostics.Updater(self, diagnostics.SimulatorStatus(self))
        if get('use_sim_time'):
            self.get_logger().info(
                'use_sim_time is true: this node is the clock source; stamps and /clock come '
                'from its own sim time and its physics timer runs on the steady clock')
        self.get_logger().info(
            f'simulating {robot.num_modules} modules, dt={sim.dt:g} s, '
            f'{self.pacer.substeps} steps per publish period ({1.0 / self.pacer.period:g} Hz '
            f'of sim time), real_time_factor={self.pacer.real_time_factor:g}')

    def _value(self, name):
        return self.get_parameter(name).value

    # ------------------------------------------------------------ commands

    def receive_trajectory(self, msg: JointTrajectory) -> None:
        """Validate a joint_trajectory message and put it in force (the topic's callback)."""
        pacer = self.pacer
        with pacer.lock:
            sim = pacer.sim
            now = sim.t
            limits = self.parameters.limits
            try:
                points = validate_trajectory(
                    msg.joint_names, msg.points, self._joint_names, limits.position,
                    limits.velocity, limits.acceleration)
                stamp = ros_common.to_seconds(msg.header.stamp)
                start = resolve_start_time(stamp, now)
                if stamp != 0.0:
                    check_not_stale(points, start, now)
                self._warn_if_far_ahead(start, points.duration, now)
                trajectory = Trajectory(points, start, state_time=now,
                                        state=(sim.q, sim.qd, sim.qdd))
                trajectory.check_interpolated(*limits)
            except ValueError as error:
                self.rejected_trajectories += 1
                self.get_logger().warning(
                    f'joint_trajectory rejected ({self.rejected_trajectories} so far): {error}; '
                    f'the last valid trajectory stays in force{self._conflict_hint()}',
                    throttle_duration_sec=WARN_THROTTLE_S)
                return
            pacer.command(trajectory)
            self.accepted_trajectories += 1

    def _conflict_hint(self):
        """Name the other clock sources on the graph (sharing.ConflictWatch), if any."""
        others = sorted(self.conflicts.others)
        if not others:
            return ''
        return (f'. Probable cause: {", ".join(others)} publishes on this graph too '
                '(see its warning)')

    def _warn_if_far_ahead(self, start, duration, now):
        ahead = start - now
        if ahead > max(duration, FUTURE_WARN_MIN_S):
            cause = self._conflict_hint() or (
                '. Probable cause: its publisher does not use sim time (set use_sim_time true '
                'on it; the simulator publishes /clock)')
            self.get_logger().warning(
                f'joint_trajectory starts {ahead:.6g} s after the simulator clock ({now:.3f} s '
                f'of sim time), more than its own {duration:g} s: the joints wait until '
                f'then{cause}', throttle_duration_sec=WARN_THROTTLE_S)

    def _take_trajectories(self):
        """
        Handle every joint_trajectory that is already waiting, before stepping.

        At real_time_factor 0 a tick covers many publish periods; a trajectory that the
        executor would only hand over after the next tick would lag sim time by two ticks
        (it is stamped with the command source's clock, one tick behind), and at a few
        hundred times real time that is more than a gait's horizon. The timer and the
        subscription share the node's mutually exclusive callback group, so the two never
        take messages at the same time.
        """
        for msg in take_messages(self._trajectory_sub, raw=False):
            self.receive_trajectory(msg)

    # ------------------------------------------------------------ services

    def reset_robot(self) -> None:
        """Robot back to its initial pose at rest; sim time goes on (reset_simulation)."""
        now = self.pacer.reset_robot()
        self.get_logger().info(f'reset_simulation at sim time {now:.3f} s')

    def _on_reset(self, request, response):
        self.reset_robot()
        return response

    def _on_pause(self, request, response):
        self.pacer.set_paused(True)
        return response

    def _on_unpause(self, request, response):
        self.pacer.set_paused(False)
        return response

    # ------------------------------------------------------------ introspection

    @property
    def simulation(self) -> SnakeSimulation:
        """Return the model being run (for in-process tests)."""
        return self.pacer.sim

    @property
    def paused(self) -> bool:
        return self.pacer.paused

    @property
    def refused_steps(self) -> int:
        """Integration steps refused because they would have made the state non-finite."""
        return self.pacer.sim.refused_steps


def main(args=None):
    ros_common.spin_node(SimulatorNode, args, node_name=NODE_NAME,
                         description=__doc__.split('\n\n')[0])


if __name__ == '__main__':
    main()
