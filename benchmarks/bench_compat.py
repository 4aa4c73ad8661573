"""
Each workaround of snake_ros.nodes.rclpy_compat against rclpy's public alternative, in one run.

    python benchmarks/bench_compat.py [--messages 2000] [--publishes 5000] [--seconds 3]

Prints one line per workaround with both figures and their ratio (public / workaround
for a cost; workaround / public for a rate). Set ROS_DOMAIN_ID (and keep DDS on
loopback: ``. scripts/ros_env.sh``) so that no other process shares the topics.
Every figure is the best of ``--repeat`` runs (default 3).
"""

import argparse
import time

import numpy as np


def _best(function, repeat):
    return min(function() for _ in range(repeat))


def _wait(condition, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise RuntimeError('bench_compat: timed out waiting for discovery')
        time.sleep(0.01)


def _odometry(seq=0):
    from nav_msgs.msg import Odometry
    msg = Odometry(child_frame_id='head_link')
    msg.header.frame_id = 'odom'
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12 + seq, 345678901
    msg.twist.twist.linear.x = 0.125 + seq
    return msg


def bench_take(messages, repeat):
    """Seconds to consume ``messages`` queued Odometry: take_messages vs executor callbacks."""
    from nav_msgs.msg import Odometry
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message, serialize_message

    from snake_ros.nodes.rclpy_compat import take_messages

    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=messages + 10,
                     reliability=ReliabilityPolicy.RELIABLE)
    node = rclpy.create_node('bench_compat_take')
    publisher = node.create_publisher(Odometry, 'bench_compat/odom', qos)
    data = [serialize_message(_odometry(k)) for k in range(messages)]
    received = []
    listener = rclpy.create_node('bench_compat_listener')
    executor = SingleThreadedExecutor()
    executor.add_node(listener)
    taken_sub = None
    callback_sub = None

    def fill(subscription_count):
        _wait(lambda: publisher.get_subscription_count() >= subscription_count)
        for raw in data:
            publisher.publish(raw)
        time.sleep(0.5)                      # delivered into the reader's queue

    def by_callbacks():
        nonlocal callback_sub
        if callback_sub is None:
            callback_sub = listener.create_subscription(
                Odometry, 'bench_compat/odom', received.append, qos, raw=True)
        received.clear()
        fill(1)
        start = time.perf_counter()
        while len(received) < messages:
            executor.spin_once(timeout_sec=1.0)
        return time.perf_counter() - start

    def by_take():
        nonlocal taken_sub
        if taken_sub is None:
            taken_sub = node.create_subscription(Odometry, 'bench_compat/odom',
                                                 lambda _: None, qos, raw=True)
        fill(1)
        start = time.perf_counter()
        got = []
        while len(got) < messages:
            got += take_messages(taken_sub, raw=True)
        elapsed = time.perf_counter() - start
        if len(got) != messages or \
                deserialize_message(got[-1], Odometry) != _odometry(messages - 1):
            raise RuntimeError('bench_compat: take_messages returned other messages')
        return elapsed

    callbacks = _best(by_callbacks, repeat)
    listener.destroy_subscription(callback_sub)
    callback_sub = None
    take = _best(by_take, repeat)
    executor.shutdown()
    listener.destroy_node()
    node.destroy_node()
    print(f'take_messages: {messages} queued Odometry (raw): executor callbacks '
          f'{callbacks * 1e3:.1f} ms ({callbacks / messages * 1e6:.1f} us each), '
          f'take_messages {take * 1e3:.1f} ms ({take / messages * 1e6:.1f} us each): '
          f'{callbacks / take:.1f}x')


