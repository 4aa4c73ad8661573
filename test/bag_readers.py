"""
Read a rosbag2 directory back with two independent readers: rosbags and mcap.

Both return {topic: [(log_time_ns, raw CDR bytes), ...]} in file order, so a test can
check that they agree, and the metadata.yaml as a dict. Imports nothing from snake_ros.
"""

import collections
import glob
import os

import yaml


def metadata(bag_dir):
    with open(os.path.join(bag_dir, 'metadata.yaml'), encoding='utf-8') as stream:
        return yaml.safe_load(stream)['rosbag2_bagfile_information']


def mcap_file(bag_dir):
    files = glob.glob(os.path.join(bag_dir, '*.mcap'))
    assert len(files) == 1, f'{bag_dir}: expected one .mcap file, found {files}'
    return files[0]


def read_with_rosbags(bag_dir):
    from rosbags.rosbag2 import Reader
    out = collections.defaultdict(list)
    with Reader(bag_dir) as reader:
        for connection, timestamp, raw in reader.messages():
            out[connection.topic].append((timestamp, bytes(raw)))
    return dict(out)


def read_with_mcap(bag_dir):
    from mcap.reader import make_reader
    out = collections.defaultdict(list)
    with open(mcap_file(bag_dir), 'rb') as stream:
        reader = make_reader(stream)
        for _, channel, message in reader.iter_messages(log_time_order=True):
            out[channel.topic].append((message.log_time, bytes(message.data)))
    return dict(out)


def read_both(bag_dir):
    """{topic: [(log_time_ns, data)]} after checking that both readers agree exactly."""
    first = read_with_rosbags(bag_dir)
    second = read_with_mcap(bag_dir)
    assert set(first) == set(second), (sorted(first), sorted(second))
    for topic in first:
        a = sorted(first[topic], key=lambda item: item[0])
        b = sorted(second[topic], key=lambda item: item[0])
        assert a == b, f'{topic}: rosbags and mcap disagree ({len(a)} vs {len(b)} messages)'
    return first


def deserialize(topic_messages, msg_type):
    """Return the rclpy messages of ``msg_type`` from [(t, raw)]."""
    from rclpy.serialization import deserialize_message
    return [(t, deserialize_message(raw, msg_type)) for t, raw in topic_messages]
