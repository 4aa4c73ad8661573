"""
What ``snake_simulator`` publishes: robot state, /clock, /tf and robot_description.

Each output is a message built once, whose numbers are set each period; it is
serialized once (``rclpy.serialization.serialize_message``), published as bytes and,
when the simulator records (``bringup --record``), handed to the bag writer as the
same bytes. In bringup the adaptation node takes odom and com from here, in-process
(``deliver``: the message itself, each period, before anything else sees it). A topic
that has no subscribers, is not recorded and not delivered costs nothing: its message is
not even filled. joint_states, odom, com, /tf and /clock follow every
publish period; module_poses and markers, ten times bigger than odom and meant for
eyes, every ``visualization_every`` periods only. /clock goes out at most every
CLOCK_MIN_WALL_S of wall time between forced ones.
"""

import math
import time
from typing import NamedTuple

from geometry_msgs.msg import Point
from geometry_msgs.msg import PointStamped
from geometry_msgs.msg import Pose
from geometry_msgs.msg import PoseArray
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from snake_ros.model.dynamics import module_frames
from snake_ros.model.urdf import robot_urdf
from snake_ros.nodes.pacing import PeriodState
from snake_ros.nodes.qos import CLOCK_QOS
from snake_ros.nodes.qos import DESCRIPTION_QOS
from snake_ros.nodes.qos import STATE_QOS
from snake_ros.nodes.qos import TF_QOS
from std_msgs.msg import String
from visualization_msgs.msg import Marker
from visualization_msgs.msg import MarkerArray

# /clock goes out with every publish period, but no more often than this in wall
# time (200 Hz), and at the end of every tick at real_time_factor 0: every
# use_sim_time node handles each /clock in Python (and the gait publishes a new
# trajectory on most of them at a high real-time factor), so one per period would
# cost them more than the physics (measured: 5 ms instead of 2 ms gave the three
# separate processes ~20 % more sim time).
CLOCK_MIN_WALL_S = 0.005


def stamp_of(t: float) -> tuple:
    """
    (sec, nanosec) of sim time ``t`` (s) on the microsecond grid.

    The model's time is t_reset + n dt; rounding to 1 us (dt >= 1 us) keeps 1e-9 s of
    floating-point noise out of the stamps.
    """
    seconds, microseconds = divmod(round(float(t) * 1e6), 1_000_000)
    return seconds, microseconds * 1000


def _set_stamp(stamp_msg, stamp) -> None:
    stamp_msg.sec, stamp_msg.nanosec = stamp


def ros_type_name(msg_type) -> str:
    """Return 'pkg/msg/Name' of an rclpy message class."""
    return f'{msg_type.__module__.split(".")[0]}/msg/{msg_type.__name__}'


def _tf_message_type():
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError as error:
        return None, f'{type(error).__name__}: {error}'
    return TFMessage, None


class Output:
    """
    One topic of the simulator: its publisher and the message it sends.

    ``wanted`` (set by ``SimOutputs.refresh``): it has a subscriber, is recorded or is
    delivered. ``send()`` hands the message to ``local`` (a callback in this process, or
    None), serializes it, publishes the bytes to the subscribers and gives them to
    ``record(topic, msgtype, data, stamp_ns)`` when the simulator records.
    """

    def __init__(self, node, msg_type, topic, qos, msg=None):
        self.publisher = node.create_publisher(msg_type, topic, qos)
        self.topic = self.publisher.topic_name
        self.msgtype = ros_type_name(msg_type)
        self.msg = msg
        self.subscribed = False
        self.wanted = False
        self.local = None

    def refresh(self, recording: bool) -> bool:
        self.subscribed = self.publisher.get_subscription_count() > 0
        self.wanted = self.subscribed or recording or self.local is not None
        return self.wanted

    def send(self, stamp, record=None) -> None:
        if self.local is not None:
            self.local(self.msg)
        if not self.subscribed and record is None:
            return
        data = serialize_message(self.msg)
        if self.subscribed:
            self.publisher.publish(data)
        if record is not None:
            record(self.topic, self.msgtype, data, stamp[0] * 1_000_000_000 + stamp[1])


class Subscribers(NamedTuple):
    """Which outputs are wanted: subscribed or recorded (checked once per tick)."""

    clock: bool = False
    joint_states: bool = False
    odom: bool = False
    com: bool = False
    module_poses: bool = False
    markers: bool = False
    tf: bool = False


