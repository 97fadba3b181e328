# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Tracking stability on footage without ground truth (``ego2hands eval video``).

Runs the four stages in-process (as the nodes do: MediaPipe in VIDEO mode, 2D pose, 3D canonical,
ManoFit tracking) on every frame of a video, GIF, image folder or bag, and measures what a
subscriber of ``hands/tracks`` sees: how many hands are tracked per frame, how often a hand changes
side or track id, how many ids were handed out, and how much the 3D wrist jitters. MediaPipe's own
detections on the same frames are the baseline. The tracker runs twice on the same stage-3 outputs,
with the smoothing on (the default) and off, so the jitter of both comes from one pass of the
networks.

Definitions (all per clip):

- *tracked hands* of a frame: published results with ``ok`` (measured or 'predicted').
- ``two_hand_fraction`` / ``mediapipe_two_hand_fraction``: frames with two tracked hands / two
  MediaPipe hands, over the frames from the first one where MediaPipe found both hands.
- ``side_swaps``: between consecutive frames, hands are paired by the image distance of their
  wrists (Hungarian assignment, pairs closer than a quarter of the image's shorter side); a pair
  whose side differs is a swap (a track changing side, or a hand handed to a track of the other
  side). The same for MediaPipe's labels gives ``mediapipe_side_swaps``. ``id_switches``: pairs
  whose track id differs.
- ``ms_per_frame`` / ``cpu_ms_per_frame``: medians per stage of the wall time and of the process's
  CPU time (all threads; steadier than wall time on a shared machine).
- ``jitter_mm``: RMS over all tracks of the 3D wrist's second difference
  ``|w[t] - (w[t-1] + w[t+1]) / 2|`` (a high-pass that ignores constant-velocity motion), on runs
  of three consecutive measured frames of one track; ``jitter_mm_unsmoothed`` with the smoothing
  off.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Iterator

import numpy as np

from ..core.errors import BagError, InputError
from ..core.types import CameraIntrinsics, HandSide

if TYPE_CHECKING:
    from ..core.manofit import ManoFitConfig

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".gif", ".m4v", ".mpg", ".mpeg")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"


@dataclass
class Frames:
    """A source of RGB frames: ``frames`` yields (stamp_ns, (H, W, 3) uint8 RGB)."""

    name: str
    kind: str  # 'video' | 'images' | 'bag' | 'recording'
    fps: float
    frames: Iterator[tuple[int, np.ndarray]]
    intrinsics: CameraIntrinsics | None = None  # from the bag's CameraInfo, if any
    notes: list[str] = field(default_factory=list)


