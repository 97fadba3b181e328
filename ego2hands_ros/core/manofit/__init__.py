# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""ManoFit: fitting the hand model to 2D (+ 3D canonical) keypoints, and two-hand tracking.

from ego2hands_ros.core.manofit import (ManoFitConfig, HandObservation, HandFitResult, HandTracker,
                                        fit_supervised, fit_unsupervised, init_translation)
"""

from __future__ import annotations

from .config import HandFitResult, HandObservation, ManoFitConfig
from .init import init_translation
from .tracker import HandTracker

__all__ = [
    "ManoFitConfig",
    "HandObservation",
    "HandFitResult",
    "HandTracker",
    "fit_supervised",
    "fit_unsupervised",
    "init_translation",
]


def __getattr__(name: str):
    if name in ("fit_supervised", "fit_unsupervised"):
        from . import api

        return getattr(api, name)
    raise AttributeError(name)
