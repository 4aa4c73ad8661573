"""
What ``snake_simulator`` publishes: robot state, /clock, /tf and robot_description.

Outputs are written into serialized templates and published as bytes
(rclpy_compat.SerializedTemplate), and a topic without subscribers costs nothing: its
message is not even filled. joint_states, odom,
com, /tf and /clock follow every publish period; module_poses and markers, ten times
bigger than odom and meant for eyes, every ``visualization_every`` periods only.
/clock goes out at most every CLOCK_MIN_WALL_S of wall time between forced ones.
"""

import math
import time
from typing import NamedTuple

from geometry_msgs.msg import Point
from geometry_msgs.msg import PointStamped
from geometry_msgs.msg import Pose
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
import numpy as np
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from snake_ros.model.dynamics import joint_torques
from snake_ros.model.dynamics import module_frames
from snake_ros.model.urdf import robot_urdf
from snake_ros.nodes.pacing import PeriodState
from snake_ros.nodes.qos import CLOCK_QOS
from snake_ros.nodes.qos import DESCRIPTION_QOS
from snake_ros.nodes.qos import STATE_QOS
from snake_ros.nodes.qos import TF_QOS
from snake_ros.nodes.rclpy_compat import SerializedTemplate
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
STAMP = ('<i4', ['header.stamp.sec', 'header.stamp.nanosec'])


def stamp_of(t: float) -> tuple:
    """
    (sec, nanosec) of sim time ``t`` (s) on the microsecond grid.

    The model's time is t_reset + n dt; rounding to 1 us (dt >= 1 us) keeps 1e-9 s of
    floating-point noise out of the stamps.
    """
    seconds, microseconds = divmod(round(float(t) * 1e6), 1_000_000)
    return seconds, microseconds * 1000


def _xy(prefix):
    return ('<f8', [f'{prefix}.x', f'{prefix}.y'])


def _warn_if_slow(logger, template):
    if not template.serialized:
        logger.warning(
            f'{template.msg_type.__name__} is published as a message, not from a '
            f'serialized template ({template.fallback_reason}); it is slower')


class Subscribers(NamedTuple):
    """Which outputs have subscribers (checked once per tick, ~1 us per topic)."""

    clock: bool = False
    joint_states: bool = False
    odom: bool = False
    com: bool = False
    module_poses: bool = False
    markers: bool = False


class HeadTransformBroadcaster:
    """odom -> head_link on /tf from a serialized template."""

    def __init__(self, node, tf_types, odom_frame, head_frame):
        TFMessage, TransformStamped = tf_types
        transform = TransformStamped(child_frame_id=head_frame)
        transform.header.frame_id = odom_frame
        transform.transform.rotation.w = 1.0
        prefix = 'transforms[0]'
        self._out = SerializedTemplate(TFMessage(transforms=[transform]), {
            'stamp': ('<i4', [f'{prefix}.header.stamp.sec', f'{prefix}.header.stamp.nanosec']),
            'translation': _xy(f'{prefix}.transform.translation'),
            'rotation': ('<f8', [f'{prefix}.transform.rotation.z',
                                 f'{prefix}.transform.rotation.w']),
        })
        self._pub = node.create_publisher(TFMessage, '/tf', TF_QOS)
        self.wanted = False
        _warn_if_slow(node.get_logger(), self._out)

    def refresh(self):
        self.wanted = self._pub.get_subscription_count() > 0

    def publish(self, stamp, x, y, yaw):
        """Publish head_link at (x, y) m with ``yaw`` rad in odom, stamped (sec, nanosec)."""
        out = self._out
        out.view('stamp')[:] = stamp
        out.view('translation')[:] = (x, y)
        out.view('rotation')[:] = (math.sin(0.5 * yaw), math.cos(0.5 * yaw))
        self._pub.publish(out.data())


