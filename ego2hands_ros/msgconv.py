# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The one place that knows ego2hands_msgs field names: core dataclasses <-> messages.

Works for both message worlds through a small factory: rclpy classes (nodes) and rosbags typestore
classes (bag tools, no ROS runtime). Constructors always receive every field, which both accept.
Decoding validates shapes and values and raises :class:`~ego2hands_ros.core.errors.InputError` (or
CalibrationError) so a node can log one warning and drop the message.
"""

from __future__ import annotations

import array
import importlib
from typing import Any, Iterable, Sequence

import numpy as np

from .core.errors import CalibrationError, InputError
from .core.geometry import wrist_frame
from .core.manofit.config import HandFitResult
from .core.types import CameraIntrinsics, HandDetection, HandPose2D, HandPose3DCanonical, HandSide

SIDE_LABEL = {HandSide.LEFT: 1, HandSide.RIGHT: 2}  # values in HandSegmentation.mask
#: HandTrack.STATE_* in value order
STATES = ("new", "tracking", "lost", "failed", "predicted")
#: The messages' side enum (UNKNOWN=0, LEFT=1, RIGHT=2); core HandSide values are LEFT=0, RIGHT=1.
_SIDE_TO_MSG = {HandSide.LEFT: 1, HandSide.RIGHT: 2}
_SIDE_FROM_MSG = {1: HandSide.LEFT, 2: HandSide.RIGHT}


def side_to_msg(side: HandSide) -> int:
    """Core side -> the messages' ``side`` value (LEFT=1, RIGHT=2)."""
    return _SIDE_TO_MSG[HandSide(side)]


def side_from_msg(value: int) -> HandSide:
    """Map a message ``side`` value to the core side.

    InputError for UNKNOWN (0, e.g. a zeroed message) or junk.
    """
    try:
        return _SIDE_FROM_MSG[int(value)]
    except (KeyError, TypeError, ValueError) as err:
        raise InputError(f"hand side {value!r} is not LEFT (1) or RIGHT (2)") from err


class RclpyFactory:
    """Message classes from the installed rclpy Python packages."""

    bytes_as_numpy = False

    def cls(self, msgtype: str) -> type:
        pkg, kind, name = msgtype.split("/")
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)

    @staticmethod
    def f32_seq(a: np.ndarray) -> Any:
        # array.array from bytes is ~15x faster for rclpy than assigning a numpy array
        # (ros-from-pip.md).
        return array.array("f", np.ascontiguousarray(a, np.float32).tobytes())

    @staticmethod
    def u8_seq(a: np.ndarray) -> Any:
        return np.ascontiguousarray(a, np.uint8).tobytes()


class RosbagsFactory:
    """Message classes from a rosbags typestore (default: the project's, with ego2hands_msgs)."""

    def __init__(self, store: Any = None) -> None:
        if store is None:
            from .bags.typestore import get_typestore

            store = get_typestore()
        self.store = store

    def cls(self, msgtype: str) -> type:
        return self.store.types[msgtype]

    @staticmethod
    def f32_seq(a: np.ndarray) -> Any:
        return np.ascontiguousarray(a, np.float32).reshape(-1)

    @staticmethod
    def u8_seq(a: np.ndarray) -> Any:
        return np.ascontiguousarray(a, np.uint8).reshape(-1)


#: Either message world (the converters only call ``cls``, ``f32_seq`` and ``u8_seq``).
Factory = RclpyFactory | RosbagsFactory


# ----------------------------------------------------------------------------------------------
# headers
def stamp_ns(header_or_stamp: Any) -> int:
    """Return the project's one stamp: nanoseconds since the epoch, of a Header or a Time."""
    st = getattr(header_or_stamp, "stamp", header_or_stamp)
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