def open_frames(path: str | Path, max_frames: int | None = None) -> Frames:
    """Open a video/GIF file, an image file or folder, or a bag (rosbag2 folder or .mcap).

    Raises InputError (a file that is not a decodable video or image, an empty folder) or BagError
    (a bag without image messages); frames of another size than the first raise InputError while
    iterating.
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p} does not exist (give a video, GIF, image folder or bag)")
    if p.is_dir() and not (p / "metadata.yaml").is_file() and not list(p.glob("*.mcap")):
        src = _image_folder(p)
    elif p.is_dir() or p.suffix.lower() == ".mcap":
        src = _bag_frames(p)
    elif p.suffix.lower() in IMAGE_SUFFIXES:
        src = _image_files([p], p.name)
    else:
        src = _video(p)
    src.frames = _checked(src.frames, src.name, max_frames)
    return src


def _checked(
    frames: Iterator[tuple[int, np.ndarray]], name: str, max_frames: int | None
) -> Iterator[tuple[int, np.ndarray]]:
    size = None
    for n, (stamp, img) in enumerate(frames):
        if max_frames is not None and n >= max_frames:
            return
        if size is None:
            size = img.shape[:2]
        elif img.shape[:2] != size:
            raise InputError(
                f"{name}: frame {n} is {img.shape[1]}x{img.shape[0]} but the first "
                f"frame was {size[1]}x{size[0]}: frames of changing size cannot be "
                f"tracked with one camera model (resize them first)"
            )
        yield stamp, img


def _video(p: Path) -> Frames:
    from ..bags.video import read_video

    video = read_video(p)
    period_ns = 1e9 / video.fps

    def gen() -> Iterator[tuple[int, np.ndarray]]:
        for n, frame in enumerate(video.frames):
            yield int(round(n * period_ns)), frame

    return Frames(p.name, "video", video.fps, gen(), notes=video.notes)


def _image_folder(p: Path) -> Frames:
    files = sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise InputError(f"{p}: no images ({', '.join(IMAGE_SUFFIXES)}) and no bag")
    return _image_files(files, p.name)


def _image_files(files: list[Path], name: str, fps: float = 30.0) -> Frames:
    import cv2

    def gen() -> Iterator[tuple[int, np.ndarray]]:
        for n, f in enumerate(files):
            img = cv2.imread(str(f), cv2.IMREAD_COLOR)
            if img is None:
                raise InputError(f"{f}: cannot decode image")
            yield int(round(n * 1e9 / fps)), np.ascontiguousarray(img[..., ::-1])

    return Frames(name, "images", fps, gen(), notes=[f"image files: stamps at {fps:g} fps"])


def _bag_frames(p: Path) -> Frames:
    from .. import msgconv
    from ..bags.reader import BagReader

    reader = BagReader(p)
    topics = {t: i for t, i in reader.topics.items() if i.msgtype in IMAGE_TYPES and i.count > 0}
    if not topics:
        raise BagError(
            f"{p} has no sensor_msgs/Image or CompressedImage messages: nothing to " f"track"
        )
    # the conventional camera topic first, then the one with most messages
    topic = min(topics, key=lambda t: (not t.startswith("/camera/image_raw"), -topics[t].count))
    intr = None
    notes = []
    infos = [t for t, i in reader.topics.items() if i.msgtype == CAMERA_INFO_TYPE and i.count > 0]
    if infos:
        for _, msg in reader.decoded(topics=infos[:1]):
            try:
                intr = msgconv.camera_info_to_intrinsics(msg)
            except Exception as err:  # a malformed CameraInfo: estimate instead, and say so
                notes.append(f"{infos[0]} unusable ({err}): intrinsics estimated")
            break
    dur = reader.duration_s
    fps = (topics[topic].count - 1) / dur if dur > 0 and topics[topic].count > 1 else 30.0

    def gen() -> Iterator[tuple[int, np.ndarray]]:
        for _, msg in reader.decoded(topics=[topic]):
            img = msgconv.any_image_to_array(msg)
            if img.ndim == 2:
                img = np.repeat(img[..., None], 3, axis=2)
            yield msgconv.stamp_ns(msg.header), img

    name = p.name.removesuffix(".mcap")
    return Frames(name, "bag", fps, gen(), intr, notes + [f"images from {topic}"])


@dataclass
class FrameRecord:
    """What one frame produced: MediaPipe's hands and the tracker's published hands."""

    stamp_ns: int
    mediapipe: list[tuple[HandSide, np.ndarray]]  # (label, (2,) wrist px)
    # side, id, state, wrist (3,) metres, wrist (2,) px
    tracked: list[tuple[HandSide, int, str, np.ndarray, np.ndarray]]
    ms: dict[str, float]  # wall time per stage
    cpu_ms: dict[str, float] = field(default_factory=dict)  # process CPU time per stage


@contextmanager
def _timed(stage: str, wall: dict[str, float], cpu: dict[str, float]) -> Iterator[None]:
    """Put the block's wall and process-CPU milliseconds in ``wall[stage]`` and ``cpu[stage]``."""
    t0, c0 = time.perf_counter(), time.process_time()
    yield
    wall[stage] = (time.perf_counter() - t0) * 1e3
    cpu[stage] = (time.process_time() - c0) * 1e3


@dataclass
class VideoReport:
    """Stability figures of one clip (see the module docstring for the definitions)."""

    source: str
    frames: int
    fps: float
    image_size: tuple[int, int]
    first_both_frame: int | None
    two_hand_fraction: float | None
    mediapipe_two_hand_fraction: float | None
    tracked_hands_fraction: dict[str, float]
    mediapipe_hands_fraction: dict[str, float]
    predicted_fraction: float
    side_swaps: int
    mediapipe_side_swaps: int
    id_switches: int
    track_ids: int
    jitter_mm: float | None
    jitter_mm_unsmoothed: float | None
    smoothing_latency_ms: dict[str, float]
    ms_per_frame: dict[str, float]
    cpu_ms_per_frame: dict[str, float]
    intrinsics: dict[str, float]
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


