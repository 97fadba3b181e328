# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Launch the four ego2hands nodes on a full ROS 2 install.

    ros2 launch ego2hands_ros ego2hands.launch.py image_topic:=/cam/image_raw dds_profile:=lan
    ros2 launch ego2hands_ros ego2hands.launch.py --show-args

The arguments are ego2hands_ros.launcher.LAUNCH_ARGUMENTS, the same as ``ego2hands run`` (pip
installs have no launch). Their values are checked before anything starts: a malformed one stops
the launch with one error that names it.
"""

from __future__ import annotations

import os

from ament_index_python.packages import get_package_prefix
from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    ExecuteProcess,
    OpaqueFunction,
    SetEnvironmentVariable,
)
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from ego2hands_ros.launcher import (
    LAUNCH_ARGUMENTS,
    NODES,
    config_dir,
    options_from_launch_arguments,
)
from ego2hands_ros.transport import PROFILE_ENV_VARS, fastdds_profile_path, profile_for


def _actions(context):
    """Check the arguments (InputError names a bad one) and build the nodes from them."""
    values = {a.name: LaunchConfiguration(a.name).perform(context) for a in LAUNCH_ARGUMENTS}
    opts = options_from_launch_arguments(values)
    actions = []
    profile = profile_for(opts.dds_profile)
    if profile is not None and not any(os.environ.get(v) for v in PROFILE_ENV_VARS):
        # large images over shared memory; a profile file of the user's own always wins
        actions += [
            SetEnvironmentVariable(v, str(fastdds_profile_path(profile))) for v in PROFILE_ENV_VARS
        ]
    if opts.composed:
        cmd = [
            os.path.join(get_package_prefix("ego2hands_ros"), "lib", "ego2hands_ros", "ego2hands"),
            "run",
            "--composed",
        ]
        for a in LAUNCH_ARGUMENTS:
            if a.name != "composed":
                cmd += (
                    [f"--{a.name.replace('_', '-')}", values[a.name]]
                    if a.choices != ("true", "false")
                    else (
                        [f"--{a.name.replace('_', '-')}"]
                        if values[a.name].lower() == "true"
                        else []
                    )
                )
        return actions + [ExecuteProcess(cmd=cmd, output="screen", name="ego2hands_composed")]
    for name in NODES:
        params = [str(config_dir() / f"{name}.yaml")]
        if opts.params_file is not None:
            params.append(str(opts.params_file))
        params.append({k: _typed(v) for k, v in opts.node_params(name).items()})
        actions.append(
            Node(
                package="ego2hands_ros",
                executable=name,
                name=name,
                namespace=opts.namespace or None,
                parameters=params,
                arguments=["--ros-args", "--log-level", opts.log_level],
                remappings=[
                    ("camera/image_raw", opts.image_topic),
                    ("camera/camera_info", opts.camera_info_topic),
                ],
                output="screen",
            )
        )
    return actions


def _typed(value: str):
    """'true'/'false' as booleans (use_sim_time is a bool parameter); other values stay strings."""
    return {"true": True, "false": False}.get(value, value)


def generate_launch_description() -> LaunchDescription:
    args = [
        DeclareLaunchArgument(
            a.name,
            default_value=a.default,
            description=a.description,
            **({"choices": list(a.choices)} if a.choices else {}),
        )
        for a in LAUNCH_ARGUMENTS
    ]
    return LaunchDescription([*args, OpaqueFunction(function=_actions)])
