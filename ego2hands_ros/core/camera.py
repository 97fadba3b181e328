# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The one camera model of the project: pinhole intrinsics, projection, viewing rays.

Projection comes in numpy and in torch (for the fitters); a point at depth z is ``rays(uv) * z``.
The module also owns the rotation that takes the optical axis onto a ray.

Pixel convention: the origin is the top-left corner of the top-left pixel, u to the right, v down
(as sensor_msgs/CameraInfo's K); camera optical frame x right, y down, z forward (REP 103).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .errors import CalibrationError

if TYPE_CHECKING:
    import torch


def _is_tensor(x) -> bool:
    return type(x).__module__.startswith("torch")


def _stack_tensor(parts):
    import torch

    return torch.stack(parts, dim=-1)


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of an image (the K of sensor_msgs/CameraInfo), distortion ignored."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        vals = np.array([self.fx, self.fy, self.cx, self.cy], dtype=float)
        if not np.all(np.isfinite(vals)):
            raise CalibrationError(
                f"camera intrinsics must be finite, got fx={self.fx} fy={self.fy} "
                f"cx={self.cx} cy={self.cy}"
            )
        if self.fx <= 0 or self.fy <= 0:
            raise CalibrationError(
                f"focal lengths must be positive (singular K), got fx={self.fx} fy={self.fy}"
            )
        if self.width <= 0 or self.height <= 0:
            raise CalibrationError(f"image size must be positive, got {self.width}x{self.height}")

    @classmethod
    def from_K(cls, K: np.ndarray | list[float], width: int, height: int) -> CameraIntrinsics:
        """From a 3x3 matrix or its row-major 9 values (CameraInfo.k)."""
        k = np.asarray(K, dtype=float).reshape(-1)
        if k.size != 9:
            raise CalibrationError(f"K must have 9 values, got {k.size}")
        k = k.reshape(3, 3)
        if not np.all(np.isfinite(k)) or abs(np.linalg.det(k)) < 1e-12:
            raise CalibrationError(f"K is singular or not finite: {k.tolist()}")
        if abs(k[0, 1]) > 1e-9 or abs(k[1, 0]) > 1e-9 or np.any(np.abs(k[2] - [0, 0, 1]) > 1e-9):
            raise CalibrationError(f"K must be [[fx,0,cx],[0,fy,cy],[0,0,1]], got {k.tolist()}")
        return cls(
            float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]), int(width), int(height)
        )

    @classmethod
    def estimate(cls, width: int, height: int, hfov_deg: float = 60.0) -> CameraIntrinsics:
        """Return a plausible K for an uncalibrated camera of a given horizontal FoV.

        The principal point is at the centre.
        """
        f = 0.5 * width / np.tan(np.radians(hfov_deg) / 2.0)
        return cls(float(f), float(f), width / 2.0, height / 2.0, int(width), int(height))

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(
        self, points: np.ndarray | torch.Tensor, min_z: float | None = None
    ) -> np.ndarray | torch.Tensor:
        """Project (..., 3) camera-frame points to (..., 2) pixels.

        Works on numpy arrays (float64 result) and torch tensors (same dtype, differentiable).
        Points should have z > 0; ``min_z`` clamps z from below first (fits whose iterates may
        cross the image plane).
        """
        if _is_tensor(points):
            z = points[..., 2] if min_z is None else points[..., 2].clamp_min(min_z)
            return _stack_tensor(
                [self.fx * points[..., 0] / z + self.cx, self.fy * points[..., 1] / z + self.cy]
            )
        p = np.asarray(points, dtype=float)
        z = p[..., 2] if min_z is None else np.maximum(p[..., 2], min_z)
        return np.stack(
            [self.fx * p[..., 0] / z + self.cx, self.fy * p[..., 1] / z + self.cy], axis=-1
        )

    def rays(self, pixels: np.ndarray) -> np.ndarray:
        """Map (..., 2) pixels to (..., 3) camera-frame viewing directions (x/z, y/z, 1).

        The rays are not unit length: a point at depth z is ``rays(uv) * z``.
        """
        uv = np.asarray(pixels, dtype=float)
        return np.stack(
            [
                (uv[..., 0] - self.cx) / self.fx,
                (uv[..., 1] - self.cy) / self.fy,
                np.ones(uv.shape[:-1]),
            ],
            axis=-1,
        )


def ray_rotation(ray: torch.Tensor) -> torch.Tensor:
    """Map (B, 3) rays to (B, 3, 3) smallest rotations taking the optical axis (0, 0, 1) onto them.

    Torch tensors in, torch tensors out. Camera-frame vector v = R @ v_view for a vector v_view in
    the viewing frame (z along the ray). Used by stage 3, whose network regresses the pose in the
    crop's viewing frame.
    """
    import torch

    r = ray / torch.linalg.norm(ray, dim=-1, keepdim=True)
    z = torch.zeros_like(r)
    z[:, 2] = 1.0
    axis = torch.linalg.cross(z, r)  # (B, 3), |axis| = sin(angle)
    s = torch.linalg.norm(axis, dim=-1)
    c = r[:, 2]
    k = axis / s.clamp_min(1e-12)[:, None]
    kx = torch.zeros(r.shape[0], 3, 3, dtype=r.dtype)
    kx[:, 0, 1], kx[:, 0, 2], kx[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    kx = kx - kx.transpose(1, 2)
    eye = torch.eye(3, dtype=r.dtype).expand_as(kx)
    return eye + s[:, None, None] * kx + (1 - c)[:, None, None] * (kx @ kx)


def ray_rotation_np(ray: np.ndarray) -> np.ndarray:
    """Map (B, 3) rays to (B, 3, 3) rotations taking the optical axis onto each ray.

    numpy float64, the same formula as :func:`ray_rotation` (the smallest rotation, Rodrigues
    about (0, 0, 1) x ray), without torch's per-call overhead (stage 3's MediaPipe source).
    """
    r = np.asarray(ray, float).reshape(-1, 3)
    r = r / np.linalg.norm(r, axis=-1, keepdims=True)
    axis = np.stack([-r[:, 1], r[:, 0], np.zeros(len(r))], -1)  # (0, 0, 1) x r, |.| = sin
    s = np.linalg.norm(axis, axis=-1)
    k = axis / np.maximum(s, 1e-12)[:, None]
    kx = np.zeros((len(r), 3, 3))
    kx[:, 0, 1], kx[:, 0, 2], kx[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    kx = kx - np.swapaxes(kx, 1, 2)
    return np.eye(3) + s[:, None, None] * kx + (1.0 - r[:, 2])[:, None, None] * (kx @ kx)
