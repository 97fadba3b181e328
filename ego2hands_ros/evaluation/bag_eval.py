# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Read ground truth and predictions from bags and match them hand by hand.

A bag is one sequence. Ground truth comes from the ``/hands/gt/*`` topics that ``ego2hands synth
bag`` writes, predictions from the pipeline's output topics (recorded into the same bag or another
one) or from :func:`~ego2hands_ros.evaluation.offline.run_pipeline_on_bag`. Hands are matched by
header stamp (exact nanoseconds) and side (one left and one right hand per frame at most).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import BagError, Ego2HandsError
from ..core.metrics.pose_eval import (
    ROOT,
    EvalThresholds,
    SequenceErrors,
    errors_2d,
    errors_3d_canonical,
    global_errors_cm,
    root_errors,
)
from ..core.types import CameraIntrinsics, HandDetection, HandSide

if TYPE_CHECKING:
    from ..bags.reader import BagReader


@dataclass(frozen=True)
class StageTopics:
    """The four per-stage hand topics of one source (ground truth or predictions)."""

    segmentation: str
    poses2d: str
    canonical3d: str
    tracks: str

    def names(self) -> tuple[str, str, str, str]:
        """Return the four topic names in stage order."""
        return (self.segmentation, self.poses2d, self.canonical3d, self.tracks)


GT_TOPICS = StageTopics(
    "/hands/gt/segmentation", "/hands/gt/poses2d", "/hands/gt/canonical3d", "/hands/gt/tracks"
)
PRED_TOPICS = StageTopics(
    "/hands/segmentation", "/hands/poses2d", "/hands/canonical3d", "/hands/tracks"
)
#: the message type each stage topic (and the CameraInfo topic) must have
STAGE_TYPES = {
    "segmentation": "ego2hands_msgs/msg/HandSegmentation",
    "poses2d": "ego2hands_msgs/msg/HandPoses2D",
    "canonical3d": "ego2hands_msgs/msg/HandPoses3DCanonical",
    "tracks": "ego2hands_msgs/msg/HandTracks",
    "camera_info": "sensor_msgs/msg/CameraInfo",
}
IMAGE_TOPIC = "/camera/image_raw"
CAMERA_INFO_TOPIC = "/camera/camera_info"
DEPTH_TOPIC = "/camera/depth/image_raw"  # aligned depth (16UC1 mm / 32FC1 m) of RGB-D bags

PerSide = dict  # HandSide -> value


@dataclass
class SequenceData:
    """Per-frame, per-side hand data of one source (GT or predictions) of one sequence.

    Every map is ``stamp_ns -> {HandSide: value}``; a missing side is a missing hand. Predictions
    that could not be decoded (NaN/inf values) are kept as NaN arrays, so they count as wrong.
    """

    name: str
    detections: dict[int, list[HandDetection]] = field(default_factory=dict)
    keypoints_2d: dict[int, PerSide] = field(
        default_factory=dict
    )  # (kp (21, 2) px, confidence (21,))
    canonical: dict[int, PerSide] = field(default_factory=dict)  # (21, 3) key-bone units
    joints: dict[int, PerSide] = field(default_factory=dict)  # (21, 3) metres, camera frame
    present: set[str] = field(
        default_factory=set
    )  # stages with a topic: 'segmentation', 'poses2d', ...
    intrinsics: CameraIntrinsics | None = None
    notes: list[str] = field(default_factory=list)

    def stamps(self) -> set[int]:
        return (
            set(self.detections) | set(self.keypoints_2d) | set(self.canonical) | set(self.joints)
        )


def open_bag(path: str | Path) -> BagReader:
    """Open a :class:`BagReader`, with a BagError naming the path if it is missing."""
    from ..bags.reader import BagReader

    p = Path(path)
    if not p.exists():
        raise BagError(f"bag {p} does not exist (give a rosbag2 directory or a .mcap file)")
    return BagReader(p)


def has_any(reader: BagReader, topics: StageTopics) -> bool:
    """Tell whether any of ``topics`` has messages in the bag."""
    return any(t in reader.topics and reader.topics[t].count > 0 for t in topics.names())


def _decode_each(msg, decode, what: str, notes: list[str]):
    """Decode hand by hand so one bad hand (NaN) does not lose the others.

    Yields (side, value | None).
    """
    from ..core.errors import InputError
    from ..msgconv import side_from_msg

    for h in msg.hands:
        try:
            side = side_from_msg(h.side)
        except InputError as err:
            notes.append(f"{what}: a hand with an invalid side was skipped ({err})")
            continue
        try:
            items = decode(SimpleNamespace(header=msg.header, hands=[h]))
        except InputError as err:
            notes.append(
                f"{what}: {side.name.lower()} hand not decodable ({err}); counted as wrong"
            )
            yield side, None
            continue
        yield side, items[0]


def _put(table: dict, stamp: int, side: HandSide, value, what: str, notes: list[str]) -> None:
    row = table.setdefault(stamp, {})
    if side in row:
        notes.append(
            f"{what}: two {side.name.lower()} hands at stamp {stamp}; the first one is kept"
        )
        return
    row[side] = value


def read_sequence(
    path: str | Path,
    topics: StageTopics,
    name: str | None = None,
    with_masks: bool = False,
    reader: BagReader | None = None,
) -> SequenceData:
    """Read one source's hand topics of a bag into a :class:`SequenceData`."""
    from .. import msgconv

    reader = reader or open_bag(path)
    data = SequenceData(name or Path(path).name.removesuffix(".mcap"))
    wanted = [t for t in topics.names() if t in reader.topics]
    stage_of = dict(zip(topics.names(), ("segmentation", "poses2d", "canonical3d", "tracks")))
    for t in wanted + [CAMERA_INFO_TOPIC]:
        want = STAGE_TYPES.get(stage_of.get(t, "camera_info"))
        if t in reader.topics and reader.topics[t].msgtype != want:
            raise BagError(
                f"{path}: topic {t} has type {reader.topics[t].msgtype!r}, " f"expected {want}"
            )
    data.present = {stage_of[t] for t in wanted if reader.topics[t].count > 0}
    if CAMERA_INFO_TOPIC in reader.topics:
        wanted.append(CAMERA_INFO_TOPIC)
    nan2 = np.full((21, 2), np.nan)
    nan3 = np.full((21, 3), np.nan)
    for raw, msg in reader.decoded(topics=wanted):
        if raw.topic == CAMERA_INFO_TOPIC:
            if data.intrinsics is None:
                try:
                    data.intrinsics = msgconv.camera_info_to_intrinsics(msg)
                except Ego2HandsError as err:
                    data.notes.append(f"camera_info ignored: {err}")
            continue
        stamp = msgconv.stamp_ns(msg.header)
        stage = stage_of[raw.topic]
        if stage == "segmentation":
            try:
                data.detections[stamp] = msgconv.segmentation_from_msg(msg, with_masks=with_masks)
            except Ego2HandsError as err:
                data.notes.append(f"{raw.topic} at {stamp}: {err}; its detections are ignored")
                data.detections[stamp] = []
        elif stage == "poses2d":
            data.keypoints_2d.setdefault(stamp, {})
            for side, p in _decode_each(msg, msgconv.poses2d_from_msg, raw.topic, data.notes):
                v = (nan2, np.ones(21)) if p is None else (p.keypoints, p.confidence)
                _put(data.keypoints_2d, stamp, side, v, raw.topic, data.notes)
        elif stage == "canonical3d":
            data.canonical.setdefault(stamp, {})
            for side, c in _decode_each(msg, msgconv.canonical_from_msg, raw.topic, data.notes):
                _put(
                    data.canonical,
                    stamp,
                    side,
                    nan3 if c is None else c.joints,
                    raw.topic,
                    data.notes,
                )
        else:
            data.joints.setdefault(stamp, {})
            for t in msgconv.tracks_from_msg(msg):
                if (
                    t.state == "failed"
                ):  # a failed fit publishes no usable joints: the hand is missed
                    continue
                _put(data.joints, stamp, t.side, t.joints, raw.topic, data.notes)
    return data


def _check_overlap(gt: SequenceData, pred: SequenceData) -> None:
    ps, gs = pred.stamps(), gt.stamps()
    if not ps:
        raise BagError(
            f"{pred.name}: no predictions (none of {', '.join(PRED_TOPICS.names())} has messages)"
        )
    if not ps & gs:
        raise BagError(
            f"{pred.name}: no prediction stamp matches a ground-truth stamp of {gt.name} "
            f"(GT {min(gs)}..{max(gs)} ns, predictions {min(ps)}..{max(ps)} ns); predictions must "
            "carry the header stamp of the image they came from"
        )


def match_sequence(gt: SequenceData, pred: SequenceData) -> SequenceErrors:
    """Match predictions to ground truth by stamp and side; a GT hand with no prediction is missed.

    Returns the raw errors of every stage present in both sources (see
    :mod:`..core.metrics.pose_eval`).
    """
    _check_overlap(gt, pred)
    se = SequenceErrors(gt.name, frames=len(gt.stamps()), notes=list(gt.notes) + list(pred.notes))
    stamps = sorted(gt.stamps())
    nan2, nan3 = np.full((21, 2), np.nan), np.full((21, 3), np.nan)

    def both(stage: str) -> bool:
        if stage not in gt.present:
            se.notes.append(f"{stage}: no ground truth in {gt.name}; not evaluated")
            return False
        if stage not in pred.present:
            se.notes.append(f"{stage}: no predictions; not evaluated")
            return False
        return True

    # The GT hands that count: those with a visible keypoint when 2D GT exists (a hand wholly out
    # of view is not scored in any stage, as the paper does not estimate hands outside the view).
    scored = {s: _gt_hands(gt, s) for s in stamps}
    if both("poses2d"):
        g, v, p = [], [], []
        for s in stamps:
            for side, (kp, vis) in gt.keypoints_2d.get(s, {}).items():
                if not np.any(np.asarray(vis) > 0):
                    continue  # a GT hand wholly out of view
                g.append(kp)
                v.append(np.asarray(vis) > 0)
                got = pred.keypoints_2d.get(s, {}).get(side)
                p.append(nan2 if got is None else got[0])
        if g:
            se.errors_2d = errors_2d(np.stack(p), np.stack(g), np.stack(v))
    if both("canonical3d"):
        g, p = [], []
        for s in stamps:
            for side, j in gt.canonical.get(s, {}).items():
                if side not in scored[s]:
                    continue
                g.append(j)
                got = pred.canonical.get(s, {}).get(side)
                p.append(nan3 if got is None else got)
        if g:
            se.errors_3d = errors_3d_canonical(np.stack(p), np.stack(g))
    if both("tracks"):
        g, p = [], []
        for s in stamps:
            for side, j in gt.joints.get(s, {}).items():
                if side not in scored[s]:
                    continue
                g.append(j)
                got = pred.joints.get(s, {}).get(side)
                p.append(nan3 if got is None else got)
        if g:
            gj, pj = np.stack(g), np.stack(p)
            se.root_angle, se.root_radius = root_errors(pj[:, ROOT], gj[:, ROOT])
            se.global_cm = global_errors_cm(pj, gj)
    for s in stamps:
        se.gt_hands += len(scored[s])
        se.detected_hands += len(scored[s] & _pred_hands(pred, s))
    return se


def _gt_hands(gt: SequenceData, stamp: int) -> set[HandSide]:
    """Select the GT hands of a frame: visible in 2D if 2D GT exists, else any stage's GT hand."""
    if "poses2d" in gt.present:
        return {
            s
            for s, (_, vis) in gt.keypoints_2d.get(stamp, {}).items()
            if np.any(np.asarray(vis) > 0)
        }
    out: set[HandSide] = set()
    for table in (gt.canonical, gt.joints):
        out |= set(table.get(stamp, {}))
    out |= {HandSide(d.side) for d in gt.detections.get(stamp, [])}
    return out


def _pred_hands(pred: SequenceData, stamp: int) -> set[HandSide]:
    """Select the predicted hands of a frame from the earliest stage that was recorded."""
    if "segmentation" in pred.present:
        return {HandSide(d.side) for d in pred.detections.get(stamp, [])}
    for stage, table in (
        ("poses2d", pred.keypoints_2d),
        ("canonical3d", pred.canonical),
        ("tracks", pred.joints),
    ):
        if stage in pred.present:
            return set(table.get(stamp, {}))
    return set()


def evaluate_bag(
    gt_bag: str | Path,
    pred: SequenceData | str | Path | None = None,
    name: str | None = None,
) -> SequenceErrors:
    """Errors of one sequence: GT from ``gt_bag``.

    Predictions come from a SequenceData, another bag, or ``gt_bag`` itself.
    """
    reader = open_bag(gt_bag)
    require_ground_truth(reader, gt_bag)
    gt = read_sequence(gt_bag, GT_TOPICS, name=name, reader=reader)
    if pred is None:
        if not has_any(reader, PRED_TOPICS):
            raise BagError(
                f"{gt_bag} holds no prediction topics ({', '.join(PRED_TOPICS.names())}); give "
                "--pred "
                "or let the command run the pipeline offline"
            )
        pred = read_sequence(gt_bag, PRED_TOPICS, name=gt.name, reader=reader)
    elif not isinstance(pred, SequenceData):
        pr = open_bag(pred)
        if not has_any(pr, PRED_TOPICS):
            raise BagError(
                f"prediction bag {pred} holds none of the prediction topics "
                f"{', '.join(PRED_TOPICS.names())}"
            )
        pred = read_sequence(pred, PRED_TOPICS, name=gt.name, reader=pr)
    return match_sequence(gt, pred)


def require_ground_truth(reader: BagReader, path: str | Path) -> None:
    """Raise a BagError naming the missing GT topics when a bag has no hand ground truth at all."""
    pose_gt = (GT_TOPICS.poses2d, GT_TOPICS.canonical3d, GT_TOPICS.tracks)
    if not any(t in reader.topics and reader.topics[t].count > 0 for t in pose_gt):
        raise BagError(
            f"{path} has no ground-truth hand topics: missing {', '.join(pose_gt)} (write a bag "
            "with "
            "ground truth with `ego2hands synth bag`)"
        )


__all__ = [
    "CAMERA_INFO_TOPIC",
    "DEPTH_TOPIC",
    "GT_TOPICS",
    "IMAGE_TOPIC",
    "PRED_TOPICS",
    "EvalThresholds",
    "SequenceData",
    "StageTopics",
    "evaluate_bag",
    "has_any",
    "match_sequence",
    "open_bag",
    "read_sequence",
    "require_ground_truth",
]
