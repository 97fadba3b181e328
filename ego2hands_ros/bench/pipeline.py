# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands bench pipeline``: end-to-end fps, latency and drops of the four-node pipeline.

Input (default): real egocentric two-hand video, the HoloAssist clip of ``bags/holoassist`` when it
is committed, else one made in a temporary folder from
``../shared/footage/holoassist/rashult_20.gif`` with the code of ``ego2hands bag from-video``;
frames resized to 640x360 and played forwards then backwards (``--loop pingpong``, so the loop has
no jump that would make MediaPipe re-detect), at 30 Hz. Then the synthetic sample bag, then one
still image. ``hands_per_frame`` says how many hands the pipeline tracked.

The benchmark publishes the frames itself from a node in this process (images with sensor-data QoS,
as the nodes subscribe; CameraInfo reliable) at a fixed rate, each header stamped with
``time.time_ns()`` at publish, and subscribes ``hands/tracks``. Latency = receive wall time -
header stamp (same host, same clock); fps = tracks received per second over the measurement window
(after a warm-up); drops = frames sent in the window - tracks received for them. Per-stage
processing times (``process_ms_p50``) and ``dropped_stale`` counts come from the nodes'
``/diagnostics``.

Modes: (a) the four nodes as separate processes over DDS (Fast DDS profile), (b) the four nodes
composed in one process (``ego2hands run --composed``), (c) MediaPipe alone in this process on the
same frames, as fast as it goes, (d) ``inprocess``: the four stages' code in this process, frame
after frame, with the message conversions each node does (to and from ROS messages, heatmaps
included) but no DDS: the per-frame cost of the pipeline's work, per stage, beside MediaPipe alone
(c). The pipeline fps is measured at ``--rate`` (default 30 Hz), so it is capped by the input rate;
unless ``--quick``, the process pipeline is also run at ``--saturate-rate`` (default 60 Hz, above
capacity) and the ratio to MediaPipe alone uses the best of both.

The machine may be shared: the load average is printed with the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..core.errors import BagError, InputError

if TYPE_CHECKING:
    from ..core.types import CameraIntrinsics

HELP = "end-to-end fps/latency/drops of the four nodes (processes and composed) vs MediaPipe alone"

FRAME_ID = "camera_optical_frame"
SIZE = (640, 480)  # width, height of the still-image fallback
REAL_SIZE = (640, 360)  # the HoloAssist clip is resized to this (16:9, as the HoloLens 2 camera)
REAL_CLIP = "rashult_20.gif"
REAL_HFOV_DEG = 60.0  # the clip has no calibration: estimated K (as bags/holoassist)


@dataclass(frozen=True)
class PipelineBenchConfig:
    """Defaults of one run."""

    rate_hz: float = 30.0
    saturate_rate_hz: float = (
        60.0  # publisher rate above capacity (throughput run; not with --quick)
    )
    measure_s: float = 20.0
    quick_measure_s: float = 10.0
    warmup_s: float = 2.0  # frames published (and not measured) after the first track arrived
    drain_s: float = 1.5  # wait after the last measured frame for tracks still in flight
    start_timeout_s: float = 150.0  # nodes start slowly on a loaded machine (torch, MediaPipe)
    max_frames: int = 150  # frames held in memory (looped)
    mediapipe_warmup: int = 5
    inprocess_frames: int = 300  # frames of the in-process run (and of MediaPipe alone beside it)
    # targets (documented, not enforced)
    target_drop_fraction: float = 0.01
    target_latency_p50_ms: float = 50.0
    target_latency_p95_ms: float = 80.0
    target_inprocess_ratio: float = 1.3  # in-process pipeline ms per frame / MediaPipe alone


DEFAULTS = PipelineBenchConfig()


@dataclass
class ModeResult:
    """One pipeline run. Latencies in ms over the measured frames whose tracks arrived."""

    mode: str
    rate_hz: float
    sent: int = 0
    received: int = 0
    drops: int = 0
    fps: float | None = None
    send_rate_hz: float | None = None
    latency_p50_ms: float | None = None
    latency_p95_ms: float | None = None
    latency_max_ms: float | None = None
    hands_per_frame: float | None = None  # tracked hands (new/tracking) per received HandTracks
    startup_s: float | None = None
    stages: dict[str, dict[str, float]] = field(
        default_factory=dict
    )  # node -> process_ms_p50, dropped_stale, ...
    error: str | None = None


# ------------------------------------------------------------------------------------------ input
def sample_bag_path() -> Path:
    return Path(__file__).resolve().parents[2] / "bags" / "sample"


def real_bag_path() -> Path:
    """Return the committed real two-hand bag (HoloAssist clip), when the checkout has it."""
    return Path(__file__).resolve().parents[2] / "bags" / "holoassist"


def shared_dir() -> Path:
    return Path(os.environ.get("EGO2HANDS_SHARED", "/work/shared"))


