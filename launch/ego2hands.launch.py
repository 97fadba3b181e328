"""Launch the four ego2hands nodes on a full ROS 2 install (``ros2 launch ego2hands_ros ego2hands.launch.py``).

Pip installs have no launch: use ``ego2hands run`` (same nodes, parameter files and remaps).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

NODES = ("segmentation_node", "pose2d_node", "canonical3d_node", "manofit_node")


def generate_launch_description():
    share = get_package_share_directory("ego2hands_ros")
    config = os.path.join(share, "config")
    image = LaunchConfiguration("image_topic")
    info = LaunchConfiguration("camera_info_topic")
    actions = [
        DeclareLaunchArgument("image_topic", default_value="/camera/image_raw"),
        DeclareLaunchArgument("camera_info_topic", default_value="/camera/camera_info"),
        DeclareLaunchArgument("namespace", default_value=""),
        # Large images need the shared-memory profile (see README, "Transport").
        SetEnvironmentVariable("FASTRTPS_DEFAULT_PROFILES_FILE", os.path.join(config, "fastdds.xml")),
    ]
    for name in NODES:
        actions.append(Node(
            package="ego2hands_ros", executable=name, name=name, namespace=LaunchConfiguration("namespace"),
            parameters=[os.path.join(config, f"{name}.yaml")],
            remappings=[("camera/image_raw", image), ("camera/camera_info", info)],
            output="screen"))
    return LaunchDescription(actions)
