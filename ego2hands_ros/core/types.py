# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Data exchanged between the pipeline stages (ROS-free dataclasses).

``CameraIntrinsics`` lives in :mod:`.camera` and is re-exported here.

Conventions: pixels for 2D, metres and radians for 3D, camera optical frame (x right, y down,
z forward); keypoints in the 21-point order of :mod:`ego2hands_ros.core.joints`. Left hands are
processed internally as mirrored right hands and reported unmirrored.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from .camera import CameraIntrinsics


class HandSide(enum.IntEnum):
    """Which hand (Python values only).

    The messages' ``side`` enum (UNKNOWN=0, LEFT=1, RIGHT=2) is mapped by
    :func:`ego2hands_ros.msgconv.side_to_msg` / ``side_from_msg``.
    """

    LEFT = 0
    RIGHT = 1

    @classmethod
    def parse(cls, value: str | int | HandSide) -> HandSide:
        if isinstance(value, str):
            try:
                return cls[value.strip().upper()]
            except KeyError as err:
                raise ValueError(
                    f"unknown hand side {value!r}: expected 'left' or 'right'"
                ) from err
        return cls(int(value))


@dataclass
class HandDetection:
    """Stage 1 output for one hand."""

    side: HandSide
    box: np.ndarray  # (4,) float: x_min, y_min, x_max, y_max in pixels
    score: float
    mask: np.ndarray | None = None  # (H, W) uint8 0/255, full image size, or None
    energy: np.ndarray | None = None  # (H, W) float32 in [0, 1], or None
    # Detectors that also find landmarks (MediaPipe) pass them on so stage 2 need not run a second
    # network: (21, 2) pixels in the full image and (21,) confidences, or None.
    keypoints: np.ndarray | None = None
    keypoint_confidence: np.ndarray | None = None
    # (21, 3) metres, hand-centred, camera-aligned axes: MediaPipe's "world" landmarks, or None.
    world_landmarks: np.ndarray | None = None
    # (21,) relative depth of each landmark in pixels of x's scale, larger = farther (MediaPipe's
    # image-landmark z, wrist 0), or None.
    landmark_depth: np.ndarray | None = None


@dataclass
class HandPose2D:
    """Stage 2 output for one hand."""

    side: HandSide
    keypoints: np.ndarray  # (21, 2) float pixels in the full image
    confidence: np.ndarray  # (21,) float in [0, 1]
    heatmaps: np.ndarray | None = (
        None  # (21, 56, 56) float32, in crop coordinates (right-hand view)
    )
    crop_to_image: np.ndarray | None = (
        None  # (2, 3) affine: image_xy = A @ [heatmap_u, heatmap_v, 1]
    )
    score: float = 1.0
    # (21, 3) metres, hand-centred: 3D landmarks of a backend that regresses them (MediaPipe), or
    # None.
    world_landmarks: np.ndarray | None = None
    # (21,) relative keypoint depths in pixels of x's scale (as HandDetection.landmark_depth), or
    # None.
    landmark_depth: np.ndarray | None = None


@dataclass
class HandPose3DCanonical:
    """Stage 3 output for one hand: root-relative joints, middle-MCP centred, key bone = 1."""

    side: HandSide
    joints: np.ndarray  # (21, 3) float, unitless (key-bone units), camera-aligned axes
    confidence: np.ndarray = field(default_factory=lambda: np.ones(21))
    source: str = "network"  # 'network' | 'mediapipe' | 'fused'


__all__ = ["CameraIntrinsics", "HandSide", "HandDetection", "HandPose2D", "HandPose3DCanonical"]