def fallback_image_path() -> Path:
    return shared_dir() / "footage" / "tfjs_hands" / "hands.jpg"


def default_input(tmp: Path) -> tuple[Path | None, str]:
    """(bag, note) of the default input.

    The committed real bag, else one packed now from the shared HoloAssist clip (as ``ego2hands
    bag from-video`` does) in ``tmp``, else the sample bag, else None.
    """
    if real_bag_path().is_dir():
        return real_bag_path(), "real egocentric two-hand video (HoloAssist, bags/holoassist)"
    clip = shared_dir() / "footage" / "holoassist" / REAL_CLIP
    if clip.is_file():
        from ..bags.video import PackOptions, pack_video

        out = tmp / "holoassist_bag"
        pack_video(
            clip,
            out,
            PackOptions(
                fps=30.0,
                width=REAL_SIZE[0],
                height=REAL_SIZE[1],
                hfov_deg=REAL_HFOV_DEG,
                start_time_s=1_700_000_000.0,
            ),
            overwrite=True,
            progress=False,
        )
        return out, (
            f"real egocentric two-hand video (HoloAssist {REAL_CLIP}, "
            "packed to a temporary bag)"
        )
    if sample_bag_path().is_dir():
        return sample_bag_path(), "synthetic renders (bags/sample): not a two-hand camera load"
    return None, ""


def _resize(frames: list, K, size: tuple[int, int] | None):
    """Frames and K resized to ``size`` (width, height); unchanged when None or already so."""
    import cv2

    from ..core.types import CameraIntrinsics

    h, w = frames[0].shape[:2]
    if size is None or (w, h) == tuple(size):
        return frames, K
    sx, sy = size[0] / w, size[1] / h
    interp = cv2.INTER_AREA if sx < 1 else cv2.INTER_LINEAR
    frames = [cv2.resize(f, tuple(size), interpolation=interp) for f in frames]
    k = np.array(K.K, float)
    k[0] *= sx
    k[1] *= sy
    return frames, CameraIntrinsics.from_K(k, size[0], size[1])


def load_frames(
    bag: str | Path | None,
    max_frames: int = DEFAULTS.max_frames,
    size: tuple[int, int] | None = None,
    loop: str = "pingpong",
) -> tuple[list[np.ndarray], CameraIntrinsics, str]:
    """Frames (list of (H, W, 3) uint8 RGB, in playing order), CameraIntrinsics and a description.

    ``bag``: its camera images (Image or CompressedImage; error if unreadable), else the
    still-image fallback. ``size`` resizes (K scaled with it). ``loop='pingpong'`` appends the
    frames backwards (without repeating the ends) so that looping them plays smoothly; 'repeat'
    leaves them.
    """
    from ..core.types import CameraIntrinsics

    if bag is not None:
        from ..bags.reader import BagReader
        from ..msgconv import any_image_to_array, camera_info_to_intrinsics

        path = Path(bag)
        if not path.exists():
            raise InputError(
                f"bag {path} does not exist " "(give an MCAP bag folder or file with --bag)"
            )
        reader = BagReader(path)
        images = {
            t: i
            for t, i in reader.topics.items()
            if i.msgtype in ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
        }
        img_topic = (
            next((t for t in images if t.endswith("image_raw")), None)
            or next((t for t in images if t.endswith("image_raw/compressed")), None)
            or next(iter(images), None)
        )
        if img_topic is None:
            raise BagError(
                f"bag {path} has no sensor_msgs/Image or CompressedImage topic "
                f"(topics: {', '.join(reader.topics)})"
            )
        info_topic = next(
            (t for t, i in reader.topics.items() if i.msgtype == "sensor_msgs/msg/CameraInfo"),
            None,
        )
        frames, K = [], None
        for raw, msg in reader.decoded([img_topic] + ([info_topic] if info_topic else [])):
            if raw.topic == info_topic:
                if K is None:
                    K = camera_info_to_intrinsics(msg)
                continue
            img = any_image_to_array(msg)
            if img.ndim != 3:
                continue
            frames.append(img)
            if len(frames) >= max_frames and (K is not None or info_topic is None):
                break
        if not frames:
            raise BagError(f"bag {path}: no RGB images on {img_topic}")
        h, w = frames[0].shape[:2]
        if K is None or (K.width, K.height) != (w, h):
            K = CameraIntrinsics.estimate(w, h)
        frames, K = _resize(frames, K, size)
        resized = f", resized from {w}x{h}" if (w, h) != (K.width, K.height) else ""
        source = f"bag {path} ({len(frames)} frames {K.width}x{K.height}{resized}, {img_topic})"
    else:
        jpg = fallback_image_path()
        if not jpg.is_file():
            raise InputError(
                f"no input: no real or sample bag and no {jpg}; " "pass a two-hand bag with --bag"
            )
        import cv2

        bgr = cv2.imread(str(jpg))
        if bgr is None:
            raise InputError(f"cannot read {jpg}")
        img = cv2.resize(bgr, SIZE, interpolation=cv2.INTER_AREA)[..., ::-1].copy()
        frames, K = _resize([img], CameraIntrinsics.estimate(*SIZE), size)
        source = f"{jpg} resized to {K.width}x{K.height} (one still image, repeated)"
    if loop == "pingpong" and len(frames) > 2:
        frames = frames + frames[-2:0:-1]
        source += ", looped forwards and backwards"
    return frames, K, source