def run_video(
    path: str | Path,
    fit_config: ManoFitConfig | None = None,
    *,
    hfov_deg: float = 60.0,
    max_frames: int | None = None,
    progress: bool = False,
) -> VideoReport:
    """Track the hands of every frame of ``path`` and measure the stability figures."""
    from ..core.canonical3d import Canonical3DConfig, Canonical3DEstimator
    from ..core.canonical3d.poses import predict_canonical
    from ..core.manofit import HandObservation, HandTracker, ManoFitConfig
    from ..core.pose2d import Pose2DConfig, create_pose_estimator
    from ..core.segmentation import SegmentationConfig, create_segmenter

    cfg = fit_config if fit_config is not None else ManoFitConfig()
    src = open_frames(path, max_frames)
    seg = create_segmenter(SegmentationConfig())
    pose = create_pose_estimator(Pose2DConfig())
    canon = Canonical3DEstimator(Canonical3DConfig())
    trackers = {
        on: HandTracker(config=replace(cfg, smoothing=on))
        for on in (cfg.smoothing, not cfg.smoothing)
    }
    records: dict[bool, list[FrameRecord]] = {on: [] for on in trackers}
    intr = src.intrinsics
    size = None
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(desc=f"eval video {src.name}", unit="frame", leave=False)
    try:
        for stamp, img in src.frames:
            if intr is None:
                intr = CameraIntrinsics.estimate(img.shape[1], img.shape[0], hfov_deg)
                src.notes.append(
                    f"no CameraInfo: intrinsics estimated ({hfov_deg:g} deg "
                    f"horizontal field of view)"
                )
            if (intr.width, intr.height) != (img.shape[1], img.shape[0]):
                raise InputError(
                    f"{src.name}: CameraInfo is {intr.width}x{intr.height} but the "
                    f"images are {img.shape[1]}x{img.shape[0]}"
                )
            size = (img.shape[1], img.shape[0])
            ms: dict[str, float] = {}
            cpu: dict[str, float] = {}
            with _timed("segmentation", ms, cpu):
                dets = seg(img, stamp)
            with _timed("poses2d", ms, cpu):
                poses = pose(img, dets) if dets else []
            with _timed("canonical3d", ms, cpu):
                cans = predict_canonical(canon, poses, intr) if poses else []
            obs = [HandObservation.from_pose2d(p, c) for p, c in zip(poses, cans)]
            mp = [(HandSide(d.side), _wrist_px(d)) for d in dets]
            for on, tracker in trackers.items():
                tms, tcpu = dict(ms), dict(cpu)
                with _timed("tracks", tms, tcpu):
                    res = tracker.update(obs, intr, stamp)
                tracked = [
                    (
                        HandSide(r.side),
                        int(r.track_id),
                        r.state,
                        r.joints[0].copy(),
                        intr.project(r.joints[0]),
                    )
                    for r in res
                    if r.ok
                ]
                records[on].append(FrameRecord(stamp, mp, tracked, tms, tcpu))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        for obj in (seg, pose):
            obj.close()
    if not records[cfg.smoothing]:
        raise InputError(f"{src.name}: no frames")
    return _report(src, records[cfg.smoothing], records[not cfg.smoothing], cfg, intr, size)


