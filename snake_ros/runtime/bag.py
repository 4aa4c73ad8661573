"""
rosbag2 bags (MCAP storage, metadata.yaml) written and read without rclpy.

A bag is a rosbag2 directory: ``metadata.yaml`` plus one ``.mcap`` file, written with the
``rosbags`` library.  Messages are stored as serialized CDR, exactly as they arrived (or
as ``rosbags`` serializes them for the model engine of snake-adapt), with the QoS each
topic was offered and log/receive times in sim time (ns).

Metadata version 9, the one Jazzy's ``ros2 bag`` writes (offered_qos_profiles as a YAML
list; Humble's rosbag2 reads only up to 8).

No rclpy: the recorder node (snake_ros.nodes.recorder_node) and the model engine of snake-adapt
(snake_ros.tools.adapt_bag) are thin layers over this module, which uses rosbags' public
Writer (add_connection, write) and Reader.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
import struct
from typing import Iterable, Optional

# Jazzy's rosbag2 (0.26) writes and reads metadata version 9.
METADATA_VERSION = 9

# The package's topics (relative names) and their types, as the nodes publish them.
PACKAGE_TOPICS = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    'joint_states': 'sensor_msgs/msg/JointState',
    'odom': 'nav_msgs/msg/Odometry',
    'com': 'geometry_msgs/msg/PointStamped',
    'module_poses': 'geometry_msgs/msg/PoseArray',
    'markers': 'visualization_msgs/msg/MarkerArray',
    'joint_trajectory': 'trajectory_msgs/msg/JointTrajectory',
    'gait/omega': 'std_msgs/msg/Float64',
    'gait/celerity': 'std_msgs/msg/Float64',
    'gait/omega_cmd': 'std_msgs/msg/Float64',
    'gait/winding_angle': 'std_msgs/msg/Float64',
    'slip_factor': 'std_msgs/msg/Float64',
    'robot_description': 'std_msgs/msg/String',
}

# Types whose CDR starts with a std_msgs/Header (or, for Clock, the time itself):
# sec (int32) and nanosec (uint32) right after the 4-byte encapsulation header.
_STAMP_AT_4 = {
    'rosgraph_msgs/msg/Clock', 'sensor_msgs/msg/JointState', 'nav_msgs/msg/Odometry',
    'geometry_msgs/msg/PointStamped', 'geometry_msgs/msg/PoseArray',
    'trajectory_msgs/msg/JointTrajectory', 'geometry_msgs/msg/PoseStamped',
    'geometry_msgs/msg/TwistStamped', 'tf2_msgs/msg/TFMessage',
}
# visualization_msgs/MarkerArray: a uint32 sequence length, then markers[0].header.
_STAMP_AT_8 = {'visualization_msgs/msg/MarkerArray'}


class BagError(ValueError):
    """A bag that cannot be written or read; the message is one line naming the path."""


def check_new_bag_dir(path: str, option: str = '--record') -> str:
    """
    Absolute path of a bag directory to create; BagError if it exists or cannot be made.

    As ``ros2 bag record -o``: the directory must not exist yet, and its parent must be a
    writable directory.
    """
    if not path:
        raise BagError(f'{option} = {path!r} is not allowed: give a directory that does '
                       'not exist yet')
    absolute = os.path.abspath(path)
    if os.path.lexists(absolute):
        raise BagError(f'{option} = {path!r} is not allowed: it exists already (a bag is '
                       'written into a new directory)')
    parent = os.path.dirname(absolute)
    if not os.path.isdir(parent):
        raise BagError(f'{option} = {path!r} is not allowed: {parent} is not a directory')
    if not os.access(parent, os.W_OK | os.X_OK):
        raise BagError(f'{option} = {path!r} is not allowed: cannot write in {parent}')
    return absolute


def header_stamp_ns(msgtype: str, data) -> Optional[int]:
    """
    Sim time (ns) in the header of serialized CDR ``data``, None if it has none or 0.

    Little- and big-endian CDR (byte 1 of the encapsulation header) both work.
    """
    if msgtype in _STAMP_AT_4:
        offset = 4
    elif msgtype in _STAMP_AT_8:
        offset = 8
    else:
        return None
    if len(data) < offset + 8:
        return None
    order = '<' if data[1] & 1 else '>'
    sec, nanosec = struct.unpack_from(order + 'iI', data, offset)
    stamp = sec * 1_000_000_000 + nanosec
    return stamp if stamp > 0 else None


@dataclass(frozen=True)
class OfferedQos:
    """One publisher's QoS as rmw numbers (rclpy's and rosbags' enums share them)."""

    history: int = 1                 # 1 keep last, 2 keep all
    depth: int = 10
    reliability: int = 1             # 1 reliable, 2 best effort
    durability: int = 2              # 1 transient local, 2 volatile
    deadline_ns: int = 0             # 0: default (infinite)
    lifespan_ns: int = 0
    liveliness: int = 1              # 1 automatic
    liveliness_lease_duration_ns: int = 0
    avoid_ros_namespace_conventions: bool = False


