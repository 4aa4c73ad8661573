"""
Each workaround of snake_ros.nodes.rclpy_compat still works with the installed rclpy.

The module reaches past rclpy's public API (see its docstring); these tests fail first
when an rclpy release changes what it relies on. They measure nothing:
benchmarks/bench_compat.py gives the figures.
"""

import time

from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.task import Future
from sensor_msgs.msg import JointState

from snake_ros.nodes import rclpy_compat
from snake_ros.nodes.rclpy_compat import (MultiThreadedExecutor, odometry_reader_works,
                                          odometry_time_and_forward_speed,
                                          parameter_overrides, PolledCallbackGroup,
                                          RCLError, RclpyCompatError, require,
                                          SerializedTemplate, take_messages)
from snake_ros.nodes.ros_common import SnakeNode

pytestmark = pytest.mark.ros

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                 reliability=ReliabilityPolicy.RELIABLE)
WAIT_S = 20.0   # generous: two shared cores


def _odometry(k):
    msg = Odometry(child_frame_id='head_link' if k % 2 else 'h')
    msg.header.frame_id = 'odom' if k % 3 else 'world_frame'
    msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + k, 1000 * k + 7
    msg.pose.pose.position.x = 0.5 * k
    msg.pose.covariance[0] = 9.0
    msg.twist.twist.linear.x = -0.25 + 0.125 * k
    msg.twist.twist.angular.z = 3.0
    return msg


@pytest.fixture
def node(context):
    made = rclpy.create_node('rclpy_compat_test', context=context)
    yield made
    made.destroy_node()


def _publish_and_take(node, sent, *, raw, limit=None, group=None):
    """Publish ``sent`` on a real topic, then take them with take_messages."""
    publisher = node.create_publisher(Odometry, 'compat_odom', QOS)
    subscription = node.create_subscription(Odometry, 'compat_odom', lambda _: None, QOS,
                                            raw=raw, callback_group=group)
    deadline = time.monotonic() + WAIT_S
    while publisher.get_subscription_count() < 1:
        assert time.monotonic() < deadline, 'the subscription was never matched'
        time.sleep(0.01)
    for msg in sent:
        publisher.publish(msg)
    taken = []
    while len(taken) < len(sent):
        assert time.monotonic() < deadline, f'only {len(taken)} of {len(sent)} taken'
        batch = take_messages(subscription, raw=raw, limit=limit)
        if limit is not None:
            assert len(batch) <= limit
        taken += batch
        time.sleep(0.01)
    assert take_messages(subscription, raw=raw) == []
    return taken, subscription


def test_take_messages_gives_every_queued_message_in_order(node):
    sent = [_odometry(k) for k in range(7)]
    taken, _ = _publish_and_take(node, sent, raw=False)
    assert taken == sent


def test_take_messages_raw_gives_the_serialized_bytes_and_honours_the_limit(node):
    sent = [_odometry(k) for k in range(9)]
    taken, _ = _publish_and_take(node, sent, raw=True, limit=4)
    assert all(isinstance(data, bytes) for data in taken)
    # Compared as messages: the padding bytes after a string are not defined.
    assert [deserialize_message(data, Odometry) for data in taken] == sent


def test_a_polled_group_is_never_run_by_the_executor_but_can_be_taken_from(node, context):
    called = []
    group = PolledCallbackGroup()
    publisher = node.create_publisher(Odometry, 'compat_polled', QOS)
    subscription = node.create_subscription(Odometry, 'compat_polled', called.append, QOS,
                                            raw=True, callback_group=group)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + WAIT_S
        while publisher.get_subscription_count() < 1:
            assert time.monotonic() < deadline
            time.sleep(0.01)
        publisher.publish(_odometry(1))
        taken = []
        while not taken:
            assert time.monotonic() < deadline, 'the message never came'
            executor.spin_once(timeout_sec=0.01)
            taken = take_messages(subscription, raw=True)
        assert [deserialize_message(data, Odometry) for data in taken] == [_odometry(1)]
        assert called == []
    finally:
        executor.shutdown()


def test_the_odometry_decode_matches_rclpys_deserialisation(node):
    sent = [_odometry(k) for k in range(5)]
    taken, _ = _publish_and_take(node, sent, raw=True)
    assert odometry_reader_works()
    for data in taken:
        msg = deserialize_message(data, Odometry)
        t, v = odometry_time_and_forward_speed(data)
        assert t == msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        assert v == msg.twist.twist.linear.x


def test_the_odometry_decode_refuses_another_encapsulation():
    data = bytearray(serialize_message(_odometry(2)))
    data[0:2] = b'\x00\x00'         # CDR big endian
    assert odometry_time_and_forward_speed(bytes(data)) is None