def header(f: Factory, stamp: int, frame_id: str) -> Any:
    Time = f.cls("builtin_interfaces/msg/Time")
    return f.cls("std_msgs/msg/Header")(
        stamp=Time(sec=int(stamp // 1_000_000_000), nanosec=int(stamp % 1_000_000_000)),
        frame_id=str(frame_id),
    )


def copy_header(f: Factory, h: Any) -> Any:
    return header(f, stamp_ns(h), h.frame_id)


# ----------------------------------------------------------------------------------------------
# images
_CHANNELS = {
    "rgb8": 3,
    "bgr8": 3,
    "mono8": 1,
    "rgba8": 4,
    "bgra8": 4,
    "8uc1": 1,
    "8uc2": 2,
    "8uc3": 3,
    "8uc4": 4,
}


def image_to_array(msg: Any) -> np.ndarray:
    """Convert an Image message to (H, W, 3) uint8 RGB, or (H, W[, C]) for mono8/8UCn.

    InputError on bad input.
    """
    enc = str(msg.encoding).lower()
    channels = _CHANNELS.get(enc)
    if channels is None:
        raise InputError(
            f"unsupported image encoding {msg.encoding!r} (supported: {', '.join(_CHANNELS)})"
        )
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h == 0 or w == 0:
        raise InputError(f"image has zero size ({w}x{h})")
    buf = (
        np.frombuffer(msg.data, np.uint8)
        if not isinstance(msg.data, np.ndarray)
        else msg.data.view(np.uint8)
    )
    if step < w * channels or buf.size < step * h:
        raise InputError(
            f"image step/data mismatch: {w}x{h} {enc} needs step >= {w * channels} and "
            f"{step * h} bytes, got step={step} and {buf.size} bytes"
        )
    a = buf[: step * h].reshape(h, step)[:, : w * channels].reshape(h, w, channels)
    if enc in ("bgr8", "bgra8"):
        a = a[..., 2::-1]
    elif enc == "rgba8":
        a = a[..., :3]
    if channels == 1:
        return a[..., 0]
    return np.ascontiguousarray(a)


def image_msg(f: Factory, img: np.ndarray, hdr: Any, encoding: str = "rgb8") -> Any:
    a = np.ascontiguousarray(img, np.uint8)
    if a.ndim not in (2, 3) or a.size == 0:
        raise InputError(f"image must be a non-empty (H, W[, C]) array, got {a.shape}")
    h, w = a.shape[:2]
    c = 1 if a.ndim == 2 else a.shape[2]
    return f.cls("sensor_msgs/msg/Image")(
        header=hdr,
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=0,
        step=w * c,
        data=f.u8_seq(a.reshape(-1)),
    )


def empty_image(f: Factory, hdr: Any) -> Any:
    return f.cls("sensor_msgs/msg/Image")(
        header=hdr,
        height=0,
        width=0,
        encoding="",
        is_bigendian=0,
        step=0,
        data=f.u8_seq(np.zeros(0, np.uint8)),
    )


#: image_transport's ``compressed`` formats that decode to colour/grey pixels (not compressedDepth)
COMPRESSED_FORMATS = ("jpeg", "jpg", "png")


def compressed_image_to_array(msg: Any) -> np.ndarray:
    """sensor_msgs/CompressedImage -> (H, W, 3) uint8 RGB, or (H, W) for a grey image.

    ``format`` follows image_transport's compressed plugin (``"bgr8; jpeg compressed bgr8"``,
    ``"mono8; png compressed mono8"``) or is a bare ``jpeg`` / ``png``. InputError when the format
    is not a jpeg/png image (e.g. compressedDepth) or the bytes do not decode.
    """
    import cv2

    fmt = str(msg.format).lower()
    kind = fmt.split(";")[-1].split()[0] if fmt.strip() else ""
    if kind not in COMPRESSED_FORMATS or "compresseddepth" in fmt.replace(" ", ""):
        raise InputError(
            f"unsupported CompressedImage format {msg.format!r} (jpeg or png images only)"
        )
    buf = (
        np.frombuffer(msg.data, np.uint8)
        if not isinstance(msg.data, np.ndarray)
        else msg.data.view(np.uint8)
    )
    if buf.size == 0:
        raise InputError("CompressedImage has no data")
    img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    if img is None or img.size == 0:
        raise InputError(f"CompressedImage ({msg.format!r}, {buf.size} bytes) does not decode")
    if img.dtype != np.uint8:
        raise InputError(f"CompressedImage decodes to {img.dtype} pixels, expected 8-bit")
    if img.ndim == 2:
        return img
    if img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    return np.ascontiguousarray(img[..., ::-1])


def compressed_image_msg(
    f: Factory, img: np.ndarray, hdr: Any, fmt: str = "jpeg", quality: int = 90
) -> Any:
    """Encode (H, W, 3) RGB or (H, W) grey uint8 as sensor_msgs/CompressedImage.

    In image_transport's format.
    """
    import cv2

    a = np.ascontiguousarray(img, np.uint8)
    if a.ndim not in (2, 3) or a.size == 0 or (a.ndim == 3 and a.shape[2] != 3):
        raise InputError(f"image must be a non-empty (H, W) or (H, W, 3) array, got {a.shape}")
    if fmt not in ("jpeg", "png"):
        raise InputError(f"compressed format must be 'jpeg' or 'png', got {fmt!r}")
    enc = "mono8" if a.ndim == 2 else "bgr8"
    bgr = a if a.ndim == 2 else a[..., ::-1]
    opts = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if fmt == "jpeg" else []
    ok, data = cv2.imencode(".jpg" if fmt == "jpeg" else ".png", bgr, opts)
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 image
        raise InputError(f"could not encode a {a.shape} image as {fmt}")
    src = "mono8" if a.ndim == 2 else "rgb8"
    return f.cls("sensor_msgs/msg/CompressedImage")(
        header=hdr, format=f"{src}; {fmt} compressed {enc}", data=f.u8_seq(data.reshape(-1))
    )


def depth_image_to_metres(msg: Any) -> np.ndarray:
    """Convert a depth Image to (H, W) float32 metres, NaN where there is no measurement.

    The encodings are 16UC1 millimetres or 32FC1 metres (REP 118). InputError for another encoding,
    zero size or a step/data mismatch.
    """
    from .core.manofit.depth import DEPTH_ENCODINGS, depth_to_metres

    enc = str(msg.encoding).upper()
    enc = "16UC1" if enc == "MONO16" else enc
    if enc not in DEPTH_ENCODINGS:
        raise InputError(
            f"unsupported depth encoding {msg.encoding!r}: expected 16UC1 (mm) or " "32FC1 (m)"
        )
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h == 0 or w == 0:
        raise InputError(f"depth image has zero size ({w}x{h})")
    size = 2 if enc == "16UC1" else 4
    data = msg.data
    buf = data.view(np.uint8) if isinstance(data, np.ndarray) else np.frombuffer(data, np.uint8)
    if step < w * size or buf.size < step * h:
        raise InputError(
            f"depth image step/data mismatch: {w}x{h} {enc} needs step >= {w * size} "
            f"and {step * h} bytes, got step={step} and {buf.size} bytes"
        )
    order = ">" if msg.is_bigendian else "<"
    dt = np.dtype(np.uint16 if size == 2 else np.float32).newbyteorder(order)
    rows = np.ascontiguousarray(buf[: step * h].reshape(h, step)[:, : w * size])
    return depth_to_metres(rows.view(dt).astype(dt.newbyteorder("=")).reshape(h, w), enc)


def depth_image_msg(f: Factory, depth_mm: np.ndarray, hdr: Any) -> Any:
    """(H, W) uint16 millimetres (0 = no measurement) -> a 16UC1 sensor_msgs/Image."""
    a = np.ascontiguousarray(depth_mm)
    if a.ndim != 2 or a.size == 0 or a.dtype != np.uint16:
        raise InputError(
            f"depth must be a non-empty (H, W) uint16 array in mm, got {a.shape} " f"{a.dtype}"
        )
    h, w = a.shape
    data = f.u8_seq(a.astype("<u2").view(np.uint8).reshape(-1))
    return f.cls("sensor_msgs/msg/Image")(
        header=hdr, height=h, width=w, encoding="16UC1", is_bigendian=0, step=w * 2, data=data
    )


def any_image_to_array(msg: Any) -> np.ndarray:
    """Convert an Image or CompressedImage (told apart by ``format``) to pixels.

    As the two functions above.
    """
    if hasattr(msg, "format"):
        return compressed_image_to_array(msg)
    return image_to_array(msg)


def camera_info_to_intrinsics(msg: Any) -> CameraIntrinsics:
    """Convert CameraInfo to CameraIntrinsics (K only).

    CalibrationError for a zero/singular K or zero size.
    """
    if int(msg.width) <= 0 or int(msg.height) <= 0:
        raise CalibrationError(f"CameraInfo has zero image size ({msg.width}x{msg.height})")
    return CameraIntrinsics.from_K(np.asarray(msg.k, float), int(msg.width), int(msg.height))


def camera_info_distortion(msg: Any) -> Any:
    """Return CameraInfo's D as a Distortion of its K, or None when D is zero/empty.

    The type is :class:`~ego2hands_ros.core.geometry.distortion.Distortion`. CalibrationError for
    an unsupported model or a wrong number of coefficients.
    """
    from .core.geometry.distortion import Distortion

    return Distortion.create(
        str(msg.distortion_model), np.asarray(msg.d, float), np.asarray(msg.k, float)
    )


def camera_info_rectified_intrinsics(msg: Any) -> CameraIntrinsics:
    """Return P's left 3x3 as intrinsics: a rectified image's camera (``image_rect``; no D)."""
    if int(msg.width) <= 0 or int(msg.height) <= 0:
        raise CalibrationError(f"CameraInfo has zero image size ({msg.width}x{msg.height})")
    P = np.asarray(msg.p, float).reshape(3, 4)
    if not np.any(P):
        raise CalibrationError(
            "CameraInfo has no projection matrix P (all zero) for a rectified image"
        )
    return CameraIntrinsics.from_K(P[:, :3], int(msg.width), int(msg.height))


def camera_info_msg(f: Factory, K: CameraIntrinsics, hdr: Any) -> Any:
    p = np.zeros((3, 4))
    p[:, :3] = K.K
    roi = f.cls("sensor_msgs/msg/RegionOfInterest")(
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    return f.cls("sensor_msgs/msg/CameraInfo")(
        header=hdr,
        height=K.height,
        width=K.width,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=K.K.reshape(-1),
        r=np.eye(3).reshape(-1),
        p=p.reshape(-1),
        binning_x=0,
        binning_y=0,
        roi=roi,
    )


# ----------------------------------------------------------------------------------------------
# stage 1
def _finite(a: np.ndarray, what: str) -> np.ndarray:
    if not np.all(np.isfinite(a)):
        raise InputError(f"{what} contains NaN or inf")
    return a


def segmentation_msg(
    f: Factory, hdr: Any, dets: Sequence[HandDetection], width: int, height: int
) -> Any:
    """Build HandSegmentation from stage-1 detections; masks merged into one label image."""
    Det = f.cls("ego2hands_msgs/msg/HandDetection")
    hands = []
    label = None
    energy = None
    for d in dets:
        side = HandSide(d.side)
        lab = 0
        if d.mask is not None:
            if label is None:
                label = np.zeros((height, width), np.uint8)
            if d.mask.shape != (height, width):
                raise InputError(
                    f"mask shape {d.mask.shape} differs from the image {height}x{width}"
                )
            lab = SIDE_LABEL[side]
            label[d.mask > 0] = lab
        if d.energy is not None:
            if energy is None:
                energy = np.zeros((height, width, 2), np.uint8)
            energy[..., 0 if side == HandSide.LEFT else 1] = np.clip(
                np.round(d.energy * 255), 0, 255
            )
        kp = (
            np.zeros(0, np.float32)
            if d.keypoints is None
            else np.asarray(d.keypoints, np.float32).reshape(-1)
        )
        kc = (
            np.zeros(0, np.float32)
            if d.keypoint_confidence is None
            else np.asarray(d.keypoint_confidence, np.float32).reshape(-1)
        )
        hands.append(
            Det(
                side=side_to_msg(side),
                score=float(d.score),
                box=np.asarray(d.box, np.float32).reshape(4),
                mask_label=lab,
                landmarks=f.f32_seq(kp),
                landmark_confidence=f.f32_seq(kc),
                world_landmarks=f.f32_seq(_world_values(d.world_landmarks)),
                landmark_depth=f.f32_seq(_depth_values(d.landmark_depth)),
            )
        )
    mask_msg = image_msg(f, label, hdr, "mono8") if label is not None else empty_image(f, hdr)
    energy_msg = image_msg(f, energy, hdr, "8UC2") if energy is not None else empty_image(f, hdr)
    return f.cls("ego2hands_msgs/msg/HandSegmentation")(
        header=hdr, mask=mask_msg, energy=energy_msg, hands=hands
    )


def segmentation_from_msg(msg: Any, with_masks: bool = True) -> list[HandDetection]:
    label = None
    if with_masks and int(msg.mask.width) > 0:
        label = image_to_array(msg.mask)
        if label.ndim != 2:
            raise InputError(f"HandSegmentation.mask must be mono8, got {msg.mask.encoding}")
    out = []
    for h in msg.hands:
        box = _finite(np.asarray(h.box, np.float64), "detection box")
        kp = np.asarray(h.landmarks, np.float64)
        kc = np.asarray(h.landmark_confidence, np.float64)
        if kp.size not in (0, 42) or kc.size not in (0, 21):
            raise InputError(
                f"detection landmarks must be 42 and 21 values, got {kp.size} and {kc.size}"
            )
        mask = None
        if label is not None and h.mask_label:
            mask = np.where(label == h.mask_label, 255, 0).astype(np.uint8)
        out.append(
            HandDetection(
                side=side_from_msg(h.side),
                box=box,
                score=float(h.score),
                mask=mask,
                keypoints=_finite(kp.reshape(21, 2), "detection landmarks") if kp.size else None,
                keypoint_confidence=kc if kc.size else None,
                world_landmarks=_world_from(h.world_landmarks),
                landmark_depth=_depth_from(h.landmark_depth),
            )
        )
    return out


def _depth_values(depth: np.ndarray | None) -> np.ndarray:
    """(21,) landmark depths (or None) -> the 21 (or 0) values of a ``landmark_depth`` field."""
    if depth is None:
        return np.zeros(0, np.float32)
    return np.asarray(depth, np.float32).reshape(21)


def _depth_from(values: Any) -> np.ndarray | None:
    """Return the values of a ``landmark_depth`` field as (21,), or None when it is empty.

    (Bags recorded before the field existed are upgraded by the reader: the field is empty.)
    """
    d = np.asarray(values, np.float64)
    if d.size == 0:
        return None
    if d.size != 21:
        raise InputError(f"landmark_depth must be 21 values, got {d.size}")
    return _finite(d, "landmark depths")


def _world_values(world: np.ndarray | None) -> np.ndarray:
    """(21, 3) world landmarks (or None) -> the 63 (or 0) values of a ``world_landmarks`` field."""
    if world is None:
        return np.zeros(0, np.float32)
    return np.asarray(world, np.float32).reshape(63)


def _world_from(values: Any) -> np.ndarray | None:
    w = np.asarray(values, np.float64)
    if w.size == 0:
        return None
    if w.size != 63:
        raise InputError(f"world_landmarks must be 63 values (21 x 3), got {w.size}")
    return _finite(w.reshape(21, 3), "world landmarks")


# ----------------------------------------------------------------------------------------------
# stage 2
def poses2d_msg(
    f: Factory,
    hdr: Any,
    poses: Sequence[HandPose2D],
    width: int,
    height: int,
    include_heatmaps: bool = True,
) -> Any:
    K2 = f.cls("ego2hands_msgs/msg/HandKeypoints2D")
    hands = []
    for p in poses:
        hm = p.heatmaps if include_heatmaps else None
        size = 0 if hm is None else int(hm.shape[-1])
        crop = (
            np.zeros(6)
            if p.crop_to_image is None
            else np.asarray(p.crop_to_image, np.float64).reshape(6)
        )
        hands.append(
            K2(
                side=side_to_msg(p.side),
                score=float(p.score),
                keypoints=np.asarray(p.keypoints, np.float32).reshape(42),
                confidence=np.asarray(p.confidence, np.float32).reshape(21),
                heatmap_size=size,
                heatmaps=f.f32_seq(np.zeros(0) if hm is None else hm),
                crop_to_image=crop,
                world_landmarks=f.f32_seq(_world_values(p.world_landmarks)),
                landmark_depth=f.f32_seq(_depth_values(p.landmark_depth)),
            )
        )
    return f.cls("ego2hands_msgs/msg/HandPoses2D")(
        header=hdr, image_width=int(width), image_height=int(height), hands=hands
    )


def poses2d_from_msg(
    msg: Any, expect_heatmap_size: int | None = None, with_heatmaps: bool = True
) -> list[HandPose2D]:
    """Convert HandPoses2D to stage-2 poses.

    ``with_heatmaps=False`` skips decoding and checking the heatmaps (``heatmaps`` is then None),
    for consumers that do not use them.
    """
    out = []
    for h in msg.hands:
        kp = _finite(np.asarray(h.keypoints, np.float64).reshape(21, 2), "2D keypoints")
        conf = _finite(np.asarray(h.confidence, np.float64).reshape(21), "2D keypoint confidences")
        hm = None
        n = len(h.heatmaps) if with_heatmaps else 0
        if n:
            s = int(h.heatmap_size)
            if s <= 0 or n != 21 * s * s:
                raise InputError(f"heatmaps have {n} values, expected 21 x {s} x {s}")
            if expect_heatmap_size is not None and s != expect_heatmap_size:
                raise InputError(
                    f"heatmaps are {s}x{s}, expected {expect_heatmap_size}x{expect_heatmap_size}"
                )
            hm = _finite(
                (
                    np.frombuffer(h.heatmaps, np.float32).reshape(21, s, s)
                    if not isinstance(h.heatmaps, np.ndarray)
                    else np.asarray(h.heatmaps, np.float32).reshape(21, s, s)
                ),
                "heatmaps",
            )
        crop = np.asarray(h.crop_to_image, np.float64).reshape(2, 3)
        out.append(
            HandPose2D(
                side=side_from_msg(h.side),
                keypoints=kp,
                confidence=conf,
                heatmaps=hm,
                crop_to_image=crop if np.any(crop) else None,
                score=float(h.score),
                world_landmarks=_world_from(h.world_landmarks),
                landmark_depth=_depth_from(h.landmark_depth),
            )
        )
    return out


# ----------------------------------------------------------------------------------------------
# stage 3
def canonical_msg(f: Factory, hdr: Any, hands: Sequence[HandPose3DCanonical]) -> Any:
    K3 = f.cls("ego2hands_msgs/msg/HandKeypoints3D")
    items = [
        K3(
            side=side_to_msg(h.side),
            joints=np.asarray(h.joints, np.float32).reshape(63),
            confidence=np.asarray(h.confidence, np.float32).reshape(21),
            source=str(h.source),
        )
        for h in hands
    ]
    return f.cls("ego2hands_msgs/msg/HandPoses3DCanonical")(header=hdr, hands=items)


def canonical_from_msg(msg: Any) -> list[HandPose3DCanonical]:
    return [
        HandPose3DCanonical(
            side=side_from_msg(h.side),
            joints=_finite(np.asarray(h.joints, np.float64).reshape(21, 3), "canonical joints"),
            confidence=np.asarray(h.confidence, np.float64).reshape(21),
            source=str(h.source) or "network",
        )
        for h in msg.hands
    ]


# ----------------------------------------------------------------------------------------------
# stage 4
def tracks_msg(f: Factory, hdr: Any, tracks: Iterable[HandFitResult], model: str = "open") -> Any:
    """Build HandTracks from ManoFit results (the core type of HandTrack)."""
    T = f.cls("ego2hands_msgs/msg/HandTrack")
    Point = f.cls("geometry_msgs/msg/Point")
    Pose = f.cls("geometry_msgs/msg/Pose")
    Quat = f.cls("geometry_msgs/msg/Quaternion")
    items = []
    for t in tracks:
        j = np.asarray(t.joints, np.float64).reshape(21, 3)
        state = str(t.state)
        pos, q = wrist_frame(j, t.side)
        pose = Pose(
            position=Point(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
            orientation=Quat(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
        )
        items.append(
            T(
                side=side_to_msg(t.side),
                side_confidence=float(t.side_confidence),
                track_id=max(int(t.track_id), 0),  # -1 (no track yet) -> 0
                state=STATES.index(state) if state in STATES else STATES.index("failed"),
                shape=np.asarray(t.shape, np.float32).reshape(10),
                pose=np.asarray(t.pose, np.float32).reshape(45),
                global_orient=np.asarray(t.global_orient, np.float32).reshape(3),
                translation=np.asarray(t.transl, np.float32).reshape(3),
                joints=[Point(x=x, y=y, z=z) for x, y, z in j.tolist()],
                wrist_pose=pose,
                hand_scale=float(t.hand_scale),
                residual_2d_px=float(t.residual_2d_px),
                residual_3d=float(t.residual_3d),
                iterations=int(t.iterations),
                fit_time_ms=float(t.time_ms),
            )
        )
    return f.cls("ego2hands_msgs/msg/HandTracks")(header=hdr, model=model, hands=items)


def tracks_from_msg(msg: Any) -> list[HandFitResult]:
    """Convert HandTracks to ManoFit results (``ok`` unless the state is lost or failed)."""
    out = []
    for t in msg.hands:
        state = STATES[int(t.state)] if int(t.state) < len(STATES) else "failed"
        out.append(
            HandFitResult(
                side=side_from_msg(t.side),
                track_id=int(t.track_id),
                state=state,
                ok=state not in ("lost", "failed"),
                shape=np.asarray(t.shape, np.float64),
                pose=np.asarray(t.pose, np.float64),
                global_orient=np.asarray(t.global_orient, np.float64),
                transl=np.asarray(t.translation, np.float64),
                joints=np.array([[p.x, p.y, p.z] for p in t.joints], np.float64).reshape(21, 3),
                residual_2d_px=float(t.residual_2d_px),
                residual_3d=float(t.residual_3d),
                iterations=int(t.iterations),
                time_ms=float(t.fit_time_ms),
                hand_scale=float(t.hand_scale),
                side_confidence=float(t.side_confidence),
            )
        )
    return out


# ---------------------------------------------------------------------------------------------- TF
#: HandTrack states whose joints are shown on /tf (measured or predicted this frame)
TF_STATES = ("new", "tracking", "predicted")


def hand_frame_names(side: HandSide, prefix: str = "") -> tuple[str, ...]:
    """Return the TF child frame names of one hand: the wrist frame, then one per keypoint.

    The wrist frame is ``<prefix><side>_hand``, the keypoints' ``<prefix><side>_hand_<keypoint>``
    (:data:`~ego2hands_ros.core.joints.KEYPOINT_NAMES`).
    """
    from .core.joints import KEYPOINT_NAMES

    root = f"{prefix}{HandSide(side).name.lower()}_hand"
    return (root, *(f"{root}_{k}" for k in KEYPOINT_NAMES))


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    """(x, y, z, w) unit quaternion -> (3, 3) rotation matrix."""
    x, y, z, w = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def tf_message(f: Factory, tracks: Any, prefix: str = "", joints: bool = False) -> Any:
    """Build a tf2_msgs/TFMessage from a HandTracks message.

    Per shown hand: its wrist frame (``wrist_pose``) under the tracks' header frame_id (the
    image's), and with ``joints`` its 21 keypoints as frames under the wrist frame (translation
    only). Lost and failed tracks and non-finite poses are left out.
    """
    TS = f.cls("geometry_msgs/msg/TransformStamped")
    Tf = f.cls("geometry_msgs/msg/Transform")
    V3 = f.cls("geometry_msgs/msg/Vector3")
    Q = f.cls("geometry_msgs/msg/Quaternion")
    out = []

    def add(parent: str, child: str, t: np.ndarray, q: np.ndarray) -> None:
        hdr = header(f, stamp_ns(tracks.header), parent)
        out.append(
            TS(
                header=hdr,
                child_frame_id=child,
                transform=Tf(
                    translation=V3(x=float(t[0]), y=float(t[1]), z=float(t[2])),
                    rotation=Q(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
                ),
            )
        )

    for h in tracks.hands:
        state = STATES[int(h.state)] if int(h.state) < len(STATES) else "failed"
        p, o = h.wrist_pose.position, h.wrist_pose.orientation
        t = np.array([p.x, p.y, p.z])
        q = np.array([o.x, o.y, o.z, o.w])
        if (
            state not in TF_STATES
            or int(h.side) not in _SIDE_FROM_MSG
            or not np.all(np.isfinite([*t, *q]))
            or np.linalg.norm(q) < 1e-6
        ):
            continue
        names = hand_frame_names(side_from_msg(h.side), prefix)
        add(tracks.header.frame_id, names[0], t, q)
        if joints:
            R = _quat_matrix(q)
            for name, pt in zip(names[1:], h.joints):
                local = R.T @ (np.array([pt.x, pt.y, pt.z]) - t)
                if np.all(np.isfinite(local)):
                    add(names[0], name, local, np.array([0.0, 0.0, 0.0, 1.0]))
    return f.cls("tf2_msgs/msg/TFMessage")(transforms=out)
