"""
Named QoS profiles of the snake_ros interface, declared once (docs/model.md §8).

Every publisher and subscription of the package takes its profile from here, so
that the two ends of a topic cannot drift apart.
"""

from rclpy.qos import DurabilityPolicy
from rclpy.qos import HistoryPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy


def _keep_last(depth, reliability=ReliabilityPolicy.RELIABLE,
               durability=DurabilityPolicy.VOLATILE) -> QoSProfile:
    """Return a KEEP_LAST profile of ``depth`` samples (reliable and volatile unless told)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=reliability, durability=durability)


# Robot state at publish_rate: joint_states, odom, com, module_poses, markers.
# Reliable, so a reliable or best-effort subscriber both match. The history keeps
# STATE_HISTORY_DEPTH samples (100 s of sim time at the default 100 Hz; about 0.6 s
# of wall time at real_time_factor 0, where the simulator runs ~170x real time).
# What a subscriber can rely on: a reliable one whose own queue is as deep
# (STATE_RECORDER_QOS) and that takes its samples within that much receives every
# sample; one that falls further behind loses the oldest. Measured at
# real_time_factor 0, odom to one Python reader that takes in batches: polling
# every 2 ms or every 150 ms (worst gaps 221 and 239 ms) lost 0 of 292,620 and
# 188,897; polling every 1 s lost 37 %. With the former depth of 10 a reader that
# kept up lost most samples, and with 1000, 6 % when the machine was loaded.
STATE_HISTORY_DEPTH = 10000
STATE_QOS = _keep_last(STATE_HISTORY_DEPTH)

# What a subscriber that must not lose a sample (a recorder) uses on the state
# topics: reliable, with a queue as deep as the publisher's history.
STATE_RECORDER_QOS = _keep_last(STATE_HISTORY_DEPTH)

# What a subscriber of those high-rate state topics should use: best effort, so the
# publisher does not run the reliable repair protocol for a reader that falls
# behind (measured 7-30 % more simulator speed per CPU second at real_time_factor
# 0, odom to one Python reader), and a deep queue, because at real_time_factor 0
# the simulator publishes in bursts of ~10-20 samples per 2 ms.
# It matches the reliable STATE_QOS publisher; ros2 topic echo and RViz, which
# subscribe reliably by default, match STATE_QOS as well.
STATE_SUBSCRIBER_QOS = _keep_last(100, ReliabilityPolicy.BEST_EFFORT)

# joint_trajectory (gait -> simulator), as joint_trajectory_controller
# subscribes to it: reliable, depth 10. A lost trajectory is not fatal (the
# previous one has a horizon) but it should not be dropped silently.
TRAJECTORY_QOS = _keep_last(10)

# Scalar commands and readings (std_msgs/Float64): gait/omega, gait/celerity,
# gait/omega_cmd, slip_factor. Reliable, depth 10, like cmd_vel in turtlesim.
COMMAND_QOS = _keep_last(10)

# /clock. rclpy's TimeSource and rosgraph subscribe with depth 1 best effort;
# the publisher is reliable depth 1 (as Gazebo's clock bridge), which matches
# both best-effort and reliable subscribers and keeps only the newest time.
CLOCK_QOS = _keep_last(1)

# What a /clock subscriber uses (rclpy time_source.py).
CLOCK_SUBSCRIBER_QOS = _keep_last(1, ReliabilityPolicy.BEST_EFFORT)

# robot_description (std_msgs/String), as robot_state_publisher offers it: reliable,
# transient local, depth 1, so a subscriber that comes later (RViz) still gets the URDF.
DESCRIPTION_QOS = _keep_last(1, durability=DurabilityPolicy.TRANSIENT_LOCAL)

# /tf (tf2_msgs/TFMessage), as tf2_ros.TransformBroadcaster publishes it
# (DynamicBroadcasterQoS: reliable, volatile, depth 100).
TF_QOS = _keep_last(100)

# Feedback of the SimulateSteps action (one message per step, published back to back):
# a queue deep enough for a client to get every one.
FEEDBACK_QOS = _keep_last(1000)

# /diagnostics (diagnostic_msgs/DiagnosticArray, 1 Hz of wall time from each node):
# reliable, depth 10, as diagnostic_updater publishes it.
DIAGNOSTICS_QOS = _keep_last(10)

__all__ = [
    'STATE_HISTORY_DEPTH', 'STATE_QOS', 'STATE_RECORDER_QOS', 'STATE_SUBSCRIBER_QOS',
    'TRAJECTORY_QOS', 'COMMAND_QOS', 'CLOCK_QOS', 'CLOCK_SUBSCRIBER_QOS', 'DESCRIPTION_QOS',
    'TF_QOS', 'FEEDBACK_QOS', 'DIAGNOSTICS_QOS',
]
