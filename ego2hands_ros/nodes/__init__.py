# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Thin rclpy nodes, one per pipeline stage. Model code lives in :mod:`ego2hands_ros.core`."""
