"""The standard simulation-control interface (simulation_interfaces) and /tf of ``snake_simulator``.

The simulator node creates one :class:`SimInterface` (``attach``) and delegates to it.
Under the node's namespace, as Gazebo's ros_gz does (``/snake_simulator/...`` by default):

| name | type |
|---|---|
| ``~/get_simulator_features`` | simulation_interfaces/srv/GetSimulatorFeatures |
| ``~/get_simulation_state`` | simulation_interfaces/srv/GetSimulationState |
| ``~/set_simulation_state`` | simulation_interfaces/srv/SetSimulationState |
| ``~/step_simulation`` | simulation_interfaces/srv/StepSimulation |
| ``~/simulate_steps`` | simulation_interfaces/action/SimulateSteps |
| ``~/reset_simulation`` | simulation_interfaces/srv/ResetSimulation |
| ``~/get_entity_state`` | simulation_interfaces/srv/GetEntityState |
| ``~/set_entity_state`` | simulation_interfaces/srv/SetEntityState |

and ``/tf`` (tf2_msgs/TFMessage): ``odom`` -> ``head_link`` at every publish period,
stamped in sim time, the pose of ``odom``.

One step is one publish period: 1/publish_rate s of sim time (publish_rate / dt
integration substeps), after which joint_states, odom, com, /tf (and module_poses and
markers at visualization_rate) are published as in free run, and /clock. The service
callback is a coroutine: it runs up to MOTION_BLOCK_PERIODS periods, then lets the
executor serve other callbacks (the gait's, when bringup runs all nodes in one
executor) before the next block, and replies when every step is done and published. A
single block (StepSimulation(1) at the defaults) runs without a break. The action steps
one period per turn of the executor, so feedback, cancel requests and other callbacks
get through between steps.

States. PLAYING = physics running; PAUSED = physics paused (``pause_physics`` too);
STOPPED = paused after a reset of time and state (as the standard defines it: "pausing
and resetting with ALL"), until a step or play moves it on.

Without the interface packages (ImportError) the node runs without these services and
says so in one warning; /tf needs only tf2_msgs.
"""

import math
import time

import numpy as np

from snake_ros.nodes import ros_common
from snake_ros.nodes.qos import FEEDBACK_QOS
from snake_ros.nodes.qos import TF_QOS
from snake_ros.model.trajectory import Trajectory

# Publish periods run between two turns of the executor in StepSimulation (the node's
# block of sampled joint motion; one call of the model).
MOTION_BLOCK_PERIODS = 10

ENTITY = 'snake'
WORLD_FRAMES = ('', 'odom')        # '' is the world frame in the standard, here odom
# Largest |x|, |y| accepted in odom (as the initial_x/initial_y parameters), m.
POSITION_LIMIT = 1.0e6
# A quaternion whose norm is this close to 1 is normalised; one farther off is refused.
QUATERNION_NORM_TOLERANCE = 1.0e-3
# Largest roll/pitch component (x, y of the unit quaternion) taken as a pure yaw.
TILT_TOLERANCE = 1.0e-6
# Wall time between two looks for a joint_trajectory while a step waits for one.
WAIT_POLL_S = 0.001


def _import_interfaces():
    """The simulation_interfaces types, or (None, reason)."""
    try:
        from simulation_interfaces import action, msg, srv
        from rclpy.action import ActionServer, CancelResponse, GoalResponse
    except ImportError as error:
        return None, f'{type(error).__name__}: {error}'
    return {'msg': msg, 'srv': srv, 'action': action, 'ActionServer': ActionServer,
            'CancelResponse': CancelResponse, 'GoalResponse': GoalResponse}, None


def _import_tf():
    try:
        from geometry_msgs.msg import TransformStamped
        from tf2_msgs.msg import TFMessage
    except ImportError as error:
        return None, f'{type(error).__name__}: {error}'
    return (TFMessage, TransformStamped), None


def _finite(*values) -> bool:
    return all(math.isfinite(v) for v in values)


