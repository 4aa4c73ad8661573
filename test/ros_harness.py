"""
Process-level test harness for the snake_ros executables.

Starts the installed executables (``lib/snake_ros/<exe>`` under the prefix that
``ament_index_python`` reports for ``snake_ros``) as separate processes on one
``ROS_DOMAIN_ID`` with localhost-only discovery, and gives the test a plain rclpy
node in the same domain that polls with ``spin_once`` until a ``time.monotonic()``
deadline. Nothing here sleeps for a fixed time.

Typical use::

    with ros_session() as ros:
        sim = ros.start('simulator', real_time_factor=0.0)
        states = ros.subscribe('joint_states', JointState)
        ros.spin_until(lambda: states.count > 10, timeout=30.0, what='joint_states')
        assert sim.stop() == 0
"""

import contextlib
import math
import os
import sys
import time

# Every ROS participant of the test process stays on loopback (set before rclpy.init).
# The imports below stay after these lines on purpose, so that nothing they load can see
# the environment before it is set; hence their E402 exemptions.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ.pop('ROS_LOCALHOST_ONLY', None)

from conftest import source_install_setup  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter, parameter_value_to_python  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,  # noqa: E402
                       ReliabilityPolicy)
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from snake_ros.tools import node_process  # noqa: E402

# Wall time after which a request that may be repeated goes again when unanswered
# (TestNode.answer: parameter gets and sets, repeatable service calls).
RESEND_S = 5.0


# --------------------------------------------------------------------------- locate


def package_prefix():
    """
    Install prefix of snake_ros as ament_index_python finds it.

    If ``AMENT_PREFIX_PATH`` does not lead to the package (install/local_setup.bash not
    sourced), this checkout's install/local_setup.bash is sourced into the environment.
    """
    try:
        return node_process.package_prefix()
    except LookupError:   # not found, or AMENT_PREFIX_PATH unset
        source_install_setup()
    return node_process.package_prefix()


def executable_path(name):
    """Path of the installed executable ``lib/snake_ros/<name>``."""
    return node_process.executable_path(name, package_prefix())


def _site_packages(prefix):
    lib = os.path.join(prefix, 'lib')
    found = []
    if os.path.isdir(lib):
        for entry in sorted(os.listdir(lib)):
            site = os.path.join(lib, entry, 'site-packages')
            if entry.startswith('python') and os.path.isdir(site):
                found.append(site)
    return found


def node_environment(domain):
    """
    Return the environment of a node process on ``domain``.

    The package's prefix on the paths, the domain, loopback discovery, unbuffered output.
    """
    prefix = package_prefix()
    env = node_process.loopback_environment(os.environ, domain)
    ament = [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if prefix not in ament:
        ament.insert(0, prefix)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(ament)
    python_path = [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p]
    for site in reversed(_site_packages(prefix)):
        if site not in python_path:
            python_path.insert(0, site)
    env['PYTHONPATH'] = os.pathsep.join(python_path)
    return env


# --------------------------------------------------------------------------- processes


def _report_ignored(proc, sig, wait):
    sys.stderr.write(f'[ros_harness] {proc.label} (pid {proc.pid}) ignored '
                     f'{sig.name} for {wait} s\n')


class NodeProcess(node_process.NodeProcess):
    """
    One installed executable running as a child process in ``domain``.

    Its ``parameters`` are given as ``-p name:=value``.
    """

    def __init__(self, executable, domain, parameters=None, ros_args=(), label=None):
        self.domain = domain
        super().__init__(executable, node_environment(domain), prefix=package_prefix(),
                         parameters=parameters, ros_args=ros_args, label=label,
                         on_escalate=_report_ignored)


# --------------------------------------------------------------------------- messages


class Recorder:
    """Subscription callback that keeps every message with its wall receipt time."""

    def __init__(self, topic, keep=None, on_message=None):
        self.topic = topic
        self.keep = keep
        self.on_message = on_message
        self.messages = []
        self.received = []      # time.monotonic() of each message
        self.total = 0

    def __call__(self, msg):
        if self.on_message is not None:
            self.on_message()
        self.messages.append(msg)
        self.received.append(time.monotonic())
        self.total += 1
        if self.keep is not None and len(self.messages) > self.keep:
            del self.messages[0]
            del self.received[0]

    @property
    def count(self):
        return self.total

    @property
    def last(self):
        return self.messages[-1] if self.messages else None

    def clear(self):
        self.messages.clear()
        self.received.clear()

    def since(self, mark):
        """Messages received after ``mark`` (a time.monotonic() value)."""
        return [m for m, t in zip(self.messages, self.received) if t > mark]


def stamp_seconds(stamp):
    return stamp.sec + 1e-9 * stamp.nanosec


def yaw_of(quaternion):
    q = quaternion
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def wrap_angle(angle):
    return math.atan2(math.sin(angle), math.cos(angle))


def _endpoint_qos(infos, depth):
    reliable = any(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    transient = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                    for i in infos)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient
                    else DurabilityPolicy.VOLATILE))


