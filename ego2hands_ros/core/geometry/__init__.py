# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Geometry shared by the stages: square crops, heatmaps and their contract, hand frames.

Square crops come with their affines; heatmaps are rendered and decoded here, and the heatmap
contract of stages 2 and 3 (size, sigma, mirroring) is defined here.
"""

from .crop import CropTransform, crop_centres, heatmap_crop, square_crop_transform
from .frames import wrist_frame
from .heatmaps import (
    CANONICAL_SIGMA,
    HEATMAP_SIZE,
    decode_heatmaps,
    heatmaps_from_keypoints,
    mirror_u,
    render_heatmaps,
)

__all__ = [
    "CropTransform",
    "square_crop_transform",
    "heatmap_crop",
    "crop_centres",
    "decode_heatmaps",
    "render_heatmaps",
    "heatmaps_from_keypoints",
    "mirror_u",
    "HEATMAP_SIZE",
    "CANONICAL_SIGMA",
    "wrist_frame",
]
