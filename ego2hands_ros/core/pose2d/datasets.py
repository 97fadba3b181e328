# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Readers for COCO-style 2D hand keypoint files (mmpose layout).

They read the test sets under ../shared/realdata and the full public releases in the same layout:
FreiHAND, RHD, OneHand10K, CMU Panoptic, COCO-WholeBody.

Each file is read into :class:`HandSample` rows, one per annotated hand, keypoints in the project's
21 order. Formats (checked per file): ``keypoints`` as a flat list of 63 numbers or a 21 x 3 nested
list (RHD); COCO-WholeBody stores ``lefthand_kpts`` / ``righthand_kpts`` with ``*_valid`` flags and
``*_box`` per person. RHD's file (mmpose test data) keeps RHD's own order: wrist, then each finger
tip -> MCP (thumb..pinky); it is reordered with :data:`RHD_TO_OPENPOSE` (checked: MediaPipe's
median error on it drops from 16-22 px to 3-6 px with the reordering). Side: FreiHAND is right
hands only; RHD has ``hand_type``; Panoptic file names end in ``_l`` / ``_r``; COCO-WholeBody from
the key; OneHand10K has none (None).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..types import HandSide

#: RHD order (wrist, then per finger tip..MCP) -> the project's 21 order.
RHD_TO_OPENPOSE: tuple[int, ...] = (0, *[4 * f + j for f in range(5) for j in (4, 3, 2, 1)])


@dataclass
class HandSample:
    image: Path
    set_name: str
    keypoints: np.ndarray  # (21, 2) float pixels
    visible: np.ndarray  # (21,) bool
    side: "HandSide | None"
    box: np.ndarray  # (4,) x0, y0, x1, y1 of the visible keypoints

    @property
    def size(self) -> float:
        """Return the PCK normaliser: the longer side of the visible keypoints' box (px)."""
        return float(max(self.box[2] - self.box[0], self.box[3] - self.box[1], 1.0))


def _kp(raw) -> tuple[np.ndarray, np.ndarray] | None:
    a = np.asarray(raw, dtype=float).reshape(-1)
    if a.size != 63:
        return None
    a = a.reshape(21, 3)
    vis = (a[:, 2] > 0) & np.all(np.isfinite(a[:, :2]), axis=1)
    if vis.sum() < 2:
        return None
    return a[:, :2].copy(), vis


def _box(kp: np.ndarray, vis: np.ndarray) -> np.ndarray:
    p = kp[vis]
    return np.array([p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()])


def _side_from_name(name: str) -> HandSide | None:
    stem = Path(name).stem.lower()
    if stem.endswith("_l"):
        return HandSide.LEFT
    if stem.endswith("_r"):
        return HandSide.RIGHT
    return None


def read_hand_json(json_path: str | Path, set_name: str | None = None) -> list[HandSample]:
    """All hands of one COCO-style file (see the module docstring)."""
    p = Path(json_path)
    try:
        data = json.loads(p.read_text())
    except (OSError, ValueError) as err:
        raise InputError(f"cannot read keypoint file {p}: {err}") from err
    if not isinstance(data, dict) or "images" not in data or "annotations" not in data:
        raise InputError(f"{p} is not a COCO-style file (needs 'images' and 'annotations')")
    name = set_name or p.parent.name
    images = {im["id"]: im for im in data["images"]}
    desc = str(data.get("info", {}).get("description", "")).lower()
    out: list[HandSample] = []
    for ann in data["annotations"]:
        im = images.get(ann.get("image_id"))
        if im is None:
            continue
        path = p.parent / im["file_name"]
        if "lefthand_kpts" in ann or "righthand_kpts" in ann:  # COCO-WholeBody
            for key, side in (("lefthand", HandSide.LEFT), ("righthand", HandSide.RIGHT)):
                if not ann.get(f"{key}_valid"):
                    continue
                got = _kp(ann.get(f"{key}_kpts", []))
                if got:
                    out.append(HandSample(path, name, got[0], got[1], side, _box(*got)))
            continue
        got = _kp(ann.get("keypoints", []))
        if got is None:
            continue
        if "rhd" in desc or "joint_cam" in ann:
            idx = list(RHD_TO_OPENPOSE)
            got = (got[0][idx], got[1][idx])
        side: "HandSide | None"
        if "hand_type" in ann:
            side = HandSide.parse(ann["hand_type"])
        elif "freihand" in desc or name.lower() == "freihand":
            side = HandSide.RIGHT
        else:
            side = _side_from_name(im["file_name"])
        out.append(HandSample(path, name, got[0], got[1], side, _box(*got)))
    return out


def find_sets(root: str | Path) -> dict[str, Path]:
    """{set name: json} for one set folder (holding a *.json) or a folder of such folders."""
    r = Path(root)
    if not r.is_dir():
        raise InputError(
            f"--data {r} is not a directory: give a set folder (e.g. realdata/freihand) or "
            "realdata/"
        )
    own = sorted(r.glob("*.json"))
    if own:
        return {r.name: own[0]}
    sets = {
        d.name: sorted(d.glob("*.json"))[0]
        for d in sorted(r.iterdir())
        if d.is_dir() and any(d.glob("*.json"))
    }
    if not sets:
        raise InputError(f"no COCO-style *.json under {r} or its sub-folders")
    return sets