def canonical3d_weights(tmp: Path) -> tuple[str, bool]:
    """(path, random): the committed ego weights, else random-init weights written to ``tmp``."""
    committed = Path(__file__).resolve().parents[1] / "weights" / "canonical3d_ego.pt"
    if committed.is_file():
        return str(committed), False
    from ..core.canonical3d.model import Canonical3DNet
    from ..core.canonical3d.weights import save_weights

    path = tmp / "canonical3d_random.pt"
    save_weights(path, Canonical3DNet(), "ego")
    return str(path), True


# -------------------------------------------------------------------------------------- measuring
def _pct(a: list[float], q: float) -> float | None:
    return float(np.percentile(a, q)) if a else None


class _Bench:
    """Publisher of camera frames + subscriber of tracks and diagnostics, spun in a thread."""

    def __init__(self, frames, K):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from ego2hands_msgs.msg import HandTracks
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from sensor_msgs.msg import CameraInfo, Image

        from .. import msgconv

        self.msgconv = msgconv
        self.f = msgconv.RclpyFactory()
        self.frames, self.K = frames, K
        # pre-converted payloads: only the header changes per frame
        self.payloads = [self.f.u8_seq(fr.reshape(-1)) for fr in frames]
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("ego2hands_bench_pipeline", context=self.context)
        reliable = QoSProfile(
            depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
        )
        self.img_pub = self.node.create_publisher(
            Image, "/camera/image_raw", qos_profile_sensor_data
        )
        self.info_pub = self.node.create_publisher(CameraInfo, "/camera/camera_info", reliable)
        self.node.create_subscription(HandTracks, "/hands/tracks", self._on_tracks, reliable)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        self._Image = Image
        self.lock = threading.Lock()
        self.arrivals: dict[int, int] = {}  # stamp -> receive time_ns
        self.hands: dict[int, int] = {}  # stamp -> tracked hands (state new or tracking)
        self._tracked = (msgconv.STATES.index("new"), msgconv.STATES.index("tracking"))
        self.diag: dict[str, dict[str, str]] = {}
        self.ex = SingleThreadedExecutor(context=self.context)
        self.ex.add_node(self.node)
        self._spin = threading.Thread(target=self._spin_loop, daemon=True)
        self._spin.start()

    def _spin_loop(self) -> None:
        while self.context.ok():
            try:
                self.ex.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - context shut down under us
                return

    def _on_tracks(self, msg) -> None:
        t = time.time_ns()
        stamp = self.msgconv.stamp_ns(msg.header)
        n = sum(int(h.state) in self._tracked for h in msg.hands)
        with self.lock:
            self.arrivals[stamp] = t
            self.hands[stamp] = n

    def _on_diag(self, msg) -> None:
        with self.lock:
            for st in msg.status:
                if st.name.startswith("ego2hands/"):
                    self.diag[st.name.rsplit("/", 1)[1]] = {
                        kv.key: kv.value for kv in st.values
                    }  # node name

    def publish(self, i: int) -> int:
        stamp = time.time_ns()
        hdr = self.msgconv.header(self.f, stamp, FRAME_ID)
        fr = self.frames[i % len(self.frames)]
        h, w = fr.shape[:2]
        self.info_pub.publish(self.msgconv.camera_info_msg(self.f, self.K, hdr))
        self.img_pub.publish(
            self._Image(
                header=hdr,
                height=h,
                width=w,
                encoding="rgb8",
                is_bigendian=0,
                step=w * 3,
                data=self.payloads[i % len(self.payloads)],
            )
        )
        return stamp

    def reset(self) -> None:
        with self.lock:
            self.arrivals.clear()
            self.hands.clear()
            self.diag.clear()

    def close(self) -> None:
        import rclpy

        try:
            self.ex.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.context)
            self._spin.join(timeout=2.0)


def _stage_snapshot(diag: dict[str, dict[str, str]]) -> dict[str, dict[str, float]]:
    out = {}
    for node, values in diag.items():
        d = {}
        for k in (
            "process_ms_p50",
            "latency_ms_p50",
            "rate_hz",
            "received",
            "published",
            "dropped_stale",
        ):
            if k in values:
                try:
                    d[k] = float(values[k])
                except ValueError:
                    pass
        out[node] = d
    return out


