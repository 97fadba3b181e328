# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Synthetic data (MANO3DHands) above the stages: poses, rendered images, stage-3 training.

This package owns the pose sampler, the stage-3 network's heatmap inputs made from 3D joints, the
CPU renderer and its backgrounds, rendered sequences with ground truth (and a depth camera's view
of them), and the training and evaluation of the 3D canonical network. The stage packages never
import it.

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