class Harness:
    """
    A node under test in this process, a tester node beside it, one executor.

    ``node`` (made in ``context`` by the test) and ``self.tester`` spin together, on
    ``executor`` (default: a SingleThreadedExecutor);
    ``clock_pub`` publishes /clock for a node on sim time.  A test adds its publishers and
    recorders on ``self.tester``.  Waits poll ``spin_once`` until a deadline.
    """

    def __init__(self, context, node, tester_name, spin_step=0.01, executor=None):
        from rosgraph_msgs.msg import Clock
        from snake_ros.nodes.qos import CLOCK_QOS
        self.node = node
        self.spin_step = spin_step
        self.tester = rclpy.create_node(tester_name, context=context)
        self.clock_pub = self.tester.create_publisher(Clock, '/clock', CLOCK_QOS)
        self.executor = executor or SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.tester)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.tester.destroy_node()

    def run_until(self, condition, timeout=10.0):
        """Spin until ``condition()`` holds or ``timeout`` s pass; return ``condition()``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=self.spin_step)
        return condition()


class TestNode:
    """A plain rclpy node in ``domain`` on its own context, polled with spin_once."""

    def __init__(self, domain, name=None):
        self.domain = domain
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(domain),
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name or f'snake_test_{os.getpid()}',
                                      context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.callbacks = 0      # messages delivered to Recorders so far

    def _count_callback(self):
        self.callbacks += 1

    # -- polling
    def spin_once(self, timeout=0.02, budget=0.2):
        """
        Wait up to ``timeout`` for work, then execute ready callbacks until none is left.

        The callbacks are executed for up to ``budget`` s, so that a slow predicate between
        two calls never lets the subscription queues overflow.
        """
        self.executor.spin_once(timeout_sec=timeout)
        end = time.monotonic() + budget
        while time.monotonic() < end:
            before = self.callbacks
            self.executor.spin_once(timeout_sec=0.0)
            if self.callbacks == before:
                break

    def spin_until(self, predicate, timeout, what='condition', processes=()):
        """
        Spin until ``predicate()`` is true or ``timeout`` (wall s) passes.

        Raises AssertionError naming ``what`` on timeout, or as soon as one of
        ``processes`` (NodeProcess) has exited, with the tail of its log.
        """
        deadline = time.monotonic() + timeout
        while True:
            if predicate():
                return
            for proc in processes:
                if not proc.alive():
                    raise AssertionError(
                        f'{proc.label} exited with {proc.process.returncode} while waiting '
                        f'for {what}; its output:\n{proc.output()}')
            if time.monotonic() >= deadline:
                raise AssertionError(f'timed out after {timeout} s waiting for {what}')
            self.spin_once()

    def spin_for(self, duration):
        """
        Process callbacks until ``duration`` wall seconds have passed.

        This collects data while other processes run; it is not a substitute for waiting
        on a condition.
        """
        deadline = time.monotonic() + duration
        while time.monotonic() < deadline:
            self.spin_once(min(0.02, max(0.0, deadline - time.monotonic())),
                           budget=max(0.0, deadline - time.monotonic()))

    def wait_future(self, future, timeout, what='future', processes=()):
        self.spin_until(future.done, timeout, what, processes)
        return future.result()

    # -- graph
    def publishers_of(self, topic):
        return self.node.get_publishers_info_by_topic(self._resolve(topic))

    def subscriptions_of(self, topic):
        return self.node.get_subscriptions_info_by_topic(self._resolve(topic))

    def _resolve(self, topic):
        return topic if topic.startswith('/') else '/' + topic

    def subscribe(self, topic, msg_type, qos=None, depth=1000, keep=None, timeout=60.0,
                  processes=()):
        """
        Record ``topic``.

        With ``qos=None`` the QoS is matched to the topic's publishers (waits until one exists), so
        the subscription is compatible with whatever profile the node declared.
        """
        if qos is None:
            self.spin_until(lambda: len(self.publishers_of(topic)) > 0, timeout,
                            f'a publisher on {topic}', processes)
            qos = _endpoint_qos(self.publishers_of(topic), depth)
        recorder = Recorder(topic, keep, self._count_callback)
        recorder.subscription = self.node.create_subscription(msg_type, topic, recorder, qos)
        recorder.qos = qos
        return recorder

    def publisher(self, topic, msg_type, timeout=60.0, processes=()):
        """Reliable publisher matched to the topic's subscribers; waits until one matched."""
        self.spin_until(lambda: len(self.subscriptions_of(topic)) > 0, timeout,
                        f'a subscriber on {topic}', processes)
        infos = self.subscriptions_of(topic)
        transient = any(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                        for i in infos)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient
                                     else DurabilityPolicy.VOLATILE))
        pub = self.node.create_publisher(msg_type, topic, qos)
        self.spin_until(lambda: pub.get_subscription_count() > 0, timeout,
                        f'{topic} publisher matched', processes)
        return pub

    def service(self, name, srv_type, timeout=60.0, processes=()):
        client = self.node.create_client(srv_type, name)
        self.spin_until(client.service_is_ready, timeout, f'service {name}', processes)
        return client

    def call(self, client, request, timeout=30.0, processes=(), repeatable=False):
        """
        Return the reply to ``request``; a ``repeatable`` one goes again every RESEND_S.

        Fast DDS drops a response whose client reader has not matched within 100 ms
        (ros2/rmw_fastrtps#390), which a loaded machine makes happen; only a request
        that may be repeated (a get, an Empty pause) is sent again.
        """
        what = f'reply of {client.srv_name}'
        if repeatable:
            return self.answer(lambda: client.call_async(request), timeout, what, processes)
        return self.wait_future(client.call_async(request), timeout, what, processes)

    def answer(self, send, timeout, what, processes=()):
        """Spin until the request ``send()`` makes is answered; sent again every RESEND_S."""
        state = {'future': send(), 'sent': time.monotonic()}

        def answered():
            if state['future'].done():
                return True
            if time.monotonic() - state['sent'] > RESEND_S:
                state['future'], state['sent'] = send(), time.monotonic()
            return False

        self.spin_until(answered, timeout, what, processes)
        return state['future'].result()

    def parameters(self, remote_node, timeout=60.0, processes=()):
        return ParameterClient(self, remote_node, timeout, processes)

    def close(self):
        try:
            self.executor.remove_node(self.node)
            self.node.destroy_node()
            self.executor.shutdown(timeout_sec=1.0)
        finally:
            rclpy.try_shutdown(context=self.context)


