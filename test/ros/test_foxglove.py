# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The Foxglove live view, seen by a WebSocket client (as the Foxglove app).

The client connects to the foxglove-sdk server, sees the four channels advertised, subscribes, and
receives the annotated image, the 3D hands, the tracks and the wrist frames that the bridge
forwards from the ROS topics.
"""

from __future__ import annotations

import base64
import json
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

pytest.importorskip("foxglove")
websocket = pytest.importorskip("websocket")

from ego2hands_ros import msgconv  # noqa: E402
from ego2hands_ros.core.types import CameraIntrinsics  # noqa: E402

if TYPE_CHECKING:
    from ego2hands_ros.core.manofit import HandFitResult
    from ego2hands_ros.core.manofit.synthetic import SyntheticFrame

REPO = Path(__file__).resolve().parents[2]
K = CameraIntrinsics(400.0, 400.0, 320.0, 240.0, 640, 480)
TOPICS = {"/hands/annotated", "/hands/scene", "/hands/tracks", "/tf"}


class Client:
    """A minimal Foxglove WebSocket protocol client (subprotocol foxglove.sdk.v1)."""

    def __init__(self, port: int) -> None:
        self.ws = websocket.create_connection(
            f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], timeout=10
        )
        self.channels: dict[int, dict] = {}
        self.subs: dict[int, int] = {}  # subscription id -> channel id

    def read_advertised(self, topics: set[str], timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while {c["topic"] for c in self.channels.values()} < topics:
            assert (
                time.monotonic() < deadline
            ), f"advertised: {[c['topic'] for c in self.channels.values()]}"
            m = self.ws.recv()
            if isinstance(m, str):
                op = json.loads(m)
                if op["op"] == "advertise":
                    self.channels.update({c["id"]: c for c in op["channels"]})

    def subscribe_all(self) -> None:
        self.subs = {i + 1: cid for i, cid in enumerate(self.channels)}
        self.ws.send(
            json.dumps(
                {
                    "op": "subscribe",
                    "subscriptions": [{"id": s, "channelId": c} for s, c in self.subs.items()],
                }
            )
        )

    def messages(self, want: set[str], timeout: float = 20.0) -> dict[str, bytes]:
        """Return the first binary message data of each topic in ``want``."""
        got: dict[str, bytes] = {}
        deadline = time.monotonic() + timeout
        while set(got) < want and time.monotonic() < deadline:
            try:
                m = self.ws.recv()
            except websocket.WebSocketTimeoutException:
                continue
            if (
                isinstance(m, bytes) and m[0] == 1
            ):  # MessageData: opcode, subscription id, log time, payload
                sub, _log_time = struct.unpack_from("<IQ", m, 1)
                got.setdefault(self.channels[self.subs[sub]]["topic"], m[13:])
        return got

    def decode(self, topic: str, payload: bytes) -> object:
        """Decode a protobuf payload with the schema the server advertised."""
        from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

        ch = next(c for c in self.channels.values() if c["topic"] == topic)
        fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(ch["schema"]))
        pool = descriptor_pool.DescriptorPool()
        for f in fds.file:
            pool.Add(f)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(ch["schemaName"]))
        return cls.FromString(payload)

    def close(self) -> None:
        self.ws.close()


@pytest.fixture(scope="module")
def frame() -> list[HandFitResult]:
    from ego2hands_ros.core.handmodel.model import default_hand_model
    from ego2hands_ros.core.manofit import HandTracker
    from ego2hands_ros.core.manofit.synthetic import two_hand_sequence

    fr = two_hand_sequence(default_hand_model(), 1, K, seed=3, sigma_px=0.0, sigma_3d=0.0)[0]
    return HandTracker().update(fr.observations, K, 1_000_000_000)


@pytest.mark.ros
def test_bridge_serves_the_channels(frame: SyntheticFrame) -> None:
    pytest.importorskip("rclpy")
    import rclpy
    from ego2hands_msgs.msg import HandTracks
    from sensor_msgs.msg import Image

    from ego2hands_ros.foxglove_view import FoxgloveBridge, FoxgloveView
    from ego2hands_ros.nodes.base import SENSOR_QOS, STAGE_QOS

    view = FoxgloveView(port=0)
    bridge = FoxgloveBridge(view, namespace="/fox_test")
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    feeder = rclpy.create_node("fox_feeder", namespace="/fox_test", context=ctx)
    client = None
    try:
        img_pub = feeder.create_publisher(Image, "hands/annotated", SENSOR_QOS)
        trk_pub = feeder.create_publisher(HandTracks, "hands/tracks", STAGE_QOS)
        deadline = time.monotonic() + 10
        while (
            img_pub.get_subscription_count() < 1 or trk_pub.get_subscription_count() < 1
        ) and time.monotonic() < deadline:
            time.sleep(0.05)
        client = Client(view.port)
        client.read_advertised(TOPICS)
        client.subscribe_all()
        time.sleep(0.3)  # let the server take the subscription
        F = msgconv.RclpyFactory()
        hdr = msgconv.header(F, 2_000_000_000, "camera_optical_frame")
        rgb = np.zeros((48, 64, 3), np.uint8)
        rgb[..., 0] = 200
        got: dict[str, bytes] = {}
        for _ in range(5):  # a few frames: the first may pass before the subscription is active
            img_pub.publish(msgconv.image_msg(F, rgb, hdr, "rgb8"))
            trk_pub.publish(msgconv.tracks_msg(F, hdr, frame))
            got.update(
                {k: v for k, v in client.messages(TOPICS, timeout=3).items() if k not in got}
            )
            if set(got) == TOPICS:
                break
        assert set(got) == TOPICS, f"received only {sorted(got)}"
        tracks = json.loads(got["/hands/tracks"])
        assert tracks["frame_id"] == "camera_optical_frame" and tracks["stamp_ns"] == 2_000_000_000
        assert sorted(h["side"] for h in tracks["hands"]) == ["left", "right"]
        image = client.decode("/hands/annotated", got["/hands/annotated"])
        assert (image.width, image.height, image.encoding) == (64, 48, "rgb8") and image.data[
            :3
        ] == b"\xc8\x00\x00"
        scene = client.decode("/hands/scene", got["/hands/scene"])
        assert sorted(e.id for e in scene.entities) == ["left_hand", "right_hand"]
        e = scene.entities[0]
        assert (
            len(e.spheres) == 21
            and len(e.lines[0].points) == 40
            and e.frame_id == "camera_optical_frame"
        )
        r = next(r for r in frame if f"{r.side.name.lower()}_hand" == e.id)
        p = e.spheres[8].pose.position
        assert np.allclose([p.x, p.y, p.z], r.joints[8], atol=1e-6)  # metres, camera frame
        tf = client.decode("/tf", got["/tf"])
        assert {t.child_frame_id for t in tf.transforms} == {"left_hand", "right_hand"}
        assert bridge.skipped == 0
    finally:
        if client is not None:
            client.close()
        feeder.destroy_node()
        rclpy.try_shutdown(context=ctx)
        bridge.close()
        view.close()


def test_bad_port_and_busy_port() -> None:
    from ego2hands_ros.core.errors import Ego2HandsError, InputError
    from ego2hands_ros.foxglove_view import FoxgloveView

    with pytest.raises(InputError, match="0..65535"):
        FoxgloveView(port=70000)
    v = FoxgloveView(port=0)
    try:
        with pytest.raises(
            Ego2HandsError, match=f"cannot start the Foxglove server on 127.0.0.1:{v.port}"
        ):
            FoxgloveView(port=v.port)
    finally:
        v.close()


def test_layout_file_shows_the_channels() -> None:
    layout = json.loads((REPO / "config" / "foxglove_layout.json").read_text())
    cfg = layout["configById"]
    assert cfg["Image!ego2hands"]["imageMode"]["imageTopic"] == "/hands/annotated"
    assert "/hands/scene" in cfg["3D!ego2hands"]["topics"]
    assert cfg["RawMessages!ego2hands"]["topicPath"].startswith("/hands/tracks")

    def panels(node):
        return [node] if isinstance(node, str) else panels(node["first"]) + panels(node["second"])

    assert sorted(panels(layout["layout"])) == sorted(cfg)


def test_run_foxglove_busy_port_is_one_error_line() -> None:
    from ego2hands_ros.foxglove_view import FoxgloveView

    v = FoxgloveView(port=0)
    try:
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "ego2hands_ros.cli.main",
                "run",
                "--foxglove",
                "--foxglove-port",
                str(v.port),
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
    finally:
        v.close()
    assert r.returncode == 1 and "error: cannot start the Foxglove server" in r.stderr, r.stderr[
        -1500:
    ]
    assert "Traceback" not in r.stderr