def measure(
    bench: _Bench,
    mode: str,
    rate_hz: float,
    measure_s: float,
    alive: Callable[[], str | None],
    cfg: PipelineBenchConfig = DEFAULTS,
    t_started: float | None = None,
) -> ModeResult:
    """Publish until the pipeline answers, warm up, then measure ``measure_s`` s at ``rate_hz``.

    ``alive()`` returns None while the pipeline processes run, else a description of what exited.
    """
    res = ModeResult(mode=mode, rate_hz=rate_hz)
    period = 1.0 / rate_hz
    t0 = t_started if t_started is not None else time.monotonic()
    bench.reset()
    i = 0
    nxt = time.monotonic()

    def tick() -> int:
        nonlocal i, nxt
        nxt += period
        delay = nxt - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        else:
            nxt = time.monotonic()  # behind: do not burst to catch up
        i += 1
        return bench.publish(i)

    # 1. until the first track arrives (nodes loading models, discovery)
    while True:
        dead = alive()
        if dead:
            res.error = f"pipeline exited during start-up: {dead}"
            return res
        if time.monotonic() - t0 > cfg.start_timeout_s:
            res.error = f"no hands/tracks within {cfg.start_timeout_s:.0f} s of start"
            return res
        tick()
        with bench.lock:
            if bench.arrivals:
                break
    res.startup_s = time.monotonic() - t0
    # 2. warm-up
    t_w = time.monotonic()
    while time.monotonic() - t_w < cfg.warmup_s:
        tick()
    with bench.lock:
        diag0 = _stage_snapshot(bench.diag)
    # 3. measurement
    stamps: list[int] = []
    t_m = time.monotonic()
    while time.monotonic() - t_m < measure_s:
        stamps.append(tick())
    t_end = time.monotonic()
    time.sleep(cfg.drain_s)
    dead = alive()
    with bench.lock:
        arrivals = dict(bench.arrivals)
        hands = dict(bench.hands)
        diag1 = _stage_snapshot(bench.diag)
    got = [(s, arrivals[s]) for s in stamps if s in arrivals]
    res.hands_per_frame = float(np.mean([hands[s] for s, _ in got])) if got else None
    lat = [(r - s) / 1e6 for s, r in got]
    dur = t_end - t_m
    res.sent, res.received = len(stamps), len(got)
    res.drops = res.sent - res.received
    res.fps = res.received / dur
    res.send_rate_hz = res.sent / dur
    res.latency_p50_ms, res.latency_p95_ms = _pct(lat, 50), _pct(lat, 95)
    res.latency_max_ms = max(lat) if lat else None
    for node, d in diag1.items():
        d = dict(d)
        if "dropped_stale" in d:
            d["dropped_stale"] -= diag0.get(node, {}).get("dropped_stale", 0.0)
        res.stages[node] = d
    if dead:
        res.error = f"pipeline exited during the measurement: {dead}"
    return res


def bench_mediapipe(
    frames: list[np.ndarray], measure_s: float, cfg: PipelineBenchConfig = DEFAULTS
) -> dict:
    """Time MediaPipe's hand landmarker alone (video mode), flat out on the frames (looped)."""
    from ..core.segmentation import SegmentationConfig, create_segmenter

    seg = create_segmenter(SegmentationConfig(backend="mediapipe"))
    stamp = time.time_ns()
    hands = []
    for k in range(cfg.mediapipe_warmup):
        stamp += 33_333_333
        seg(frames[k % len(frames)], stamp)
    n, ms = 0, []
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < measure_s:
        stamp += 33_333_333
        t = time.perf_counter()
        dets = seg(frames[n % len(frames)], stamp)
        ms.append((time.perf_counter() - t) * 1e3)
        hands.append(len(dets))
        n += 1
    dur = time.perf_counter() - t0
    close = getattr(seg, "close", None)
    if callable(close):
        close()
    return {
        "fps": n / dur,
        "frames": n,
        "ms_per_frame": float(np.mean(ms)) if ms else None,
        "ms_p50": _pct(ms, 50),
        "ms_p95": _pct(ms, 95),
        "hands_mean": float(np.mean(hands)) if hands else 0.0,
    }


INPROCESS_STEPS = (
    "image_from_msg",
    "segmentation",
    "segmentation_msg",
    "pose2d",
    "poses2d_msg",
    "canonical3d",
    "canonical3d_msg",
    "manofit",
    "manofit_msgs",
)


