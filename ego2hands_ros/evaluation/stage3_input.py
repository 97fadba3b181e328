# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Measure which input stage 3 should consume: the 2D keypoints, or the heatmaps stage 2 publishes.

Stage 2 publishes, per hand, 21 keypoints and 21 56x56 heatmaps (the default MediaPipe backend
renders its maps as sigma-2 Gaussians of its own keypoints; HRNet would publish its raw output).
Stage 3's network was trained, as in the authors' public code, on sigma-4 Gaussians re-rendered
from 2D keypoints. Three ways to feed it are measured on the same hands:

- ``keypoints``: the keypoints mapped into the hand's heatmap crop, re-rendered at sigma 4 (today's
  path);
- ``heatmaps``: the received maps decoded (sub-pixel argmax, peak = confidence) and re-rendered at
  sigma 4 (:meth:`Canonical3DEstimator.predict_from_heatmaps`: "the heatmaps it receives,
  resampled");
- ``heatmaps_raw``: the received maps fed to the network as they are (no re-rendering).

On rendered poses (the held-out synthetic test set, stage-2 maps simulated as the MediaPipe backend
makes them) and on real photos (``ge2019_dev``: MediaPipe stages 1+2 on each image, GT canonical
pose from the 3D annotation). Scores: mean error and PCK AUC of the root-relative,
key-bone-normalised joints (0-1 key bone), as ``ego2hands eval canonical3d``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import InputError

if TYPE_CHECKING:
    from ..core.canonical3d import Canonical3DEstimator
from ..core.geometry import HEATMAP_SIZE, crop_centres, render_heatmaps

INPUTS = ("keypoints", "heatmaps", "heatmaps_raw")
#: sigma of the maps the default (MediaPipe) stage-2 backend publishes (Pose2DConfig.heatmap_sigma)
STAGE2_SIGMA = 2.0


@dataclass
class InputScores:
    n: int
    epe: dict[str, float]  # input -> mean error (key-bone units) over the 20 non-root joints
    auc: dict[str, float]  # input -> PCK AUC over 0-1 key bone
    ms_per_hand: dict[str, float]

    def to_dict(self) -> dict:
        r = lambda d: {k: round(v, 4) for k, v in d.items()}  # noqa: E731
        return {
            "n": self.n,
            "epe": r(self.epe),
            "auc": r(self.auc),
            "ms_per_hand": r(self.ms_per_hand),
        }


def _score(pred: dict[str, np.ndarray], gt: np.ndarray, ms: dict[str, float]) -> InputScores:
    from ..core.synth.eval_canonical3d import score

    res = {k: score(v, gt) for k, v in pred.items()}
    return InputScores(
        len(gt), {k: r.epe for k, r in res.items()}, {k: r.auc for k, r in res.items()}, ms
    )


def _three_ways(
    est,
    uv56: np.ndarray,
    conf: np.ndarray,
    maps: np.ndarray,
    is_left: np.ndarray,
    ray: np.ndarray | None,
) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """Stage 3 on the same hands from each input (inputs in the right-hand view of the crop)."""
    import torch

    out, ms = {}, {}
    t = time.perf_counter()
    out["keypoints"] = est.predict_from_keypoints(uv56, conf, is_left, mirrored=True, ray=ray)
    ms["keypoints"] = (time.perf_counter() - t) * 1e3 / len(uv56)
    t = time.perf_counter()
    out["heatmaps"] = est.predict_from_heatmaps(maps, is_left, mirrored=True, ray=ray)
    ms["heatmaps"] = (time.perf_counter() - t) * 1e3 / len(uv56)
    t = time.perf_counter()
    out["heatmaps_raw"] = est._run(
        torch.as_tensor(maps, dtype=torch.float32), np.asarray(is_left, bool), ray
    )
    ms["heatmaps_raw"] = (time.perf_counter() - t) * 1e3 / len(uv56)
    return out, ms


def rendered(est: Canonical3DEstimator, n: int = 5000, view: str = "ego") -> InputScores:
    """Score the held-out synthetic poses of ``view`` with the training augmentation.

    The augmentation is crop jitter, keypoint noise, dropped joints; the stage-2 maps are sigma-2
    renders of the noisy keypoints.
    """
    import torch

    from ..core.synth.eval_canonical3d import TEST_SEED, make_test_set
    from ..core.synth.heatmaps import HeatmapAugConfig, make_heatmap_batch

    joints, is_left = make_test_set(view, n)
    hb = make_heatmap_batch(
        torch.as_tensor(joints, dtype=torch.float32),
        torch.as_tensor(is_left),
        torch.Generator().manual_seed(TEST_SEED),
        HeatmapAugConfig(),
    )
    uv = hb.uv.numpy()
    vis = hb.visible.numpy()
    maps = render_heatmaps(uv, HEATMAP_SIZE, STAGE2_SIGMA, visible=vis)
    # the batch is in the right-hand view already: pass it as "right hands", compare in that view
    right = np.zeros(len(uv), bool)
    pred, ms = _three_ways(est, uv, vis.astype(np.float32), maps, right, hb.ray.numpy())
    return _score(pred, hb.canonical.numpy(), ms)


def real_ge2019(
    est: Canonical3DEstimator, data: str | Path, limit: int | None = None
) -> tuple[InputScores, int, int]:
    """Score a ``ge2019_dev``-layout set: MediaPipe stages 1+2 (IMAGE mode), GT from the 3D joints.

    Returns (scores over the hands MediaPipe found with the right side, found, total).
    """
    import cv2

    from ..core.canonical3d import normalise_canonical
    from ..core.canonical3d.poses import heatmap_frame
    from ..core.pose2d import Pose2DConfig, create_pose_estimator
    from ..core.segmentation import SegmentationConfig, create_segmenter
    from ..core.types import HandSide
    from .real3d_data import load_real3d_set

    root = Path(data)
    try:
        hands = load_real3d_set(root).hands
    except InputError as err:
        raise InputError(f"{root}/annotations.json is missing or malformed: {err}") from err
    hands = hands[:limit] if limit else hands
    seg = create_segmenter(SegmentationConfig())
    pose = create_pose_estimator(Pose2DConfig())
    uvs, confs, maps, lefts, rays, gts = [], [], [], [], [], []
    try:
        for h in hands:
            img = cv2.imread(str(h.image), cv2.IMREAD_COLOR)
            if img is None:
                continue
            rgb = np.ascontiguousarray(img[..., ::-1])
            found = [p for p in pose(rgb, seg(rgb, None)) if p.side == h.side]
            if not found or found[0].heatmaps is None:
                continue
            p = found[0]
            uvs.append(heatmap_frame(p)[0])  # right-hand view of the crop for left hands
            confs.append(p.confidence)
            maps.append(p.heatmaps)
            lefts.append(h.side == HandSide.LEFT)
            rays.append(h.intrinsics.rays(crop_centres(p.crop_to_image))[0])
            gts.append(h.joints)
    finally:
        seg.close()
        pose.close()
    if not uvs:
        raise InputError(f"no hand of {root} was found by MediaPipe: nothing to score")
    import torch

    left = np.array(lefts)
    pred, ms = _three_ways(
        est, np.stack(uvs), np.stack(confs), np.stack(maps), left, np.stack(rays)
    )
    gt = normalise_canonical(torch.as_tensor(np.stack(gts), dtype=torch.float32)).numpy()
    return _score(pred, gt, ms), len(uvs), len(hands)


def message_bytes_per_hand(with_heatmaps: bool) -> int:
    """Return the serialised size of one HandKeypoints2D (float32, world landmarks included)."""
    fixed = 1 + 4 + 42 * 4 + 21 * 4 + 2 + 6 * 8 + 2 * 4 + 63 * 4
    return fixed + (21 * HEATMAP_SIZE * HEATMAP_SIZE * 4 if with_heatmaps else 0)
