# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Live view in the Foxglove app without a ROS install (the foxglove-sdk WebSocket server).

The server is fed from the pipeline's topics by an rclpy node in the ``ego2hands run --foxglove``
process.

Channels (open ``config/foxglove_layout.json`` in Foxglove, connect to ``ws://HOST:8765``):

==========================  ========================  =============================================
topic                       schema                    content
==========================  ========================  =============================================
``/hands/annotated``        foxglove.RawImage         the image with 2D keypoints and fitted
                                                      skeletons
``/hands/scene``            foxglove.SceneUpdate      per hand: 21 joint spheres and the bones,
                                                      metres, in the image's frame_id
``/hands/tracks``           JSON                      per hand: side, track id, state, wrist
                                                      position, hand scale, residuals, fit time
``/tf``                     foxglove.FrameTransforms  the wrist frames (as /tf of manofit_node)
==========================  ========================  =============================================

:class:`FoxgloveView` (no rclpy) owns the server and channels; :class:`FoxgloveBridge` is the rclpy
node that subscribes ``hands/annotated`` and ``hands/tracks`` and forwards them.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from .core.errors import Ego2HandsError, InputError
from .core.joints import BONES
from .core.manofit.config import HandFitResult
from .core.types import HandSide

#: RGBA per side (left blue, right orange), as the annotated image draws them
COLORS = {HandSide.LEFT: (0.2, 0.5, 1.0, 1.0), HandSide.RIGHT: (1.0, 0.55, 0.1, 1.0)}
SHOWN_STATES = ("new", "tracking", "predicted")


def _stamp(stamp_ns: int):
    from foxglove.messages import Timestamp

    return Timestamp(int(stamp_ns // 1_000_000_000), int(stamp_ns % 1_000_000_000))


def tracks_json(results: list[HandFitResult], stamp_ns: int, frame_id: str) -> dict[str, Any]:
    """Return the ``/hands/tracks`` JSON message of one frame."""
    hands = []
    for r in results:
        hands.append(
            {
                "side": HandSide(r.side).name.lower(),
                "track_id": int(r.track_id),
                "state": r.state,
                "wrist_m": (
                    [float(v) for v in r.joints[0]] if np.all(np.isfinite(r.joints[0])) else None
                ),
                "hand_scale": float(r.hand_scale),
                "residual_2d_px": _num(r.residual_2d_px),
                "fit_time_ms": float(r.time_ms),
            }
        )
    return {"stamp_ns": int(stamp_ns), "frame_id": frame_id, "hands": hands}


def _num(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


class FoxgloveView:
    """A foxglove-sdk WebSocket server with the pipeline's channels (``port=0``: a free port)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, name: str = "ego2hands") -> None:
        import foxglove
        from foxglove.channels import FrameTransformsChannel, RawImageChannel, SceneUpdateChannel

        if not 0 <= int(port) <= 65535:
            raise InputError(f"Foxglove port must be in 0..65535, got {port}")
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(
                name=name, host=host, port=int(port), context=self.context
            )
        except (
            Exception
        ) as err:  # noqa: BLE001 - the SDK raises its own error types (address in use, ...)
            raise Ego2HandsError(
                f"cannot start the Foxglove server on {host}:{port}: {err}"
            ) from err
        self.image = RawImageChannel("/hands/annotated", context=self.context)
        self.scene = SceneUpdateChannel("/hands/scene", context=self.context)
        self.tf = FrameTransformsChannel("/tf", context=self.context)
        self.tracks = foxglove.Channel(
            "/hands/tracks", message_encoding="json", context=self.context
        )
        self._lock = threading.Lock()

    @property
    def port(self) -> int:
        return int(self.server.port)

    def log_image(self, rgb: np.ndarray, stamp_ns: int, frame_id: str) -> None:
        """Send an (H, W, 3) uint8 RGB (or (H, W) mono) image on ``/hands/annotated``."""
        from foxglove.messages import RawImage

        a = np.ascontiguousarray(rgb, np.uint8)
        enc = "mono8" if a.ndim == 2 else "rgb8"
        msg = RawImage(
            timestamp=_stamp(stamp_ns),
            frame_id=frame_id,
            width=a.shape[1],
            height=a.shape[0],
            encoding=enc,
            step=a.shape[1] * (1 if a.ndim == 2 else 3),
            data=a.tobytes(),
        )
        with self._lock:
            self.image.log(msg, log_time=int(stamp_ns))

    def log_tracks(self, results: list[HandFitResult], stamp_ns: int, frame_id: str) -> None:
        """Send one frame's tracks on ``/hands/scene``, ``/hands/tracks`` and ``/tf``.

        ``/hands/scene`` carries the 3D skeletons.

        ``/hands/tracks`` is JSON.
        """
        from foxglove.messages import (
            Color,
            FrameTransform,
            FrameTransforms,
            LinePrimitive,
            LinePrimitiveLineType,
            Point3,
            Pose,
            Quaternion,
            SceneEntity,
            SceneUpdate,
            SpherePrimitive,
            Vector3,
        )

        from .core.geometry import wrist_frame

        ts = _stamp(stamp_ns)
        entities, transforms = [], []
        for r in results:
            j = np.asarray(r.joints, float)
            if r.state not in SHOWN_STATES or not np.all(np.isfinite(j)):
                continue
            side = HandSide(r.side)
            color = Color(
                r=COLORS[side][0], g=COLORS[side][1], b=COLORS[side][2], a=COLORS[side][3]
            )
            spheres = [
                SpherePrimitive(
                    pose=Pose(
                        position=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                        orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
                    ),
                    size=Vector3(x=0.012, y=0.012, z=0.012),
                    color=color,
                )
                for p in j
            ]
            points = [
                Point3(x=float(j[k][0]), y=float(j[k][1]), z=float(j[k][2]))
                for bone in BONES
                for k in bone
            ]
            lines = [
                LinePrimitive(
                    type=LinePrimitiveLineType.LineList,
                    thickness=0.005,
                    points=points,
                    color=color,
                )
            ]
            entities.append(
                SceneEntity(
                    timestamp=ts,
                    frame_id=frame_id,
                    id=f"{side.name.lower()}_hand",
                    spheres=spheres,
                    lines=lines,
                )
            )
            pos, q = wrist_frame(j, side)
            transforms.append(
                FrameTransform(
                    timestamp=ts,
                    parent_frame_id=frame_id,
                    child_frame_id=f"{side.name.lower()}_hand",
                    translation=Vector3(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
                    rotation=Quaternion(
                        x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])
                    ),
                )
            )
        with self._lock:
            self.scene.log(SceneUpdate(entities=entities), log_time=int(stamp_ns))
            self.tracks.log(tracks_json(results, stamp_ns, frame_id), log_time=int(stamp_ns))
            if transforms:
                self.tf.log(FrameTransforms(transforms=transforms), log_time=int(stamp_ns))

    def close(self) -> None:
        self.server.stop()


class FoxgloveBridge:
    """An rclpy node forwarding a namespace's annotated image and tracks to a FoxgloveView.

    The view is a :class:`FoxgloveView`.

    The node has its own context and thread and forwards ``hands/annotated`` and ``hands/tracks``.
    Bad messages are skipped with a counted, rate-limited warning.
    """

    def __init__(
        self, view: FoxgloveView, namespace: str = "", args: list[str] | None = None
    ) -> None:
        import rclpy
        from ego2hands_msgs.msg import HandTracks
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import Image

        from . import msgconv
        from .nodes.base import SENSOR_QOS, STAGE_QOS

        self.view = view
        self.msgconv = msgconv
        self.skipped = 0
        self.ctx = rclpy.Context()
        rclpy.init(args=args, context=self.ctx)
        self.node = rclpy.create_node(
            "foxglove_bridge", namespace=namespace or "", context=self.ctx
        )
        self.node.create_subscription(Image, "hands/annotated", self._on_image, SENSOR_QOS)
        self.node.create_subscription(HandTracks, "hands/tracks", self._on_tracks, STAGE_QOS)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name="foxglove_bridge", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            self.ex.spin()
        except ExternalShutdownException:
            pass

    def _skip(self, what: str, err: Exception) -> None:
        self.skipped += 1
        self.node.get_logger().warning(
            f"foxglove: skipping a {what} message: {err}", throttle_duration_sec=5.0
        )

    def _on_image(self, msg) -> None:
        try:
            img = self.msgconv.any_image_to_array(msg)
            self.view.log_image(img, self.msgconv.stamp_ns(msg.header), msg.header.frame_id)
        except Ego2HandsError as err:
            self._skip("hands/annotated", err)

    def _on_tracks(self, msg) -> None:
        try:
            results = self.msgconv.tracks_from_msg(msg)
            self.view.log_tracks(results, self.msgconv.stamp_ns(msg.header), msg.header.frame_id)
        except Ego2HandsError as err:
            self._skip("hands/tracks", err)

    def close(self) -> None:
        import rclpy

        self.ex.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)
        self._thread.join(timeout=2.0)