def _rosbags_qos(qos: OfferedQos):
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)

    def duration(ns):
        return QosTime(*divmod(int(ns), 1_000_000_000))

    return Qos(QosHistory(qos.history), int(qos.depth), QosReliability(qos.reliability),
               QosDurability(qos.durability), duration(qos.deadline_ns),
               duration(qos.lifespan_ns), QosLiveliness(qos.liveliness),
               duration(qos.liveliness_lease_duration_ns),
               bool(qos.avoid_ros_namespace_conventions))


def typestore():
    """Return the rosbags type store of ROS 2 Jazzy (message definitions, CDR serializer)."""
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


class BagWriter:
    """
    A rosbag2 bag (MCAP storage, metadata version 9) being written.

    ``open()`` creates the directory (it must not exist); ``write()`` stores serialized
    CDR at a log time in ns; ``close()`` writes the MCAP summary and metadata.yaml.
    Topics are added when first written (``add_topic``), as ``ros2 bag record`` does on
    discovery, so a topic that never appears is not in the bag.
    """

    def __init__(self, path: str, custom_data: Optional[dict] = None):
        from rosbags.rosbag2 import StoragePlugin, Writer
        self.path = check_new_bag_dir(path, 'bag directory')
        self._writer = Writer(self.path, version=METADATA_VERSION,
                              storage_plugin=StoragePlugin.MCAP)
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(str(key), str(value))
        self._types = typestore()
        self._connections = {}
        self.counts: dict[str, int] = {}
        self._open = False

    def open(self) -> 'BagWriter':  # noqa: A003 - the name of rosbags' Writer.open
        self._writer.open()
        self._open = True
        return self

    def __enter__(self):
        return self.open()

    def __exit__(self, *exc):
        self.close()

    @property
    def is_open(self) -> bool:
        return self._open

    def has_topic(self, topic: str) -> bool:
        return topic in self._connections

    def add_topic(self, topic: str, msgtype: str, qos: Iterable[OfferedQos] = ()) -> None:
        """Register ``topic`` of ROS type ``msgtype`` (e.g. 'std_msgs/msg/Float64')."""
        if topic in self._connections:
            return
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self._types,
            offered_qos_profiles=[_rosbags_qos(q) for q in qos])
        self.counts[topic] = 0

    def write(self, topic: str, log_time_ns: int, data) -> None:
        """Store serialized CDR ``data`` of an added topic at ``log_time_ns`` (sim time)."""
        self._writer.write(self._connections[topic], int(log_time_ns), data)
        self.counts[topic] += 1

    def write_message(self, topic: str, log_time_ns: int, message) -> None:
        """Serialize a rosbags message object to CDR and store it."""
        connection = self._connections[topic]
        self.write(topic, log_time_ns, self._types.serialize_cdr(message, connection.msgtype))

    def message_types(self):
        """Return the rosbags message classes by ROS type name, for write_message."""
        return self._types.types

    def close(self) -> None:
        """Write the MCAP summary and metadata.yaml (once)."""
        if self._open:
            self._open = False
            self._writer.close()


# ------------------------------------------------------------------ reading


@dataclass(frozen=True)
class BagMessage:
    topic: str
    msgtype: str
    log_time_ns: int
    message: object         # rosbags message (attributes as the ROS message)


