# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""ego2hands synth bag -o OUT: a rendered two-hand sequence with ground truth, as an MCAP bag."""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, replace
from pathlib import Path

HELP = (
    "render a synthetic two-hand sequence (MANO3DHands poses) into an MCAP bag with ground-truth "
    "topics"
)

IMAGE_TOPIC = "/camera/image_raw"
INFO_TOPIC = "/camera/camera_info"
DEPTH_TOPIC = "/camera/depth/image_raw"  # 16UC1 mm, registered to the colour image (--depth)
GT_TOPICS = {
    "/hands/gt/segmentation": "ego2hands_msgs/msg/HandSegmentation",
    "/hands/gt/poses2d": "ego2hands_msgs/msg/HandPoses2D",
    "/hands/gt/canonical3d": "ego2hands_msgs/msg/HandPoses3DCanonical",
    "/hands/gt/tracks": "ego2hands_msgs/msg/HandTracks",
}
FRAME_ID = "camera_optical_frame"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", required=True, help="output bag directory (must not exist)")
    p.add_argument("--frames", type=int, default=150, help="number of frames (default 150)")
    p.add_argument("--size", default="640x480", metavar="WxH", help="image size (default 640x480)")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate of the stamps (default 30)")
    p.add_argument(
        "--seed", type=int, default=0, help="random seed: same seed, same bag (default 0)"
    )
    p.add_argument(
        "--view", default="ego", choices=("ego", "third"), help="pose distribution (default ego)"
    )
    p.add_argument(
        "--mano",
        metavar="PATH",
        help="MANO_RIGHT.pkl/MANO_LEFT.pkl (or their folder): render the mesh",
    )
    p.add_argument(
        "--start-time",
        type=float,
        metavar="SEC",
        help="stamp of the first frame, seconds since epoch (default now)",
    )
    p.add_argument(
        "--hfov",
        type=float,
        default=60.0,
        help="horizontal field of view of the camera in degrees",
    )
    p.add_argument(
        "--backgrounds",
        metavar="DIR",
        help="folder of photos/videos to use as backgrounds half of the time (default: procedural "
        "only)",
    )
    p.add_argument(
        "--background-kinds",
        metavar="K1,K2",
        help="procedural kinds to draw from: gradient,noise,stripes,blobs,flat (default all)",
    )
    p.add_argument(
        "--archetypes",
        metavar="A1,A2",
        help="pose archetypes to sample (e.g. open,point,pinch; 'interaction' = the XR gesture "
        "mix); "
        "default: the full prior",
    )
    p.add_argument(
        "--noise", type=float, default=2.0, help="sensor noise std in grey levels (default 2)"
    )
    p.add_argument(
        "--check-mediapipe",
        action="store_true",
        help="also run MediaPipe's HandLandmarker on every frame and report how often it finds "
        "the hands",
    )
    p.add_argument(
        "--depth",
        action="store_true",
        help=f"also write an aligned depth image ({DEPTH_TOPIC}, 16UC1 mm, with "
        "sensor-like noise and holes)",
    )
    p.add_argument("--overwrite", action="store_true", help="replace OUT if it exists")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def parse_size(text: str) -> tuple[int, int]:
    from ..core.errors import InputError

    try:
        w, h = (int(v) for v in str(text).lower().split("x"))
    except ValueError as err:
        raise InputError(f"--size must be WxH, e.g. 640x480, got {text!r}") from err
    if w < 16 or h < 16:
        raise InputError(f"--size must be at least 16x16, got {text!r}")
    return w, h


@dataclass
class SynthBagResult:
    path: Path
    frames: int
    fps: float
    model: str
    seconds: float
    mediapipe: object = None  # DetectionRate when checked


