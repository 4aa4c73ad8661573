"""
The control: adaptation strategies, the ground-adaptive controller and the cycle monitor.

Imports neither rclpy nor the dynamics (numba); only ``snake_ros.model.params`` and
``snake_ros.model.separation`` from the model.
"""
