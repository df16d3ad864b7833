"""
Launch the unav_ros backpack runtime: the five nodes with the backpack parameters.

    ros2 launch unav_ros backpack.launch.py
    ros2 launch unav_ros backpack.launch.py namespace:=backpack map_dir:=/home/unav/maps/lab
    ros2 launch unav_ros backpack.launch.py params_file:=/path/to/my_backpack.yaml

Every node gets ``params_file`` (keys ``/**/<node>``, so they match in any
namespace) and runs in ``namespace``; the nodes that read a map (localizer,
planner, voice) get ``map_dir`` from the argument, overriding the file's.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    """Return the launch description of the camera, localizer, planner, speech and voice nodes."""
    default_params = os.path.join(
        get_package_share_directory('unav_ros'), 'config', 'backpack.yaml')
    namespace = LaunchConfiguration('namespace')
    map_dir = LaunchConfiguration('map_dir')
    params_file = LaunchConfiguration('params_file')
    return LaunchDescription([
        DeclareLaunchArgument(
            'namespace', default_value='',
            description='Namespace of every node and its topics (empty: the root namespace)'),
        DeclareLaunchArgument(
            'map_dir', default_value='/home/unav/maps/building',
            description="The building's map directory (unav map build) for the localizer, "
                        'planner and voice nodes'),
        DeclareLaunchArgument(
            'params_file', default_value=default_params,
            description='Parameters of every node (default: the installed backpack.yaml)'),
        Node(package='unav_ros', executable='camera_node', namespace=namespace,
             parameters=[params_file], output='screen'),
        Node(package='unav_ros', executable='localizer_node', namespace=namespace,
             parameters=[params_file, {'map_dir': map_dir}], output='screen'),
        Node(package='unav_ros', executable='planner_node', namespace=namespace,
             parameters=[params_file, {'map_dir': map_dir}], output='screen'),
        Node(package='unav_ros', executable='speech_node', namespace=namespace,
             parameters=[params_file], output='screen'),
        Node(package='unav_ros', executable='voice_node', namespace=namespace,
             parameters=[params_file, {'map_dir': map_dir}], output='screen'),
    ])
