"""
Node ``snake_recorder``: the package's topics into a rosbag2 bag (MCAP, metadata.yaml).

    recorder -o DIR [--ros-args -p topics:="['odom', 'slip_factor']"]

Every topic of ``topics`` (default: all of the package's, names relative to the node's
namespace) is stored as it arrives, serialized CDR, with the QoS its publishers offered;
a topic is added to the bag at its first message (one that never appears is not in
the bag). Log and receive times are sim time: the message's header stamp when it has
one, else the latest ``/clock`` (the receive time in sim time; the latest stamp seen
when no ``/clock`` is recorded), so the first message is never at time 0; a message
that comes before any time is known waits for the first one.
With ``use_sim_time`` false and no time seen yet, the node's clock is used.

Subscriptions are reliable with a deep queue (RECORD_DEPTH), and each callback also
takes whatever else is already queued on its topic, so the recorder keeps up with the
bursts of the simulator at real_time_factor 0. Topics of the package have their types
built in; another topic is subscribed once discovery shows its type.

The bag directory must not exist (as ``ros2 bag record``): an existing one is refused
at start-up. SIGINT and SIGTERM close the bag (MCAP summary and metadata.yaml).
"""

import argparse
import importlib
import sys

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy
from rclpy.qos import HistoryPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from snake_ros.nodes import ros_common
from snake_ros.nodes.bag import BagError
from snake_ros.nodes.bag import BagWriter
from snake_ros.nodes.bag import check_new_bag_dir
from snake_ros.nodes.bag import header_stamp_ns
from snake_ros.nodes.bag import OfferedQos
from snake_ros.nodes.bag import PACKAGE_TOPICS
from snake_ros.nodes.param_table import NodeParameters
from snake_ros.nodes.parameters import RECORDER
from snake_ros.nodes.qos import STATE_HISTORY_DEPTH
from snake_ros.nodes.rclpy_compat import take_messages

NODE_NAME = 'snake_recorder'
# Queue of each subscription: at real_time_factor 0 the simulator publishes bursts of
# up to a second of sim time (100 messages per topic) between two turns of an executor.
RECORD_DEPTH = STATE_HISTORY_DEPTH   # as deep as the publishers keep (qos.py)
# Topics published transient local (latched): subscribed the same way to get the sample.
LATCHED_TOPICS = ('robot_description',)
DISCOVERY_PERIOD_S = 0.5      # wall time between two looks for topics of unknown type
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'


def message_class(msgtype: str):
    """Return the rclpy message class of 'pkg/msg/Name'."""
    package, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def offered_qos(info) -> OfferedQos:
    """Return the OfferedQos of an rclpy TopicEndpointInfo (one publisher)."""
    qos = info.qos_profile
    return OfferedQos(
        history=int(qos.history), depth=int(qos.depth), reliability=int(qos.reliability),
        durability=int(qos.durability), deadline_ns=qos.deadline.nanoseconds,
        lifespan_ns=qos.lifespan.nanoseconds, liveliness=int(qos.liveliness),
        liveliness_lease_duration_ns=qos.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions))


