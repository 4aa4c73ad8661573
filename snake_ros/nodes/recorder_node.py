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

Subscriptions are reliable with a deep queue (RECORD_DEPTH), so the recorder keeps up
with the bursts of the simulator at real_time_factor 0. Topics of the package have their types
built in; another topic is subscribed once discovery shows its type.

The bag directory must not exist (as ``ros2 bag record``): an existing one is refused
at start-up. SIGINT and SIGTERM close the bag (MCAP summary and metadata.yaml).
"""

import importlib

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy
from rclpy.qos import HistoryPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from snake_ros.nodes.param_table import NodeParameters
from snake_ros.nodes.parameters import RECORDER
from snake_ros.nodes.qos import STATE_HISTORY_DEPTH
from snake_ros.runtime.bag import BagWriter
from snake_ros.runtime.bag import check_new_bag_dir
from snake_ros.runtime.bag import header_stamp_ns
from snake_ros.runtime.bag import OfferedQos
from snake_ros.runtime.bag import PACKAGE_TOPICS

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
    """
    Subscribes to ``topics`` and writes every message into the bag at ``output``.

    Topics in ``tapped`` (names as their publisher gives them, in this node's namespace
    and remappings) are not subscribed to: their messages come
    through :meth:`record`, from a publisher in this process (bringup --record: the
    simulator's outputs hand over the bytes they publish).
    """

    def __init__(self, tapped=(), **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.parameters = NodeParameters(self, RECORDER)
        tapped = {self.resolve_topic_name(name) for name in tapped}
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
            if resolved in tapped:
                continue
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
            self.received[topic] += 1
            self._store(topic, msgtype, data, header_stamp_ns(msgtype, data))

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

    def record(self, topic: str, msgtype: str, data, stamp_ns: int) -> None:
        """Store serialized ``data`` of ``topic`` stamped ``stamp_ns`` (a tapped topic)."""
        self.received[topic] = self.received.get(topic, 0) + 1
        self._store(topic, msgtype, data, stamp_ns if stamp_ns > 0 else None)

    def _store(self, topic: str, msgtype: str, data, stamp) -> None:
        """Write ``data`` at ``stamp`` (ns; None: the latest sim time known)."""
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

    def close(self) -> None:
        """Close the bag (once); messages still waiting for a time are dropped."""
        if self._bag.is_open:
            self._bag.close()
            total = sum(self._bag.counts.values())
            dropped = f', {len(self._waiting)} without a time dropped' if self._waiting else ''
            self.get_logger().info(f'closed {self._bag.path}: {total} messages on '
                                   f'{len(self._bag.counts)} topics{dropped}')

    def destroy_node(self):
        self.close()
        return super().destroy_node()


def _recorder(options):
    overrides = [] if options.output is None else [Parameter('output', value=options.output)]
    return RecorderNode(parameter_overrides=overrides)


def _new_bag_dir(path):
    import argparse
    try:
        return check_new_bag_dir(path, '--output')
    except ValueError as error:          # BagError
        raise argparse.ArgumentTypeError(str(error)) from None


def _add_arguments(parser):
    parser.add_argument('-o', '--output', default=None, type=_new_bag_dir,
                        help='bag directory to create; it must not exist (or -p output:=DIR)')


def main(args=None):
    from .ros_process import run_node
    run_node(_recorder, args, 'Record the snake_ros topics into a rosbag2 bag (MCAP storage) '
             'in sim time.', _add_arguments)


if __name__ == '__main__':
    main()