class ParameterClient:
    """
    Remote parameters through rcl_interfaces services, as ``ros2 param set/get`` do.

    One SetParameters request per parameter.
    """

    def __init__(self, test_node, remote_node, timeout=60.0, processes=()):
        self.test_node = test_node
        self.remote_node = remote_node
        self.processes = processes
        self.client = AsyncParameterClient(test_node.node, remote_node)
        test_node.spin_until(self.client.services_are_ready, timeout,
                             f'parameter services of {remote_node}', processes)

    # The name mirrors ``ros2 param set`` and the tests call it; renaming it would change the
    # harness's interface, so the builtin-shadowing check is waived here.
    def set(self, name, value, timeout=30.0):  # noqa: A003
        """Set one parameter; returns its rcl_interfaces SetParametersResult."""
        # A set to the same value may go again (see TestNode.call).
        response = self.test_node.answer(
            lambda: self.client.set_parameters([Parameter(name, value=value)]), timeout,
            f'set {name}', self.processes)
        assert len(response.results) == 1
        return response.results[0]

    def get(self, *names, timeout=30.0):
        """Values of ``names`` as Python values (one per name)."""
        response = self.test_node.answer(lambda: self.client.get_parameters(list(names)),
                                         timeout, f'get {names}', self.processes)
        return [parameter_value_to_python(v) for v in response.values]

    def get_one(self, name, timeout=30.0):
        return self.get(name, timeout=timeout)[0]


# --------------------------------------------------------------------------- session


