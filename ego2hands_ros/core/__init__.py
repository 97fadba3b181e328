# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""ROS-free core of ego2hands_ros.

Nothing under this package may import rclpy or generated message modules (a test enforces it), so
the hand model, fitting, networks, synthetic data and metrics can be used and tested without ROS.
"""
