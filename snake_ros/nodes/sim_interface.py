"""
The standard simulation-control interface (simulation_interfaces) of ``snake_simulator``.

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

One step is one publish period: 1/publish_rate s of sim time (publish_rate / dt
integration substeps), after which joint_states, odom, com, /tf (and module_poses and
markers at visualization_rate) are published as in free run, and /clock
(snake_ros.nodes.sim_steps runs the steps).

States. PLAYING = physics running; PAUSED = physics paused (``pause_physics`` too);
STOPPED = paused after a reset of time and state (as the standard defines it: "pausing
and resetting with ALL"), until a step or play moves it on.

Without the interface packages (ImportError) the node runs without these services and
says so in one warning (/tf is one of the outputs, snake_ros.nodes.sim_outputs).
"""

import numpy as np

from snake_ros.nodes import sim_entity
from snake_ros.nodes.qos import FEEDBACK_QOS
from snake_ros.nodes.sim_entity import ENTITY
from snake_ros.nodes.sim_outputs import stamp_of
from snake_ros.nodes.sim_steps import result_msg
from snake_ros.nodes.sim_steps import SimSteps


def _import_interfaces():
    """Import the simulation_interfaces types; return them, or (None, reason)."""
    try:
        from simulation_interfaces import action, msg, srv
        from rclpy.action import ActionServer, CancelResponse, GoalResponse
    except ImportError as error:
        return None, f'{type(error).__name__}: {error}'
    return {'msg': msg, 'srv': srv, 'action': action, 'ActionServer': ActionServer,
            'CancelResponse': CancelResponse, 'GoalResponse': GoalResponse}, None