class _Yield:
    """Awaitable that lets the executor serve other callbacks once, then resumes.

    rclpy runs a coroutine callback as a task and resumes a pending task at the start of
    its next turn. While the task is pending, its callback group (the node's mutually
    exclusive default group) is busy, so the node's own timers and guard conditions are
    left out of the executor's wait set; ``Executor.wake()`` (the executor's own guard
    condition, always waited on) makes the next turn come at once.
    """

    def __init__(self, node):
        self._node = node

    def __await__(self):
        executor = self._node.executor
        if executor is not None:
            executor.wake()
        yield


class HeadTransformBroadcaster:
    """odom -> head_link on /tf from a serialized template (ros_common.SerializedTemplate)."""

    def __init__(self, node, tf_types, odom_frame, head_frame):
        TFMessage, TransformStamped = tf_types
        transform = TransformStamped(child_frame_id=head_frame)
        transform.header.frame_id = odom_frame
        transform.transform.rotation.w = 1.0
        prefix = 'transforms[0]'
        self._out = ros_common.SerializedTemplate(TFMessage(transforms=[transform]), {
            'stamp': ('<i4', [f'{prefix}.header.stamp.sec', f'{prefix}.header.stamp.nanosec']),
            'translation': ('<f8', [f'{prefix}.transform.translation.x',
                                    f'{prefix}.transform.translation.y']),
            'rotation': ('<f8', [f'{prefix}.transform.rotation.z',
                                 f'{prefix}.transform.rotation.w']),
        })
        self._pub = node.create_publisher(TFMessage, '/tf', TF_QOS)
        self.wanted = False
        if not self._out.serialized:
            node.get_logger().warning(
                f'TFMessage is published as a message, not from a serialized template '
                f'({self._out.fallback_reason}); it is slower')

    def refresh(self):
        self.wanted = self._pub.get_subscription_count() > 0

    def publish(self, stamp, x, y, yaw):
        """Publish head_link at (x, y) m with ``yaw`` rad in odom, stamped (sec, nanosec)."""
        out = self._out
        out.view('stamp')[:] = stamp
        out.view('translation')[:] = (x, y)
        out.view('rotation')[:] = (math.sin(0.5 * yaw), math.cos(0.5 * yaw))
        self._pub.publish(out.data())