class RecorderNode(Node):
    """Subscribes to ``topics`` and writes every message into the bag at ``output``."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.parameters = NodeParameters(self, RECORDER)
        output = self.get_parameter('output').value
        custom = {}
        for entry in self.get_parameter('custom_data').value or ():
            if entry:
                key, sep, value = entry.partition('=')
                if not sep or not key:
                    raise ValueError(f'custom_data entry {entry!r} is not allowed: must be '
                                     'KEY=VALUE')
                custom[key] = value
        # BagError (a ValueError) names the directory when it exists already.
        self._bag = BagWriter(check_new_bag_dir(output, 'output'), custom).open()
        self._use_sim_time = bool(self.get_parameter('use_sim_time').value)
        self._latest_ns = 0             # latest sim time seen (ns)
        self._clock_ns = 0              # latest /clock (ns): the receive time in sim time
        self._waiting = []              # (topic, msgtype, data) before any time is known
        self.received = {}              # resolved topic -> messages received
        self._subscriptions_by_topic = {}
        self._unknown = []              # resolved names whose type discovery must give
        self._refused = set()           # topics whose type the bag cannot describe
        for name in self.get_parameter('topics').value or sorted(PACKAGE_TOPICS):
            resolved = self.resolve_topic_name(name)
            msgtype = PACKAGE_TOPICS.get(name) or PACKAGE_TOPICS.get(resolved.lstrip('/'))
            if name == '/clock' or resolved == '/clock':
                msgtype = CLOCK_TYPE
            if msgtype is None:
                self._unknown.append(resolved)
            else:
                self._subscribe(resolved, msgtype, latched=name in LATCHED_TOPICS)
        if self._unknown:
            self._discovery = self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        self.get_logger().info(f'recording {len(self._subscriptions_by_topic)} topics '
                               f'(+{len(self._unknown)} of unknown type) to {self._bag.path}')

    @property
    def bag_path(self) -> str:
        return self._bag.path

    def _subscribe(self, topic: str, msgtype: str, latched: bool = False):
        cls = message_class(msgtype)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=1 if latched else RECORD_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else
            DurabilityPolicy.VOLATILE)
        self.received[topic] = 0

        def on_message(data):
            self._store(topic, msgtype, data)
            # Take what is already queued: one wake of the executor per burst.
            for queued in take_messages(subscription, raw=True):
                self._store(topic, msgtype, queued)

        subscription = self.create_subscription(cls, topic, on_message, qos, raw=True)
        self._subscriptions_by_topic[topic] = (subscription, msgtype)

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self._unknown and types:
                self._unknown.remove(topic)
                try:
                    self._subscribe(topic, types[0])
                except (ImportError, AttributeError, ValueError) as error:
                    self.get_logger().warning(f'{topic} ({types[0]}) cannot be recorded: '
                                              f'{error}')
        if not self._unknown:
            self._discovery.cancel()

    def _store(self, topic: str, msgtype: str, data) -> None:
        self.received[topic] += 1
        stamp = header_stamp_ns(msgtype, data)
        if stamp is not None:
            if stamp > self._latest_ns:
                self._latest_ns = stamp
            if msgtype == CLOCK_TYPE and stamp > self._clock_ns:
                self._clock_ns = stamp
        elif self._clock_ns > 0:
            stamp = self._clock_ns
        elif self._latest_ns > 0:
            stamp = self._latest_ns
        elif not self._use_sim_time:
            stamp = self.get_clock().now().nanoseconds
        else:
            self._waiting.append((topic, msgtype, data))
            return
        if self._waiting:
            waiting, self._waiting = self._waiting, []
            for item in waiting:
                self._write(*item, stamp)
        self._write(topic, msgtype, data, stamp)

    def _write(self, topic, msgtype, data, stamp):
        if topic in self._refused:
            return
        if not self._bag.has_topic(topic):
            infos = self.get_publishers_info_by_topic(topic)
            try:
                self._bag.add_topic(topic, msgtype, [offered_qos(i) for i in infos])
            except Exception as error:      # noqa: B902 e.g. a type rosbags does not know
                self._refused.add(topic)
                self.get_logger().error(f'{topic} ({msgtype}) is not recorded: the bag '
                                        f'cannot describe it ({type(error).__name__}: '
                                        f'{error})')
                return
        self._bag.write(topic, stamp, data)

    def drain(self) -> int:
        """
        Store every message already queued on the subscriptions; how many.

        Called at close, after the executor has stopped: what the publishers sent before
        the stop signal is in the bag too (rcl still takes from a subscription after its
        context is shut down, until the node is destroyed).
        """
        count = 0
        for topic, (subscription, msgtype) in list(self._subscriptions_by_topic.items()):
            try:
                for queued in take_messages(subscription, raw=True):
                    self._store(topic, msgtype, queued)
                    count += 1
            except Exception as error:      # noqa: B902 (rclpy raises several kinds here)
                self.get_logger().warning(f'{topic}: queued messages not taken at close '
                                          f'({type(error).__name__}: {error})')
        return count

    def close(self) -> None:
        """Close the bag (once); messages still waiting for a time are dropped."""
        if self._bag.is_open:
            drained = self.drain()
            if drained:
                self.get_logger().info(f'{drained} queued messages taken at close')
            self._bag.close()
            total = sum(self._bag.counts.values())
            dropped = f', {len(self._waiting)} without a time dropped' if self._waiting else ''
            self.get_logger().info(f'closed {self._bag.path}: {total} messages on '
                                   f'{len(self._bag.counts)} topics{dropped}')

    def destroy_node(self):
        self.close()
        return super().destroy_node()


def output_override(argv):
    """
    (argv without -o/--output DIR, Parameter overrides); SystemExit(2) on a bad directory.

    The option may stand before ``--ros-args`` or after its closing ``--``.
    """
    parser = argparse.ArgumentParser(
        prog='recorder', description='Record the snake_ros topics into a rosbag2 bag '
        '(MCAP storage) in sim time.', add_help=False)
    parser.add_argument('-o', '--output', default=None,
                        help='bag directory to create; it must not exist (or -p output:=DIR)')
    options, _ = parser.parse_known_args(remove_ros_args(list(argv))[1:])
    remaining, skip = [], False
    for token in argv:
        if skip:
            skip = False
        elif token in ('-o', '--output'):
            skip = True
        elif not token.startswith('--output='):
            remaining.append(token)
    if options.output is None:
        return remaining, []
    try:
        path = check_new_bag_dir(options.output, '--output')
    except BagError as error:
        parser.exit(2, f'recorder: {error}\n')
    return remaining, [Parameter('output', value=path)]


def main(args=None):
    argv = list(sys.argv if args is None else args)
    argv, overrides = output_override(argv)
    try:
        ros_common.spin_node(lambda: RecorderNode(parameter_overrides=overrides), argv,
                             node_name=NODE_NAME,
                             description='Record the snake_ros topics into a rosbag2 bag '
                             '(MCAP storage) in sim time; -o/--output DIR or -p output:=DIR.')
    except BagError as error:          # e.g. -p output:=DIR that exists
        sys.exit(f'recorder: {error}')


if __name__ == '__main__':
    main()
