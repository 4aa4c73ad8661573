"""
The ROS 2 nodes of snake_ros and their glue.

Simulator, gait, adaptation, recorder, bringup, QoS, parameters and the start and end
of the node executables (ros_process). What needs no rclpy (the tools' stop flag, the
command-line helpers, the bag writer) is in ``snake_ros.runtime``.
"""
