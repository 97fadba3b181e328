# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 3: 3D canonical hand pose from 2D keypoints / heatmaps of a hand crop.

Public API::

    from ego2hands_ros.core.canonical3d import Canonical3DConfig, Canonical3DEstimator
    est = Canonical3DEstimator(Canonical3DConfig(view="ego"))
    rays = intrinsics.rays(crop_centres(crop_to_image))     # core.camera, core.geometry
    joints = est.predict_from_keypoints(uv56, confidence, is_left, ray=rays)

Training and evaluation on synthetic poses live above the stages, in
:mod:`ego2hands_ros.core.synth` (``train_canonical3d``, ``eval_canonical3d``).
"""

from __future__ import annotations

from .backend import Canonical3DConfig, Canonical3DEstimator
from .model import (
    DEFAULT_NET,
    PAPER_NET,
    Canonical3DNet,
    Canonical3DNetConfig,
    normalise_canonical,
)
from .weights import default_weights_path, load_weights, map_public_state_dict, save_weights

__all__ = [
    "Canonical3DConfig",
    "Canonical3DEstimator",
    "Canonical3DNet",
    "Canonical3DNetConfig",
    "DEFAULT_NET",
    "PAPER_NET",
    "normalise_canonical",
    "default_weights_path",
    "load_weights",
    "map_public_state_dict",
    "save_weights",
]