def bench_templates(publishes, repeat):
    """Per-publish time of SerializedTemplate vs publish(msg), JointState and Odometry."""
    import rclpy
    from sensor_msgs.msg import JointState

    from snake_ros.nodes.qos import STATE_QOS, STATE_SUBSCRIBER_QOS
    from snake_ros.nodes.rclpy_compat import SerializedTemplate

    joints = 9
    node = rclpy.create_node('bench_compat_templates')
    reader = rclpy.create_node('bench_compat_reader')
    stamp = ('<i4', ['header.stamp.sec', 'header.stamp.nanosec'])
    rng = np.random.default_rng(1)
    values = rng.standard_normal((publishes, 3, joints))

    def joint_msg():
        return JointState(name=[f'joint_{i}' for i in range(joints)],
                          position=[0.0] * joints, velocity=[0.0] * joints,
                          effort=[0.0] * joints)

    results = []
    for label, topic, make, fields in (
            ('JointState (9 joints)', 'bench_compat/joints', joint_msg, {
                'stamp': stamp,
                'position': ('<f8', [f'position[{i}]' for i in range(joints)]),
                'velocity': ('<f8', [f'velocity[{i}]' for i in range(joints)]),
                'effort': ('<f8', [f'effort[{i}]' for i in range(joints)])}),
            ('Odometry', 'bench_compat/odom_out', _odometry, {
                'stamp': stamp,
                'position': ('<f8', ['pose.pose.position.x', 'pose.pose.position.y']),
                'orientation': ('<f8', ['pose.pose.orientation.z',
                                        'pose.pose.orientation.w']),
                'linear': ('<f8', ['twist.twist.linear.x', 'twist.twist.linear.y']),
                'angular': ('<f8', ['twist.twist.angular.z'])})):
        msg = make()
        publisher = node.create_publisher(type(msg), topic, STATE_QOS)
        reader.create_subscription(type(msg), topic, lambda _: None, STATE_SUBSCRIBER_QOS)
        _wait(lambda: publisher.get_subscription_count() >= 1)
        template = SerializedTemplate(make(), fields)
        if not template.serialized:
            raise RuntimeError(f'bench_compat: {label} template fell back: '
                               f'{template.fallback_reason}')
        is_joints = isinstance(msg, JointState)

        def by_template():
            start = time.perf_counter()
            for k in range(publishes):
                row = values[k]
                template.view('stamp')[:] = (k, 1000 * k)
                if is_joints:
                    template.view('position')[:] = row[0]
                    template.view('velocity')[:] = row[1]
                    template.view('effort')[:] = row[2]
                else:
                    template.view('position')[:] = row[0, :2]
                    template.view('orientation')[:] = row[0, 2:4]
                    template.view('linear')[:] = row[1, :2]
                    template.view('angular')[:] = row[1, 2:3]
                publisher.publish(template.data())
            return (time.perf_counter() - start) / publishes

        def by_message():
            start = time.perf_counter()
            for k in range(publishes):
                row = values[k]
                msg.header.stamp.sec, msg.header.stamp.nanosec = k, 1000 * k
                if is_joints:
                    msg.position = row[0].tolist()
                    msg.velocity = row[1].tolist()
                    msg.effort = row[2].tolist()
                else:
                    msg.pose.pose.position.x, msg.pose.pose.position.y = row[0, :2].tolist()
                    z, w = row[0, 2:4].tolist()
                    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = z, w
                    msg.twist.twist.linear.x, msg.twist.twist.linear.y = row[1, :2].tolist()
                    msg.twist.twist.angular.z = float(row[1, 2])
                publisher.publish(msg)
            return (time.perf_counter() - start) / publishes

        message = _best(by_message, repeat)
        filled = _best(by_template, repeat)
        results.append(f'SerializedTemplate: {label}, {publishes} publishes to one '
                       f'subscriber: publish(msg) {message * 1e6:.1f} us, template '
                       f'{filled * 1e6:.1f} us: {message / filled:.1f}x')
    reader.destroy_node()
    node.destroy_node()
    print('\n'.join(results))


