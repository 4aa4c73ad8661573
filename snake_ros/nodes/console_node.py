"""
Node ``snake_console``: a live page in the browser for a running robot.

    snake-console [--host 127.0.0.1] [--port 8080] [--allow-remote] [--ros-args -r __ns:=/a]
    bringup --console [--port N]

(The executable and the server glue: snake_ros.nodes.console; the in-place reader:
snake_ros.nodes.console_tap.)

The node joins the robot of its namespace over the ROS graph (``snake_simulator``,
``snake_gait`` and ``snake_adaptation``) and serves one page (snake_ros/nodes/console.html,
with no outside asset) from the standard library's HTTP server. Everything it shows and
changes goes through the interfaces any ROS client uses:

- shown: the robot (modules, wheels, head) and the head's trail, sim time and the
  real-time factor achieved over the last seconds of wall time, the simulation
  state (``~/get_simulation_state``), ``slip_factor`` with ``gait/omega`` and
  ``gait/celerity`` per completed cycle, the parameters in force (``mu_s``, ``mu_k``,
  ``real_time_factor``, ``friction_zones.*``, ``omega``, ``enabled``, ``strategy``,
  read every POLL_PERIOD_S) and the adaptation's status on ``/diagnostics`` when
  diagnostic_msgs is installed;
- changed: those parameters through each node's parameter services (a refused value
  comes back with the node's own reason), pause, play, step and reset through the
  simulator's simulation_interfaces services, or its std_srvs services where the
  interface types are not built (no step then).

It is cheap by construction: the node does its work WAKE_PERIOD_S of wall time apart
(on an executor thread of its own, sooner while a request of the page waits; in
``bringup --console`` on a timer of bringup's executor, see console.Console), and
its state subscriptions keep one sample, so the robot's rate of publishing does not set
the console's work. Where the robot and sim time come from depends on how it runs:

- ``snake-console`` (its own process): ``markers`` and ``/clock``; it subscribes to
  ``markers``, which the simulator computes only for a subscriber, only while a page is
  open;
- ``bringup --console`` (the robot's process and context): a SimulatorTap (console_tap) reads the
  simulator's sim time, pose and joint angles at each wake of the console's thread,
  and the three nodes' parameters in force and the simulation state every
  POLL_PERIOD_S, in place: the simulator publishes nothing more for the console (no
  ``markers``, no other ``/clock`` reader) and bringup's executor answers no service
  call but the page's own requests, which go through the services as from another
  process; so do the cycle topics and ``/diagnostics``.
"""

import math
import threading
import time

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64
from std_srvs.srv import Empty
from visualization_msgs.msg import MarkerArray

from .console_tap import parameter_ranges
from .console_tap import parameter_value
from .console_tap import READ
from ..control.strategy import STRATEGIES
from ..model.separation import SEPARATION_THRESHOLD_PP

NODE_NAME = 'snake_console'
WAKE_PERIOD_S = 0.1          # wall time between two turns of the console's executor
POLL_PERIOD_S = 0.5          # wall time between two reads of the parameters and state
GRAPH_PERIOD_S = 1.0         # wall time between two looks for the robot on the graph
RTF_WINDOW_S = 3.0           # wall time over which the achieved real-time factor is taken
TRAIL_POINTS = 300           # head positions kept for the trail
CYCLES_KEPT = 60             # completed cycles kept for the plots
WATCH_TIMEOUT_S = 3.0        # wall time after the page's last look that markers are kept
REQUEST_TIMEOUT_S = 5.0      # wall time a request of the page waits for the node's answer

# Each control of the page: parameter name -> node that holds it.
CONTROLS = {
    'mu_s': 'snake_simulator', 'mu_k': 'snake_simulator',
    'real_time_factor': 'snake_simulator', 'omega': 'snake_gait',
    'enabled': 'snake_adaptation', 'strategy': 'snake_adaptation',
}
ACTIONS = ('pause', 'play', 'step', 'reset')
MAX_STEPS = 100000

LATEST = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
CYCLE_QOS = QoSProfile(depth=100)


def _interfaces():
    """simulation_interfaces' msg and srv modules, or None where they are not built."""
    try:
        from simulation_interfaces import msg, srv
    except ImportError:
        return None
    return msg, srv


