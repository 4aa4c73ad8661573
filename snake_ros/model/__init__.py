"""The model: parameters and their checks, the multibody dynamics, the gait, trajectories,
the cycle measures, the sweep protocols and the URDF. Imports no rclpy.

Imports nothing on its own: ``snake_ros.model.separation`` must load without the dynamics.
"""