def bench_decode(publishes, repeat):
    """Per-message time of the hand CDR decode vs deserialize_message, Odometry."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message

    from snake_ros.nodes.rclpy_compat import odometry_time_and_forward_speed

    data = serialize_message(_odometry(3))
    count = 4 * publishes

    def by_hand():
        start = time.perf_counter()
        for _ in range(count):
            odometry_time_and_forward_speed(data)
        return (time.perf_counter() - start) / count

    def by_rclpy():
        start = time.perf_counter()
        for _ in range(count):
            msg = deserialize_message(data, Odometry)
            (msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec, msg.twist.twist.linear.x)
        return (time.perf_counter() - start) / count

    msg = deserialize_message(data, Odometry)
    expected = (msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec,
                msg.twist.twist.linear.x)
    if odometry_time_and_forward_speed(data) != expected:
        raise RuntimeError('bench_compat: the hand decode differs from deserialize_message')
    rclpy_s = _best(by_rclpy, repeat)
    hand = _best(by_hand, repeat)
    print(f'Odometry decode: deserialize_message + 2 reads {rclpy_s * 1e6:.2f} us, '
          f'odometry_time_and_forward_speed {hand * 1e6:.2f} us: {rclpy_s / hand:.1f}x')


def bench_executor(seconds, repeat):
    """Callbacks served and CPU: rclpy_compat.MultiThreadedExecutor vs rclpy's, alternately."""
    import statistics

    import rclpy
    from rclpy.executors import MultiThreadedExecutor as RclpyMultiThreadedExecutor
    from std_msgs.msg import Float64

    from snake_ros.nodes.rclpy_compat import MultiThreadedExecutor

    period, work, fanout = 0.005, 0.001, 5

    def run(executor_class):
        # bringup --executor multi in small: a simulator-like tick (1 ms of Python every
        # 5 ms, publishing 5 messages), two nodes that subscribe and have a 10 ms timer.
        executor = executor_class(2)
        counts = {'tick': 0, 'message': 0, 'timer': 0}
        nodes = [rclpy.create_node(f'bench_compat_exec_{k}') for k in range(3)]
        publisher = nodes[0].create_publisher(Float64, 'bench_compat/tick', 100)

        def tick():
            end = time.perf_counter() + work
            while time.perf_counter() < end:
                pass
            counts['tick'] += 1
            for _ in range(fanout):
                publisher.publish(Float64(data=float(counts['tick'])))

        def message(_):
            counts['message'] += 1

        def timer():
            counts['timer'] += 1

        nodes[0].create_timer(period, tick)
        for node in nodes[1:]:
            node.create_subscription(Float64, 'bench_compat/tick', message, 100)
            node.create_timer(0.01, timer)
        for node in nodes:
            executor.add_node(node)
        wall0, cpu0 = time.perf_counter(), time.process_time()
        end = wall0 + seconds
        while time.perf_counter() < end:
            executor.spin_once(timeout_sec=0.1)
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        delivered = counts['message'] / max(1, 2 * fanout * counts['tick'])
        return counts['tick'] / wall, delivered, cpu / wall, sum(counts.values()) / cpu

    runs = {MultiThreadedExecutor: [], RclpyMultiThreadedExecutor: []}
    for _ in range(repeat):
        for executor_class in runs:
            runs[executor_class].append(run(executor_class))

    def median(executor_class):
        return [statistics.median(r[k] for r in runs[executor_class]) for k in range(4)]

    ours, theirs = median(MultiThreadedExecutor), median(RclpyMultiThreadedExecutor)

    def text(figures):
        ticks, delivered, cpu, per_cpu = figures
        return (f'{ticks:.0f} ticks/s of {1 / period:.0f}, {delivered * 100:.0f} % of the '
                f'messages delivered, {cpu * 100:.0f} % CPU, {per_cpu:.0f} callbacks per CPU s')

    print(f'executor: 3 nodes on 2 threads, {seconds:g} s, median of {repeat} alternate runs: '
          f'rclpy MultiThreadedExecutor {text(theirs)}; rclpy_compat {text(ours)}: '
          f'{ours[0] / theirs[0]:.1f}x ticks/s, {ours[3] / theirs[3]:.1f}x callbacks per CPU s')


def report_rclerror():
    """Report what rclpy raises for ROS arguments that rcl refuses, and whether it is public."""
    import rclpy
    import rclpy.exceptions
    from rclpy.context import Context

    from snake_ros.nodes.rclpy_compat import RCLError

    context = Context()
    try:
        rclpy.init(args=['bench', '--ros-args', '--remap'], context=context)
    except Exception as error:          # noqa: B902 - reporting what it is
        raised = error
    else:
        raised = None
        context.try_shutdown()
    print(f'RCLError: rclpy.init with "--ros-args --remap" raises '
          f'{type(raised).__module__}.{type(raised).__name__} (is rclpy_compat.RCLError: '
          f'{type(raised) is RCLError}; a RuntimeError: {isinstance(raised, RuntimeError)}); '
          f'rclpy.exceptions names it: {hasattr(rclpy.exceptions, "RCLError")}')


def report_overrides():
    """Report rclpy's own handling of ``-p mu_s:=1`` for a double parameter, vs SnakeNode's."""
    import rclpy
    from rclpy.parameter import Parameter

    from snake_ros.nodes.ros_common import SnakeNode

    overrides = [Parameter('mu_s', value=1)]
    plain = rclpy.create_node('bench_compat_plain', parameter_overrides=overrides)
    try:
        plain.declare_parameter('mu_s', 0.5)
        outcome = f'takes {plain.get_parameter("mu_s").value!r}'
    except Exception as error:          # noqa: B902 - reporting what it is
        outcome = f'raises {type(error).__name__}'
    plain.destroy_node()
    snake = SnakeNode('bench_compat_snake', parameter_overrides=overrides)
    snake.declare_parameter('mu_s', 0.5)
    value = snake.get_parameter('mu_s').value
    snake.destroy_node()
    print(f'parameter_overrides: -p mu_s:=1 for a double parameter: rclpy Node {outcome}; '
          f'SnakeNode (via parameter_overrides) takes {value!r}')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--messages', type=int, default=2000)
    parser.add_argument('--publishes', type=int, default=5000)
    parser.add_argument('--seconds', type=float, default=3.0)
    parser.add_argument('--repeat', type=int, default=3)
    options = parser.parse_args(argv)
    import rclpy

    from snake_ros.nodes.rclpy_compat import rclpy_version, RCLPY_CHECKED

    rclpy.init()
    try:
        print(f'rclpy {rclpy_version()} (rclpy_compat checked against {RCLPY_CHECKED})')
        bench_take(options.messages, options.repeat)
        bench_templates(options.publishes, options.repeat)
        bench_decode(options.publishes, options.repeat)
        bench_executor(options.seconds, options.repeat)
        report_rclerror()
        report_overrides()
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
