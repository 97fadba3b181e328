# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Run the four pipeline stages in-process on a bag's images (no ROS), for evaluation and benches.

``run_pipeline_on_bag`` calls the core stages directly, as the nodes do: segmentation -> 2D pose ->
3D canonical (from the 2D keypoints mapped into the 56x56 heatmap frame) -> ManoFit tracking. In
``isolated`` mode each stage gets the ground truth of the stages before it instead (the paper's
"stage1 ground truth" study): 2D pose from the GT boxes/masks, 3D canonical from the GT 2D
keypoints, ManoFit from GT 2D + GT canonical joints.

A stage whose module or weights are unavailable is skipped with a note (its metrics are then not
evaluated), so one missing piece does not stop the others.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import BagError, Ego2HandsError
from ..core.types import CameraIntrinsics, HandPose2D, HandSide

if TYPE_CHECKING:
    from ..core.canonical3d import Canonical3DConfig
    from ..core.manofit import ManoFitConfig
    from ..core.pose2d import Pose2DConfig
    from ..core.segmentation import SegmentationConfig
from .bag_eval import (
    CAMERA_INFO_TOPIC,
    DEPTH_TOPIC,
    GT_TOPICS,
    IMAGE_TOPIC,
    SequenceData,
    open_bag,
    read_sequence,
)

STAGES = ("segmentation", "poses2d", "canonical3d", "tracks")


@dataclass
class PipelineRun:
    """What :func:`run_pipeline_on_bag` returns: predictions plus per-stage timings and notes."""

    predictions: SequenceData
    frames: int = 0
    timings_ms: dict[str, list[float]] = field(default_factory=lambda: {s: [] for s in STAGES})
    notes: list[str] = field(default_factory=list)

    def median_ms(self) -> dict[str, float | None]:
        return {k: (float(np.median(v)) if v else None) for k, v in self.timings_ms.items()}


def _try(stage: str, notes: list[str], fn):
    try:
        return fn()
    except (ImportError, Ego2HandsError, OSError) as err:
        notes.append(f"{stage}: not run ({type(err).__name__}: {err})")
        return None