def stability_from_recording(
    bag: str | Path, fit_config: ManoFitConfig | None = None
) -> VideoReport:
    """Compute the same figures from a recorded run (``hands/segmentation`` + ``hands/tracks``).

    Frames are the stamps with both a segmentation and a tracks message (what a subscriber of both
    received; frames a busy node dropped as stale are not counted, which a note says). The
    unsmoothed jitter is not available (the nodes ran once).
    """
    from .. import msgconv
    from ..bags.reader import BagReader
    from ..core.manofit import ManoFitConfig

    cfg = fit_config if fit_config is not None else ManoFitConfig()
    reader = BagReader(Path(bag))
    seg_t, trk_t = "/hands/segmentation", "/hands/tracks"
    for t in (seg_t, trk_t):
        if t not in reader.topics:
            raise BagError(f"{bag} has no {t} messages: not a recorded pipeline run")
    intr = None
    for _, msg in reader.decoded(topics=["/camera/camera_info"]):
        intr = msgconv.camera_info_to_intrinsics(msg)
        break
    seg = {}
    for _, msg in reader.decoded(topics=[seg_t]):
        seg[msgconv.stamp_ns(msg.header)] = [
            (HandSide(d.side), _wrist_px(d)) for d in msgconv.segmentation_from_msg(msg, False)
        ]
        if intr is None:
            intr = CameraIntrinsics.estimate(int(msg.width), int(msg.height))
    tracks = {
        msgconv.stamp_ns(msg.header): msgconv.tracks_from_msg(msg)
        for _, msg in reader.decoded(topics=[trk_t])
    }
    if not seg or intr is None:
        raise BagError(f"{bag}: no {seg_t} messages")
    recs = []
    for stamp in sorted(s for s in seg if s in tracks):
        res = [r for r in tracks[stamp] if r.ok]
        recs.append(
            FrameRecord(
                stamp,
                seg[stamp],
                [
                    (
                        HandSide(r.side),
                        int(r.track_id),
                        r.state,
                        r.joints[0].copy(),
                        intr.project(r.joints[0]),
                    )
                    for r in res
                    if r.joints[0, 2] > 0
                ],
                {},
            )
        )
    n_img = max((i.count for t, i in reader.topics.items() if i.msgtype in IMAGE_TYPES), default=0)
    dur = reader.duration_s
    src = Frames(
        Path(bag).name,
        "recording",
        (len(recs) - 1) / dur if dur > 0 else 0.0,
        iter(()),
        notes=[
            f"recorded run: {len(recs)} frames reached hands/tracks ({len(seg)} "
            f"reached stage 1"
            + (f", of {n_img} camera images" if n_img else "")
            + "); the others were dropped as stale by a busy node, not counted"
        ],
    )
    return _report(src, recs, [], cfg, intr, (intr.width, intr.height))


def _wrist_px(det) -> np.ndarray:
    if det.keypoints is not None:
        return np.asarray(det.keypoints[0], float)
    b = np.asarray(det.box, float)
    return np.array([(b[0] + b[2]) / 2, b[3]])


def _report(
    src: Frames,
    recs: list[FrameRecord],
    recs_other: list[FrameRecord],
    cfg,
    intr: CameraIntrinsics,
    size,
) -> VideoReport:
    from ..core.manofit.smoothing import one_euro_lag_s

    n = len(recs)
    n_mp = np.array([len(r.mediapipe) for r in recs])
    n_tr = np.array([len(r.tracked) for r in recs])
    both = np.flatnonzero(n_mp >= 2)
    first = int(both[0]) if len(both) else None
    hand_px = 0.25 * min(size) if size else 100.0

    def fractions(counts: np.ndarray) -> dict[str, float]:
        return {str(k): float(np.mean(np.minimum(counts, 2) == k)) for k in (0, 1, 2)}

    def pair_changes(seq: list[list[tuple]]) -> tuple[int, int]:
        """(side changes, id changes) between consecutive frames' wrist-paired (side, id, px)."""
        sides = ids = 0
        for a, b in zip(seq, seq[1:]):
            for i, j in _pairs([h[2] for h in a], [h[2] for h in b], hand_px):
                sides += a[i][0] != b[j][0]
                ids += a[i][1] != b[j][1]
        return sides, ids

    side_swaps, id_switches = pair_changes(
        [[(s, tid, px) for s, tid, _, _, px in r.tracked] for r in recs]
    )
    mp_swaps, _ = pair_changes([[(s, 0, px) for s, px in r.mediapipe] for r in recs])
    on = cfg.smoothing
    jit = {on: _jitter_mm(recs), not on: _jitter_mm(recs_other) if recs_other else None}

    def medians(get) -> dict[str, float]:
        out = {k: float(np.median([get(r)[k] for r in recs])) for k in get(recs[0])}
        if out:
            out["total"] = float(np.median([sum(get(r).values()) for r in recs]))
        return {k: round(v, 2) for k, v in out.items()}

    lat = {
        f"{v:g} m/s": 1e3 * one_euro_lag_s(v, cfg.smooth_min_cutoff_hz, cfg.smooth_beta_transl)
        for v in (0.0, 0.1, 0.3)
    }
    after = slice(first, None) if first is not None else slice(0, 0)
    return VideoReport(
        source=src.name,
        frames=n,
        fps=round(src.fps, 3),
        image_size=tuple(size or (0, 0)),
        first_both_frame=first,
        two_hand_fraction=_mean_or_none(n_tr[after] >= 2),
        mediapipe_two_hand_fraction=_mean_or_none(n_mp[after] >= 2),
        tracked_hands_fraction=fractions(n_tr),
        mediapipe_hands_fraction=fractions(n_mp),
        predicted_fraction=(
            float(np.mean([h[2] == "predicted" for r in recs for h in r.tracked]))
            if n_tr.sum()
            else 0.0
        ),
        side_swaps=int(side_swaps),
        mediapipe_side_swaps=int(mp_swaps),
        id_switches=int(id_switches),
        track_ids=len({h[1] for r in recs for h in r.tracked}),
        jitter_mm=jit[True],
        jitter_mm_unsmoothed=jit[False],
        smoothing_latency_ms=lat,
        ms_per_frame=medians(lambda r: r.ms),
        cpu_ms_per_frame=medians(lambda r: r.cpu_ms),
        intrinsics={"fx": intr.fx, "fy": intr.fy, "cx": intr.cx, "cy": intr.cy},
        notes=list(src.notes),
    )


