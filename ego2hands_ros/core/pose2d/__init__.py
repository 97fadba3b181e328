# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 2: 2D hand pose (21 keypoints + 56x56 heatmaps per hand).

Usage::

    from ego2hands_ros.core.pose2d import Pose2DConfig, create_pose_estimator
    pose = create_pose_estimator(Pose2DConfig(backend="mediapipe"))
    poses = pose(image_rgb, dets)            # list[HandPose2D]
"""

from __future__ import annotations

from .backend import (
    BACKENDS,
    HEATMAP_SIZE,
    INPUT_SIZE,
    HRNetPose,
    MediaPipePose,
    Pose2DConfig,
    PoseEstimator,
    create_pose_estimator,
    heatmap_crop,
)

__all__ = [
    "BACKENDS",
    "HEATMAP_SIZE",
    "INPUT_SIZE",
    "HRNetPose",
    "MediaPipePose",
    "Pose2DConfig",
    "PoseEstimator",
    "create_pose_estimator",
    "heatmap_crop",
]