def test_rclerror_is_the_class_rclpy_raises_for_refused_ros_arguments():
    context = Context()
    with pytest.raises(RCLError) as raised:
        rclpy.init(args=['compat', '--ros-args', '--remap'], context=context)
    assert type(raised.value) is RCLError
    assert issubclass(RCLError, RuntimeError)


def test_a_missing_private_name_is_one_line_naming_it():
    class Owner:
        pass

    with pytest.raises(RclpyCompatError) as raised:
        require(Owner, 'take_message', 'rclpy.Subscription', 'take_messages()')
    text = str(raised.value)
    assert '\n' not in text
    assert 'rclpy.Subscription.take_message' in text
    assert rclpy_compat.RCLPY_CHECKED in text and 'take_messages()' in text
    assert require(Owner, '__name__', 'x', 'y') == 'Owner'


def test_parameter_overrides_are_the_nodes_start_up_values(context):
    made = SnakeNode('compat_overrides', context=context,
                     parameter_overrides=[Parameter('mu_s', value=1)])
    try:
        assert parameter_overrides(made)['mu_s'].value == 1
        made.declare_parameter('mu_s', 0.5)
        assert made.get_parameter('mu_s').value == 1.0      # coerced through the dict
    finally:
        made.destroy_node()
    with pytest.raises(RclpyCompatError, match='_parameter_overrides'):
        parameter_overrides(object())


def test_serialized_template_writes_the_fields_in_place():
    joints = JointState(name=['a', 'b', 'c'], position=[0.0] * 3, velocity=[0.0] * 3)
    template = SerializedTemplate(joints, {
        'stamp': ('<i4', ['header.stamp.sec', 'header.stamp.nanosec']),
        'position': ('<f8', [f'position[{i}]' for i in range(3)]),
        'velocity': ('<f8', [f'velocity[{i}]' for i in range(3)]),
    })
    assert template.serialized, template.fallback_reason
    template.view('stamp')[:] = (12, 345)
    template.view('position')[:] = (0.5, -1.5, 2.0)
    template.view('velocity')[:] = np.arange(3.0)
    data = template.data()
    assert isinstance(data, bytes)
    msg = deserialize_message(data, JointState)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 345)
    assert list(msg.position) == [0.5, -1.5, 2.0]
    assert list(msg.velocity) == [0.0, 1.0, 2.0]
    assert list(msg.name) == ['a', 'b', 'c']


def test_serialized_template_falls_back_to_the_message_when_fields_are_not_adjacent():
    joints = JointState(name=['a'], position=[0.0], velocity=[0.0])
    template = SerializedTemplate(joints, {'both': ('<f8', ['position[0]', 'velocity[0]'])})
    assert not template.serialized
    assert 'both' in template.fallback_reason
    template.view('both')[:] = (1.25, -2.5)
    msg = template.data()
    assert isinstance(msg, JointState)
    assert (list(msg.position), list(msg.velocity)) == ([1.25], [-2.5])


def test_the_multithreaded_executor_serves_callbacks_and_futures(node, context):
    from std_msgs.msg import Float64
    executor = MultiThreadedExecutor(2, context=context)
    other = rclpy.create_node('rclpy_compat_other', context=context)
    received, ticks = [], []
    future = Future()
    publisher = node.create_publisher(Float64, 'compat_tick', QOS)
    other.create_subscription(Float64, 'compat_tick', received.append, QOS)

    def tick():
        ticks.append(1)
        publisher.publish(Float64(data=float(len(ticks))))
        if len(ticks) == 20 and not future.done():
            future.set_result('done')

    node.create_timer(0.01, tick)
    executor.add_node(node)
    executor.add_node(other)
    try:
        executor.spin_until_future_complete(future, timeout_sec=WAIT_S)
        assert future.result() == 'done'
        deadline = time.monotonic() + WAIT_S
        while not received:
            assert time.monotonic() < deadline, 'no subscription callback was served'
            executor.spin_once(timeout_sec=0.05)
        assert all(isinstance(msg, Float64) for msg in received)
    finally:
        executor.shutdown()
        other.destroy_node()


def test_the_multithreaded_executor_raises_a_callbacks_error(node, context):
    executor = MultiThreadedExecutor(2, context=context)

    def fail():
        raise ZeroDivisionError('from the callback')

    node.create_timer(0.01, fail)
    executor.add_node(node)
    try:
        with pytest.raises(ZeroDivisionError, match='from the callback'):
            deadline = time.monotonic() + WAIT_S
            while time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
