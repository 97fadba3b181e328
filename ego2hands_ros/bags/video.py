# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Packing a video or a directory of images into a bag (Image or CompressedImage, CameraInfo)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from ..core.errors import BagError, InputError
from ..core.types import CameraIntrinsics
from . import messages
from .writer import BagWriter

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")


@dataclass(frozen=True)
class PackOptions:
    image_topic: str = "/camera/image_raw"
    info_topic: str = "/camera/camera_info"
    frame_id: str = "camera_optical_frame"
    fps: float | None = None  # None: the video's own rate (images: 30)
    start_time_s: float | None = None  # None: now
    width: int | None = None  # resize to width x height when both are given
    height: int | None = None
    max_frames: int | None = None
    fx: float | None = None
    fy: float | None = None
    cx: float | None = None
    cy: float | None = None
    hfov_deg: float = 60.0  # used for the estimate when fx is not given
    compressed: str | None = None  # 'jpeg' | 'png': CompressedImage on <image_topic>/compressed
    quality: int = 90  # JPEG quality (0-100) with compressed='jpeg'

    @property
    def written_image_topic(self) -> str:
        """Return the bag's image topic: ``image_topic``, or ``<image_topic>/compressed``."""
        return (
            f"{self.image_topic.rstrip('/')}/compressed" if self.compressed else self.image_topic
        )


@dataclass
class PackResult:
    path: Path
    frames: int
    fps: float
    intrinsics: CameraIntrinsics
    estimated_intrinsics: bool
    notes: list[str] = field(default_factory=list)  # what went wrong reading the input


@dataclass
class VideoStream:
    """A decoded video or GIF: RGB frames, the container's rate, and what went wrong on the way.

    ``notes`` gains a line once the frames are exhausted if the file ended early (a GIF without its
    trailer byte, or fewer frames decoded than the container states): OpenCV then simply stops, so
    without the note a cut-off file would look like a shorter, complete clip.
    """

    frames: Iterator[np.ndarray]
    fps: float
    notes: list[str]


def _gif_is_cut(path: Path) -> bool:
    if path.suffix.lower() != ".gif":
        return False
    with open(path, "rb") as f:
        f.seek(0, 2)
        if f.tell() == 0:
            return False
        f.seek(-1, 2)
        return f.read(1) != b";"  # every complete GIF ends with the trailer byte 0x3B


def read_video(path: Path) -> VideoStream:
    """Open a video or GIF with OpenCV; raise InputError if no frame decodes."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path} does not exist")
    cap = cv2.VideoCapture(str(path))
    ok, first = cap.read() if cap.isOpened() else (False, None)
    if not ok or first is None:
        cap.release()
        raise InputError(f"{path}: cannot decode a frame (not a video or GIF OpenCV can read)")
    fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
    stated = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    notes: list[str] = []

    def gen() -> Iterator[np.ndarray]:
        n = 0
        try:
            frame = first
            while frame is not None:
                n += 1
                yield np.ascontiguousarray(frame[..., ::-1])
                ok, frame = cap.read()
                frame = frame if ok else None
        finally:
            cap.release()
        if _gif_is_cut(path) or 0 < n < stated:
            notes.append(
                f"{path.name} ends early (damaged or cut off): {n} frame"
                f"{'s' if n != 1 else ''} decoded"
                + (f" of {stated} stated" if n < stated else "")
            )

    return VideoStream(gen(), fps if 0 < fps < 1000 else 30.0, notes)


def _image_frames(directory: Path) -> Iterator[np.ndarray]:
    import cv2

    if not directory.is_dir():
        raise InputError(f"{directory} is not a directory")
    files = sorted(p for p in directory.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise InputError(f"{directory}: no images ({', '.join(IMAGE_SUFFIXES)})")
    size = None
    for f in files:
        img = cv2.imread(str(f), cv2.IMREAD_COLOR)
        if img is None:
            raise InputError(f"{f}: cannot decode image")
        if size is not None and img.shape[:2] != size:
            img = cv2.resize(img, (size[1], size[0]), interpolation=cv2.INTER_AREA)
        size = img.shape[:2]
        yield img[..., ::-1]


def _intrinsics(opts: PackOptions, w: int, h: int) -> tuple[CameraIntrinsics, bool]:
    if opts.fx is not None:
        fy = opts.fy if opts.fy is not None else opts.fx
        cx = opts.cx if opts.cx is not None else w / 2.0
        cy = opts.cy if opts.cy is not None else h / 2.0
        return CameraIntrinsics(opts.fx, fy, cx, cy, w, h), False
    return CameraIntrinsics.estimate(w, h, opts.hfov_deg), True


def pack_frames(
    frames: Iterator[np.ndarray],
    fps: float,
    out: Path,
    opts: PackOptions,
    overwrite: bool = False,
    progress: bool = True,
) -> PackResult:
    import cv2
    from tqdm import tqdm

    if fps <= 0:
        raise InputError(f"fps must be positive, got {fps}")
    if opts.compressed not in (None, "jpeg", "png"):
        raise InputError(f"compressed must be 'jpeg' or 'png', got {opts.compressed!r}")
    if not 0 <= opts.quality <= 100:
        raise InputError(f"JPEG quality must be in 0..100, got {opts.quality}")
    image_topic = opts.written_image_topic
    start_ns = int((opts.start_time_s if opts.start_time_s is not None else time.time()) * 1e9)
    period_ns = 1e9 / fps
    n = 0
    K = None
    estimated = False
    with BagWriter(out, overwrite=overwrite) as w:
        w.add_topic(
            image_topic,
            "sensor_msgs/msg/CompressedImage" if opts.compressed else "sensor_msgs/msg/Image",
        )
        w.add_topic(opts.info_topic, "sensor_msgs/msg/CameraInfo")
        for rgb in tqdm(
            frames, desc="packing", unit="frame", disable=not progress, total=opts.max_frames
        ):
            if opts.max_frames is not None and n >= opts.max_frames:
                break
            if opts.width and opts.height and rgb.shape[:2] != (opts.height, opts.width):
                rgb = cv2.resize(
                    np.ascontiguousarray(rgb),
                    (opts.width, opts.height),
                    interpolation=cv2.INTER_AREA,
                )
            h, wd = rgb.shape[:2]
            if K is None:
                K, estimated = _intrinsics(opts, wd, h)
            stamp = start_ns + int(round(n * period_ns))
            rgb = np.ascontiguousarray(rgb)
            if opts.compressed:
                msg = messages.compressed_image(
                    rgb, stamp, opts.frame_id, opts.compressed, opts.quality, store=w.store
                )
            else:
                msg = messages.image(rgb, stamp, opts.frame_id, store=w.store)
            w.write(image_topic, stamp, msg)
            w.write(
                opts.info_topic,
                stamp,
                messages.camera_info(K, stamp, opts.frame_id, store=w.store),
            )
            n += 1
        if n == 0:
            raise BagError("no frames were written")
    return PackResult(Path(out), n, fps, K, estimated)


def pack_video(
    video: Path, out: Path, opts: PackOptions, overwrite: bool = False, progress: bool = True
) -> PackResult:
    video = read_video(Path(video))
    res = pack_frames(video.frames, opts.fps or video.fps, out, opts, overwrite, progress)
    res.notes.extend(video.notes)
    return res


def pack_images(
    directory: Path, out: Path, opts: PackOptions, overwrite: bool = False, progress: bool = True
) -> PackResult:
    return pack_frames(
        _image_frames(Path(directory)), opts.fps or 30.0, out, opts, overwrite, progress
    )
