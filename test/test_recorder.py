"""
The recorder on the ROS graph: in bringup, standalone, and its start-up refusal.

Covered: bringup --record at real_time_factor 0, the standalone recorder with a late and
a missing topic, and the start-up refusal of an existing bag.

Every bag is read back with rosbags and with mcap (test/bag_readers.py), which must agree.
"""

import io
import math
import subprocess
import time

from bag_readers import deserialize, metadata, read_both
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from ros_harness import assert_clean_exit, ros_session, stamp_seconds
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String

pytestmark = pytest.mark.ros

TIMEOUT = 180.0            # s wall
SIM_SECONDS = 30.0         # sim time to record
PUBLISH_RATE = 100.0       # Hz of sim time: joint_states, odom, com
VISUALIZATION_RATE = 20.0  # Hz of sim time: module_poses, markers


def _topics(info):
    return {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}


def test_bringup_record_is_lossless_in_sim_time(tmp_path):
    bag = tmp_path / 'run'
    with ros_session() as ros:
        proc = ros.start('bringup', ros_args=('--', '--record', str(bag)),
                         **{'snake_simulator:real_time_factor': 0.0})
        clock = ros.subscribe('/clock', Clock, keep=2)
        ros.spin_until(lambda: clock.count and stamp_seconds(clock.last.clock) > SIM_SECONDS,
                       TIMEOUT, f'{SIM_SECONDS} s of sim time')
        last_clock = stamp_seconds(clock.last.clock)
        assert_clean_exit(proc)

    info = metadata(str(bag))
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    topics = _topics(info)
    expected_types = {
        '/clock': 'rosgraph_msgs/msg/Clock', '/joint_states': 'sensor_msgs/msg/JointState',
        '/odom': 'nav_msgs/msg/Odometry', '/com': 'geometry_msgs/msg/PointStamped',
        '/module_poses': 'geometry_msgs/msg/PoseArray',
        '/markers': 'visualization_msgs/msg/MarkerArray',
        '/joint_trajectory': 'trajectory_msgs/msg/JointTrajectory',
        '/gait/omega': 'std_msgs/msg/Float64', '/gait/celerity': 'std_msgs/msg/Float64',
        '/slip_factor': 'std_msgs/msg/Float64', '/robot_description': 'std_msgs/msg/String'}
    for name, msg_type in expected_types.items():
        assert topics[name]['topic_metadata']['type'] == msg_type, name
    # the QoS the nodes offer (snake_ros.nodes.qos), as the ROS graph reports it: reliability,
    # durability, deadline, lifespan and liveliness; history and depth are not part of
    # what DDS discovery tells (unknown, 0), as in bags that ros2 bag records
    odom_qos = topics['/odom']['topic_metadata']['offered_qos_profiles'][0]
    assert (odom_qos['reliability'], odom_qos['durability'], odom_qos['liveliness']) == (
        'reliable', 'volatile', 'automatic')
    description_qos = topics['/robot_description']['topic_metadata']['offered_qos_profiles'][0]
    assert description_qos['durability'] == 'transient_local'

    messages = read_both(str(bag))
    for name, entries in messages.items():
        assert entries[0][0] > 0, f'{name}: first message at time 0'
        times = [t for t, _ in entries]
        assert all(b >= a for a, b in zip(times, times[1:])), f'{name}: stamps go back'
        assert len(entries) == topics[name]['message_count'], name

    # Lossless: every publish period from the first one, in sim time.
    for name, rate in (('/joint_states', PUBLISH_RATE), ('/odom', PUBLISH_RATE),
                       ('/com', PUBLISH_RATE), ('/module_poses', VISUALIZATION_RATE)):
        times = np.array([t for t, _ in messages[name]]) * 1e-9
        assert times[0] <= 1.0 / rate + 1e-9, f'{name} starts at {times[0]} s'
        # what was published before SIGINT is in the bag (queued messages taken at close)
        assert times[-1] > last_clock - 1.0 / rate - 1e-9, (name, times[-1], last_clock)
        span = times[-1] - times[0]
        assert len(times) == round(span * rate) + 1, (name, len(times), span)
        assert np.allclose(np.diff(times), 1.0 / rate, atol=1e-6), name
    # the log time of a stamped message is its stamp
    for t, msg in deserialize(messages['/odom'][:50], Odometry):
        assert t == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    assert len(messages['/slip_factor']) >= 3

    # The URDF of the bag: FK from joint_states + odom gives module_poses within 1e-9 m.
    import yourdfpy
    urdf = deserialize(messages['/robot_description'], String)[0][1].data
    model = yourdfpy.URDF.load(io.StringIO(urdf), build_scene_graph=True, load_meshes=False,
                               build_collision_scene_graph=False)
    joints = dict(deserialize(messages['/joint_states'], JointState))
    odoms = dict(deserialize(messages['/odom'], Odometry))
    checked = 0
    for t, poses in deserialize(messages['/module_poses'], PoseArray):
        if t not in joints or t not in odoms:
            continue
        state, odom = joints[t], odoms[t]
        model.update_cfg(dict(zip(state.name, state.position)))
        pose = odom.pose.pose
        yaw = 2.0 * math.atan2(pose.orientation.z, pose.orientation.w)
        base = np.eye(4)
        base[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
        base[:2, 3] = (pose.position.x, pose.position.y)
        for j, module in enumerate(poses.poses, start=1):
            transform = base @ model.get_transform(f'wheel_{j}_link', 'head_link')
            assert abs(transform[0, 3] - module.position.x) < 1e-9
            assert abs(transform[1, 3] - module.position.y) < 1e-9
            module_yaw = 2.0 * math.atan2(module.orientation.z, module.orientation.w)
            error = math.atan2(transform[1, 0], transform[0, 0]) - module_yaw
            assert abs(math.remainder(error, 2 * math.pi)) < 1e-9
        checked += 1
    assert checked >= SIM_SECONDS * VISUALIZATION_RATE * 0.9


def test_recorder_survives_a_late_topic_and_one_that_never_appears(tmp_path):
    bag = tmp_path / 'late'
    with ros_session() as ros:
        proc = ros.start('recorder', ros_args=('--', '-o', str(bag)),
                         topics=['/clock', 'late_value', 'never_there'])
        clock_pub = ros.node.node.create_publisher(Clock, '/clock', 10)
        ros.spin_until(lambda: ros.node.node.count_subscribers('/clock') >= 1, TIMEOUT,
                       'the recorder on /clock')
        # 2 s of wall time with only /clock: the other topics do not exist yet
        late_pub = None
        sent = 0
        clock_time = 5.0
        deadline = 2.0
        start = time.monotonic()
        while late_pub is None or sent < 20:
            clock_time += 0.01
            clock_pub.publish(Clock(clock=_time(clock_time)))
            if late_pub is None and time.monotonic() - start > deadline:
                late_pub = ros.node.node.create_publisher(Float64, 'late_value', 10)
            if late_pub is not None and ros.node.node.count_subscribers('late_value') >= 1:
                late_pub.publish(Float64(data=float(sent)))
                sent += 1
            ros.spin_for(0.02)
            assert time.monotonic() - start < TIMEOUT, 'the recorder never took late_value'
        ros.spin_for(0.5)
        assert proc.alive()
        proc.process.send_signal(15)                 # SIGTERM closes the bag as well
        assert proc.process.wait(timeout=30) == 0, proc.output()
        proc.returncode = 0

    info = metadata(str(bag))
    topics = _topics(info)
    assert '/never_there' not in topics
    assert topics['/late_value']['topic_metadata']['type'] == 'std_msgs/msg/Float64'
    messages = read_both(str(bag))
    values = deserialize(messages['/late_value'], Float64)
    # messages published before the recorder matched may be missed, none after
    data = [m.data for _, m in values]
    assert data == [float(i) for i in range(int(data[0]), 20)] and len(data) >= 15
    # a message without a header is logged at the latest /clock time (> 5 s, never 0)
    for t, _ in values:
        assert 5.0e9 < t <= clock_time * 1e9 + 1


def _time(seconds):
    from builtin_interfaces.msg import Time
    sec = int(math.floor(seconds))
    return Time(sec=sec, nanosec=int(round((seconds - sec) * 1e9)) % 1_000_000_000)


def test_existing_bag_directory_is_refused_at_start(tmp_path, snake_executable, ros_env):
    existing = tmp_path / 'bag'
    existing.mkdir()
    for command in ([snake_executable('bringup'), '--record', str(existing)],
                    [snake_executable('recorder'), '-o', str(existing)]):
        result = subprocess.run(command, env=ros_env, capture_output=True, text=True,
                                timeout=120)
        assert result.returncode == 2, result
        lines = result.stderr.strip().splitlines()
        assert 'exists already' in lines[-1] and str(existing) in lines[-1]
        assert 'Traceback' not in result.stderr
    assert list(existing.iterdir()) == []
