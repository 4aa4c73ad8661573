"""
Launch the snake robot: simulator, serpenoid gait and slip adaptation (docs/model.md §8).

    ros2 launch snake_ros snake.launch.py [params_file:=...] [use_sim_time:=true]

The three nodes read config/snake.yaml from the installed share directory; the gait
and the adaptation run on the simulator's /clock (use_sim_time), which the simulator
publishes.  `bringup` runs the same three nodes in one process.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    default_params = os.path.join(
        get_package_share_directory('snake_ros'), 'config', 'snake.yaml')
    params_file = LaunchConfiguration('params_file')
    use_sim_time = ParameterValue(LaunchConfiguration('use_sim_time'), value_type=bool)

    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file', default_value=default_params,
            description='ROS 2 parameter file of the three nodes'),
        DeclareLaunchArgument(
            'use_sim_time', default_value='true',
            description='Gait and adaptation follow the /clock of the simulator'),
        Node(
            package='snake_ros', executable='simulator', name='snake_simulator',
            parameters=[params_file, {'publish_clock': True}],
            output='screen', emulate_tty=True),
        Node(
            package='snake_ros', executable='gait', name='snake_gait',
            parameters=[params_file, {'use_sim_time': use_sim_time}],
            output='screen', emulate_tty=True),
        Node(
            package='snake_ros', executable='adaptation', name='snake_adaptation',
            parameters=[params_file, {'use_sim_time': use_sim_time}],
            output='screen', emulate_tty=True),
    ])
