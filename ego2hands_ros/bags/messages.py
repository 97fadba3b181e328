"""Building standard messages as rosbags objects (no ROS runtime): headers, images, camera infos."""

from __future__ import annotations

import numpy as np

from ..core.errors import InputError
from ..core.types import CameraIntrinsics
from .typestore import get_typestore


def header(stamp_ns: int, frame_id: str, store=None):
    store = store or get_typestore()
    T = store.types
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000)),
        frame_id=frame_id)


def stamp_to_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def image(rgb: np.ndarray, stamp_ns: int, frame_id: str, encoding: str = "rgb8", store=None):
    """sensor_msgs/Image from an (H, W, 3) uint8 array (or (H, W) for mono8)."""
    store = store or get_typestore()
    a = np.ascontiguousarray(rgb)
    if a.dtype != np.uint8 or a.ndim not in (2, 3) or a.size == 0:
        raise InputError(f"image must be a non-empty uint8 (H, W[, C]) array, got {a.dtype} {a.shape}")
    h, w = a.shape[:2]
    c = 1 if a.ndim == 2 else a.shape[2]
    return store.types["sensor_msgs/msg/Image"](
        header=header(stamp_ns, frame_id, store), height=h, width=w, encoding=encoding, is_bigendian=0,
        step=w * c, data=a.reshape(-1))


def camera_info(K: CameraIntrinsics, stamp_ns: int, frame_id: str, store=None):
    """sensor_msgs/CameraInfo with plumb_bob zero distortion, P = [K | 0]."""
    store = store or get_typestore()
    T = store.types
    k = K.K
    p = np.zeros((3, 4))
    p[:, :3] = k
    roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return T["sensor_msgs/msg/CameraInfo"](
        header=header(stamp_ns, frame_id, store), height=K.height, width=K.width, distortion_model="plumb_bob",
        d=np.zeros(5), k=k.reshape(-1), r=np.eye(3).reshape(-1), p=p.reshape(-1), binning_x=0, binning_y=0, roi=roi)


def image_to_array(msg) -> np.ndarray:
    """(H, W, 3) uint8 RGB (or (H, W) mono) view of an Image message with a known encoding."""
    enc = msg.encoding.lower()
    channels = {"rgb8": 3, "bgr8": 3, "mono8": 1, "rgba8": 4, "bgra8": 4, "8uc1": 1, "8uc3": 3, "8uc2": 2}.get(enc)
    if channels is None:
        raise InputError(f"unsupported image encoding {msg.encoding!r} (use rgb8, bgr8, rgba8, bgra8 or mono8)")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h == 0 or w == 0:
        raise InputError(f"image has zero size {w}x{h}")
    if step < w * channels or len(msg.data) < step * h:
        raise InputError(f"image step/data mismatch: {w}x{h} {enc} step={step} data={len(msg.data)} bytes")
    buf = np.frombuffer(bytes(msg.data) if not isinstance(msg.data, np.ndarray) else msg.data.tobytes(), np.uint8)
    a = buf[: step * h].reshape(h, step)[:, : w * channels].reshape(h, w, channels)
    if enc in ("bgr8", "bgra8"):
        a = a[..., [2, 1, 0]]
    elif enc == "rgba8":
        a = a[..., :3]
    if channels == 1:
        return a[..., 0]
    return np.ascontiguousarray(a)
