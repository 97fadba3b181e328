# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""A depth camera's view of a rendered frame: the renderer's exact depth as 16UC1 millimetres.

What a structured-light / time-of-flight sensor registered to the colour camera adds to the exact
depth (:attr:`~ego2hands_ros.core.synth.sequence.SynthFrame.depth`):

* a background: the renders have none (inf), a sensor sees a wall; here a plane at
  ``background_m``;
* axial noise growing with the square of the distance, sigma(z) = 1.2 mm + 1.9 mm * (z / m - 0.4)^2
  (the Kinect model of Nguyen, Izadi and Lovell, "Modeling Kinect Sensor Noise for Improved 3D
  Reconstruction and Tracking", 3DIMPVT 2012);
* 1 mm quantisation (16UC1);
* missing pixels (value 0): at depth discontinuities (half of the pixels next to a jump of more
  than ``edge_jump_m``, where real sensors lose the pattern or mix two surfaces) and at random.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DepthSensorConfig:
    background_m: float = 1.2  # the wall behind the hands
    edge_jump_m: float = 0.02  # neighbours farther apart than this are a discontinuity
    edge_dropout: float = 0.5  # fraction of the discontinuity pixels without a measurement
    hole_fraction: float = 0.01  # other pixels without a measurement


def sensor_depth_mm(
    depth_m: np.ndarray,
    rng: np.random.Generator | int | None = None,
    config: DepthSensorConfig = DepthSensorConfig(),
) -> np.ndarray:
    """(H, W) float metres (inf: nothing rendered) -> (H, W) uint16 mm, 0 = no measurement."""
    rng = np.random.default_rng(rng)
    z = np.where(np.isfinite(depth_m), depth_m, config.background_m).astype(np.float64)
    sigma = 0.0012 + 0.0019 * (z - 0.4) ** 2
    noisy = z + rng.normal(size=z.shape) * sigma
    jump = np.zeros(z.shape, bool)
    dx = np.abs(np.diff(z, axis=1)) > config.edge_jump_m
    dy = np.abs(np.diff(z, axis=0)) > config.edge_jump_m
    jump[:, 1:] |= dx
    jump[:, :-1] |= dx
    jump[1:] |= dy
    jump[:-1] |= dy
    drop = jump & (rng.random(z.shape) < config.edge_dropout)
    drop |= rng.random(z.shape) < config.hole_fraction
    mm = np.clip(np.round(noisy * 1000.0), 1, 65535).astype(np.uint16)
    mm[drop] = 0
    return mm


__all__ = ["DepthSensorConfig", "sensor_depth_mm"]
