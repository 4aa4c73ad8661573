"""
What the snake_ros executables share that needs no rclpy.

``stop`` (the tools' stop flag, stop with the parent), ``cli`` (one-line command-line
errors) and ``bag`` (rosbag2 bags with rosbags). The tools import them without loading
ROS; the nodes import them too.
"""