def _mean_or_none(v: np.ndarray) -> float | None:
    return float(np.mean(v)) if len(v) else None


def _pairs(a: list[np.ndarray], b: list[np.ndarray], gate: float) -> list[tuple[int, int]]:
    """Index pairs of points of ``a`` and ``b`` (Hungarian on distances), closer than ``gate``."""
    if not a or not b:
        return []
    from scipy.optimize import linear_sum_assignment

    d = np.linalg.norm(np.asarray(a)[:, None] - np.asarray(b)[None], axis=-1)
    rows, cols = linear_sum_assignment(d)
    return [(int(i), int(j)) for i, j in zip(rows, cols) if d[i, j] < gate]


def _jitter_mm(recs: list[FrameRecord]) -> float | None:
    by_id: dict[int, list[tuple[int, np.ndarray]]] = {}
    for n, r in enumerate(recs):
        for _, tid, state, w, _ in r.tracked:
            if state != "predicted":
                by_id.setdefault(tid, []).append((n, w))
    res = []
    for seq in by_id.values():
        for (n0, a), (n1, b), (n2, c) in zip(seq, seq[1:], seq[2:]):
            if n1 == n0 + 1 and n2 == n1 + 1:
                res.append(float(np.linalg.norm(b - (a + c) / 2.0)) * 1e3)
    return float(np.sqrt(np.mean(np.square(res)))) if res else None


def format_report(r: VideoReport) -> str:
    """Summarise one clip in a short human-readable text."""

    def pct(v: float | None) -> str:
        return "-" if v is None else f"{100 * v:.1f} %"

    def mm(v: float | None) -> str:
        return "-" if v is None else f"{v:.1f} mm"

    lines = [
        f"{r.source}: {r.frames} frames {r.image_size[0]}x{r.image_size[1]} at {r.fps:g} fps",
        f"  both hands first found by MediaPipe at frame {r.first_both_frame}; two tracked hands "
        f"after that: {pct(r.two_hand_fraction)} "
        f"(MediaPipe alone: {pct(r.mediapipe_two_hand_fraction)})",
        "  frames with 0/1/2 tracked hands: "
        + " / ".join(pct(r.tracked_hands_fraction[k]) for k in ("0", "1", "2"))
        + "   MediaPipe: "
        + " / ".join(pct(r.mediapipe_hands_fraction[k]) for k in ("0", "1", "2")),
        f"  track ids: {r.track_ids}, id switches: {r.id_switches}, side swaps: {r.side_swaps} "
        f"(MediaPipe labels: {r.mediapipe_side_swaps}), predicted: {pct(r.predicted_fraction)} of "
        f"tracked hands",
        f"  3D wrist jitter: {mm(r.jitter_mm)} smoothed, {mm(r.jitter_mm_unsmoothed)} unsmoothed "
        "(smoothing lag "
        + ", ".join(f"{v:.0f} ms at {k}" for k, v in r.smoothing_latency_ms.items())
        + ")",
    ]
    if r.ms_per_frame:
        lines.append(
            "  ms per frame (median, wall / process CPU): "
            + ", ".join(
                f"{k} {v:.1f} / {r.cpu_ms_per_frame.get(k, float('nan')):.1f}"
                for k, v in r.ms_per_frame.items()
            )
        )
    lines += [f"  note: {n}" for n in r.notes]
    return "\n".join(lines)


__all__ = [
    "FrameRecord",
    "Frames",
    "VideoReport",
    "format_report",
    "open_frames",
    "run_video",
    "stability_from_recording",
]
