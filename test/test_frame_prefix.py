"""
The simulator's frame_prefix: every frame it publishes and every link of its URDF.

Over DDS with one simulator process; the URDF is read with yourdfpy.
"""

import io

from geometry_msgs.msg import PointStamped
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import assert_clean_exit, ros_session
from snake_ros.model.params import RobotParams
from snake_ros.model.urdf import robot_urdf
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray
import yourdfpy

tf2_msgs = pytest.importorskip('tf2_msgs.msg')
srv = pytest.importorskip('simulation_interfaces.srv')

TIMEOUT = 120.0
PREFIX = 'robot_a/'


def load(text):
    return yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True, load_meshes=False,
                              build_collision_scene_graph=False)


def test_urdf_links_take_the_prefix_and_joints_keep_their_names():
    robot = RobotParams(num_modules=4)
    plain, prefixed = load(robot_urdf(robot)), load(robot_urdf(robot, frame_prefix=PREFIX))
    assert prefixed.base_link == PREFIX + 'head_link'
    assert sorted(prefixed.link_map) == sorted(PREFIX + name for name in plain.link_map)
    assert prefixed.actuated_joint_names == plain.actuated_joint_names == [
        'joint_2', 'joint_3', 'joint_4']
    for name, joint in prefixed.joint_map.items():
        assert joint.parent == PREFIX + plain.joint_map[name].parent
        assert joint.child == PREFIX + plain.joint_map[name].child


def test_simulator_prefixes_every_frame_it_publishes():
    latched = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    with ros_session() as ros:
        sim = ros.start('simulator', frame_prefix=PREFIX, real_time_factor=0.0)
        topics = {name: ros.subscribe(name, kind, keep=5) for name, kind in (
            ('odom', Odometry), ('com', PointStamped), ('module_poses', PoseArray),
            ('markers', MarkerArray), ('/tf', tf2_msgs.TFMessage))}
        description = ros.subscribe('robot_description', String, qos=latched)
        ros.spin_until(lambda: description.count and all(r.count for r in topics.values()),
                       TIMEOUT, 'every output of the simulator')
        odom = topics['odom'].last
        assert (odom.header.frame_id, odom.child_frame_id) == (
            PREFIX + 'odom', PREFIX + 'head_link')
        assert topics['com'].last.header.frame_id == PREFIX + 'odom'
        assert topics['module_poses'].last.header.frame_id == PREFIX + 'odom'
        assert {m.header.frame_id for m in topics['markers'].last.markers} == {
            PREFIX + 'odom'}
        transform, = topics['/tf'].last.transforms
        assert (transform.header.frame_id, transform.child_frame_id) == (
            PREFIX + 'odom', PREFIX + 'head_link')
        model = load(description.last.data)
        assert model.base_link == PREFIX + 'head_link'
        assert all(name.startswith(PREFIX) for name in model.link_map)
        # The entity state is in the prefixed odom, and a state given in it is taken.
        get = ros.service('/snake_simulator/get_entity_state', srv.GetEntityState)
        response = ros.call(get, srv.GetEntityState.Request(entity='snake'), repeatable=True)
        assert response.state.header.frame_id == PREFIX + 'odom'
        put = ros.service('/snake_simulator/set_entity_state', srv.SetEntityState)
        request = srv.SetEntityState.Request(entity='snake')
        request.state.header.frame_id = PREFIX + 'odom'
        request.state.pose.orientation.w = 1.0
        assert ros.call(put, request).result.result == 1        # RESULT_OK
        request.state.header.frame_id = 'odom'                  # not this robot's frame
        result = ros.call(put, request).result
        assert result.result != 1 and PREFIX + 'odom' in result.error_message
        assert_clean_exit(sim)


def test_a_frame_prefix_that_makes_no_frame_id_is_refused_in_one_line():
    with ros_session() as ros:
        sim = ros.start('simulator', frame_prefix='/a/')
        ros.spin_until(lambda: not sim.alive(), TIMEOUT, 'the simulator to refuse it')
        assert sim.process.returncode == 1
        lines = [line for line in sim.output().splitlines() if 'frame_prefix' in line]
        assert len(lines) == 1 and "frame_prefix='/a/' is not allowed" in lines[0], lines