class SimInterface:
    """simulation_interfaces services and action, and /tf, on a SimulatorNode.

    It drives the node through its own stepping (``_run_periods``), reset and pause
    state, under the node's lock, so stepped periods are the periods of a free run.
    """

    def __init__(self, node, odom_frame='odom', head_frame='head_link'):
        self._node = node
        self._odom_frame = odom_frame
        self._stopped_at = None          # sim time at which STOPPED was entered, or None
        self.available = False
        self.tf = None
        logger = node.get_logger()
        node.declare_parameter('start_paused', False, ros_common.bool_descriptor(
            'start with the physics paused (PAUSED: nothing moves until play, '
            'unpause_physics or a step)', read_only=True))

        tf_types, tf_reason = _import_tf()
        if tf_types is None:
            logger.warning(f'tf2_msgs is not importable ({tf_reason}): no /tf')
        else:
            self.tf = HeadTransformBroadcaster(node, tf_types, odom_frame, head_frame)

        types, reason = _import_interfaces()
        if types is None:
            logger.warning(
                f'simulation_interfaces is not importable ({reason}): the standard '
                'simulation services (step, state, reset scopes, entity state) are off')
        else:
            self._types = types
            self._msg, self._srv, self._action = types['msg'], types['srv'], types['action']
            self._create_endpoints()
            self.available = True

        if node.get_parameter('start_paused').value:
            with node._lock:
                node._paused = True
                node._timer.timer_period_ns = int(node._timer_period() * 1e9)

    # ------------------------------------------------------------ hooks for the node

    def refresh(self):
        """Check the /tf subscribers (the node calls this once per tick)."""
        if self.tf is not None:
            self.tf.refresh()

    def publish_tf(self, stamp, pose):
        """/tf of the model pose (x, y, theta_1) at ``stamp``: head_link = F_1 turned by pi."""
        tf = self.tf
        if tf is not None and tf.wanted:
            tf.publish(stamp, float(pose[0]), float(pose[1]), float(pose[2]) + math.pi)

    # ------------------------------------------------------------ endpoints

    def _create_endpoints(self):
        node, srv = self._node, self._srv
        node.create_service(srv.GetSimulatorFeatures, '~/get_simulator_features',
                            self._on_get_features)
        node.create_service(srv.GetSimulationState, '~/get_simulation_state',
                            self._on_get_state)
        node.create_service(srv.SetSimulationState, '~/set_simulation_state',
                            self._on_set_state)
        node.create_service(srv.StepSimulation, '~/step_simulation', self._on_step)
        node.create_service(srv.ResetSimulation, '~/reset_simulation', self._on_reset)
        node.create_service(srv.GetEntityState, '~/get_entity_state', self._on_get_entity)
        node.create_service(srv.SetEntityState, '~/set_entity_state', self._on_set_entity)
        types = self._types
        self._action_server = types['ActionServer'](
            node, self._action.SimulateSteps, '~/simulate_steps',
            execute_callback=self._execute_steps,
            goal_callback=lambda goal: types['GoalResponse'].ACCEPT,
            cancel_callback=lambda goal_handle: types['CancelResponse'].ACCEPT,
            feedback_pub_qos_profile=FEEDBACK_QOS)

    def features(self):
        """The SimulatorFeatures values implemented here (exactly these)."""
        f = self._msg.SimulatorFeatures
        return [f.ENTITY_STATE_GETTING, f.ENTITY_STATE_SETTING,
                f.SIMULATION_RESET, f.SIMULATION_RESET_TIME, f.SIMULATION_RESET_STATE,
                f.SIMULATION_STATE_GETTING, f.SIMULATION_STATE_SETTING,
                f.SIMULATION_STATE_PAUSE,
                f.STEP_SIMULATION_SINGLE, f.STEP_SIMULATION_MULTIPLE,
                f.STEP_SIMULATION_ACTION]

    def _result(self, code, message=''):
        return self._msg.Result(result=code, error_message=message)

    def _ok(self):
        return self._result(self._msg.Result.RESULT_OK)

    # ------------------------------------------------------------ state

    def state(self) -> int:
        """SimulationState value now: PLAYING, PAUSED or STOPPED."""
        s = self._msg.SimulationState
        node = self._node
        if not node._paused:
            self._stopped_at = None
            return s.STATE_PLAYING
        if self._stopped_at is not None and node._sim.t == self._stopped_at:
            return s.STATE_STOPPED
        self._stopped_at = None
        return s.STATE_PAUSED

    def _on_get_features(self, request, response):
        node = self._node
        response.features.features = self.features()
        response.features.spawn_formats = []
        response.features.custom_info = (
            f"snake_ros simulator: one entity '{ENTITY}' (head_link pose and twist in "
            f"odom; joints follow the joint_trajectory in force); one step = one publish "
            f"period = {node._period:g} s of sim time ({node._substeps} substeps of "
            f"dt = {node._sim.dt:g} s); SetEntityState ignores acceleration")
        return response

    def _on_get_state(self, request, response):
        with self._node._lock:
            response.state.state = self.state()
        response.result = self._ok()
        return response

    def _on_set_state(self, request, response):
        s = self._msg.SimulationState
        codes = self._srv.SetSimulationState.Response
        names = {s.STATE_STOPPED: 'STOPPED', s.STATE_PLAYING: 'PLAYING',
                 s.STATE_PAUSED: 'PAUSED', s.STATE_QUITTING: 'QUITTING',
                 s.STATE_NO_WORLD: 'NO_WORLD', s.STATE_LOADING_WORLD: 'LOADING_WORLD'}
        target = request.state.state
        node = self._node
        with node._lock:
            current = self.state()
            if target not in (s.STATE_STOPPED, s.STATE_PLAYING, s.STATE_PAUSED):
                name = names.get(target, 'not a SimulationState value')
                response.result = self._result(
                    self._msg.Result.RESULT_FEATURE_UNSUPPORTED,
                    f'state.state = {target} ({name}) is not supported: use STOPPED (0), '
                    'PLAYING (1) or PAUSED (2)')
                return response
            if target == current:
                response.result = self._result(
                    codes.ALREADY_IN_TARGET_STATE, f'the simulation is already {names[target]}')
                return response
            if target == s.STATE_PAUSED and current == s.STATE_STOPPED:
                response.result = self._result(
                    codes.INCORRECT_TRANSITION,
                    'STOPPED -> PAUSED is not a transition of the standard: play, or step')
                return response
            if target == s.STATE_PLAYING:
                self._set_paused(False)
            elif target == s.STATE_PAUSED:
                self._set_paused(True)
            else:
                self._set_paused(True)
                self._reset_all()
                self._stopped_at = node._sim.t
        node.get_logger().info(f'simulation state {names[current]} -> {names[target]}')
        response.result = self._ok()
        return response

    def _set_paused(self, paused: bool):
        node = self._node
        if node._paused == paused:
            return
        node._paused = paused
        node._timer.timer_period_ns = int(node._timer_period() * 1e9)
        if not paused:
            self._stopped_at = None
            node._restart_pacing()

    # ------------------------------------------------------------ stepping

    def _not_steppable_reason(self):
        if not self._node._paused:
            return 'the simulation is PLAYING: pause it first (steps run only when paused)'
        if not self._node.context.ok():
            return 'the node is shutting down'
        return None

    def _try_step_block(self, wanted: int):
        """Run up to ``wanted`` publish periods (each published, then /clock).

        Returns how many ran, or None while the physics waits for a joint_trajectory: it
        first takes the trajectories already received and, like the free run, waits up to
        trajectory_wait s of wall time for a new one when the one in force is about to
        run out (the caller lets the executor run meanwhile).
        """
        node = self._node
        with node._lock:
            node._take_trajectories()
            if not node._ready_to_step():
                return None
            node._refresh_subscribers()
            done = node._run_periods(wanted)
            node._publish_clock_msg()
        self._stopped_at = None
        return done

    async def _run_steps(self, steps: int, block: int):
        """Run ``steps`` periods, ``block`` at most between two turns of the executor.

        Returns (steps done, None), or (steps done, the one-line reason it stopped early).
        """
        done = 0
        while done < steps:
            reason = self._not_steppable_reason()
            if reason:
                return done, reason
            ran = self._try_step_block(min(steps - done, block))
            if ran is None:                   # waiting for a trajectory
                time.sleep(WAIT_POLL_S)
                await _Yield(self._node)
                continue
            done += ran
            if done < steps:
                await _Yield(self._node)
        return done, None

    async def _on_step(self, request, response):
        codes = self._msg.Result
        steps = int(request.steps)
        with self._node._lock:
            reason = self._not_steppable_reason()
            if reason is not None:
                response.result = self._result(
                    codes.RESULT_OPERATION_FAILED, f'step_simulation refused: {reason}')
                return response
        done, reason = await self._run_steps(steps, MOTION_BLOCK_PERIODS)
        if reason is not None:
            response.result = self._result(
                codes.RESULT_OPERATION_FAILED,
                f'step_simulation stopped after {done} of {steps} steps: {reason}')
        else:
            response.result = self._ok()
        return response

    async def _execute_steps(self, goal_handle):
        """SimulateSteps: one period per turn of the executor, feedback after each."""
        codes = self._msg.Result
        action = self._action.SimulateSteps
        result = action.Result()
        steps = int(goal_handle.request.steps)
        feedback = action.Feedback(completed_steps=0, remaining_steps=steps)
        done = 0
        while done < steps:
            if goal_handle.is_cancel_requested:
                goal_handle.canceled()
                result.result = self._result(
                    codes.RESULT_OK, f'canceled after {done} of {steps} steps')
                return result
            _, reason = await self._run_steps(1, 1)
            if reason is not None:
                goal_handle.abort()
                result.result = self._result(
                    codes.RESULT_OPERATION_FAILED,
                    f'simulate_steps stopped after {done} of {steps} steps: {reason}')
                return result
            done += 1
            feedback.completed_steps = done
            feedback.remaining_steps = steps - done
            goal_handle.publish_feedback(feedback)
            await _Yield(self._node)
        goal_handle.succeed()
        result.result = self._ok()
        return result

    # ------------------------------------------------------------ reset

    def _on_reset(self, request, response):
        codes = self._srv.ResetSimulation.Request
        scope = int(request.scope)
        if scope in (codes.SCOPE_DEFAULT, codes.SCOPE_ALL):
            scope = codes.SCOPE_TIME | codes.SCOPE_STATE
        elif scope & codes.SCOPE_SPAWNED or scope & ~(codes.SCOPE_TIME | codes.SCOPE_STATE):
            response.result = self._result(
                self._msg.Result.RESULT_FEATURE_UNSUPPORTED,
                f'scope = {request.scope} is not supported: use SCOPE_TIME (1), SCOPE_STATE '
                '(2), both (3), SCOPE_ALL (255) or SCOPE_DEFAULT (0); nothing is spawned here')
            return response
        node = self._node
        with node._lock:
            node._take_trajectories()      # the joints follow the newest trajectory received
            if scope == codes.SCOPE_TIME | codes.SCOPE_STATE:
                self._reset_all()
            elif scope == codes.SCOPE_TIME:
                self._reset_time()
            else:
                node._on_reset(None, None)
            if self._stopped_at is not None:
                self._stopped_at = node._sim.t
        response.result = self._ok()
        return response

    def _after_time_change(self):
        node = self._node
        node._motion_block = None
        node._waited_out = None
        if node._wait_started is not None:
            node._end_wait()
        node._last_clock_stamp = None
        node._restart_pacing()
        node._publish_clock_msg()      # every use_sim_time node sees the jump at once

    def _reset_all(self):
        """As if started again: time 0, the initial pose at rest, joints straight (q = 0)."""
        node = self._node
        n = len(node._joint_names)
        node._trajectory = None
        node._sim.reset(np.zeros(n), np.zeros(n), pose=node._initial_pose, t=0.0)
        self._after_time_change()
        node.get_logger().info('reset (time and state): sim time 0, initial pose')

    def _reset_time(self):
        """Sim time back to 0; pose, velocities and joint motion go on (trajectory shifted)."""
        node = self._node
        sim = node._sim
        shift = sim.t
        trajectory = node._trajectory
        if trajectory is not None:
            node._trajectory = Trajectory(trajectory.points, trajectory.start_time - shift)
        sim.reset(sim.q, sim.qd, pose=sim.pose, eta=sim.eta, t=0.0)
        self._after_time_change()
        node.get_logger().info(f'reset (time): sim time {shift:.3f} s -> 0')

    # ------------------------------------------------------------ entity state

    def _check_entity(self, name):
        if name != ENTITY:
            return self._result(self._msg.Result.RESULT_NOT_FOUND,
                                f"entity = '{name}' is not found: the only entity is "
                                f"'{ENTITY}'")
        return None

    def _on_get_entity(self, request, response):
        missing = self._check_entity(request.entity)
        if missing is not None:
            response.result = missing
            return response
        node = self._node
        with node._lock:
            sim = node._sim
            x, y, theta = sim.pose.tolist()
            v_x, v_y, omega = sim.eta.tolist()
            a_x, a_y, alpha = np.asarray(sim.head_acceleration(), dtype=float).tolist()
            sec, nanosec = node._stamp()
        c, s = math.cos(theta), math.sin(theta)
        state = response.state
        state.header.frame_id = self._odom_frame
        state.header.stamp.sec, state.header.stamp.nanosec = int(sec), int(nanosec)
        yaw = theta + math.pi
        state.pose.position.x, state.pose.position.y = x, y
        state.pose.orientation.z = math.sin(0.5 * yaw)
        state.pose.orientation.w = math.cos(0.5 * yaw)
        # Twist of head_link in odom axes: R(theta_1) (V_1x, V_1y); acceleration likewise,
        # with the transport term of the turning frame F_1.
        state.twist.linear.x = c * v_x - s * v_y
        state.twist.linear.y = s * v_x + c * v_y
        state.twist.angular.z = omega
        ax, ay = a_x - omega * v_y, a_y + omega * v_x
        state.acceleration.linear.x = c * ax - s * ay
        state.acceleration.linear.y = s * ax + c * ay
        state.acceleration.angular.z = alpha
        response.result = self._ok()
        return response

    def _entity_state_error(self, state):
        """(result code, one-line reason) for a state that cannot be set, or None."""
        invalid = self._srv.SetEntityState.Response.INVALID_POSE
        failed = self._msg.Result.RESULT_OPERATION_FAILED
        frame = state.header.frame_id
        if frame not in WORLD_FRAMES:
            return failed, (f"state.header.frame_id = '{frame}' is not allowed: use "
                            f"'{self._odom_frame}' or '' (the world frame)")
        p, o = state.pose.position, state.pose.orientation
        for name, value in (('x', p.x), ('y', p.y), ('z', p.z)):
            if not _finite(value):
                return invalid, f'state.pose.position.{name} = {value} is not allowed: not finite'
        for name, value in (('x', p.x), ('y', p.y)):
            if abs(value) > POSITION_LIMIT:
                return invalid, (f'state.pose.position.{name} = {value:g} is not allowed: '
                                 f'|{name}| <= {POSITION_LIMIT:g} m')
        if p.z != 0.0:
            return invalid, (f'state.pose.position.z = {p.z:g} is not allowed: the robot '
                             'moves in the plane z = 0')
        quaternion = (o.x, o.y, o.z, o.w)
        if not _finite(*quaternion):
            return invalid, f'state.pose.orientation = {quaternion} is not allowed: not finite'
        norm = math.sqrt(sum(v * v for v in quaternion))
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            return invalid, (f'state.pose.orientation = {quaternion} is not allowed: not a '
                             f'unit quaternion (norm {norm:.6g})')
        if abs(o.x) / norm > TILT_TOLERANCE or abs(o.y) / norm > TILT_TOLERANCE:
            return invalid, (f'state.pose.orientation = {quaternion} is not allowed: it tilts '
                             'the robot out of the plane (only a rotation about z)')
        t = state.twist
        for name, value in (('linear.x', t.linear.x), ('linear.y', t.linear.y),
                            ('linear.z', t.linear.z), ('angular.x', t.angular.x),
                            ('angular.y', t.angular.y), ('angular.z', t.angular.z)):
            if not _finite(value):
                return failed, f'state.twist.{name} = {value} is not allowed: not finite'
        for name, value in (('linear.z', t.linear.z), ('angular.x', t.angular.x),
                            ('angular.y', t.angular.y)):
            if value != 0.0:
                return failed, (f'state.twist.{name} = {value:g} is not allowed: the robot '
                                'moves in the plane (must be 0)')
        return None

    def _on_set_entity(self, request, response):
        missing = self._check_entity(request.entity)
        if missing is not None:
            response.result = missing
            return response
        state = request.state
        error = self._entity_state_error(state)
        if error is not None:
            response.result = self._result(*error)
            return response
        o = state.pose.orientation
        yaw = 2.0 * math.atan2(o.z, o.w)
        theta = yaw - math.pi              # head_link is F_1 turned by pi about z
        c, s = math.cos(theta), math.sin(theta)
        vx, vy = state.twist.linear.x, state.twist.linear.y
        eta = (c * vx + s * vy, -s * vx + c * vy, state.twist.angular.z)   # R(theta_1)^T v
        theta = math.atan2(math.sin(theta), math.cos(theta))
        node = self._node
        with node._lock:
            node._take_trajectories()
            now = node._sim.t
            if node._trajectory is None:
                q = qd = np.zeros(len(node._joint_names))
            else:       # the joints stay on the commanded motion
                q, qd, _ = node._trajectory.sample(now)
            node._sim.reset(q, qd, pose=(state.pose.position.x, state.pose.position.y, theta),
                            eta=eta, t=now)
        response.result = self._ok()
        return response


def attach(node, odom_frame='odom', head_frame='head_link') -> SimInterface:
    """Create the interface on the simulator ``node`` (services only if the types import)."""
    return SimInterface(node, odom_frame, head_frame)


__all__ = ['ENTITY', 'HeadTransformBroadcaster', 'SimInterface', 'attach']