class ConsoleNode(Node):
    """The ROS side of the console: what the page shows, and the requests it makes."""

    def __init__(self, tap=None, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.tap = tap                   # a SimulatorTap in the simulator's process
        self.lock = threading.Lock()
        self.progress = 0                # new work done (the wake loop stops when idle)
        self.taken = set()               # LATEST topics taken in this wake
        self.pending = 0                 # requests of the page waiting for an answer
        self.wake = threading.Event()
        self._joined = False
        self._clock = []                 # (wall s, sim s) of /clock, last RTF_WINDOW_S
        self._body = []
        self._wheels = []
        self._trail = []
        self._omega = None
        self._celerity = None
        self._cycles = []
        self._params = {}
        self._ranges = {}
        self._state = None
        self._adaptation_status = {}
        self._last_poll = -math.inf
        self._last_graph = -math.inf
        ns = self.get_namespace().rstrip('/')
        self.robot = {name: f'{ns}/{name}' for name in READ}
        self._param_clients = {name: AsyncParameterClient(self, full)
                               for name, full in self.robot.items()}
        sim = self.robot['snake_simulator']
        self._interfaces = _interfaces()
        if self._interfaces is not None:
            _, srv = self._interfaces
            self._sim_state = self.create_client(srv.GetSimulationState,
                                                 f'{sim}/get_simulation_state')
            self._set_state = self.create_client(srv.SetSimulationState,
                                                 f'{sim}/set_simulation_state')
            self._step = self.create_client(srv.StepSimulation, f'{sim}/step_simulation')
            self._reset = self.create_client(srv.ResetSimulation, f'{sim}/reset_simulation')
        else:
            self._std = {action: self.create_client(Empty, name) for action, name in (
                ('pause', 'pause_physics'), ('play', 'unpause_physics'),
                ('reset', 'reset_simulation'))}
        if tap is None:
            self.create_subscription(Clock, '/clock', self._on_clock, LATEST)
        self._markers = None             # subscribed only while a page is open
        self.last_view = -math.inf       # wall time the page last asked for the state
        self.create_subscription(Float64, 'gait/omega', self._on_omega, LATEST)
        self.create_subscription(Float64, 'gait/celerity', self._on_celerity, LATEST)
        self.create_subscription(Float64, 'slip_factor', self._on_slip, CYCLE_QOS)
        try:
            from diagnostic_msgs.msg import DiagnosticArray
        except ImportError:
            pass
        else:
            self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                     QoSProfile(depth=10))

    # ---------------------------------------------------------------- subscriptions

    def _fresh(self, topic) -> bool:
        """
        Count a sample of a LATEST topic as new work once per wake; True if it is the first.

        At real_time_factor 0 there is a new /clock and markers sample at every turn of
        the executor; counting each would keep the wake loop from ever going idle.
        """
        if topic in self.taken:
            return False
        self.taken.add(topic)
        self.progress += 1
        return True

    def _on_clock(self, msg):
        self._fresh('clock')
        self._add_clock(msg.clock.sec + msg.clock.nanosec * 1e-9)

    def _add_clock(self, sim):
        now = time.monotonic()
        with self.lock:
            if self._clock and sim < self._clock[-1][1]:
                self._clock = []          # time went back: another run
            self._clock.append((now, sim))
            while self._clock and now - self._clock[0][0] > RTF_WINDOW_S:
                self._clock.pop(0)

    def _on_markers(self, msg):
        if not self._fresh('markers'):
            return
        body = wheels = None
        for marker in msg.markers:
            if marker.ns == 'snake' and marker.id == 0:
                body = [[round(p.x, 4), round(p.y, 4)] for p in marker.points]
            elif marker.ns == 'snake' and marker.id == 1:
                wheels = [[round(p.x, 4), round(p.y, 4)] for p in marker.points]
        self._add_shape(body, wheels)

    def _add_shape(self, body, wheels):
        with self.lock:
            if wheels:
                self._wheels = wheels
            if body:
                self._body = body
                head = body[0]      # the nose: origin of module 1's frame (head_link)
                if not self._trail or math.dist(self._trail[-1], head) > 1e-3:
                    self._trail.append(head)
                    del self._trail[:-TRAIL_POINTS]

    def _on_omega(self, msg):
        self._fresh('omega')
        self._omega = float(msg.data)

    def _on_celerity(self, msg):
        self._fresh('celerity')
        self._celerity = float(msg.data)

    def _on_slip(self, msg):
        self.progress += 1
        slip = float(msg.data)
        c = self._celerity
        cycle = {'slip': slip, 'omega': self._omega, 'c': c,
                 'v1x': None if c is None else c * (1.0 - slip / 100.0),
                 't': self._sim_time()}
        with self.lock:
            self._cycles.append(cycle)
            del self._cycles[:-CYCLES_KEPT]

    def _on_diagnostics(self, msg):
        self.progress += 1
        # Named after the node: its full name, with or without the leading slash.
        wanted = self.robot['snake_adaptation'].lstrip('/')
        for status in msg.status:
            if status.name.lstrip('/') == wanted:
                with self.lock:
                    self._adaptation_status = {v.key: v.value for v in status.values}
                    self._adaptation_status['message'] = status.message

    def _sim_time(self):
        with self.lock:
            return self._clock[-1][1] if self._clock else None

    # ---------------------------------------------------------------- periodic work

    def tick(self):
        """Look for the robot and read its parameters and state (at most every period)."""
        now = time.monotonic()
        watched = now - self.last_view < WATCH_TIMEOUT_S
        if self.tap is not None:
            t, body, wheels = self.tap.read(shape=watched)
            self._add_clock(t)
            if watched:
                self._add_shape(body, wheels)
        # The simulator computes markers only for a subscriber: take them while watched.
        elif watched and self._markers is None:
            self._markers = self.create_subscription(MarkerArray, 'markers',
                                                     self._on_markers, LATEST)
        elif not watched and self._markers is not None:
            self.destroy_subscription(self._markers)
            self._markers = None
        if now - self._last_graph >= GRAPH_PERIOD_S:
            self._last_graph = now
            ns = self.get_namespace()
            found = ('snake_simulator', ns) in self.get_node_names_and_namespaces()
            if found and not self._joined:
                self.get_logger().info(f'joined the robot {self.robot["snake_simulator"]}')
                self._last_poll = -math.inf
            elif self._joined and not found:
                self.get_logger().info('the robot left the graph; waiting for it')
            self._joined = found
        if not self._joined or now - self._last_poll < POLL_PERIOD_S:
            return
        self._last_poll = now
        if self.tap is not None:        # in place: no service call for the robot to answer
            params = self.tap.parameters()
            state = self._state_name(self.tap.state()) if self._interfaces else None
            with self.lock:
                self._params.update(params)
                if not self._ranges:
                    self._ranges = self.tap.ranges()
                self._state = state
            return
        for node, names in READ.items():
            client = self._param_clients[node]
            if not client.services_are_ready():
                continue
            future = client.get_parameters(names)
            future.add_done_callback(lambda f, n=node, k=names: self._on_params(n, k, f))
            if node not in self._ranges:
                future = client.describe_parameters(names)
                future.add_done_callback(lambda f, n=node: self._on_describe(n, f))
        if self._interfaces is not None and self._sim_state.service_is_ready():
            _, srv = self._interfaces
            future = self._sim_state.call_async(srv.GetSimulationState.Request())
            future.add_done_callback(self._on_sim_state)

    def _on_params(self, node, names, future):
        self.progress += 1
        response = future.result()
        if response is None:
            return
        with self.lock:
            for name, value in zip(names, response.values):
                self._params[name] = parameter_value(value)

    def _on_describe(self, node, future):
        self.progress += 1
        response = future.result()
        if response is None:
            return
        ranges = parameter_ranges(response.descriptors)
        with self.lock:
            self._ranges[node] = ranges

    def _on_sim_state(self, future):
        self.progress += 1
        response = future.result()
        if response is None:
            return
        with self.lock:
            self._state = self._state_name(response.state.state)

    def _state_name(self, value):
        msg, _ = self._interfaces
        names = {msg.SimulationState.STATE_STOPPED: 'stopped',
                 msg.SimulationState.STATE_PLAYING: 'playing',
                 msg.SimulationState.STATE_PAUSED: 'paused'}
        return names.get(value, str(value))

    # ---------------------------------------------------------------- the page's view

    def snapshot(self) -> dict:
        """Everything the page draws, as plain data (JSON)."""
        self.last_view = time.monotonic()
        with self.lock:
            rtf = None
            if len(self._clock) >= 2:
                (w0, s0), (w1, s1) = self._clock[0], self._clock[-1]
                if w1 - w0 > 0.5:
                    rtf = (s1 - s0) / (w1 - w0)
            ranges = {}
            for per_node in self._ranges.values():
                ranges.update(per_node)
            cycles = list(self._cycles)
            status = dict(self._adaptation_status)
            plateau = status.get('plateau')
            try:
                plateau = float(plateau) if plateau not in (None, '') else None
            except ValueError:
                plateau = None
            if plateau is not None and not math.isfinite(plateau):
                plateau = None
            if plateau is None:
                plateau = _lowest_omega_slip(cycles)
            return {
                'joined': self._joined, 'robot': self.robot['snake_simulator'],
                'sim_time': self._clock[-1][1] if self._clock else None, 'rtf': rtf,
                'state': self._state if self._interfaces is not None else None,
                'body': self._body, 'wheels': self._wheels, 'trail': self._trail,
                'params': dict(self._params), 'ranges': ranges,
                'strategies': sorted(STRATEGIES), 'cycles': cycles,
                'plateau': plateau, 'threshold_pp': SEPARATION_THRESHOLD_PP,
                'adaptation': status, 'can_step': self._interfaces is not None,
            }

    # ---------------------------------------------------------------- the page's requests

    def _wait(self, future):
        """Block the calling (HTTP) thread until ``future`` is done; None on timeout."""
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        with self.lock:
            self.pending += 1
        self.wake.set()
        try:
            if not done.wait(REQUEST_TIMEOUT_S):
                return None
            return future.result()
        finally:
            with self.lock:
                self.pending -= 1

    def set_parameter(self, name, value) -> dict:
        """Set one control's parameter on its node; the node's answer and the value in force."""
        if name not in CONTROLS:
            return {'ok': False, 'reason': f'{name!r} is not a control of the console: must '
                    f'be one of {", ".join(CONTROLS)}'}
        node = CONTROLS[name]
        client = self._param_clients[node]
        if not client.services_are_ready():
            return {'ok': False, 'reason': f'{self.robot[node]} is not on the graph'}
        with self.lock:
            current = self._params.get(name)
        if isinstance(current, float) and isinstance(value, int) and \
                not isinstance(value, bool):
            value = float(value)        # JSON writes 1.0 as 1
        try:
            parameter = Parameter(name, value=value)
        except (TypeError, ValueError) as error:
            return {'ok': False, 'reason': f'{name} = {value!r} is not allowed: {error}'}
        response = self._wait(client.set_parameters([parameter]))
        if response is None:
            return {'ok': False, 'reason': f'{self.robot[node]} did not answer within '
                    f'{REQUEST_TIMEOUT_S:g} s'}
        result = response.results[0]
        got = self._wait(client.get_parameters([name]))
        if got is not None:
            with self.lock:
                self._params[name] = parameter_value(got.values[0])
        with self.lock:
            in_force = self._params.get(name)
        return {'ok': bool(result.successful), 'reason': result.reason, 'value': in_force}

    def act(self, action, steps=1) -> dict:
        """Pause, play, step ``steps`` publish periods, or reset the robot."""
        if action not in ACTIONS:
            return {'ok': False, 'reason': f'action {action!r} is not allowed: must be one of '
                    f'{", ".join(ACTIONS)}'}
        if self._interfaces is None:
            if action == 'step':
                return {'ok': False, 'reason': 'step needs simulation_interfaces, which is '
                        'not built here'}
            client, request = self._std[action], Empty.Request()
        else:
            msg, srv = self._interfaces
            if action in ('pause', 'play'):
                request = srv.SetSimulationState.Request()
                request.state.state = (msg.SimulationState.STATE_PAUSED if action == 'pause'
                                       else msg.SimulationState.STATE_PLAYING)
                client = self._set_state
            elif action == 'step':
                if not isinstance(steps, int) or isinstance(steps, bool) or \
                        not 1 <= steps <= MAX_STEPS:
                    return {'ok': False, 'reason': f'steps = {steps!r} is not allowed: must '
                            f'be a whole number from 1 to {MAX_STEPS}'}
                client, request = self._step, srv.StepSimulation.Request(steps=steps)
            else:
                client = self._reset
                request = srv.ResetSimulation.Request(
                    scope=srv.ResetSimulation.Request.SCOPE_STATE)
        if not client.service_is_ready():
            return {'ok': False, 'reason': f'{client.srv_name} is not on the graph'}
        response = self._wait(client.call_async(request))
        if response is None:
            return {'ok': False, 'reason': f'{client.srv_name} did not answer within '
                    f'{REQUEST_TIMEOUT_S:g} s'}
        self._last_poll = -math.inf
        self.wake.set()
        result = getattr(response, 'result', None)
        if result is None:
            return {'ok': True, 'reason': ''}
        ok = result.result == self._interfaces[0].Result.RESULT_OK or (
            action in ('pause', 'play') and result.result ==
            srv.SetSimulationState.Response.ALREADY_IN_TARGET_STATE)
        return {'ok': bool(ok), 'reason': result.error_message}


def _lowest_omega_slip(cycles):
    """Slip (%) of the cycles at the lowest ω seen (the plateau of the sweep's rule), or None."""
    measured = [c for c in cycles if c['omega'] is not None]
    if not measured:
        return None
    lowest = min(c['omega'] for c in measured)
    slips = sorted(c['slip'] for c in measured if abs(c['omega'] - lowest) <= 1e-9)
    return slips[len(slips) // 2]
