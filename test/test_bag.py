"""snake_ros.runtime.bag without ROS nodes: stamps from CDR, the writer, two readers, SIGKILL."""

import os
import subprocess
import sys

from bag_readers import metadata, read_both, read_with_mcap
from builtin_interfaces.msg import Time
import pytest
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from snake_ros.runtime.bag import (BagError, BagWriter, check_new_bag_dir, header_stamp_ns,
                                   METADATA_VERSION, OfferedQos, read_messages, recover)
from std_msgs.msg import Float64, String
from visualization_msgs.msg import Marker, MarkerArray


def test_stamps_come_from_the_serialized_header():
    stamp = Time(sec=12, nanosec=340_000_000)
    joints = JointState(name=['joint_2'], position=[0.1])
    joints.header.stamp = stamp
    assert header_stamp_ns('sensor_msgs/msg/JointState',
                           serialize_message(joints)) == 12_340_000_000
    assert header_stamp_ns('rosgraph_msgs/msg/Clock',
                           serialize_message(Clock(clock=stamp))) == 12_340_000_000
    marker = Marker()
    marker.header.stamp = Time(sec=3, nanosec=5)
    assert header_stamp_ns('visualization_msgs/msg/MarkerArray',
                           serialize_message(MarkerArray(markers=[marker]))) == 3_000_000_005
    # no header, an empty array, a zero stamp ("now"): no time from the message
    assert header_stamp_ns('std_msgs/msg/Float64', serialize_message(Float64(data=1.0))) is None
    assert header_stamp_ns('visualization_msgs/msg/MarkerArray',
                           serialize_message(MarkerArray())) is None
    assert header_stamp_ns('sensor_msgs/msg/JointState', serialize_message(JointState())) is None


def test_an_existing_directory_is_refused_in_one_line(tmp_path):
    with pytest.raises(BagError) as error:
        check_new_bag_dir(str(tmp_path), '--record')
    text = str(error.value)
    assert '\n' not in text and '--record' in text and str(tmp_path) in text
    with pytest.raises(BagError, match='is not a directory'):
        check_new_bag_dir(str(tmp_path / 'missing' / 'bag'))
    assert check_new_bag_dir(str(tmp_path / 'new')) == str(tmp_path / 'new')


def test_written_bag_reads_back_with_rosbags_and_mcap(tmp_path):
    path = str(tmp_path / 'bag')
    qos = OfferedQos(depth=7, durability=1)
    with BagWriter(path, {'who': 'test'}) as bag:
        bag.add_topic('/a', 'std_msgs/msg/Float64', [qos])
        bag.add_topic('/b', 'std_msgs/msg/String', [])
        for i in range(50):
            bag.write('/a', (i + 1) * 10_000_000, serialize_message(Float64(data=i * 0.5)))
        bag.write('/b', 5, serialize_message(String(data='hello')))
        with pytest.raises(KeyError):
            bag.write('/never_added', 1, b'')
    info = metadata(path)
    assert info['version'] == METADATA_VERSION == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['custom_data'] == {'who': 'test'}
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert topics['/a']['message_count'] == 50
    assert topics['/a']['topic_metadata']['type'] == 'std_msgs/msg/Float64'
    offered = topics['/a']['topic_metadata']['offered_qos_profiles']
    assert offered[0]['depth'] == 7 and offered[0]['durability'] == 'transient_local'
    assert offered[0]['reliability'] == 'reliable' and offered[0]['history'] == 'keep_last'
    messages = read_both(path)
    assert [t for t, _ in messages['/a']] == [(i + 1) * 10_000_000 for i in range(50)]
    custom, decoded = read_messages(path, ['/a'])
    assert custom == {'who': 'test'}
    assert [m.message.data for m in decoded] == [i * 0.5 for i in range(50)]


KILLED_WRITER = r"""
import sys, time
from snake_ros.runtime.bag import BagWriter, OfferedQos
bag = BagWriter(sys.argv[1]).open()
types = bag.message_types()
bag.add_topic('/x', 'std_msgs/msg/String', [OfferedQos()])
for i in range(int(sys.argv[2])):
    bag.write_message('/x', (i + 1) * 10**7, types['std_msgs/msg/String'](data='y' * 1000))
print('written', flush=True)
time.sleep(120)
"""


def test_sigkill_leaves_every_closed_chunk_readable(tmp_path):
    """
    What a SIGKILL leaves: every chunk closed before the kill can still be read.

    There is no metadata.yaml and no MCAP summary, so rosbags and the seeking mcap reader
    refuse the file; mcap's stream reader reads every message of the chunks (1 MiB each)
    closed before the kill, and loses the one being filled.
    """
    from mcap.records import Message
    from mcap.stream_reader import StreamReader
    from rosbags.rosbag2 import Reader

    path = str(tmp_path / 'bag')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
         os.environ.get('PYTHONPATH', '')]))
    writer = subprocess.Popen([sys.executable, '-c', KILLED_WRITER, path, '2500'],
                              stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert writer.stdout.readline().strip() == 'written'
    finally:
        writer.kill()
        assert writer.wait(timeout=30) == -9
    assert not os.path.exists(os.path.join(path, 'metadata.yaml'))
    mcap_path = os.path.join(path, 'bag.mcap')
    with pytest.raises(Exception):
        with Reader(mcap_path) as reader:
            list(reader.messages())
    count = 0
    with open(mcap_path, 'rb') as stream:
        try:
            for record in StreamReader(stream).records:
                count += isinstance(record, Message)
        except Exception as error:      # the truncated end: EndOfFile
            assert type(error).__name__ == 'EndOfFile'
    # ~1040 bytes per message: two full 1 MiB chunks, the third one lost
    assert 1900 <= count < 2500, count
    # recover(): those messages into a bag that both readers open
    recovered = str(tmp_path / 'recovered')
    assert recover(mcap_path, recovered) == count
    messages = read_both(recovered)
    assert [t for t, _ in messages['/x']] == [(i + 1) * 10**7 for i in range(count)]
    offered = metadata(recovered)['topics_with_message_count'][0]['topic_metadata']
    assert offered['type'] == 'std_msgs/msg/String'
    assert offered['offered_qos_profiles'][0]['reliability'] == 'reliable'


def test_mcap_reader_sees_the_channel_qos(tmp_path):
    path = str(tmp_path / 'bag')
    with BagWriter(path) as bag:
        bag.add_topic('/a', 'std_msgs/msg/Float64', [OfferedQos(depth=3)])
        bag.write('/a', 1, serialize_message(Float64(data=2.0)))
    from mcap.reader import make_reader
    with open(os.path.join(path, 'bag.mcap'), 'rb') as stream:
        summary = make_reader(stream).get_summary()
    channel = next(iter(summary.channels.values()))
    assert channel.message_encoding == 'cdr'
    assert 'depth: 3' in channel.metadata['offered_qos_profiles']
    assert read_with_mcap(path)['/a'][0][0] == 1
