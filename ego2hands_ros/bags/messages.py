# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Standard messages (Header, Image, CompressedImage, CameraInfo) as rosbags objects.

No ROS runtime is needed: these are thin wrappers over :mod:`ego2hands_ros.msgconv`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .. import msgconv
from ..core.errors import InputError
from ..core.types import CameraIntrinsics

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

image_to_array = msgconv.image_to_array
stamp_to_ns = msgconv.stamp_ns


def _factory(store: Typestore | None) -> msgconv.RosbagsFactory:
    return msgconv.RosbagsFactory(store)


def header(stamp_ns: int, frame_id: str, store: Typestore | None = None) -> Any:
    """std_msgs/Header (a rosbags message object)."""
    return msgconv.header(_factory(store), stamp_ns, frame_id)


def image(
    rgb: np.ndarray,
    stamp_ns: int,
    frame_id: str,
    encoding: str = "rgb8",
    store: Typestore | None = None,
) -> Any:
    """sensor_msgs/Image from an (H, W, 3) uint8 array (or (H, W) for mono8)."""
    a = np.asarray(rgb)
    if a.dtype != np.uint8 or a.ndim not in (2, 3) or a.size == 0:
        raise InputError(
            f"image must be a non-empty uint8 (H, W[, C]) array, got {a.dtype} {a.shape}"
        )
    f = _factory(store)
    return msgconv.image_msg(f, a, msgconv.header(f, stamp_ns, frame_id), encoding)


def compressed_image(
    rgb: np.ndarray,
    stamp_ns: int,
    frame_id: str,
    fmt: str = "jpeg",
    quality: int = 90,
    store: Typestore | None = None,
) -> Any:
    """sensor_msgs/CompressedImage (image_transport's ``compressed`` format) of an image array."""
    f = _factory(store)
    return msgconv.compressed_image_msg(
        f, np.asarray(rgb), msgconv.header(f, stamp_ns, frame_id), fmt, quality
    )


def camera_info(
    K: CameraIntrinsics, stamp_ns: int, frame_id: str, store: Typestore | None = None
) -> Any:
    """sensor_msgs/CameraInfo with plumb_bob zero distortion, P = [K | 0]."""
    f = _factory(store)
    return msgconv.camera_info_msg(f, K, msgconv.header(f, stamp_ns, frame_id))