def read_messages(path: str, topics: Optional[Iterable[str]] = None):
    """(custom_data, list of BagMessage in log-time order) of a rosbag2 bag (rosbags)."""
    from rosbags.rosbag2 import Reader
    try:
        reader = Reader(path)
    except Exception as error:       # rosbags raises several types for a bad bag
        raise BagError(f'bag {path!r} cannot be read: {error}') from None
    store = typestore()
    wanted = None if topics is None else set(topics)
    out = []
    with reader:
        custom = dict(reader.storage.metadata.custom or {})
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for connection, timestamp, raw in reader.messages(connections=connections):
            out.append(BagMessage(connection.topic, connection.msgtype, timestamp,
                                  store.deserialize_cdr(raw, connection.msgtype)))
    return custom, out


def _qos_from_text(text: str) -> list:
    """Parse an MCAP channel's offered_qos_profiles (metadata v8 or v9 YAML) to OfferedQos."""
    import yaml
    from rosbags.interfaces import QosDurability, QosHistory, QosLiveliness, QosReliability
    profiles = yaml.safe_load(text or '[]') or []

    def number(enum, value):
        return int(value) if isinstance(value, int) else enum[str(value).upper()].value

    def ns(value):
        return int(value.get('sec', 0)) * 1_000_000_000 + int(value.get('nsec', 0))

    return [OfferedQos(
        history=number(QosHistory, p['history']), depth=int(p['depth']),
        reliability=number(QosReliability, p['reliability']),
        durability=number(QosDurability, p['durability']), deadline_ns=ns(p['deadline']),
        lifespan_ns=ns(p['lifespan']), liveliness=number(QosLiveliness, p['liveliness']),
        liveliness_lease_duration_ns=ns(p['liveliness_lease_duration']),
        avoid_ros_namespace_conventions=bool(p['avoid_ros_namespace_conventions']))
        for p in profiles]


def recover(mcap_path: str, path: str) -> int:
    """
    Copy the readable messages of an MCAP file without summary to a new bag at ``path``.

    Such a file is a bag whose writer was SIGKILLed. Returns how many messages were copied.

    The file is read as a stream up to its truncated end: every chunk closed before the
    kill. Topics, types and offered QoS come from the file's channels; custom_data, which
    only metadata.yaml held, is lost.
    """
    try:
        from mcap.records import Channel, Message, Schema
        from mcap.stream_reader import StreamReader
    except ImportError as error:
        raise BagError(f'recover needs the mcap package, which requirements-test.txt '
                       f'installs ({error})') from None

    schemas, channels, count = {}, {}, 0
    with open(mcap_path, 'rb') as stream, BagWriter(path) as bag:
        try:
            for record in StreamReader(stream).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels[record.channel_id]
                    if not bag.has_topic(channel.topic):
                        bag.add_topic(channel.topic, schemas[channel.schema_id], _qos_from_text(
                            channel.metadata.get('offered_qos_profiles', '')))
                    bag.write(channel.topic, record.log_time, record.data)
                    count += 1
        except Exception as error:       # noqa: B902 the truncated end (mcap EndOfFile)
            if type(error).__name__ != 'EndOfFile':
                raise BagError(f'{mcap_path}: not readable after {count} messages '
                               f'({type(error).__name__}: {error})') from None
    return count


__all__ = ['METADATA_VERSION', 'recover', 'PACKAGE_TOPICS', 'BagError', 'check_new_bag_dir',
           'header_stamp_ns', 'OfferedQos', 'typestore', 'BagWriter', 'BagMessage',
           'read_messages']


def main(argv=None) -> int:
    """``python -m snake_ros.runtime.bag recover FILE.mcap NEW_DIR``: see :func:`recover`."""
    import argparse
    parser = argparse.ArgumentParser(
        prog='python -m snake_ros.runtime.bag', description='Bag tools. recover: copy what a '
        'SIGKILLed recording left (an .mcap without summary) into a new, complete bag.')
    parser.add_argument('command', choices=('recover',))
    parser.add_argument('mcap_file')
    parser.add_argument('new_bag_dir')
    args = parser.parse_args(argv)
    try:
        check_new_bag_dir(args.new_bag_dir, 'new_bag_dir')
        count = recover(args.mcap_file, args.new_bag_dir)
    except (BagError, OSError) as error:
        parser.exit(2, f'{parser.prog}: {error}\n')
    print(f'recovered {count} messages into {os.path.abspath(args.new_bag_dir)}')
    return 0


if __name__ == '__main__':
    import sys
    sys.exit(main())