class SimOutputs:
    """
    The simulator's publishers and the serialized templates they send.

    ``tf`` (a HeadTransformBroadcaster or None) is set once the /tf publisher exists.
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
        self.tf = None
        self.subscribers = Subscribers()
        self._last_clock_wall = -math.inf
        self._last_clock_stamp = None
        self._clock_pub = node.create_publisher(ClockMsg, '/clock', CLOCK_QOS)
        self._joint_pub = node.create_publisher(JointState, 'joint_states', STATE_QOS)
        self._odom_pub = node.create_publisher(Odometry, 'odom', STATE_QOS)
        self._com_pub = node.create_publisher(PointStamped, 'com', STATE_QOS)
        self._poses_pub = node.create_publisher(PoseArray, 'module_poses', STATE_QOS)
        self._marker_pub = node.create_publisher(MarkerArray, 'markers', STATE_QOS)
        # The URDF (snake_ros.model.urdf), latched, as robot_state_publisher offers it.
        self._description_pub = node.create_publisher(String, 'robot_description',
                                                      DESCRIPTION_QOS)

    def publish_description(self, joint_limit: float) -> None:
        """robot_description: the URDF of the robot in force, joint limits ±joint_limit rad."""
        self._description_pub.publish(String(data=robot_urdf(
            self._sim.robot, joint_limit, frame_prefix=self._frame_prefix)))

    def build(self, joint_names) -> None:
        """Make the serialized templates of every output."""
        p = self._sim.robot.num_modules
        n = p - 1
        length = self._sim.robot.module_length
        odom_frame = self._odom_frame
        self._clock_out = SerializedTemplate(
            ClockMsg(), {'stamp': ('<i4', ['clock.sec', 'clock.nanosec'])})
        joints = JointState(name=list(joint_names), position=[0.0] * n,
                            velocity=[0.0] * n, effort=[0.0] * n)
        self._joint_out = SerializedTemplate(joints, {
            'stamp': STAMP,
            'position': ('<f8', [f'position[{i}]' for i in range(n)]),
            'velocity': ('<f8', [f'velocity[{i}]' for i in range(n)]),
            'effort': ('<f8', [f'effort[{i}]' for i in range(n)]),
        })
        odom = Odometry(child_frame_id=self._head_frame)
        odom.header.frame_id = odom_frame
        self._odom_out = SerializedTemplate(odom, {
            'stamp': STAMP,
            'position': _xy('pose.pose.position'),
            'orientation': ('<f8', ['pose.pose.orientation.z', 'pose.pose.orientation.w']),
            'linear': _xy('twist.twist.linear'),
            'angular': ('<f8', ['twist.twist.angular.z']),
        })
        com = PointStamped()
        com.header.frame_id = odom_frame
        self._com_out = SerializedTemplate(com, {'stamp': STAMP, 'point': _xy('point')})
        poses = PoseArray(poses=[Pose() for _ in range(p)])
        poses.header.frame_id = odom_frame
        pose_fields = ('position.x', 'position.y', 'position.z', 'orientation.x',
                       'orientation.y', 'orientation.z', 'orientation.w')
        self._poses_out = SerializedTemplate(poses, {
            'stamp': STAMP,
            'poses': ('<f8', [f'poses[{j}].{f}' for j in range(p) for f in pose_fields]),
        })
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
        self._markers_out = SerializedTemplate(MarkerArray(markers=[body, wheels]), {
            'body_stamp': ('<i4', ['markers[0].header.stamp.sec',
                                   'markers[0].header.stamp.nanosec']),
            'wheels_stamp': ('<i4', ['markers[1].header.stamp.sec',
                                     'markers[1].header.stamp.nanosec']),
            'body': ('<f8', [f'markers[0].points[{j}].{c}' for j in range(p + 1)
                             for c in 'xyz']),
            'wheels': ('<f8', [f'markers[1].points[{j}].{c}' for j in range(p)
                               for c in 'xyz']),
        })
        # Fixed parts: z = 0 and the module poses' orientation x = y = 0.
        self._poses_view = self._poses_out.view('poses').reshape(p, 7)
        self._body_view = self._markers_out.view('body').reshape(p + 1, 3)
        self._wheels_view = self._markers_out.view('wheels').reshape(p, 3)
        logger = self._node.get_logger()
        for template in (self._clock_out, self._joint_out, self._odom_out, self._com_out,
                         self._poses_out, self._markers_out):
            _warn_if_slow(logger, template)

    def refresh(self) -> None:
        """Check which outputs have subscribers (once per tick)."""
        self.subscribers = Subscribers(*(pub.get_subscription_count() > 0 for pub in (
            self._clock_pub, self._joint_pub, self._odom_pub, self._com_pub,
            self._poses_pub, self._marker_pub)))
        if self.tf is not None:
            self.tf.refresh()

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
        self._clock_out.view('stamp')[:] = stamp
        self._clock_pub.publish(self._clock_out.data())

    def publish_state(self, state: PeriodState, repeat_clock=False) -> None:
        """
        Publish ``state`` on every topic that has a subscriber.

        module_poses and markers go out every ``visualization_every`` periods only.
        """
        sim = self._sim
        robot = sim.robot
        stamp = stamp_of(state.t)
        pose, eta, q = state.pose, state.eta, state.q
        wanted = self.subscribers
        # /clock first, so that a use_sim_time subscriber's clock has reached this stamp
        # (when /clock is thinned, it may lag the stamps by < CLOCK_MIN_WALL_S of wall time).
        if wanted.clock:
            self.publish_clock(state.t, stamp, force=False, repeat=repeat_clock)
        if wanted.joint_states:
            joints = self._joint_out
            joints.view('stamp')[:] = stamp
            joints.view('position')[:] = q
            joints.view('velocity')[:] = state.qd
            # The simulation's own torques at its current state (friction zones and
            # all); for an earlier period of a multi-period step (uniform friction
            # only, see Pacer.run_periods) the same Eq. from that period's state.
            joints.view('effort')[:] = (sim.joint_torques() if state.current else
                                        joint_torques(robot, eta, q, state.qd, state.qdd))
            self._joint_pub.publish(joints.data())
        if wanted.odom:
            # head_link = F_1 turned by pi about z: x forward out of the nose (contract).
            x, y, theta = pose.tolist()
            v_x, v_y, omega_z = eta.tolist()
            yaw = theta + math.pi
            odom = self._odom_out
            odom.view('stamp')[:] = stamp
            odom.view('position')[:] = (x, y)
            odom.view('orientation')[:] = (math.sin(0.5 * yaw), math.cos(0.5 * yaw))
            odom.view('linear')[:] = (-v_x, -v_y)
            odom.view('angular')[0] = omega_z
            self._odom_pub.publish(odom.data())
        if self.tf is not None and self.tf.wanted:
            self.tf.publish(stamp, float(pose[0]), float(pose[1]), float(pose[2]) + math.pi)
        visualize = state.index % self.visualization_every == 0
        want_poses = wanted.module_poses and visualize
        want_markers = wanted.markers and visualize
        if wanted.com or want_poses or want_markers:
            self._publish_shape(stamp, pose, q, wanted.com, want_poses, want_markers)

    def _publish_shape(self, stamp, pose, q, want_com, want_poses, want_markers):
        """com, module_poses and markers: the module frames at joint angles ``q``."""
        robot = self._sim.robot
        origins, headings, centres = module_frames(
            pose, q, robot.module_length, robot.contact_offset)
        if want_com:
            com = self._com_out
            com.view('stamp')[:] = stamp
            com.view('point')[:] = centres.mean(axis=0)    # Eq. 28
            self._com_pub.publish(com.data())
        if want_poses:
            # Module centres G_j, oriented like head_link (x toward the nose).
            poses = self._poses_view
            self._poses_out.view('stamp')[:] = stamp
            poses[:, 0:2] = centres
            half_yaw = 0.5 * (headings + math.pi)
            poses[:, 5] = np.sin(half_yaw)
            poses[:, 6] = np.cos(half_yaw)
            self._poses_pub.publish(self._poses_out.data())
        if want_markers:
            markers = self._markers_out
            markers.view('body_stamp')[:] = stamp
            markers.view('wheels_stamp')[:] = stamp
            self._body_view[:-1, 0:2] = origins
            self._body_view[-1, 0] = origins[-1, 0] + robot.module_length * math.cos(headings[-1])
            self._body_view[-1, 1] = origins[-1, 1] + robot.module_length * math.sin(headings[-1])
            self._wheels_view[:, 0:2] = centres
            self._marker_pub.publish(markers.data())