def run_pipeline_on_bag(
    bag: str | Path,
    seg_config: SegmentationConfig | None = None,
    pose_config: Pose2DConfig | None = None,
    canonical_config: Canonical3DConfig | None = None,
    fit_config: ManoFitConfig | None = None,
    *,
    isolated: bool = False,
    gt: SequenceData | None = None,
    max_frames: int | None = None,
    progress: bool = True,
    name: str | None = None,
    depth: bool = False,
) -> PipelineRun:
    """Run the pipeline on the images of ``bag`` and collect its outputs as predictions.

    Parameters
    ----------
    bag
        rosbag2 directory or .mcap with /camera/image_raw (and /camera/camera_info; without it the
        intrinsics are estimated with a 60 degree horizontal field of view).
    seg_config, pose_config, canonical_config, fit_config
        SegmentationConfig, Pose2DConfig, Canonical3DConfig, ManoFitConfig (None: each stage's
        defaults).
    isolated
        feed each stage the ground truth of the earlier stages (needs the GT topics).
    gt
        the bag's ground truth if already read (isolated mode reads it otherwise).
    max_frames
        stop after this many images.
    progress
        show a tqdm bar.
    name
        the sequence name (default: the bag's file name without ``.mcap``).
    depth
        give ManoFit the aligned depth of ``/camera/depth/image_raw`` (matched by stamp; a frame
        without a usable depth image is fitted from the colour image alone, with a note).

    Returns
    -------
    PipelineRun
        its ``predictions`` go to :func:`..bag_eval.match_sequence`.

    """
    from .. import msgconv

    reader = open_bag(bag)
    if IMAGE_TOPIC not in reader.topics or reader.topics[IMAGE_TOPIC].count == 0:
        raise BagError(f"{bag} has no {IMAGE_TOPIC} messages: nothing to run the pipeline on")
    name = name or Path(bag).name.removesuffix(".mcap")
    run = PipelineRun(SequenceData(name))
    notes = run.notes
    pred = run.predictions
    if isolated and gt is None:
        gt = read_sequence(bag, GT_TOPICS, name=name, with_masks=True, reader=reader)
    elif (
        isolated
        and gt.detections
        and all(d.mask is None for ds in gt.detections.values() for d in ds)
    ):
        gt = read_sequence(bag, GT_TOPICS, name=name, with_masks=True, reader=reader)

    seg = pose = canon = tracker = None
    if not isolated:
        seg = _try("segmentation", notes, lambda: _make_segmenter(seg_config))
    pose = _try("poses2d", notes, lambda: _make_pose(pose_config))
    canon = _try("canonical3d", notes, lambda: _make_canonical(canonical_config))
    if isolated:
        # ground-truth keypoints follow the model's own skeleton, not MediaPipe's convention
        fit_config = _model_skeleton(fit_config)
    tracker = _try("tracks", notes, lambda: _make_tracker(fit_config))
    for stage, obj in (
        ("segmentation", seg),
        ("poses2d", pose),
        ("canonical3d", canon),
        ("tracks", tracker),
    ):
        if obj is not None:
            pred.present.add(stage)
    if isolated:
        notes.append("isolated mode: each stage fed the ground truth of the earlier stages")

    total = reader.topics[IMAGE_TOPIC].count
    if max_frames is not None:
        total = min(total, int(max_frames))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, desc=f"pipeline {name}", unit="frame", leave=False)
    intr = gt.intrinsics if gt is not None else None
    if intr is None and CAMERA_INFO_TOPIC in reader.topics:
        for _, msg in reader.decoded(
            topics=[CAMERA_INFO_TOPIC]
        ):  # the first CameraInfo (static camera)
            intr = _try("camera_info", notes, lambda: msgconv.camera_info_to_intrinsics(msg))
            break
    if depth and (DEPTH_TOPIC not in reader.topics or reader.topics[DEPTH_TOPIC].count == 0):
        raise BagError(
            f"{bag} has no {DEPTH_TOPIC} messages: write an RGB-D bag with `ego2hands "
            "synth bag --depth` or evaluate without depth"
        )
    try:
        for msg, depth_msg in _frames(reader, depth):
            if run.frames >= total:
                break
            stamp = msgconv.stamp_ns(msg.header)
            depth_m = _depth_of(depth_msg, msg, notes) if depth else None
            try:
                image = msgconv.image_to_array(msg)
            except Ego2HandsError as err:
                notes.append(f"image at {stamp} skipped: {err}")
                continue
            if image.ndim == 2:
                image = np.repeat(image[..., None], 3, axis=2)
            if intr is None:
                intr = CameraIntrinsics.estimate(image.shape[1], image.shape[0])
                notes.append("no usable camera_info: intrinsics estimated (60 deg HFoV)")
            _run_frame(
                run,
                stamp,
                image,
                intr,
                seg,
                pose,
                canon,
                tracker,
                gt if isolated else None,
                depth_m,
            )
            run.frames += 1
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        for obj in (seg, pose):
            if obj is not None and hasattr(obj, "close"):
                obj.close()
    pred.intrinsics = intr
    pred.notes.extend(notes)
    return run


def _frames(reader, depth: bool):
    """(image message, depth message or None) per image, in order; depth matched by exact stamp."""
    from .. import msgconv

    if not depth:
        for _, msg in reader.decoded(topics=[IMAGE_TOPIC]):
            yield msg, None
        return
    images: dict[int, object] = {}
    depths: dict[int, object] = {}
    for raw, msg in reader.decoded(topics=[IMAGE_TOPIC, DEPTH_TOPIC]):
        stamp = msgconv.stamp_ns(msg.header)
        (images if raw.topic == IMAGE_TOPIC else depths)[stamp] = msg
        for s in sorted(set(images) & set(depths)):
            yield images.pop(s), depths.pop(s)
        while len(images) > 2:  # no depth came with this image: fit it from colour alone
            s = min(images)
            yield images.pop(s), None
        while len(depths) > 2:
            depths.pop(min(depths))
    for s in sorted(images):
        yield images[s], None


def _depth_of(depth_msg, image_msg, notes: list[str]) -> np.ndarray | None:
    """Find the aligned depth in metres, or None (noted) when missing or unusable here."""
    from .. import msgconv

    why = None
    if depth_msg is None:
        why = "no depth image with the same stamp"
    else:
        try:
            d = msgconv.depth_image_to_metres(depth_msg)
        except Ego2HandsError as err:
            why = str(err)
        else:
            if d.shape != (int(image_msg.height), int(image_msg.width)):
                why = (
                    f"depth {d.shape[1]}x{d.shape[0]} is not the colour image's "
                    f"{image_msg.width}x{image_msg.height} (depth must be registered to it)"
                )
    if why is None:
        return d
    note = f"depth dropped, frame fitted from colour alone: {why}"
    if note not in notes:
        notes.append(note)
    return None


