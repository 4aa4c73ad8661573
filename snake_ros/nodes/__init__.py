"""
The ROS 2 nodes of snake_ros and their glue.

Simulator, gait, adaptation, recorder, bringup, QoS, parameters, the stop signals, the
command-line checks and the bag writer.

Imports nothing on its own, so that a tool can use ``snake_ros.nodes.stop_signals`` or
``snake_ros.nodes.bag`` without loading rclpy.
"""
