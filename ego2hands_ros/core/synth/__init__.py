# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""MANO3DHands synthetic data: the pose sampler and the 3D canonical network's heatmap inputs.

from ego2hands_ros.core.synth import sample_hand_poses, HandPoseSample
s = sample_hand_poses(1000, view="ego", rng=0)   # s.pose (n,45), s.joints (n,21,3) metres, ...
"""

from __future__ import annotations

from .sampler import (
    ARCHETYPE_NAMES,
    ARCHETYPES,
    DEFAULT_SAMPLER,
    HandPoseSample,
    SamplerConfig,
    interpolate_samples,
    sample_hand_poses,
    self_intersecting,
)

__all__ = [
    "ARCHETYPE_NAMES",
    "ARCHETYPES",
    "DEFAULT_SAMPLER",
    "HandPoseSample",
    "SamplerConfig",
    "interpolate_samples",
    "sample_hand_poses",
    "self_intersecting",
]
