"""Named QoS profiles of the snake_ros interface, declared once (SPEC §5).

Every publisher and subscription of the package takes its profile from here, so
that the two ends of a topic cannot drift apart.
"""

from rclpy.qos import DurabilityPolicy
from rclpy.qos import HistoryPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy

# Robot state at publish_rate: joint_states, odom, com, module_poses, markers.
# Reliable with a short queue, the default of robot_state_publisher and
# joint_state_publisher, so a reliable or best-effort subscriber both match and
# a slow subscriber sees the newest samples.
STATE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# What a subscriber of those high-rate state topics should use: best effort, so the
# publisher does not run the reliable repair protocol for a reader that falls
# behind (measured 7-30 % more simulator speed per CPU second at real_time_factor
# 0, odom to one Python reader), and a deep queue, because at real_time_factor 0
# the simulator publishes in bursts of ~10-20 samples per 2 ms.
# It matches the reliable STATE_QOS publisher; ros2 topic echo and RViz, which
# subscribe reliably by default, match STATE_QOS as well.
STATE_SUBSCRIBER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)

# joint_trajectory (gait -> simulator), as joint_trajectory_controller
# subscribes to it: reliable, depth 10. A lost trajectory is not fatal (the
# previous one has a horizon) but it should not be dropped silently.
TRAJECTORY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# Scalar commands and readings (std_msgs/Float64): gait/omega, gait/celerity,
# gait/omega_cmd, slip_factor. Reliable, depth 10, like cmd_vel in turtlesim.
COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# /clock. rclpy's TimeSource and rosgraph subscribe with depth 1 best effort;
# the publisher is reliable depth 1 (as Gazebo's clock bridge), which matches
# both best-effort and reliable subscribers and keeps only the newest time.
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# What a /clock subscriber uses (rclpy time_source.py).
CLOCK_SUBSCRIBER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)

# /tf (tf2_msgs/TFMessage), as tf2_ros.TransformBroadcaster publishes it
# (DynamicBroadcasterQoS: reliable, volatile, depth 100).
TF_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# Feedback of the SimulateSteps action (one message per step, published back to back):
# a queue deep enough for a client to get every one.
FEEDBACK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

__all__ = [
    'STATE_QOS', 'STATE_SUBSCRIBER_QOS', 'TRAJECTORY_QOS', 'COMMAND_QOS', 'CLOCK_QOS', 'CLOCK_SUBSCRIBER_QOS',
    'TF_QOS', 'FEEDBACK_QOS',
]
