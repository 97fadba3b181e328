# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Readers of real-image sets with 3D hand joints in the camera frame and per-image intrinsics.

Two layouts (a folder holds one of them):

* ``annotations.json`` (the ge2019_dev layout of ../shared/realdata3d): ``{"hands": [{"file_name",
  "width", "height", "side", "K" (3x3), "joints_3d_m" (21x3 metres, camera frame)}, ...]}``;
* a COCO-style ``*.json`` whose annotations carry ``joint_cam`` (mm) and whose images carry
  ``cam_param`` ``{"focal": [fx, fy], "princpt": [cx, cy]}`` (mmpose's RHD test file). RHD lists
  every finger tip first; joints are reordered with
  :data:`~ego2hands_ros.core.pose2d.datasets.RHD_TO_OPENPOSE`.

A file that cannot be read or has no hand list is an :class:`InputError`; a hand entry with missing
or bad fields (no K, K with zeros, joints of the wrong shape or not in front of the camera) is
dropped and counted in :attr:`Real3DSet.dropped` with its reason, never silently.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.errors import Ego2HandsError, InputError
from ..core.joints import NUM_KEYPOINTS
from ..core.pose2d.datasets import RHD_TO_OPENPOSE
from ..core.types import CameraIntrinsics, HandSide

ANNOTATIONS = "annotations.json"


@dataclass
class Real3DHand:
    """One ground-truth hand."""

    image: Path
    side: HandSide | None
    intrinsics: CameraIntrinsics
    joints: np.ndarray  # (21, 3) metres, camera frame

    @property
    def keypoints(self) -> np.ndarray:
        """(21, 2) the joints projected with K (pixels)."""
        return self.intrinsics.project(self.joints)

    @property
    def size_px(self) -> float:
        """Longer side of the projected keypoints' box (pixels): the matching radius' unit."""
        kp = self.keypoints
        return float(max(np.ptp(kp[:, 0]), np.ptp(kp[:, 1]), 1.0))


@dataclass
class Real3DSet:
    name: str
    hands: list[Real3DHand]
    dropped: Counter = field(default_factory=Counter)  # reason -> count (entries not loaded)

    def by_image(self) -> dict[Path, list[Real3DHand]]:
        out: dict[Path, list[Real3DHand]] = {}
        for h in self.hands:
            out.setdefault(h.image, []).append(h)
        return out


def _read_json(path: Path) -> object:
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise InputError(f"cannot read {path}: {err}") from err


def _joints(raw: object, scale: float) -> np.ndarray:
    j = np.asarray(raw, dtype=float) * scale
    if j.shape != (NUM_KEYPOINTS, 3):
        raise InputError(f"joints must be 21x3, got shape {j.shape}")
    if not np.all(np.isfinite(j)) or np.any(j[:, 2] <= 0):
        raise InputError("joints must be finite and in front of the camera (z > 0)")
    return j


def _side(raw: object) -> HandSide | None:
    if raw is None:
        return None
    try:
        return HandSide.parse(raw)
    except (ValueError, TypeError) as err:
        raise InputError(f"unknown side {raw!r}") from err


def _load_annotations(folder: Path, path: Path) -> Real3DSet:
    data = _read_json(path)
    if not isinstance(data, dict) or not isinstance(data.get("hands"), list):
        raise InputError(
            f"{path} has no 'hands' list (expected {{'hands': [{{file_name, K, joints_3d_m, "
            f"side, width, height}}, ...]}})"
        )
    out = Real3DSet(folder.name, [])
    for i, h in enumerate(data["hands"]):
        try:
            if not isinstance(h, dict):
                raise InputError("entry is not an object")
            missing = [
                k for k in ("file_name", "K", "joints_3d_m", "width", "height") if k not in h
            ]
            if missing:
                raise InputError(f"missing {', '.join(missing)}")
            intr = CameraIntrinsics.from_K(h["K"], int(h["width"]), int(h["height"]))
            out.hands.append(
                Real3DHand(
                    folder / str(h["file_name"]),
                    _side(h.get("side")),
                    intr,
                    _joints(h["joints_3d_m"], 1.0),
                )
            )
        except (Ego2HandsError, ValueError, TypeError) as err:
            out.dropped[f"bad annotation: {_reason(err)}"] += 1
    return out


def _reason(err: Exception) -> str:
    """Keep an error message's generic part (so counts group).

    E.g. 'K is singular or not finite'.
    """
    return str(err).split(":")[0].strip() or type(err).__name__


def _load_coco3d(folder: Path, path: Path) -> Real3DSet:
    data = _read_json(path)
    if (
        not isinstance(data, dict)
        or not isinstance(data.get("annotations"), list)
        or not isinstance(data.get("images"), list)
    ):
        raise InputError(
            f"{path} is not a COCO-style file (needs 'images' and 'annotations' lists)"
        )
    images = {im.get("id"): im for im in data["images"] if isinstance(im, dict)}
    out = Real3DSet(folder.name, [])
    idx = list(RHD_TO_OPENPOSE)
    for a in data["annotations"]:
        try:
            if not isinstance(a, dict) or "joint_cam" not in a:
                raise InputError("no joint_cam")
            im = images.get(a.get("image_id"))
            if im is None:
                raise InputError("unknown image_id")
            cam = im.get("cam_param") or {}
            (fx, fy), (cx, cy) = cam["focal"], cam["princpt"]
            intr = CameraIntrinsics.from_K(
                [fx, 0, cx, 0, fy, cy, 0, 0, 1], int(im["width"]), int(im["height"])
            )
            joints = _joints(np.asarray(a["joint_cam"], float).reshape(-1, 3)[idx], 1e-3)
            out.hands.append(
                Real3DHand(folder / str(im["file_name"]), _side(a.get("hand_type")), intr, joints)
            )
        except (Ego2HandsError, ValueError, TypeError, KeyError, IndexError) as err:
            out.dropped[f"bad annotation: {_reason(err)}"] += 1
    return out


def load_real3d_set(folder: str | Path) -> Real3DSet:
    """Read one set folder (either layout; see the module docstring).

    Raises
    ------
    InputError
        not a folder, no annotation file, unreadable/malformed file, or no usable hand.

    """
    f = Path(folder)
    if not f.is_dir():
        raise InputError(f"--data {f} is not a directory")
    if (f / ANNOTATIONS).is_file():
        s = _load_annotations(f, f / ANNOTATIONS)
    else:
        jsons = sorted(f.glob("*.json"))
        if not jsons:
            raise InputError(f"no {ANNOTATIONS} (or COCO-style *.json with joint_cam) in {f}")
        s = _load_coco3d(f, jsons[0])
    if not s.hands:
        why = "; ".join(f"{k} ({v})" for k, v in s.dropped.items()) or "the hand list is empty"
        raise InputError(f"no usable hand with 3D joints in {f}: {why}")
    return s


__all__ = ["ANNOTATIONS", "Real3DHand", "Real3DSet", "load_real3d_set"]