def _gt_messages(f, hdr, frame, track_state: str):
    """Build the four GT messages of one frame (rosbags objects via msgconv)."""
    import numpy as np

    from .. import msgconv
    from ..core.manofit import HandFitResult
    from ..core.types import HandDetection, HandPose2D, HandPose3DCanonical

    K = frame.intrinsics
    seen = [h for h in frame.hands if h.area_px > 0]
    dets = [
        HandDetection(
            side=h.side,
            box=h.box.astype(np.float64),
            score=1.0,
            mask=np.where(frame.mask == h.label, 255, 0).astype(np.uint8),
        )
        for h in seen
    ]
    seg = msgconv.segmentation_msg(f, hdr, dets, K.width, K.height)
    if not seen:  # keep an (empty) GT label image even when no hand is visible
        seg.mask = msgconv.image_msg(f, frame.mask, hdr, "mono8")
    p2d = msgconv.poses2d_msg(
        f,
        hdr,
        [
            HandPose2D(
                side=h.side, keypoints=h.keypoints_2d, confidence=h.visible.astype(np.float64)
            )
            for h in seen
        ],
        K.width,
        K.height,
        include_heatmaps=False,
    )
    can = msgconv.canonical_msg(
        f,
        hdr,
        [
            HandPose3DCanonical(side=h.side, joints=h.canonical, confidence=np.ones(21))
            for h in seen
        ],
    )
    tracks = [
        HandFitResult(
            side=h.side,
            track_id=int(h.side) + 1,
            state=track_state,
            ok=True,
            shape=h.shape,
            pose=h.pose,
            global_orient=h.global_orient,
            transl=h.transl,
            joints=h.joints_3d,
            residual_2d_px=0.0,
            residual_3d=0.0,
        )
        for h in frame.hands
    ]
    trk = msgconv.tracks_msg(f, hdr, tracks, model=frame.model)
    return seg, p2d, can, trk


def write_synth_bag(
    out: str | Path,
    frames: int = 150,
    width: int = 640,
    height: int = 480,
    fps: float = 30.0,
    seed: int = 0,
    view: str = "ego",
    mano: str | None = None,
    start_time_s: float | None = None,
    hfov_deg: float = 60.0,
    backgrounds: str | None = None,
    background_kinds: tuple[str, ...] | None = None,
    noise_std: float = 2.0,
    overwrite: bool = False,
    progress: bool = True,
    check_mediapipe: bool = False,
    depth: bool = False,
    **sequence_overrides: object,
) -> SynthBagResult:
    """Render and write the bag; see the module and docs/synth.md for the topics.

    ``depth``: also write :data:`DEPTH_TOPIC` (the render's depth through
    :func:`~ego2hands_ros.core.synth.depth_sensor.sensor_depth_mm`, seeded from ``seed``).
    ``sequence_overrides`` are fields of :class:`~ego2hands_ros.core.synth.sequence.SequenceConfig`
    (e.g. ``skin_texture=0.0`` for the compact sample bag).
    """
    import numpy as np

    from .. import msgconv
    from ..bags.writer import BagWriter
    from ..core.errors import InputError
    from ..core.synth.backgrounds import PROCEDURAL_KINDS, PhotoSource
    from ..core.synth.sequence import DEFAULT_SEQUENCE, render_sequence
    from ..core.types import CameraIntrinsics

    if int(frames) < 1:
        raise InputError(f"--frames must be >= 1, got {frames}")
    if not fps or fps <= 0:
        raise InputError(f"--fps must be > 0, got {fps}")
    if not 10.0 <= hfov_deg <= 170.0:
        raise InputError(f"--hfov must be within 10..170 degrees, got {hfov_deg}")
    if noise_std < 0:
        raise InputError(f"--noise must be >= 0, got {noise_std}")
    kinds = tuple(background_kinds) if background_kinds else PROCEDURAL_KINDS
    bad = [k for k in kinds if k not in PROCEDURAL_KINDS]
    if bad:
        raise InputError(
            f"unknown background kind(s) {bad}: choose from {','.join(PROCEDURAL_KINDS)}"
        )
    photos = PhotoSource.from_dir(backgrounds) if backgrounds else None
    model = None
    if mano:
        from ..core.handmodel import load_mano_model

        model = load_mano_model(mano)
    start_ns = int(round((time.time() if start_time_s is None else float(start_time_s)) * 1e9))
    if start_ns < 0:
        raise InputError(f"--start-time must be >= 0, got {start_time_s}")
    cfg = replace(
        DEFAULT_SEQUENCE,
        fps=float(fps),
        hfov_deg=float(hfov_deg),
        start_ns=start_ns,
        backgrounds=kinds,
        noise_std=float(noise_std),
        **sequence_overrides,
    )
    K = CameraIntrinsics.estimate(int(width), int(height), hfov_deg)
    gen = render_sequence(
        int(frames), K=K, seed=int(seed), view=view, model=model, photos=photos, config=cfg
    )
    if progress:
        from tqdm import tqdm

        gen = tqdm(gen, total=int(frames), desc="rendering", unit="frame")
    detector = None
    rate = None
    if check_mediapipe:
        from ..core.mediapipe_hands import MediaPipeHands
        from ..core.synth.render_check import DetectionRate

        detector = MediaPipeHands()
        rate = DetectionRate()
    t0 = time.time()
    n = 0
    model_name = "open"
    try:
        with BagWriter(out, overwrite=overwrite) as w:
            w.add_topic(IMAGE_TOPIC, "sensor_msgs/msg/Image")
            w.add_topic(INFO_TOPIC, "sensor_msgs/msg/CameraInfo")
            if depth:
                from ..core.synth.depth_sensor import sensor_depth_mm

                w.add_topic(DEPTH_TOPIC, "sensor_msgs/msg/Image")
                depth_rng = np.random.default_rng([int(seed), 118])
            for topic, msgtype in GT_TOPICS.items():
                w.add_topic(topic, msgtype)
            f = msgconv.RosbagsFactory(w.store)
            for frame in gen:
                stamp = frame.stamp_ns
                hdr = msgconv.header(f, stamp, FRAME_ID)
                w.write(IMAGE_TOPIC, stamp, msgconv.image_msg(f, frame.image, hdr, "rgb8"))
                w.write(INFO_TOPIC, stamp, msgconv.camera_info_msg(f, frame.intrinsics, hdr))
                if depth:
                    mm = sensor_depth_mm(frame.depth, depth_rng)
                    w.write(DEPTH_TOPIC, stamp, msgconv.depth_image_msg(f, mm, hdr))
                msgs = _gt_messages(f, hdr, frame, "new" if n == 0 else "tracking")
                for topic, msg in zip(GT_TOPICS, msgs):
                    w.write(topic, stamp, msg)
                if detector is not None:
                    from ..core.synth.render_check import mediapipe_detection_rate

                    part = mediapipe_detection_rate([frame], detector)
                    _accumulate(rate, part)
                model_name = frame.model
                n += 1
    finally:
        if detector is not None:
            detector.close()
    return SynthBagResult(Path(out), n, float(fps), model_name, time.time() - t0, rate)