class RosSession:
    """One domain: the test node plus the processes started in it."""

    def __init__(self, domain):
        self.domain = domain
        self.processes = []
        self.node = TestNode(domain)

    def start(self, executable, label=None, ros_args=(), **parameters):
        proc = NodeProcess(executable, self.domain, parameters, ros_args, label)
        self.processes.append(proc)
        return proc

    # convenience passthroughs; every wait fails early if a started process died
    def _running(self):
        return [p for p in self.processes if p.returncode is None]

    def spin_until(self, predicate, timeout, what='condition'):
        self.node.spin_until(predicate, timeout, what, self._running())

    def spin_for(self, duration):
        self.node.spin_for(duration)

    def subscribe(self, topic, msg_type, **kwargs):
        kwargs.setdefault('processes', self._running())
        return self.node.subscribe(topic, msg_type, **kwargs)

    def publisher(self, topic, msg_type, **kwargs):
        kwargs.setdefault('processes', self._running())
        return self.node.publisher(topic, msg_type, **kwargs)

    def service(self, name, srv_type, **kwargs):
        kwargs.setdefault('processes', self._running())
        return self.node.service(name, srv_type, **kwargs)

    def call(self, client, request, timeout=30.0, repeatable=False):
        return self.node.call(client, request, timeout, self._running(), repeatable)

    def parameters(self, remote_node, timeout=60.0):
        return self.node.parameters(remote_node, timeout, self._running())

    def cleanup(self):
        """
        Stop whatever a failed test left running; returns {label: exit code}.

        Logs of processes that exited with 0 (or were killed on purpose) are removed; the others
        stay for a look.
        """
        codes = {}
        for proc in self.processes:
            if proc.returncode is None:
                codes[proc.label] = proc.stop()
        self.node.close()
        for proc in self.processes:
            if proc.returncode == 0 or proc.killed:
                with contextlib.suppress(OSError):
                    os.unlink(proc.log_path)
        return codes


@contextlib.contextmanager
def reserved_domain():
    """Reserve a ROS_DOMAIN_ID no other user of domain_coordinator holds, for the block."""
    from domain_coordinator import domain_id
    with domain_id() as domain:
        try:
            yield domain
        except OSError as error:
            # domain_coordinator's generator would swallow an OSError thrown into it and
            # fail with "generator didn't stop after throw()"; keep the real error.
            raise RuntimeError(f'{type(error).__name__}: {error}') from error


@contextlib.contextmanager
def ros_session():
    """
    Yield a RosSession: a fresh ROS_DOMAIN_ID (domain_coordinator) with a test node in it.

    Every process still running at the end is stopped.
    """
    with reserved_domain() as domain:
        session = RosSession(domain)
        try:
            yield session
        finally:
            session.cleanup()


def assert_clean_exit(proc):
    """Stop ``proc`` with SIGINT and assert it exits with 0."""
    code = proc.stop()
    assert code == 0, (f'{proc.label} exited with {code} on SIGINT (expected 0); its output '
                       f'({proc.log_path}):\n{proc.output()}')


# --------------------------------------------------------------------------- robot state


def joint_positions(msg, names):
    """Positions of ``names`` from a JointState (by name, in that order), as a list."""
    index = {name: i for i, name in enumerate(msg.name)}
    return [msg.position[index[name]] for name in names]


def all_finite(values):
    return all(math.isfinite(v) for v in values)


def joint_state_is_finite(msg):
    return all_finite(msg.position) and all_finite(msg.velocity) and all_finite(msg.effort)


def odom_is_finite(msg):
    pose, twist = msg.pose.pose, msg.twist.twist
    return all_finite([pose.position.x, pose.position.y, pose.position.z,
                       pose.orientation.x, pose.orientation.y, pose.orientation.z,
                       pose.orientation.w, twist.linear.x, twist.linear.y,
                       twist.angular.z])


def time_mean(times, values, start, end):
    """
    Trapezoidal mean of samples ``values`` at ``times`` over [start, end], the ends interpolated.

    Raises AssertionError if the samples do not cover the interval.
    """
    pairs = sorted(zip(times, values))
    assert pairs and pairs[0][0] <= start and pairs[-1][0] >= end, (
        f'samples cover [{pairs[0][0] if pairs else None}, '
        f'{pairs[-1][0] if pairs else None}] s, not [{start}, {end}] s')

    def at(t):
        for (t0, v0), (t1, v1) in zip(pairs, pairs[1:]):
            if t0 <= t <= t1:
                return v0 if t1 == t0 else v0 + (v1 - v0) * (t - t0) / (t1 - t0)
        raise AssertionError(f'no sample around t={t}')

    inner = [(t, v) for t, v in pairs if start < t < end]
    points = [(start, at(start))] + inner + [(end, at(end))]
    area = sum(0.5 * (v0 + v1) * (t1 - t0) for (t0, v0), (t1, v1) in zip(points, points[1:]))
    return area / (end - start)