def bench_inprocess(
    frames: list[np.ndarray],
    K: CameraIntrinsics,
    n_frames: int = DEFAULTS.inprocess_frames,
    heatmaps: bool = False,
) -> dict:
    """Time the four stages' code on ``n_frames`` frames in this process, one after the other.

    With the conversions each node makes (its input messages decoded, its output encoded) and no
    DDS.

    Per step: mean ms per frame. ``*_msg`` steps are the encode of a stage's output plus the
    decode(s) by its consumers: ``poses2d_msg`` decodes twice (canonical3d_node and manofit_node
    each read it), ``image_from_msg`` once per image consumer that runs every frame (segmentation
    and pose2d nodes). Stage objects are made as the nodes make them (default configs; canonical3d
    on one thread), and the heatmaps travel only with ``heatmaps`` (pose2d_node's
    ``publish_heatmaps``, off by default; the consumers then decode them as the nodes do:
    canonical3d_node only when its input is heatmaps).

    MediaPipe alone runs in the same loop, on the same frame just before the pipeline does (its own
    HandLandmarker instance, video mode): both see the same machine load, which on a shared machine
    moves by several times within a minute. ``mediapipe`` in the result holds its figures.
    """
    from sensor_msgs.msg import Image

    from .. import msgconv
    from ..core.canonical3d import Canonical3DConfig, Canonical3DEstimator
    from ..core.canonical3d.poses import predict_canonical
    from ..core.geometry.heatmaps import HEATMAP_SIZE
    from ..core.manofit import HandObservation, HandTracker, ManoFitConfig
    from ..core.pose2d import Pose2DConfig, create_pose_estimator
    from ..core.segmentation import SegmentationConfig, create_segmenter
    from ..nodes.markers import hand_markers

    f = msgconv.RclpyFactory()
    seg = create_segmenter(SegmentationConfig(backend="mediapipe"))
    alone = create_segmenter(SegmentationConfig(backend="mediapipe"))
    pose = create_pose_estimator(Pose2DConfig(backend="mediapipe"))
    pose.render_heatmaps = heatmaps  # as pose2d_node: the maps only when it publishes them
    can_cfg = Canonical3DConfig(num_threads=1)
    canon = Canonical3DEstimator(can_cfg)
    can_maps = heatmaps and can_cfg.input == "heatmaps"
    tracker = HandTracker(None, ManoFitConfig())
    steps = {k: [] for k in INPROCESS_STEPS}
    total, cpu, hands, mp_ms, mp_hands, viz = [], [], [], [], [], []
    stamp = time.time_ns()
    h, w = frames[0].shape[:2]
    payloads = [f.u8_seq(fr.reshape(-1)) for fr in frames]

    def timed(step: str, fn):
        t = time.perf_counter()
        out = fn()
        acc[step] += (time.perf_counter() - t) * 1e3
        return out

    for n in range(n_frames):
        stamp += 33_333_333
        acc = dict.fromkeys(INPROCESS_STEPS, 0.0)
        frame = frames[n % len(frames)]
        t0 = time.perf_counter()
        mp_hands.append(len(alone(frame, stamp)))
        mp_ms.append((time.perf_counter() - t0) * 1e3)
        t0, c0 = time.perf_counter(), time.process_time()
        hdr = msgconv.header(f, stamp, FRAME_ID)
        img_msg = Image(
            header=hdr,
            height=h,
            width=w,
            encoding="rgb8",
            is_bigendian=0,
            step=w * 3,
            data=payloads[n % len(payloads)],
        )
        img = timed("image_from_msg", lambda: msgconv.any_image_to_array(img_msg))
        dets = timed("segmentation", lambda: seg(img, stamp))
        seg_msg = timed("segmentation_msg", lambda: msgconv.segmentation_msg(f, hdr, dets, w, h))
        img2 = timed("image_from_msg", lambda: msgconv.any_image_to_array(img_msg))
        dets2 = timed(
            "segmentation_msg", lambda: msgconv.segmentation_from_msg(seg_msg, with_masks=False)
        )
        poses = timed("pose2d", lambda: pose(img2, dets2) if dets2 else [])
        p_msg = timed(
            "poses2d_msg",
            lambda: msgconv.poses2d_msg(f, hdr, poses, w, h, include_heatmaps=heatmaps),
        )
        p_can = timed(
            "poses2d_msg",
            lambda: msgconv.poses2d_from_msg(
                p_msg, expect_heatmap_size=HEATMAP_SIZE, with_heatmaps=can_maps
            ),
        )
        p_fit = timed("poses2d_msg", lambda: msgconv.poses2d_from_msg(p_msg, with_heatmaps=False))
        hands3d = timed("canonical3d", lambda: predict_canonical(canon, p_can, K))
        c_msg = timed("canonical3d_msg", lambda: msgconv.canonical_msg(f, hdr, hands3d))
        c_fit = timed(
            "canonical3d_msg", lambda: {c.side: c for c in msgconv.canonical_from_msg(c_msg)}
        )
        obs = [HandObservation.from_pose2d(p, c_fit.get(p.side)) for p in p_fit]
        res = timed("manofit", lambda: tracker.update(obs, K, stamp))
        timed("manofit_msgs", lambda: msgconv.tracks_msg(f, hdr, res))
        total.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.process_time() - c0) * 1e3)
        # /tf and markers: manofit_node builds them only while they have a subscriber (none in
        # this bench, nor in its DDS modes); what a subscriber to both would add, outside the total
        t = time.perf_counter()
        msgconv.tf_message(f, msgconv.tracks_msg(f, hdr, res), "")
        hand_markers(hdr, [r for r in res if r.ok], None)
        viz.append((time.perf_counter() - t) * 1e3)
        hands.append(sum(r.ok and r.state in ("new", "tracking") for r in res))
        for k, v in acc.items():
            steps[k].append(v)
    for s in (seg, alone):
        close = getattr(s, "close", None)
        if callable(close):
            close()
    mp = {
        "frames": n_frames,
        "ms_per_frame": float(np.mean(mp_ms)),
        "ms_p50": _pct(mp_ms, 50),
        "ms_p95": _pct(mp_ms, 95),
        "fps": 1e3 / float(np.mean(mp_ms)),
        "hands_mean": float(np.mean(mp_hands)),
    }
    return {
        "frames": n_frames,
        "ms_per_frame": float(np.mean(total)),
        "ms_p50": _pct(total, 50),
        "ms_p95": _pct(total, 95),
        "cpu_ms_per_frame": float(np.mean(cpu)),
        "hands_per_frame": float(np.mean(hands)),
        "steps_ms": {k: float(np.mean(v)) for k, v in steps.items()},
        "tf_markers_ms": float(np.mean(viz)),
        "mediapipe": mp,
    }