class SimInterface:
    """
    simulation_interfaces services and action on a SimulatorNode.

    It drives the node's pacer (snake_ros.nodes.pacing): its stepping, resets and
    pause, under the pacer's lock, so stepped periods are the periods of a free run.
    """

    def __init__(self, node, odom_frame='odom', head_frame='head_link'):
        self._node = node
        self._pacer = node.pacer
        self._odom_frame = odom_frame
        self._stopped_at = None          # sim time at which STOPPED was entered, or None
        self.available = False
        logger = node.get_logger()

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
            self._pacer.set_paused(True)

    # ------------------------------------------------------------ endpoints

    def _create_endpoints(self):
        node, srv = self._node, self._srv
        node.create_service(srv.GetSimulatorFeatures, '~/get_simulator_features',
                            self._on_get_features)
        node.create_service(srv.GetSimulationState, '~/get_simulation_state',
                            self._on_get_state)
        node.create_service(srv.SetSimulationState, '~/set_simulation_state',
                            self._on_set_state)
        steps = SimSteps(node, self._msg, self._action, self._clear_stopped)
        node.create_service(srv.StepSimulation, '~/step_simulation', steps.on_step)
        node.create_service(srv.ResetSimulation, '~/reset_simulation', self._on_reset)
        node.create_service(srv.GetEntityState, '~/get_entity_state', self._on_get_entity)
        node.create_service(srv.SetEntityState, '~/set_entity_state', self._on_set_entity)
        types = self._types
        self._action_server = types['ActionServer'](
            node, self._action.SimulateSteps, '~/simulate_steps',
            execute_callback=steps.execute_steps,
            goal_callback=lambda goal: types['GoalResponse'].ACCEPT,
            cancel_callback=lambda goal_handle: types['CancelResponse'].ACCEPT,
            feedback_pub_qos_profile=FEEDBACK_QOS)

    def features(self):
        """Return the SimulatorFeatures values implemented here (exactly these)."""
        f = self._msg.SimulatorFeatures
        return [f.ENTITY_STATE_GETTING, f.ENTITY_STATE_SETTING,
                f.SIMULATION_RESET, f.SIMULATION_RESET_TIME, f.SIMULATION_RESET_STATE,
                f.SIMULATION_STATE_GETTING, f.SIMULATION_STATE_SETTING,
                f.SIMULATION_STATE_PAUSE,
                f.STEP_SIMULATION_SINGLE, f.STEP_SIMULATION_MULTIPLE,
                f.STEP_SIMULATION_ACTION]

    def _result(self, code, message=''):
        return result_msg(self._msg, code, message)

    def _ok(self):
        return self._result(self._msg.Result.RESULT_OK)

    # ------------------------------------------------------------ state

    def state(self) -> int:
        """Return the SimulationState value now: PLAYING, PAUSED or STOPPED."""
        s = self._msg.SimulationState
        pacer = self._pacer
        if not pacer.paused:
            self._stopped_at = None
            return s.STATE_PLAYING
        if self._stopped_at is not None and pacer.sim.t == self._stopped_at:
            return s.STATE_STOPPED
        self._stopped_at = None
        return s.STATE_PAUSED

    def _on_get_features(self, request, response):
        pacer = self._pacer
        response.features.features = self.features()
        response.features.spawn_formats = []
        response.features.custom_info = (
            f"snake_ros simulator: one entity '{ENTITY}' (head_link pose and twist in "
            f'odom; joints follow the joint_trajectory in force); one step = one publish '
            f'period = {pacer.period:g} s of sim time ({pacer.substeps} substeps of '
            f'dt = {pacer.sim.dt:g} s); SetEntityState ignores acceleration')
        return response

    def _on_get_state(self, request, response):
        with self._pacer.lock:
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
        with self._pacer.lock:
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
                self._stopped_at = self._pacer.sim.t
        node.get_logger().info(f'simulation state {names[current]} -> {names[target]}')
        response.result = self._ok()
        return response

    def _clear_stopped(self):
        self._stopped_at = None

    def _set_paused(self, paused: bool):
        if not paused:
            self._stopped_at = None
        self._pacer.set_paused(paused)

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
        pacer = self._pacer
        with pacer.lock:
            pacer.take_trajectories()      # the joints follow the newest trajectory received
            if scope == codes.SCOPE_TIME | codes.SCOPE_STATE:
                self._reset_all()
            elif scope == codes.SCOPE_TIME:
                self._reset_time()
            else:
                self._node.reset_robot()
            if self._stopped_at is not None:
                self._stopped_at = pacer.sim.t
        response.result = self._ok()
        return response

    def _reset_all(self):
        """As if started again: time 0, the initial pose at rest, joints straight (q = 0)."""
        self._pacer.reset_all()
        self._node.get_logger().info('reset (time and state): sim time 0, initial pose')

    def _reset_time(self):
        """Sim time back to 0; pose, velocities and joint motion go on (trajectory shifted)."""
        shift = self._pacer.reset_time()
        self._node.get_logger().info(f'reset (time): sim time {shift:.3f} s -> 0')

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
        with self._pacer.lock:
            sim = self._pacer.sim
            pose, eta = sim.pose.tolist(), sim.eta.tolist()
            acceleration = np.asarray(sim.head_acceleration(), dtype=float).tolist()
            stamp = stamp_of(sim.t)
        sim_entity.fill_entity_state(response.state, self._odom_frame, stamp, pose, eta,
                                     acceleration)
        response.result = self._ok()
        return response

    def _on_set_entity(self, request, response):
        missing = self._check_entity(request.entity)
        if missing is not None:
            response.result = missing
            return response
        state = request.state
        error = sim_entity.entity_state_error(state, self._odom_frame)
        if error is not None:
            kind, reason = error
            code = (self._srv.SetEntityState.Response.INVALID_POSE
                    if kind == sim_entity.INVALID_POSE
                    else self._msg.Result.RESULT_OPERATION_FAILED)
            response.result = self._result(code, reason)
            return response
        pose, eta = sim_entity.head_state_of(state)
        with self._pacer.lock:
            self._pacer.take_trajectories()
            self._pacer.set_head_state(pose, eta)   # the joints stay on the commanded motion
        response.result = self._ok()
        return response


def attach(node, odom_frame='odom', head_frame='head_link') -> SimInterface:
    """Create the interface on the simulator ``node`` (services only if the types import)."""
    return SimInterface(node, odom_frame, head_frame)


__all__ = ['ENTITY', 'SimInterface', 'attach']
