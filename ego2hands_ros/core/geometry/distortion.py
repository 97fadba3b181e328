# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Lens distortion (sensor_msgs/CameraInfo's D): raw-image pixels <-> ideal pinhole pixels.

The pipeline's geometry (ManoFit's projection, stage 3's viewing rays) is pinhole with K. Keypoints
found in a raw, distorted image (``image_raw``) are therefore undistorted first:
:meth:`Distortion.undistort` maps them to where an ideal camera with the same K would have seen
them (OpenCV's ``undistortPoints`` with ``P = K``). The inverse, :meth:`Distortion.distort`, maps
ideal projections back into the raw image (to draw fitted skeletons on it). Models: ROS's
``plumb_bob`` (k1, k2, p1, p2, k3) and ``rational_polynomial`` (k1, k2, p1, p2, k3, k4, k5, k6),
OpenCV's radial-tangential model with 5 or 8 coefficients, and ``equidistant`` (k1..k4, OpenCV's
fisheye model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import CalibrationError

#: CameraInfo distortion_model -> number of D coefficients
MODELS = {"plumb_bob": 5, "rational_polynomial": 8, "equidistant": 4}


@dataclass(frozen=True)
class Distortion:
    """``model`` (a key of MODELS), ``coeffs`` (D), and the (3, 3) ``K`` they belong to."""

    model: str
    coeffs: tuple[float, ...]
    K: tuple[float, ...]  # row-major 3x3

    @classmethod
    def create(cls, model: str, coeffs: ArrayLike, K: ArrayLike) -> Distortion | None:
        """Build a Distortion, or None when all coefficients are zero (nothing to undo).

        Raises CalibrationError for an unknown model with non-zero coefficients, a wrong number of
        coefficients, or non-finite values.
        """
        d = np.asarray(coeffs, dtype=float).reshape(-1)
        if d.size == 0 or not np.any(d):
            return None
        if model not in MODELS:
            raise CalibrationError(
                f"distortion model {model!r} is not supported " f"(supported: {', '.join(MODELS)})"
            )
        if not np.all(np.isfinite(d)):
            raise CalibrationError(f"distortion coefficients must be finite, got {d.tolist()}")
        n = MODELS[model]
        if model == "plumb_bob" and d.size in (4, 5):
            d = np.pad(d, (0, 5 - d.size))
        if d.size != n:
            raise CalibrationError(
                f"distortion model {model!r} has {n} coefficients, " f"got {d.size}"
            )
        k = np.asarray(K, dtype=float).reshape(3, 3)
        return cls(model, tuple(d.tolist()), tuple(k.reshape(-1).tolist()))

    @property
    def K_matrix(self) -> np.ndarray:
        return np.asarray(self.K, dtype=float).reshape(3, 3)

    def undistort(self, uv: np.ndarray) -> np.ndarray:
        """Map (N, 2) raw-image pixels to ideal pinhole pixels of the same K (NaN rows: NaN)."""
        return _finite_rows(uv, self._undistort)

    def distort(self, uv: np.ndarray) -> np.ndarray:
        """Map (N, 2) ideal pinhole pixels to raw-image pixels (NaN rows stay NaN)."""
        return _finite_rows(uv, self._distort)

    def _undistort(self, uv: np.ndarray) -> np.ndarray:
        import cv2

        pts = uv.reshape(-1, 1, 2)
        K, D = self.K_matrix, np.asarray(self.coeffs)
        if self.model == "equidistant":
            return cv2.fisheye.undistortPoints(pts, K, D, P=K).reshape(-1, 2)
        # enough iterations for strong lenses (OpenCV's default of 5 leaves pixels of error at
        # the edge)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-9)
        return cv2.undistortPoints(pts, K, D, R=None, P=K, criteria=crit).reshape(-1, 2)

    def _distort(self, uv: np.ndarray) -> np.ndarray:
        import cv2

        K, D = self.K_matrix, np.asarray(self.coeffs)
        xy = (uv - K[:2, 2]) / np.array([K[0, 0], K[1, 1]])
        rays = np.concatenate([xy, np.ones((len(xy), 1))], axis=1).reshape(-1, 1, 3)
        zero = np.zeros(3)
        project = cv2.fisheye.projectPoints if self.model == "equidistant" else cv2.projectPoints
        raw, _ = project(rays, zero, zero, K, D)
        return raw.reshape(-1, 2)


def _finite_rows(uv: np.ndarray, fn) -> np.ndarray:
    """``fn`` applied to the finite rows of an (N, 2) array; the other rows are NaN."""
    uv = np.asarray(uv, dtype=float).reshape(-1, 2)
    out = np.full_like(uv, np.nan)
    ok = np.all(np.isfinite(uv), axis=1)
    if ok.any():
        out[ok] = fn(uv[ok])
    return out