# -------------------------------------------------------------------------------------- processes
def _tail(path: Path, n: int = 5) -> str:
    try:
        lines = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        return ""
    return " | ".join(lines[-n:])


def run_mode(
    bench: _Bench,
    mode: str,
    rate_hz: float,
    measure_s: float,
    weights: str,
    log_dir: Path,
    cfg: PipelineBenchConfig = DEFAULTS,
    heatmaps: bool = False,
) -> ModeResult:
    """Start the pipeline ('processes' or 'composed'), measure, stop it (always)."""
    from ..launcher import PipelineOptions, ProcessPipeline

    params: dict = {"canonical3d_node": {"weights": weights}}
    if heatmaps:
        params["pose2d_node"] = {"publish_heatmaps": True}
    opts = PipelineOptions(params=params, log_level="warn")
    t0 = time.monotonic()
    log = log_dir / f"{mode}_{rate_hz:g}hz"
    pipe = ProcessPipeline(opts, log_dir=log, composed=mode == "composed")
    try:
        pipe.start()

        def alive():
            dead = pipe.failed()
            if not dead:
                return None
            return "; ".join(f"{n} rc={rc} ({_tail(log / f'{n}.log')})" for n, rc in dead.items())

        return measure(bench, mode, rate_hz, measure_s, alive, cfg, t_started=t0)
    finally:
        pipe.stop()
        time.sleep(0.5)  # let the nodes' DDS participants leave before the next mode


# -------------------------------------------------------------------------------------------- CLI
def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--bag",
        help="input bag (Image or CompressedImage; default: the real two-hand "
        "HoloAssist bag, else one packed from ../shared/footage/holoassist, "
        "else bags/sample)",
    )
    p.add_argument(
        "--size",
        help="resize frames to WxH (default: 640x360 for the HoloAssist input, else as is)",
    )
    p.add_argument(
        "--loop",
        choices=("pingpong", "repeat"),
        default="pingpong",
        help="how the frames loop: forwards then backwards (default), " "or from the start again",
    )
    p.add_argument(
        "--inprocess-frames",
        type=int,
        default=DEFAULTS.inprocess_frames,
        help="frames of the in-process run and of MediaPipe alone beside it " "(0 = skip both)",
    )
    p.add_argument(
        "--frames",
        type=int,
        default=DEFAULTS.max_frames,
        help="frames loaded into memory (looped)",
    )
    p.add_argument(
        "--rate",
        type=float,
        default=DEFAULTS.rate_hz,
        help="publish rate of the measured runs (Hz)",
    )
    p.add_argument(
        "--saturate-rate",
        type=float,
        default=DEFAULTS.saturate_rate_hz,
        help="publish rate of the extra throughput run (above capacity; 0 = skip; skipped with "
        "--quick)",
    )
    p.add_argument("--seconds", type=float, default=None, help="measurement seconds per mode")
    p.add_argument(
        "--quick",
        action="store_true",
        help=f"{DEFAULTS.quick_measure_s:g} s per mode, no throughput run",
    )
    p.add_argument(
        "--json", action="store_true", help="print one JSON object instead of the table"
    )
    p.add_argument(
        "--no-composed", action="store_true", help="skip the composed (one-process) mode"
    )
    p.add_argument(
        "--heatmaps",
        action="store_true",
        help="pose2d_node publishes its 21x56x56 heatmaps (publish_heatmaps), " "in process too",
    )
    p.add_argument(
        "--no-mediapipe", action="store_true", help="skip MediaPipe alone and the in-process run"
    )
    p.add_argument(
        "--log-dir", help="keep the nodes' logs here (default: a temporary folder, removed)"
    )


