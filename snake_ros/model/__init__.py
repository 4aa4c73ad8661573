"""
The model layer of snake_ros; imports no rclpy.

Parameters and their checks, the multibody dynamics (kernels, integrator, simulation),
the gait, trajectories, the cycle measures, the sweep protocols and the URDF.

Imports nothing on its own: ``snake_ros.model.separation`` must load without the dynamics.
"""
