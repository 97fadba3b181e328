# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bench metric-depth``: where ManoFit's camera-space error on real hands comes from.

On a set with 3D joints in the camera frame and K (``annotations.json`` as in
../shared/realdata3d/ge2019_dev), MediaPipe (IMAGE mode: the pipeline's default 2D keypoints and
its world landmarks) runs once per image; ManoFit (default config, a fresh fit per image) is
then fed the same keypoints with each 3D input and each oracle, so the differences between rows
are the effect of one input alone:

* 3D input: ``mediapipe`` (MediaPipe's world landmarks, normalised to the canonical frame),
  ``network`` (the stage-3 network on the keypoints, committed ego weights), ``none`` (2D only),
  ``gt`` (the ground truth, an oracle);
* oracles: ``size`` (hand_scale = the hand's total ground-truth bone length over the model's),
  ``skeleton`` (the model rebuilt with every ground-truth bone length), ``2D`` (the projected
  ground truth instead of MediaPipe's keypoints).

Reported per row, over the hands MediaPipe found (the one nearest the ground truth per image):
root-relative MPJPE (middle-MCP centred), camera-space MPJPE (mean and median), root error and
the signed error of its distance from the camera (mm); and MediaPipe's world landmarks alone
(root-relative). What it idealises: the ``size``/``skeleton``/``2D`` oracles use the ground
truth; the ground truth's skeleton is the data set's (ge2019's wrist sits ~1 cm nearer the
knuckles than MANO's), so even the ``gt`` input cannot reach 0.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass

import numpy as np

HELP = "ManoFit on real hands with 3D ground truth: the error's parts (size, skeleton, 2D, 3D)"

SOURCES = ("mediapipe", "network", "none", "gt")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--data",
        required=True,
        help="folder with annotations.json (hands[] with "
        "file_name, width, height, side, K, joints_3d_m) and the images",
    )
    parser.add_argument("--every", type=int, default=1, help="use every N-th hand (default 1)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


@dataclass
class _Hand:
    gt: np.ndarray  # (21, 3) m
    K: np.ndarray
    size: tuple[int, int]  # width, height
    side: object  # HandSide MediaPipe gave
    gt_side: object  # HandSide of the annotation
    keypoints: np.ndarray  # (21, 2) MediaPipe
    confidence: np.ndarray  # (21,)
    world: np.ndarray  # (21, 3) MediaPipe world landmarks (m)
    network: np.ndarray  # (21, 3) stage-3 canonical


def _bones(j: np.ndarray) -> np.ndarray:
    from ..core.joints import PARENTS

    return np.array([np.linalg.norm(j[k] - j[PARENTS[k]]) for k in range(1, 21)])


def _canonical(j: np.ndarray) -> np.ndarray:
    p = j - j[9]
    return p / np.linalg.norm(p[0])


def _skeleton_model(base, bones: np.ndarray):
    """Build the open model with every bone set to ``bones`` (directions and frames kept)."""
    from ..core.handmodel import HandModel
    from ..core.joints import PARENTS

    rest = base.rest_joints_np()
    out = rest.copy()
    for k in range(1, 21):  # parents come first in the 21 order
        d = rest[k] - rest[PARENTS[k]]
        out[k] = out[PARENTS[k]] + d / np.linalg.norm(d) * bones[k - 1]
    t = lambda a: a.detach().cpu().double().numpy()  # noqa: E731
    return HandModel(out, np.zeros((21, 3, 10)), t(base.rest_frames), t(base.hands_mean))


def collect(data: str, every: int = 1) -> tuple[list[_Hand], int]:
    """Run MediaPipe and stage 3 once on every ``every``-th hand; (hands found, hands tried)."""
    import cv2

    from ..core.canonical3d import Canonical3DConfig, Canonical3DEstimator
    from ..core.canonical3d.poses import predict_canonical
    from ..core.errors import InputError
    from ..core.mediapipe_hands import MediaPipeHands
    from ..core.types import CameraIntrinsics, HandPose2D, HandSide
    from ..evaluation.conversion import load_ground_truth_3d

    if every < 1:
        raise InputError(f"--every must be >= 1, got {every}")
    insts = load_ground_truth_3d(data).instances[::every]
    est = Canonical3DEstimator(Canonical3DConfig())
    out = []
    with MediaPipeHands() as mp:
        for inst in insts:
            img = cv2.imread(str(inst.image))
            if img is None:
                continue
            found = mp.detect(np.ascontiguousarray(img[..., ::-1]))
            if not found:
                continue
            h = min(
                found,
                key=lambda f: float(np.linalg.norm(f.keypoints - inst.keypoints, axis=1).mean()),
            )
            intr = CameraIntrinsics.from_K(inst.K, inst.width, inst.height)
            conf = np.full(21, h.score)
            net = predict_canonical(est, [HandPose2D(h.side, h.keypoints, conf)], intr)[0].joints
            out.append(
                _Hand(
                    inst.joints_gt,
                    inst.K,
                    (inst.width, inst.height),
                    h.side,
                    HandSide.parse(inst.side),
                    h.keypoints,
                    conf,
                    h.world,
                    np.asarray(net, float),
                )
            )
    return out, len(insts)


def _row(hands: list[_Hand], source: str, oracle: str) -> dict:
    from dataclasses import replace

    from ..core.handmodel import default_hand_model
    from ..core.manofit import HandObservation, ManoFitConfig, fit_unsupervised
    from ..core.types import CameraIntrinsics

    base = default_hand_model()
    model_bones = _bones(base.rest_joints_np()).sum()
    # the model's own skeleton: the oracle rows feed the ground truth's projections, and the
    # figures in docs/manofit.md were measured so (joint_offsets was 'none' then)
    cfg = ManoFitConfig(joint_offsets="none")
    rel, cs, root, rad = [], [], [], []
    for h in hands:
        intr = CameraIntrinsics.from_K(h.K, *h.size)
        can = {
            "mediapipe": _canonical(h.world),
            "network": h.network,
            "none": None,
            "gt": _canonical(h.gt),
        }[source]
        kp, side, c, model = h.keypoints, h.side, cfg, base
        if oracle.startswith("2D"):
            kp, side = intr.project(h.gt), h.gt_side
        if oracle == "size":
            c = replace(cfg, hand_scale=float(np.clip(_bones(h.gt).sum() / model_bones, 0.5, 2.0)))
        if oracle == "skeleton" or oracle == "2D + skeleton":
            model = _skeleton_model(base, _bones(h.gt))
        r = fit_unsupervised([HandObservation(side, kp, h.confidence, can)], intr, model, c)[0]
        if not r.ok:
            continue
        j, g = r.joints, h.gt
        rel.append(np.linalg.norm((j - j[9]) - (g - g[9]), axis=1).mean())
        cs.append(np.linalg.norm(j - g, axis=1).mean())
        root.append(np.linalg.norm(j[9] - g[9]))
        rad.append(np.linalg.norm(j[9]) - np.linalg.norm(g[9]))
    mm = lambda v, f=np.mean: round(1e3 * float(f(v)), 1) if v else None  # noqa: E731
    return {
        "input": source,
        "oracle": oracle or "-",
        "fitted": len(cs),
        "rel_mpjpe_mm": mm(rel),
        "cs_mpjpe_mm": mm(cs),
        "cs_mpjpe_median_mm": mm(cs, np.median),
        "root_mm": mm(root),
        "radial_bias_mm": mm(rad),
    }


ROWS = (
    [(s, "") for s in SOURCES]
    + [(s, o) for o in ("size", "skeleton") for s in SOURCES]
    + [(s, o) for o in ("2D", "2D + skeleton") for s in ("mediapipe", "gt")]
)


def run(args: argparse.Namespace) -> int:
    import torch

    torch.set_num_threads(1)
    hands, tried = collect(args.data, args.every)
    mp_rel = [
        np.linalg.norm((h.world - h.world[9]) - (h.gt - h.gt[9]), axis=1).mean() for h in hands
    ]
    mp_mm = round(1e3 * float(np.mean(mp_rel)), 1) if mp_rel else None
    out = {
        "data": args.data,
        "hands": tried,
        "found": len(hands),
        "mediapipe_world_rel_mpjpe_mm": mp_mm,
        "rows": [_row(hands, s, o) for s, o in ROWS],
    }
    if args.json:
        print(json.dumps(out))
        return 0
    print(
        f"{out['found']} of {tried} hands found by MediaPipe; its world landmarks alone: "
        f"root-relative MPJPE {out['mediapipe_world_rel_mpjpe_mm']} mm"
    )
    print(
        "| 3D input | oracle | root-relative MPJPE | cs MPJPE mean / median | root | "
        "radial bias |"
    )
    print("|---|---|---|---|---|---|")
    for r in out["rows"]:
        print(
            f"| {r['input']} | {r['oracle']} | {r['rel_mpjpe_mm']} | {r['cs_mpjpe_mm']} / "
            f"{r['cs_mpjpe_median_mm']} | {r['root_mm']} | {r['radial_bias_mm']} |"
        )
    return 0