def _make_segmenter(cfg):
    from ..core.segmentation import SegmentationConfig, create_segmenter

    return create_segmenter(cfg if cfg is not None else SegmentationConfig())


def _make_pose(cfg):
    from ..core.pose2d import Pose2DConfig, create_pose_estimator

    return create_pose_estimator(cfg if cfg is not None else Pose2DConfig())


def _make_canonical(cfg):
    from ..core.canonical3d import Canonical3DConfig, Canonical3DEstimator

    return Canonical3DEstimator(cfg if cfg is not None else Canonical3DConfig())


def _model_skeleton(cfg):
    """``cfg`` (or the default) with ``joint_offsets`` 'mediapipe' turned to 'none'."""
    from dataclasses import replace

    from ..core.manofit import ManoFitConfig

    cfg = cfg if cfg is not None else ManoFitConfig()
    return replace(cfg, joint_offsets="none") if cfg.joint_offsets == "mediapipe" else cfg


def _make_tracker(cfg):
    from ..core.manofit import HandTracker  # being written alongside; ImportError -> stage skipped

    return HandTracker(config=cfg) if cfg is not None else HandTracker()


def _timed(run: PipelineRun, stage: str, fn, default=None):
    """Run one stage call, timing it; a typed error skips that call (noted once per message)."""
    t0 = time.perf_counter()
    try:
        out = fn()
    except Ego2HandsError as err:
        msg = f"{stage}: a call failed and its hands count as missed ({type(err).__name__}: {err})"
        if msg not in run.notes:
            run.notes.append(msg)
        return default
    run.timings_ms[stage].append((time.perf_counter() - t0) * 1e3)
    return out


def _run_frame(
    run: PipelineRun,
    stamp: int,
    image: np.ndarray,
    intr: CameraIntrinsics,
    seg,
    pose,
    canon,
    tracker,
    gt: SequenceData | None,
    depth_m: np.ndarray | None = None,
) -> None:
    pred = run.predictions
    # Stage 1
    if gt is not None:
        dets = list(gt.detections.get(stamp, []))
    elif seg is not None:
        dets = _timed(run, "segmentation", lambda: seg(image, stamp), [])
        pred.detections[stamp] = dets
    else:
        dets = []
    # Stage 2
    poses: list[HandPose2D] = []
    if pose is not None:
        poses = _timed(run, "poses2d", lambda: pose(image, dets), []) if dets else []
        pred.keypoints_2d[stamp] = {}
        for p in poses:
            pred.keypoints_2d[stamp].setdefault(HandSide(p.side), (p.keypoints, p.confidence))
    # Inputs of stages 3 and 4: predictions, or the ground truth in isolated mode.
    if gt is not None:
        hands2d = [
            HandPose2D(side, np.asarray(kp, float), np.asarray(vis, float))
            for side, (kp, vis) in gt.keypoints_2d.get(stamp, {}).items()
            if np.any(np.asarray(vis) > 0)
        ]
    else:
        hands2d = list(poses)
    # Stage 3 (the node's code path: core.canonical3d.poses.predict_canonical, rays from K)
    canon_out: dict[HandSide, np.ndarray] = {}
    if canon is not None:
        from ..core.canonical3d.poses import predict_canonical

        for hp in hands2d:
            out = _timed(run, "canonical3d", lambda: predict_canonical(canon, [hp], intr))
            if out:
                canon_out[HandSide(hp.side)] = np.asarray(out[0].joints, float)
        pred.canonical[stamp] = dict(canon_out)
    # Stage 4
    if tracker is not None:
        from ..core.manofit import HandObservation
        from ..core.manofit.depth import sample_depth

        can_in = gt.canonical.get(stamp, {}) if gt is not None else canon_out
        obs = [
            HandObservation.from_pose2d(
                hp,
                can_in.get(HandSide(hp.side)),
                depth_samples=(
                    None
                    if depth_m is None
                    else sample_depth(depth_m, hp.keypoints, np.asarray(hp.confidence) > 0)
                ),
            )
            for hp in hands2d
        ]
        results = _timed(run, "tracks", lambda: tracker.update(obs, intr, stamp), [])
        pred.joints[stamp] = {}
        for r in results:
            if getattr(r, "ok", True) and str(getattr(r, "state", "")) != "failed":
                pred.joints[stamp].setdefault(HandSide(r.side), np.asarray(r.joints, float))


__all__ = ["PipelineRun", "STAGES", "run_pipeline_on_bag"]
