# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""ego2hands_ros: two-hand 3D global pose tracking from one RGB camera, as ROS 2 nodes.

The ROS-free library lives in :mod:`ego2hands_ros.core`; ROS nodes in :mod:`ego2hands_ros.nodes`;
bag tooling in :mod:`ego2hands_ros.bags`; the ``ego2hands`` command in :mod:`ego2hands_ros.cli`.
"""

__version__ = "0.1.0"