def _fmt(v, spec: str = ".1f") -> str:
    return "-" if v is None else format(v, spec)


def print_table(res: dict) -> None:
    print(f"input:   {res['input']}")
    print(
        "weights: canonical3d "
        f"{'RANDOM init (speed is the same)' if res['random_weights'] else res['weights']}"
    )
    print(f"machine: {res['machine']}")
    print(
        f"\n{'mode':<22} {'rate':>5} {'sent':>5} {'recv':>5} {'drops':>5} {'fps':>6} "
        f"{'p50 ms':>7} {'p95 ms':>7} "
        f"{'start s':>7} {'hands':>5}"
    )
    for r in res["modes"]:
        name = f"{r['mode']}"
        print(
            f"{name:<22} {r['rate_hz']:>5g} {r['sent']:>5} {r['received']:>5} {r['drops']:>5} "
            f"{_fmt(r['fps']):>6} "
            f"{_fmt(r['latency_p50_ms']):>7} {_fmt(r['latency_p95_ms']):>7} "
            f"{_fmt(r['startup_s']):>7} "
            f"{_fmt(r['hands_per_frame'], '.2f'):>5}"
            + (f"  ERROR {r['error']}" if r.get("error") else "")
        )
    mp = res.get("mediapipe")
    if mp:
        print(
            f"{'mediapipe alone':<22} {'max':>5} {mp['frames']:>5} {'':>5} {'':>5} "
            f"{mp['fps']:>6.1f} "
            f"{_fmt(mp['ms_p50']):>7} {_fmt(mp['ms_p95']):>7}   (per-frame ms; "
            f"{mp['hands_mean']:.2f} hands/frame)"
        )
    print("\nper-stage process_ms_p50 / dropped_stale in the window (node diagnostics):")
    for r in res["modes"]:
        parts = [
            f"{n.replace('_node', '')} "
            f"{_fmt(d.get('process_ms_p50'))}/{int(d.get('dropped_stale', 0))}"
            for n, d in sorted(r["stages"].items())
        ]
        print(f"  {r['mode']:<20} " + ("  ".join(parts) or "-"))
    ip = res.get("inprocess")
    if ip:
        print(
            f"\nin process, {ip['frames']} frames: {ip['ms_per_frame']:.1f} ms per frame (p50 "
            f"{_fmt(ip['ms_p50'])}, "
            f"p95 {_fmt(ip['ms_p95'])}; {ip['hands_per_frame']:.2f} hands/frame) vs MediaPipe "
            "alone "
            f"{_fmt(res['mediapipe_ms_per_frame'])} ms: {_fmt(res['inprocess_ratio'], '.2f')}x"
        )
        print("  " + "  ".join(f"{k} {v:.2f}" for k, v in ip["steps_ms"].items()))
    t = res["targets"]
    print(
        f"\ndropped {_fmt(res['drop_fraction'] and 100 * res['drop_fraction'])} % (target <= "
        f"{100 * t['drop_fraction']:g})  p50 {_fmt(res['latency_p50_ms'])} ms (target <= "
        f"{t['latency_p50_ms']:g})  "
        f"p95 {_fmt(res['latency_p95_ms'])} ms (target <= {t['latency_p95_ms']:g})  in-process / "
        "MediaPipe "
        f"{_fmt(res['inprocess_ratio'], '.2f')} (target <= {t['inprocess_ratio']:g})"
    )


