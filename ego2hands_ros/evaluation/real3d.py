# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands eval real3d``: the pipeline on real images with 3D ground truth, vs MediaPipe's 3D.

For every image of a set (:mod:`.real3d_data`), in process and without ROS:

1. the pipeline as the nodes run it with default backends: stage 1 (MediaPipe, IMAGE mode: every
   image searched from scratch), stage 2, stage 3 (all three sources from one network pass, see
   :mod:`~ego2hands_ros.core.canonical3d.world`) and ManoFit's tracker, reset before every image (a
   fresh track, so the fit is the one-image (re)appearance fit), with the image's own K; ManoFit
   runs once per stage-3 source and once without 3D input ("none"), on the same 2D keypoints;
2. MediaPipe's HandLandmarker alone (the same model, a separate instance), whose world landmarks
   are the baseline.

Predicted hands are matched to ground-truth hands in 2D (greedy on the mean keypoint error against
the projected GT joints, accepted below half the GT hand's size, as ``eval pose2d`` does). Metrics
(see :mod:`~ego2hands_ros.core.metrics.pose3d`): detection rate (matched / GT hands), side accuracy
(matched hands with a GT side), 2D error of stage 2; per method root-relative MPJPE and PA-MPJPE
(mm, middle-MCP centred), 3D PCK AUC over 0..1 key bone; for ManoFit also camera-space MPJPE, root
error and its angle and radius parts, and the size-oracle figures (the fit's joints scaled about
the camera centre, which keeps their projection: by the GT / fitted key-bone ratio, and by the best
factor).

Stage-3 output is unitless (key bone = 1); its mm figures scale it by the GT key bone (an oracle
scale, so they measure shape only). MediaPipe's world landmarks are in metres and are scored as
they are (``mediapipe``), and scaled to the GT key bone (``mediapipe_gt_scale``) for comparison
with stage 3.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from ..core.errors import Ego2HandsError
from ..core.joints import MIDDLE_MCP
from ..core.metrics import pose3d
from ..core.metrics.pck import auc, pck_curve
from ..core.types import CameraIntrinsics, HandPose2D, HandSide
from .real3d_data import Real3DHand, Real3DSet, load_real3d_set

if TYPE_CHECKING:
    from ..core.canonical3d import Canonical3DConfig
    from ..core.manofit import ManoFitConfig
    from ..core.segmentation import SegmentationConfig

#: ManoFit's 3D inputs compared in one run ('none': 2D keypoints only).
FIT_INPUTS = ("network", "mediapipe", "fused", "none")
MATCH_RADIUS = 0.5  # of the GT hand size (longer side of its projected keypoint box)
PCK_RANGES = {
    "canonical": (0.0, 1.0),
    "rr_mm": (0.0, 50.0),
    "cs_mm": (0.0, 100.0),
    "root_angle_deg": (0.0, 10.0),
    "root_radius_mm": (0.0, 100.0),
}


@dataclass
class HandRecord:
    """One GT hand and what each method predicted for it (None: not matched / not produced)."""

    set_name: str
    image: str
    gt: Real3DHand
    matched: bool = False
    side: HandSide | None = None
    keypoints: np.ndarray | None = None  # (21, 2) stage-2 keypoints
    confidence: np.ndarray | None = None  # (21,) stage-2 keypoint confidences
    world: np.ndarray | None = None  # (21, 3) m, stage 2's MediaPipe world landmarks (refined)
    depth: np.ndarray | None = None  # (21,) px, stage 2's MediaPipe image-landmark depth
    crop_ray: np.ndarray | None = None  # (3,) viewing ray through the hand crop's centre
    stage3: dict[str, np.ndarray] = field(default_factory=dict)  # source -> (21, 3) canonical
    stage3_used: dict[str, str] = field(default_factory=dict)  # source asked -> source given
    fits: dict[str, np.ndarray | None] = field(
        default_factory=dict
    )  # fit input -> (21, 3) m or None
    fit_sides: dict[str, HandSide] = field(default_factory=dict)  # fit input -> the tracker's side
    mp_matched: bool = False
    mp_side: HandSide | None = None
    mp_world: np.ndarray | None = None  # (21, 3) m, MediaPipe alone


@dataclass
class Real3DRun:
    """Records of one set plus what was dropped on the way."""

    name: str
    records: list[HandRecord]
    dropped: Counter
    images: int = 0
    notes: list[str] = field(default_factory=list)


def _match(gts: Sequence[Real3DHand], preds: Sequence[np.ndarray]) -> dict[int, int]:
    """{gt index: prediction index}, greedy on mean 2D error, within MATCH_RADIUS x GT size."""
    cands = sorted(
        (float(np.mean(np.linalg.norm(p - g.keypoints, axis=-1))), gi, pi)
        for gi, g in enumerate(gts)
        for pi, p in enumerate(preds)
    )
    out: dict[int, int] = {}
    used: set[int] = set()
    for err, gi, pi in cands:
        if gi in out or pi in used or not err < MATCH_RADIUS * gts[gi].size_px:
            continue
        out[gi] = pi
        used.add(pi)
    return out


class Real3DPipeline:
    """The default-backend pipeline plus MediaPipe alone, built once and reused image by image."""

    def __init__(
        self,
        canonical_config: Canonical3DConfig | None = None,
        fit_config: ManoFitConfig | None = None,
        fit_inputs: Sequence[str] = FIT_INPUTS,
        seg_config: SegmentationConfig | None = None,
    ) -> None:
        from ..core.canonical3d import Canonical3DConfig, Canonical3DEstimator
        from ..core.manofit import HandTracker, ManoFitConfig
        from ..core.mediapipe_hands import MediaPipeHands, MediaPipeHandsConfig
        from ..core.pose2d import Pose2DConfig, create_pose_estimator
        from ..core.segmentation import SegmentationConfig, create_segmenter

        self.canonical_config = canonical_config or Canonical3DConfig()
        self.fit_inputs = tuple(fit_inputs)
        self.seg = create_segmenter(seg_config or SegmentationConfig())
        self.pose = create_pose_estimator(Pose2DConfig())
        self.canon = Canonical3DEstimator(self.canonical_config)
        self.trackers = {
            k: HandTracker(config=fit_config or ManoFitConfig()) for k in self.fit_inputs
        }
        # the baseline: MediaPipe as it comes (IMAGE mode, palm-detector regions, no refinement)
        self.mediapipe = MediaPipeHands(MediaPipeHandsConfig(refine_passes=0))

    @property
    def default_source(self) -> str:
        return self.canonical_config.source

    def close(self) -> None:
        for obj in (self.seg, self.pose, self.mediapipe):
            obj.close()

    def __enter__(self) -> Real3DPipeline:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def run_image(
        self,
        image: np.ndarray,
        intr: CameraIntrinsics,
        gts: Sequence[Real3DHand],
        records: Sequence[HandRecord],
    ) -> None:
        """Fill ``records`` (one per GT hand of this image) from one image."""
        from ..core.canonical3d.poses import predict_canonical_sources
        from ..core.manofit import HandObservation

        dets = self.seg(image)
        poses: list[HandPose2D] = self.pose(image, dets) if dets else []
        sources = [s for s in self.fit_inputs if s != "none"]
        canon = predict_canonical_sources(self.canon, poses, intr, sources) if poses else {}
        fits: dict[str, list] = {}
        for k, tracker in self.trackers.items():
            tracker.reset()
            obs = [
                HandObservation.from_pose2d(p, None if k == "none" else canon[k][i])
                for i, p in enumerate(poses)
            ]
            fits[k] = tracker.update(obs, intr, 0) if obs else []
        for gi, pi in _match(gts, [p.keypoints for p in poses]).items():
            r = records[gi]
            r.matched, r.side, r.keypoints = (
                True,
                HandSide(poses[pi].side),
                np.asarray(poses[pi].keypoints),
            )
            r.confidence = np.asarray(poses[pi].confidence, float)
            if poses[pi].world_landmarks is not None:
                r.world = np.asarray(poses[pi].world_landmarks, float)
            if poses[pi].landmark_depth is not None:
                r.depth = np.asarray(poses[pi].landmark_depth, float)
            r.crop_ray = _crop_ray(poses[pi], intr)
            for s in sources:
                r.stage3[s] = np.asarray(canon[s][pi].joints, float)
                r.stage3_used[s] = canon[s][pi].source
            for k in self.fit_inputs:
                f = fits[k][pi]
                r.fits[k] = np.asarray(f.joints, float) if f.ok else None
                r.fit_sides[k] = HandSide(f.side)
        alone = self.mediapipe.detect(image)
        for gi, pi in _match(gts, [h.keypoints for h in alone]).items():
            r = records[gi]
            r.mp_matched, r.mp_side, r.mp_world = (
                True,
                alone[pi].side,
                np.asarray(alone[pi].world, float),
            )


def _crop_ray(pose: HandPose2D, intr: CameraIntrinsics) -> np.ndarray | None:
    from ..core.canonical3d.poses import heatmap_frame
    from ..core.geometry.crop import crop_centres

    try:
        return intr.rays(crop_centres(heatmap_frame(pose)[1][None]))[0]
    except Ego2HandsError:
        return None


def _read_rgb(path: Path) -> np.ndarray | None:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    return None if img is None else cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def run_set(
    data: Real3DSet | str | Path,
    pipeline: Real3DPipeline,
    every: int = 1,
    limit: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Real3DRun:
    """Run ``pipeline`` on every ``every``-th image of a set (at most ``limit`` images).

    An image that is missing or does not decode drops its hands (counted in ``dropped``); a stage
    that raises a typed error on an image counts that image's hands as missed, with a note.
    """
    s = data if isinstance(data, Real3DSet) else load_real3d_set(data)
    groups = list(s.by_image().items())[:: max(1, int(every))]
    if limit is not None:
        groups = groups[: max(0, int(limit))]
    run = Real3DRun(s.name, [], Counter(s.dropped))
    for n, (path, gts) in enumerate(groups):
        if progress:
            progress(n, len(groups))
        img = _read_rgb(path)
        if img is None:
            run.dropped["image missing or not decodable"] += len(gts)
            continue
        if any(
            g.intrinsics.width != img.shape[1] or g.intrinsics.height != img.shape[0] for g in gts
        ):
            run.dropped["image size differs from the annotation"] += len(gts)
            continue
        recs = [HandRecord(s.name, path.name, g) for g in gts]
        try:
            pipeline.run_image(img, gts[0].intrinsics, gts, recs)
        except Ego2HandsError as err:
            note = f"{path.name}: {type(err).__name__}: {err} (its hands count as missed)"
            run.notes.append(note)
            recs = [HandRecord(s.name, path.name, g) for g in gts]
        run.records.extend(recs)
        run.images += 1
    return run


# -------------------------------------------------------------------------------------------
# metrics
def _stat(v: np.ndarray) -> tuple[float | None, float | None]:
    v = np.asarray(v, float)
    v = v[np.isfinite(v)]
    return (float(v.mean()), float(np.median(v))) if v.size else (None, None)


def _put(out: dict, key: str, values: np.ndarray) -> None:
    out[key], out[f"{key}_median"] = _stat(values)


def score_joints(pred: np.ndarray, gt: np.ndarray, camera_space: bool) -> dict:
    """Summarise (N, 21, 3) predictions (metres) against GT.

    With ``camera_space``, the camera-space terms too.
    """
    out: dict = {"n": int(len(pred))}
    if len(pred) == 0:
        return out
    _put(out, "mpjpe_mm", pose3d.mpjpe_rr_mm(pred, gt))
    _put(out, "pa_mpjpe_mm", pose3d.pa_mpjpe_mm(pred, gt))
    out["auc_3d"] = auc(pose3d.canonical_errors(pred, gt), *PCK_RANGES["canonical"])
    out["per_joint_mm"] = [
        round(float(x), 2) for x in np.nanmean(pose3d.per_joint_rr_mm(pred, gt), 0)
    ]
    if camera_space:
        _put(out, "cs_mpjpe_mm", pose3d.cs_mpjpe_mm(pred, gt))
        dist, ang, rad = pose3d.root_error_mm(pred, gt)
        _put(out, "root_mm", dist)
        _put(out, "root_angle_deg", ang)
        _put(out, "root_radius_mm", rad)
        # size oracles: scaling about the camera centre keeps the projection (see pose3d)
        s_kb = pose3d.key_bone_length(gt) / pose3d.key_bone_length(pred)
        s_best = pose3d.best_scale_about_camera(pred, gt)
        _put(out, "cs_mpjpe_mm_gt_keybone", pose3d.cs_mpjpe_mm(pred * s_kb[:, None, None], gt))
        _put(out, "cs_mpjpe_mm_best_scale", pose3d.cs_mpjpe_mm(pred * s_best[:, None, None], gt))
        _put(out, "root_mm_best_scale", pose3d.root_error_mm(pred * s_best[:, None, None], gt)[0])
        out["scale_best_median"] = float(np.nanmedian(s_best))
        out["key_bone_ratio_median"] = float(np.nanmedian(1.0 / s_kb))
    return out


def size_error_2d(kp: np.ndarray, gt_kp: np.ndarray) -> float:
    """Log of the 2D keypoints' spread over the GT's (RMS distance to their centroid).

    ``exp`` of it is the factor by which the keypoints look too large; a fit that trusts them puts
    the hand that factor too near (the depth of a one-camera fit comes from the apparent size).
    """

    def spread(k: np.ndarray) -> float:
        k = np.asarray(k, float)
        return float(np.sqrt(np.mean(np.sum((k - k.mean(0)) ** 2, axis=1))))

    return float(np.log(spread(kp) / max(spread(gt_kp), 1e-9)))


def _method_arrays(
    records: Sequence[HandRecord], default_source: str
) -> dict[str, tuple[np.ndarray, np.ndarray, bool]]:
    """Collect {method: (pred (N, 21, 3) m, gt (N, 21, 3) m, camera_space)} over its hands."""
    out: dict[str, tuple[list, list, bool]] = {}

    def add(name: str, pred: np.ndarray, gt: np.ndarray, cs: bool) -> None:
        out.setdefault(name, ([], [], cs))
        out[name][0].append(pred)
        out[name][1].append(gt)

    for r in records:
        g = r.gt.joints
        kb = float(pose3d.key_bone_length(g)[0])
        if r.matched:
            for s, c in r.stage3.items():
                add(f"stage3/{s}", c * kb + g[MIDDLE_MCP], g, False)
            for k, j in r.fits.items():
                if j is not None:
                    add(f"manofit/{k}", j, g, True)
        if r.mp_matched and r.mp_world is not None:
            add("mediapipe", r.mp_world, g, False)
            add(
                "mediapipe_gt_scale",
                pose3d.canonical(r.mp_world)[0] * kb + g[MIDDLE_MCP],
                g,
                False,
            )
    return {k: (np.stack(p), np.stack(gt), cs) for k, (p, gt, cs) in out.items()}


def summarise(
    records: Sequence[HandRecord],
    default_source: str,
    dropped: Counter | None = None,
    images: int = 0,
) -> dict:
    """Build the JSON-ready result of a set (or pooled sets); headline keys: default ManoFit."""
    n = len(records)
    matched = [r for r in records if r.matched]
    sided = [r for r in matched if r.gt.side is not None]
    mp = [r for r in records if r.mp_matched]
    err2d = np.array(
        [np.mean(np.linalg.norm(r.keypoints - r.gt.keypoints, axis=-1)) for r in matched]
    )
    methods = {
        k: score_joints(p, g, cs)
        for k, (p, g, cs) in _method_arrays(records, default_source).items()
    }
    default = methods.get(f"manofit/{default_source}", {"n": 0})
    fit_failed = sum(1 for r in matched if r.fits.get(default_source, 0) is None)
    both = [
        r for r in records if r.matched and r.mp_matched and r.fits.get(default_source) is not None
    ]
    out: dict = {
        "gt_hands": n,
        "images": images,
        "dropped": dict(dropped or {}),
        "default_source": default_source,
        "detection_rate": len(matched) / n if n else None,
        # the pipeline's output side: ManoFit's tracker decides it (stage 2's where the fit failed)
        "side_accuracy": (
            sum(r.fit_sides.get(default_source, r.side) == r.gt.side for r in sided) / len(sided)
            if sided
            else None
        ),
        "side_accuracy_stage2": (
            sum(r.side == r.gt.side for r in sided) / len(sided) if sided else None
        ),
        "side_known": len(sided),
        "fit_failed": fit_failed,
    }
    _put(out, "error_2d_px", err2d)
    # apparent size of the 2D keypoints vs the projected GT's (the depth cue of a one-camera fit)
    size = np.array([size_error_2d(r.keypoints, r.gt.keypoints) for r in matched])
    out["size_2d_pct"] = float(size.mean() * 100) if size.size else None
    out["size_2d_pct_std"] = float(size.std() * 100) if size.size else None
    for key in (
        "mpjpe_mm",
        "pa_mpjpe_mm",
        "auc_3d",
        "cs_mpjpe_mm",
        "root_mm",
        "root_angle_deg",
        "root_radius_mm",
    ):
        out[key] = default.get(key)
        if f"{key}_median" in default:
            out[f"{key}_median"] = default[f"{key}_median"]
    mpm = methods.get("mediapipe", {})
    out["mediapipe_detection_rate"] = len(mp) / n if n else None
    out["mediapipe_side_accuracy"] = (
        (
            sum(r.mp_side == r.gt.side for r in mp if r.gt.side is not None)
            / max(1, sum(r.gt.side is not None for r in mp))
        )
        if mp
        else None
    )
    out["mediapipe_mpjpe_mm"] = mpm.get("mpjpe_mm")
    out["mediapipe_mpjpe_mm_median"] = mpm.get("mpjpe_mm_median")
    if both:
        g = np.stack([r.gt.joints for r in both])
        ours = pose3d.mpjpe_rr_mm(np.stack([r.fits[default_source] for r in both]), g).mean()
        theirs = pose3d.mpjpe_rr_mm(np.stack([r.mp_world for r in both]), g).mean()
        out["common_hands"] = len(both)
        out["mpjpe_ratio_vs_mediapipe"] = float(ours / theirs)
    out["methods"] = methods
    return out


def curves(records: Sequence[HandRecord], default_source: str) -> dict[str, dict[str, tuple]]:
    """{panel: {method: (thresholds, pck)}} for the PCK plots."""
    out: dict[str, dict[str, tuple]] = {k: {} for k in PCK_RANGES}
    for name, (p, g, cs) in _method_arrays(records, default_source).items():
        errs = {
            "canonical": pose3d.canonical_errors(p, g),
            "rr_mm": pose3d.per_joint_rr_mm(p, g)[:, pose3d.NON_ROOT],
        }
        if cs:
            errs["cs_mm"] = np.linalg.norm(p - g, axis=-1) * 1e3
            _, errs["root_angle_deg"], errs["root_radius_mm"] = pose3d.root_error_mm(p, g)
        for k, e in errs.items():
            t = np.linspace(*PCK_RANGES[k], 101)
            out[k][name] = (t, pck_curve(e, t), auc(e, *PCK_RANGES[k]))
    return out


def plot_pck(
    records: Sequence[HandRecord], default_source: str, out_dir: str | Path, title: str
) -> Path:
    """One PNG with the PCK panels of a set. Returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = {
        "canonical": "3D PCK, root-relative (key bones, shape only)",
        "rr_mm": "root-relative (mm)",
        "cs_mm": "camera-space joints (mm)",
        "root_angle_deg": "root direction (degrees)",
        "root_radius_mm": "root distance (mm)",
    }
    c = curves(records, default_source)
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5))
    for ax, key in zip(axes.flat, PCK_RANGES):
        for name, (t, y, a) in sorted(c[key].items()):
            ax.plot(
                t,
                y,
                lw=2.4 if name in (f"manofit/{default_source}", "mediapipe") else 1.1,
                label=f"{name} ({a:.3f})",
            )
        ax.set_title(labels[key], fontsize=10)
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes.flat[-1].axis("off")
    fig.suptitle(title)
    fig.tight_layout()
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    f = d / f"pck_real3d_{title.split()[0]}.png"
    fig.savefig(f, dpi=100)
    plt.close(fig)
    return f


__all__ = [
    "FIT_INPUTS",
    "HandRecord",
    "Real3DPipeline",
    "Real3DRun",
    "run_set",
    "score_joints",
    "size_error_2d",
    "summarise",
    "curves",
    "plot_pck",
]