class SimOutputs:
    """
    The simulator's publishers and the messages they send.

    ``record`` (None, or ``record(topic, msgtype, data, stamp_ns)``): every output is
    also handed to it, serialized, whether or not it has subscribers (``bringup
    --record`` sets it to the bag writer's ``record``).
    """

    def __init__(self, node, sim, odom_frame, head_frame, *, visualization_every,
                 publish_clock, frame_prefix=''):
        self._node = node
        self._frame_prefix = frame_prefix
        self._sim = sim
        self._odom_frame = odom_frame
        self._head_frame = head_frame
        self.visualization_every = visualization_every
        self.publish_clock_enabled = publish_clock
        self.record = None
        self.subscribers = Subscribers()
        self._last_clock_wall = -math.inf
        self._last_clock_stamp = None
        self._clock = Output(node, ClockMsg, '/clock', CLOCK_QOS, ClockMsg())
        self._joints = Output(node, JointState, 'joint_states', STATE_QOS)
        self._odom = Output(node, Odometry, 'odom', STATE_QOS)
        self._com = Output(node, PointStamped, 'com', STATE_QOS)
        self._poses = Output(node, PoseArray, 'module_poses', STATE_QOS)
        self._markers = Output(node, MarkerArray, 'markers', STATE_QOS)
        # odom -> head_link on /tf (tf2_msgs; without it, no /tf).
        tf_type, reason = _tf_message_type()
        self._tf = None
        if tf_type is None:
            node.get_logger().warning(f'tf2_msgs is not importable ({reason}): no /tf')
        else:
            transform = TransformStamped(child_frame_id=head_frame)
            transform.header.frame_id = odom_frame
            self._tf = Output(node, tf_type, '/tf', TF_QOS, tf_type(transforms=[transform]))
        # The URDF (snake_ros.model.urdf), latched, as robot_state_publisher offers it.
        self._description = Output(node, String, 'robot_description', DESCRIPTION_QOS)

    @property
    def publishes_tf(self) -> bool:
        """Tell whether /tf is published (tf2_msgs is importable)."""
        return self._tf is not None

    def outputs(self) -> list:
        """Every Output, robot_description first (e.g. to register them in a bag)."""
        return [o for o in (self._description, self._clock, self._joints, self._odom,
                            self._com, self._tf, self._poses, self._markers)
                if o is not None]

    def deliver(self, odom=None, com=None) -> None:
        """Hand each odom and com message to these callbacks, in this process (None: stop)."""
        self._odom.local, self._com.local = odom, com
        self.refresh()

    def publish_description(self, joint_limit: float) -> None:
        """robot_description: the URDF of the robot in force, joint limits ±joint_limit rad."""
        out = self._description
        out.msg = String(data=robot_urdf(self._sim.robot, joint_limit,
                                         frame_prefix=self._frame_prefix))
        out.refresh(self.record is not None)
        out.subscribed = True           # latched: for subscribers that come later too
        out.send((0, 0), self.record)

    def build(self, joint_names) -> None:
        """Make the messages of every output."""
        p = self._sim.robot.num_modules
        n = p - 1
        length = self._sim.robot.module_length
        odom_frame = self._odom_frame
        self._joints.msg = JointState(name=list(joint_names), position=[0.0] * n,
                                      velocity=[0.0] * n, effort=[0.0] * n)
        odom = Odometry(child_frame_id=self._head_frame)
        odom.header.frame_id = odom_frame
        self._odom.msg = odom
        com = PointStamped()
        com.header.frame_id = odom_frame
        self._com.msg = com
        poses = PoseArray(poses=[Pose() for _ in range(p)])
        poses.header.frame_id = odom_frame
        self._poses.msg = poses
        body = Marker(ns='snake', id=0, type=Marker.LINE_STRIP, action=Marker.ADD)
        body.header.frame_id = odom_frame
        body.pose.orientation.w = 1.0
        body.scale.x = 0.2 * length
        body.color.r, body.color.g, body.color.b, body.color.a = 0.1, 0.6, 0.2, 1.0
        body.points = [Point() for _ in range(p + 1)]
        wheels = Marker(ns='snake', id=1, type=Marker.SPHERE_LIST, action=Marker.ADD)
        wheels.header.frame_id = odom_frame
        wheels.pose.orientation.w = 1.0
        wheels.scale.x = wheels.scale.y = wheels.scale.z = 0.3 * length
        wheels.color.r, wheels.color.g, wheels.color.b, wheels.color.a = 0.2, 0.2, 0.2, 1.0
        wheels.points = [Point() for _ in range(p)]
        self._markers.msg = MarkerArray(markers=[body, wheels])

    def refresh(self) -> None:
        """Check which outputs are wanted (once per tick)."""
        recording = self.record is not None
        self.subscribers = Subscribers(*(
            out is not None and out.refresh(recording) for out in (
                self._clock, self._joints, self._odom, self._com, self._poses,
                self._markers, self._tf)))

    def publish_clock(self, t, stamp=None, force=True, repeat=False, jumped=False) -> None:
        """
        Publish sim time ``t`` (s) on /clock; unless ``force``, at most every CLOCK_MIN_WALL_S.

        A stamp already sent is not sent again, unless ``repeat`` (while paused) or after
        time ``jumped`` back.
        """
        if jumped:
            self._last_clock_stamp = None
        if not self.publish_clock_enabled:
            return
        if force:
            self.refresh()
        if not self.subscribers.clock:
            return
        now = time.monotonic()
        if not force and now - self._last_clock_wall < CLOCK_MIN_WALL_S:
            return
        stamp = stamp or stamp_of(t)
        if stamp == self._last_clock_stamp and not repeat:
            return                          # this time is out already
        self._last_clock_wall = now
        self._last_clock_stamp = stamp
        _set_stamp(self._clock.msg.clock, stamp)
        self._clock.send(stamp, self.record)

    def publish_state(self, state: PeriodState, repeat_clock=False) -> None:
        """
        Publish ``state`` on every topic that is wanted.

        module_poses and markers go out every ``visualization_every`` periods only.
        """
        record = self.record
        stamp = stamp_of(state.t)
        pose, eta, q = state.pose, state.eta, state.q
        wanted = self.subscribers
        # /clock first, so that a use_sim_time subscriber's clock has reached this stamp
        # (when /clock is thinned, it may lag the stamps by < CLOCK_MIN_WALL_S of wall time).
        if wanted.clock:
            self.publish_clock(state.t, stamp, force=False, repeat=repeat_clock)
        if wanted.joint_states and state.effort is not None:
            joints = self._joints.msg
            _set_stamp(joints.header.stamp, stamp)
            joints.position = q
            joints.velocity = state.qd
            joints.effort = state.effort
            self._joints.send(stamp, record)
        x, y, theta = pose.tolist()
        # head_link = F_1 turned by pi about z: x forward out of the nose (contract).
        yaw = theta + math.pi
        half_sin, half_cos = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
        if wanted.odom:
            v_x, v_y, omega_z = eta.tolist()
            odom = self._odom.msg
            _set_stamp(odom.header.stamp, stamp)
            position, orientation = odom.pose.pose.position, odom.pose.pose.orientation
            position.x, position.y = x, y
            orientation.z, orientation.w = half_sin, half_cos
            twist = odom.twist.twist
            twist.linear.x, twist.linear.y = -v_x, -v_y
            twist.angular.z = omega_z
            self._odom.send(stamp, record)
        if wanted.tf:
            transform = self._tf.msg.transforms[0]
            _set_stamp(transform.header.stamp, stamp)
            transform.transform.translation.x, transform.transform.translation.y = x, y
            rotation = transform.transform.rotation
            rotation.z, rotation.w = half_sin, half_cos
            self._tf.send(stamp, record)
        visualize = state.index % self.visualization_every == 0
        want_poses = wanted.module_poses and visualize
        want_markers = wanted.markers and visualize
        if wanted.com or want_poses or want_markers:
            self._publish_shape(stamp, pose, q, wanted.com, want_poses, want_markers)

    def _publish_shape(self, stamp, pose, q, want_com, want_poses, want_markers):
        """com, module_poses and markers: the module frames at joint angles ``q``."""
        record = self.record
        robot = self._sim.robot
        origins, headings, centres = module_frames(
            pose, q, robot.module_length, robot.contact_offset)
        if want_com:
            com = self._com.msg
            _set_stamp(com.header.stamp, stamp)
            com.point.x, com.point.y = centres.mean(axis=0).tolist()    # Eq. 28
            self._com.send(stamp, record)
        if want_poses:
            # Module centres G_j, oriented like head_link (x toward the nose).
            poses = self._poses.msg
            _set_stamp(poses.header.stamp, stamp)
            half_yaw = 0.5 * (headings + math.pi)
            for item, (cx, cy), sz, cz in zip(poses.poses, centres.tolist(),
                                              np.sin(half_yaw).tolist(),
                                              np.cos(half_yaw).tolist()):
                item.position.x, item.position.y = cx, cy
                item.orientation.z, item.orientation.w = sz, cz
            self._poses.send(stamp, record)
        if want_markers:
            body, wheels = self._markers.msg.markers
            _set_stamp(body.header.stamp, stamp)
            _set_stamp(wheels.header.stamp, stamp)
            ends = origins.tolist()
            ends.append([origins[-1, 0] + robot.module_length * math.cos(headings[-1]),
                         origins[-1, 1] + robot.module_length * math.sin(headings[-1])])
            for point, (px, py) in zip(body.points, ends):
                point.x, point.y = px, py
            for point, (px, py) in zip(wheels.points, centres.tolist()):
                point.x, point.y = px, py
            self._markers.send(stamp, record)
