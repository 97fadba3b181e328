"""Data exchanged between the pipeline stages (ROS-free dataclasses).

Conventions: pixels for 2D, metres and radians for 3D, camera optical frame (x right, y down,
z forward); keypoints in the 21-point order of :mod:`ego2hands_ros.core.joints`. Left hands are
processed internally as mirrored right hands and reported unmirrored.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from .errors import CalibrationError


class HandSide(enum.IntEnum):
    """Which hand; values match the ``side`` field of the ego2hands_msgs messages."""

    LEFT = 0
    RIGHT = 1

    @classmethod
    def parse(cls, value: "str | int | HandSide") -> "HandSide":
        if isinstance(value, str):
            try:
                return cls[value.strip().upper()]
            except KeyError as err:
                raise ValueError(f"unknown hand side {value!r}: expected 'left' or 'right'") from err
        return cls(int(value))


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
            raise CalibrationError(f"camera intrinsics must be finite, got fx={self.fx} fy={self.fy} "
                                   f"cx={self.cx} cy={self.cy}")
        if self.fx <= 0 or self.fy <= 0:
            raise CalibrationError(f"focal lengths must be positive (singular K), got fx={self.fx} fy={self.fy}")
        if self.width <= 0 or self.height <= 0:
            raise CalibrationError(f"image size must be positive, got {self.width}x{self.height}")

    @classmethod
    def from_K(cls, K: "np.ndarray | list[float]", width: int, height: int) -> "CameraIntrinsics":
        """From a 3x3 matrix or its row-major 9 values (CameraInfo.k)."""
        k = np.asarray(K, dtype=float).reshape(-1)
        if k.size != 9:
            raise CalibrationError(f"K must have 9 values, got {k.size}")
        k = k.reshape(3, 3)
        if not np.all(np.isfinite(k)) or abs(np.linalg.det(k)) < 1e-12:
            raise CalibrationError(f"K is singular or not finite: {k.tolist()}")
        if abs(k[0, 1]) > 1e-9 or abs(k[1, 0]) > 1e-9 or np.any(np.abs(k[2] - [0, 0, 1]) > 1e-9):
            raise CalibrationError(f"K must be [[fx,0,cx],[0,fy,cy],[0,0,1]], got {k.tolist()}")
        return cls(float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]), int(width), int(height))

    @classmethod
    def estimate(cls, width: int, height: int, hfov_deg: float = 60.0) -> "CameraIntrinsics":
        """A plausible K for an uncalibrated camera: principal point at the centre, given horizontal FoV."""
        f = 0.5 * width / np.tan(np.radians(hfov_deg) / 2.0)
        return cls(float(f), float(f), width / 2.0, height / 2.0, int(width), int(height))

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, points: np.ndarray) -> np.ndarray:
        """Project (..., 3) camera-frame points to (..., 2) pixels; points must have z > 0."""
        p = np.asarray(points, dtype=float)
        z = p[..., 2]
        return np.stack([self.fx * p[..., 0] / z + self.cx, self.fy * p[..., 1] / z + self.cy], axis=-1)


@dataclass
class HandDetection:
    """Stage 1 output for one hand."""

    side: HandSide
    box: np.ndarray  # (4,) float: x_min, y_min, x_max, y_max in pixels
    score: float
    mask: np.ndarray | None = None  # (H, W) uint8 0/255, full image size, or None
    energy: np.ndarray | None = None  # (H, W) float32 in [0, 1], or None
    # Detectors that also find landmarks (MediaPipe) pass them on so stage 2 need not run a second
    # network: (21, 2) pixels in the full image and (21,) confidences, or None.
    keypoints: np.ndarray | None = None
    keypoint_confidence: np.ndarray | None = None
    # (21, 3) metres, hand-centred, camera-aligned axes: MediaPipe's "world" landmarks, or None.
    world_landmarks: np.ndarray | None = None


@dataclass
class HandPose2D:
    """Stage 2 output for one hand."""

    side: HandSide
    keypoints: np.ndarray  # (21, 2) float pixels in the full image
    confidence: np.ndarray  # (21,) float in [0, 1]
    heatmaps: np.ndarray | None = None  # (21, 56, 56) float32, in crop coordinates (right-hand view)
    crop_to_image: np.ndarray | None = None  # (2, 3) affine: image_xy = A @ [heatmap_u, heatmap_v, 1]
    score: float = 1.0
    # (21, 3) metres, hand-centred: 3D landmarks of a backend that regresses them (MediaPipe), or None.
    world_landmarks: np.ndarray | None = None


@dataclass
class HandPose3DCanonical:
    """Stage 3 output for one hand: root-relative joints, middle-MCP centred, key bone = 1."""

    side: HandSide
    joints: np.ndarray  # (21, 3) float, unitless (key-bone units), camera-aligned axes
    confidence: np.ndarray = field(default_factory=lambda: np.ones(21))
    source: str = "network"  # 'network' | 'mediapipe' | 'fused'