def _parse_size(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--size must be WxH, e.g. 640x360, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise InputError(f"--size must be between 16x16 and 8192x8192, got {text!r}")
    return w, h


def run(args: argparse.Namespace) -> int:
    from ..launcher import PipelineOptions, child_env

    if not args.rate > 0:
        raise InputError(f"--rate must be > 0, got {args.rate}")
    if args.frames < 1:
        raise InputError(f"--frames must be >= 1, got {args.frames}")
    if args.inprocess_frames < 0:
        raise InputError(f"--inprocess-frames must be >= 0, got {args.inprocess_frames}")
    size = _parse_size(args.size)
    cfg = DEFAULTS
    measure_s = args.seconds or (cfg.quick_measure_s if args.quick else cfg.measure_s)
    tmp = Path(tempfile.mkdtemp(prefix="e2h_bench_pipeline_"))
    try:
        note = "given with --bag"
        bag: Path | str | None = args.bag
        if bag is None:
            bag, note = default_input(tmp)
            if size is None and note.startswith("real"):
                size = REAL_SIZE
        frames, K, source = load_frames(bag, args.frames, size, args.loop)
        source = f"{source}; {note}"
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    log_dir = Path(args.log_dir) if args.log_dir else tmp / "logs"
    # Same transport settings as the nodes (Fast DDS reads the profile when this process's first
    # participant starts).
    os.environ.update(child_env(PipelineOptions()))

    def on_term(*_):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, on_term)
    bench = None
    modes: list[ModeResult] = []
    mp = ip = None
    try:
        weights, random_w = canonical3d_weights(tmp)
        load0 = os.getloadavg()
        if not args.json:
            print(
                f"input: {source}; measuring {measure_s:g} s per mode (load average "
                f"{load0[0]:.2f})",
                flush=True,
            )
        bench = _Bench(frames, K)
        plan = [("processes", args.rate)]
        if not args.no_composed:
            plan.append(("composed", args.rate))
        if not args.quick and args.saturate_rate > 0:
            plan.append(("processes", args.saturate_rate))
        for mode, rate in plan:
            if not args.json:
                print(f"running {mode} at {rate:g} Hz ...", flush=True)
            modes.append(
                run_mode(
                    bench, mode, rate, measure_s, weights, log_dir, cfg, heatmaps=args.heatmaps
                )
            )
        bench.close()
        bench = None
        if not args.no_mediapipe:
            n_ip = args.inprocess_frames
            if n_ip > 0:
                if not args.json:
                    print(
                        f"running the stages in process ({n_ip} frames) and MediaPipe alone ...",
                        flush=True,
                    )
                ip = bench_inprocess(frames, K, n_ip, heatmaps=args.heatmaps)
                mp = ip.pop("mediapipe")
            else:
                if not args.json:
                    print("running MediaPipe alone ...", flush=True)
                mp = bench_mediapipe(frames, measure_s, cfg)
        load1 = os.getloadavg()
    finally:
        signal.signal(signal.SIGTERM, old)
        if bench is not None:
            bench.close()
        if not args.log_dir:
            shutil.rmtree(tmp, ignore_errors=True)
    main = modes[0]
    comp = next((m for m in modes if m.mode == "composed"), None)
    best = max((m.fps or 0.0) for m in modes if m.mode == "processes")
    mp_ms = mp["ms_per_frame"] if mp else None
    res = {
        "fps": main.fps,
        "latency_p50_ms": main.latency_p50_ms,
        "latency_p95_ms": main.latency_p95_ms,
        "drops": main.drops,
        "sent": main.sent,
        "rate_hz": args.rate,
        "drop_fraction": (main.drops / main.sent) if main.sent else None,
        "hands_per_frame": main.hands_per_frame,
        "inprocess_ms_per_frame": ip["ms_per_frame"] if ip else None,
        "mediapipe_ms_per_frame": mp_ms,
        "inprocess_ratio": (ip["ms_per_frame"] / mp_ms) if ip and mp_ms else None,
        "composed_fps": comp.fps if comp else None,
        "composed_latency_p50_ms": comp.latency_p50_ms if comp else None,
        "composed_latency_p95_ms": comp.latency_p95_ms if comp else None,
        "composed_drops": comp.drops if comp else None,
        "saturated_fps": next((m.fps for m in modes[1:] if m.mode == "processes"), None),
        "mediapipe_fps": mp["fps"] if mp else None,
        "ratio_fps_mediapipe": (best / mp["fps"]) if mp and mp["fps"] else None,
        "stages_ms": {n: d.get("process_ms_p50") for n, d in main.stages.items()},
        "heatmaps": bool(args.heatmaps),
        "input": source,
        "frames_loaded": len(frames),
        "size": [K.width, K.height],
        "weights": weights,
        "random_weights": random_w,
        "measure_s": measure_s,
        "load_average": {"start": list(load0), "end": list(load1)},
        "cpu_count": os.cpu_count(),
        "machine": f"{os.cpu_count()} CPUs, load average 1/5/15 min "
        f"{load0[0]:.2f}/{load0[1]:.2f}/{load0[2]:.2f} at "
        f"start, {load1[0]:.2f} at end (shared machine: other jobs compete for the CPUs)",
        "targets": {
            "drop_fraction": cfg.target_drop_fraction,
            "latency_p50_ms": cfg.target_latency_p50_ms,
            "latency_p95_ms": cfg.target_latency_p95_ms,
            "inprocess_ratio": cfg.target_inprocess_ratio,
        },
        "modes": [asdict(m) for m in modes],
        "mediapipe": mp,
        "inprocess": ip,
    }
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print_table(res)
    failed = [m for m in modes if m.error]
    if failed and not args.json:
        print(
            f"error: {len(failed)} mode(s) failed"
            + ("" if args.log_dir else " (rerun with --log-dir to keep logs)"),
            file=sys.stderr,
        )
    return 1 if failed else 0


if __name__ == "__main__":  # pragma: no cover
    from ..cli.main import main as _main

    sys.exit(_main(["bench", "pipeline", *sys.argv[1:]]))