def _accumulate(total, part) -> None:
    for name in (
        "frames",
        "both_found",
        "hands",
        "hands_found",
        "side_correct",
        "full_frames",
        "full_both_found",
    ):
        setattr(total, name, getattr(total, name) + getattr(part, name))
    for side, (a, b) in part.per_side.items():
        total.per_side[side][0] += a
        total.per_side[side][1] += b
    total.median_err_frac.extend(part.median_err_frac)


def run(args: argparse.Namespace) -> int:
    w, h = parse_size(args.size)
    kinds = (
        tuple(k.strip() for k in args.background_kinds.split(",") if k.strip())
        if args.background_kinds
        else None
    )
    extra = {}
    if args.archetypes:
        from ..core.synth.sampler import INTERACTION_ARCHETYPES

        names = tuple(a.strip() for a in args.archetypes.split(",") if a.strip())
        extra["archetypes"] = INTERACTION_ARCHETYPES if names == ("interaction",) else names
    res = write_synth_bag(
        args.output,
        frames=args.frames,
        width=w,
        height=h,
        fps=args.fps,
        seed=args.seed,
        view=args.view,
        mano=args.mano,
        start_time_s=args.start_time,
        hfov_deg=args.hfov,
        backgrounds=args.backgrounds,
        background_kinds=kinds,
        noise_std=args.noise,
        overwrite=args.overwrite,
        progress=not args.quiet,
        check_mediapipe=args.check_mediapipe,
        depth=args.depth,
        **extra,
    )
    print(
        f"wrote {res.path}: {res.frames} frames at {res.fps:g} fps, {w}x{h}, model {res.model}, "
        f"{1000 * res.seconds / max(res.frames, 1):.0f} ms/frame"
    )
    if res.mediapipe is not None:
        print(res.mediapipe.summary())
    return 0
