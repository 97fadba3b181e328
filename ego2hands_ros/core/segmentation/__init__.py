# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 1: two-hand segmentation and detection (image -> per-hand mask, energy, box, side).

Usage::

    from ego2hands_ros.core.segmentation import SegmentationConfig, create_segmenter
    seg = create_segmenter(SegmentationConfig(backend="mediapipe"))
    dets = seg(image_rgb, stamp_ns)          # list[HandDetection], at most one per side
"""

from __future__ import annotations

from .backend import (
    BACKENDS,
    MediaPipeSegmenter,
    NetworkSegmenter,
    SegmentationConfig,
    Segmenter,
    create_segmenter,
    one_per_side,
)
from ..image import as_rgb_uint8
from .postprocess import energy_to_box, keypoint_box, landmark_mask

__all__ = [
    "BACKENDS",
    "MediaPipeSegmenter",
    "NetworkSegmenter",
    "SegmentationConfig",
    "Segmenter",
    "as_rgb_uint8",
    "create_segmenter",
    "energy_to_box",
    "keypoint_box",
    "landmark_mask",
    "one_per_side",
]
