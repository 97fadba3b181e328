# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The ROS-free core of ego2hands_ros: the shared layer, the four stages, synthetic data.

Three layers (test_core_layers.py enforces them): the shared layer (:mod:`.types`, :mod:`.camera`,
:mod:`.geometry`, :mod:`.joints`, :mod:`.handmodel`, :mod:`.errors`, :mod:`.metrics` and the
shared helpers beside them); the stages :mod:`.segmentation`, :mod:`.pose2d`, :mod:`.canonical3d`
and :mod:`.manofit`, each importing only the shared layer; and :mod:`.synth` (data generation,
stage-3 training and evaluation) above them.

Nothing under this package may import rclpy or generated message modules (a test enforces it), so
the hand model, fitting, networks, synthetic data and metrics can be used and tested without ROS.
"""
