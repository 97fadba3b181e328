# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Per-track hand size (``hand_scale``): the estimate a track keeps across frames.

From one colour image only size / depth is observable: a hand twice as large twice as far away
has the same image, and a key-bone-normalised 3D pose carries no size at all. So the evidence
for a hand's size is a metric measurement: the root depth of an aligned depth image
(:mod:`.depth`), which with the 2D keypoints gives one size measurement per frame
(:func:`.fast.scale_from_depth`). A track keeps the median of its last ``window`` measurements
(robust to frames where the depth hit the other hand); with none, the configured default
:attr:`~.config.ManoFitConfig.hand_scale` is used.

Measured on ge2019_dev (290 real hands, see docs/manofit.md) the sizes of real hands differ from
the model's default by a few per cent (std 3.4 %), and other evidence was tried and rejected
there: the metric size of MediaPipe's world landmarks correlates 0.26 with the true size and
made fits worse.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from .config import SCALE_RANGE


class HandScaleEstimate:
    """Robust running estimate of one hand's size from per-frame measurements."""

    def __init__(self, window: int = 30) -> None:
        self._values: deque[float] = deque(maxlen=max(int(window), 1))
        self._median: float | None = None  # of _values, kept until they change

    def update(self, measurement: float | None) -> None:
        """Add one frame's measurement (ignored when None, NaN or outside :data:`SCALE_RANGE`)."""
        if measurement is None:
            return
        m = float(measurement)
        if np.isfinite(m) and SCALE_RANGE[0] <= m <= SCALE_RANGE[1]:
            self._values.append(m)
            self._median = None

    @property
    def count(self) -> int:
        return len(self._values)

    @property
    def value(self) -> float | None:
        """Return the median of the kept measurements, or None before the first."""
        if self._median is None and self._values:
            self._median = float(np.median(self._values))  # the tracker asks every frame
        return self._median


__all__ = ["HandScaleEstimate"]
