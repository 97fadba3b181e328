# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""sensor_msgs/CompressedImage input (image_transport's ``compressed`` convention).

Conversion, bag tools, the stage nodes, and a CompressedImage bag through the four-process
pipeline.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ego2hands_ros import msgconv
from ego2hands_ros.core.errors import InputError

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "bags" / "sample"


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "ego2hands_ros.cli.main", *args]


def _smooth_rgb(h: int = 48, w: int = 64) -> np.ndarray:
    """Make a smooth colour image (JPEG keeps it within a few grey levels)."""
    y, x = np.mgrid[0:h, 0:w]
    return np.stack([x * 255 // (w - 1), y * 255 // (h - 1), np.full_like(x, 90)], -1).astype(
        np.uint8
    )


@pytest.fixture(scope="module")
def factory() -> msgconv.RosbagsFactory:
    return msgconv.RosbagsFactory()


def _hdr(f, stamp: int = 5):
    return msgconv.header(f, stamp, "cam")


@pytest.mark.parametrize("fmt", ["jpeg", "png"])
def test_compressed_round_trip(factory: msgconv.RosbagsFactory, fmt: str) -> None:
    rgb = _smooth_rgb()
    msg = msgconv.compressed_image_msg(factory, rgb, _hdr(factory), fmt)
    assert msg.format == f"rgb8; {fmt} compressed bgr8"
    out = msgconv.any_image_to_array(msg)
    assert out.shape == rgb.shape and out.dtype == np.uint8
    tol = 0 if fmt == "png" else 6
    assert np.abs(out.astype(int) - rgb).mean() <= tol, "channel order or decoding wrong"
    grey = rgb[..., 0]
    g = msgconv.any_image_to_array(msgconv.compressed_image_msg(factory, grey, _hdr(factory), fmt))
    assert g.shape == grey.shape


def test_compressed_rclpy_message_and_bare_format() -> None:
    pytest.importorskip("rclpy")
    import cv2
    from sensor_msgs.msg import CompressedImage

    rgb = _smooth_rgb()
    msg = msgconv.compressed_image_msg(
        msgconv.RclpyFactory(), rgb, _hdr(msgconv.RclpyFactory()), "png"
    )
    assert isinstance(msg, CompressedImage)
    assert np.array_equal(msgconv.any_image_to_array(msg), rgb)
    # older publishers write a bare "jpeg"/"png" format string
    ok, data = cv2.imencode(".png", rgb[..., ::-1])
    bare = CompressedImage(format="png", data=data.tobytes())
    assert np.array_equal(msgconv.compressed_image_to_array(bare), rgb)


@pytest.mark.parametrize(
    "fmt, data, match",
    [
        ("jpeg", b"not a jpeg at all", "does not decode"),
        ("jpeg", b"", "no data"),
        ("16UC1; compressedDepth png", b"\x89PNG", "unsupported CompressedImage format"),
        ("theora", b"\x00" * 10, "unsupported CompressedImage format"),
        ("", b"\x00" * 10, "unsupported CompressedImage format"),
    ],
)
def test_compressed_bad_input(
    factory: msgconv.RosbagsFactory, fmt: str, data: bytes, match: str
) -> None:
    cls = factory.cls("sensor_msgs/msg/CompressedImage")
    msg = cls(header=_hdr(factory), format=fmt, data=np.frombuffer(data, np.uint8))
    with pytest.raises(InputError, match=match):
        msgconv.any_image_to_array(msg)


def test_truncated_jpeg_is_rejected(factory: msgconv.RosbagsFactory) -> None:
    msg = msgconv.compressed_image_msg(factory, _smooth_rgb(), _hdr(factory), "jpeg")
    msg.data = msg.data[:20]
    with pytest.raises(InputError, match="does not decode"):
        msgconv.compressed_image_to_array(msg)


def _image_dir(tmp_path: Path, n: int = 4) -> Path:
    import cv2

    d = tmp_path / "imgs"
    d.mkdir()
    for i in range(n):
        cv2.imwrite(str(d / f"f{i}.png"), np.roll(_smooth_rgb(), i, axis=1)[..., ::-1])
    return d


@pytest.mark.parametrize("fmt", ["jpeg", "png"])
def test_bag_from_images_compressed(tmp_path: Path, fmt: str) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = tmp_path / "bag"
    r = subprocess.run(
        _cli(
            "bag",
            "from-images",
            str(_image_dir(tmp_path)),
            "-o",
            str(out),
            "--compressed",
            fmt,
            "--quiet",
        ),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    # an independent reader decodes the standard type
    with open(next(out.glob("*.mcap")), "rb") as fh:
        msgs = [
            (ch.topic, schema.name, m)
            for schema, ch, _, m in make_reader(
                fh, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages()
        ]
    topics = {(t, s) for t, s, _ in msgs}
    assert topics == {
        ("/camera/image_raw/compressed", "sensor_msgs/msg/CompressedImage"),
        ("/camera/camera_info", "sensor_msgs/msg/CameraInfo"),
    }
    imgs = [m for t, _, m in msgs if t.endswith("compressed")]
    assert len(imgs) == 4 and all(fmt in m.format for m in imgs)
    a = msgconv.compressed_image_to_array(imgs[0])
    assert a.shape == (48, 64, 3)


def test_bag_from_video_compressed_and_bad_quality(tmp_path: Path) -> None:
    import cv2

    video = tmp_path / "v.avi"
    wr = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (64, 48))
    if not wr.isOpened():
        pytest.skip("this OpenCV build cannot write MJPG video")
    for i in range(5):
        wr.write(np.roll(_smooth_rgb(), i, axis=0)[..., ::-1].copy())
    wr.release()
    out = tmp_path / "bag"
    r = subprocess.run(
        _cli("bag", "from-video", str(video), "-o", str(out), "--compressed", "--quiet"),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    from ego2hands_ros.bags import BagReader

    rd = BagReader(out)
    assert rd.topics["/camera/image_raw/compressed"].msgtype == "sensor_msgs/msg/CompressedImage"
    assert rd.topics["/camera/image_raw/compressed"].count == 5
    bad = subprocess.run(
        _cli(
            "bag",
            "from-video",
            str(video),
            "-o",
            str(tmp_path / "b2"),
            "--compressed",
            "--quality",
            "150",
            "--quiet",
        ),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert (
        bad.returncode == 1
        and "error:" in bad.stderr + bad.stdout
        and "quality" in bad.stderr + bad.stdout
    )
    assert not (tmp_path / "b2").exists()


# ----------------------------------------------------------------------------------------------
# nodes
@pytest.mark.ros
def test_segmentation_node_compressed_input_and_undecodable_drop() -> None:
    """With image_transport=compressed the node subscribes <camera/image_raw>/compressed.

    That is after remapping; it publishes for a good CompressedImage and drops an undecodable one
    with a counted warning.
    """
    pytest.importorskip("rclpy")
    from ego2hands_msgs.msg import HandSegmentation
    from sensor_msgs.msg import CompressedImage

    from ego2hands_ros.nodes.segmentation_node import SegmentationNode

    from .node_harness import NodeHarness
    from .test_nodes_bad_input import expect_drop_then_alive, next_stamp

    F = msgconv.RclpyFactory()
    rgb = np.ascontiguousarray(np.repeat(np.repeat(_smooth_rgb(), 4, 0), 4, 1))

    def good_msg():
        return msgconv.compressed_image_msg(F, rgb, msgconv.header(F, next_stamp(), "cam"), "jpeg")

    with NodeHarness(
        SegmentationNode,
        params={"image_transport": "compressed"},
        outputs={"hands/segmentation": HandSegmentation},
        namespace="/compressed_test",
    ) as h:
        topic = "camera/image_raw/compressed"
        assert (
            h.node.resolve_topic_name("camera/image_raw") + "/compressed"
            == "/compressed_test/camera/image_raw/compressed"
        )
        h.wait_connected({topic: CompressedImage})
        h.publish(topic, CompressedImage, good_msg())
        assert h.wait_for("hands/segmentation", 1, timeout=30), dict(h.node.counts)
        seg = h.received["hands/segmentation"][-1]
        assert seg.header.frame_id == "cam"

        def bad():
            m = good_msg()
            m.data = b"\xff\xd8 truncated"
            h.publish(topic, CompressedImage, m)

        expect_drop_then_alive(
            h,
            "hands/segmentation",
            "dropped_invalid",
            bad,
            lambda: h.publish(topic, CompressedImage, good_msg()),
        )


@pytest.mark.ros
def test_bad_image_transport_value_is_refused() -> None:
    pytest.importorskip("rclpy")
    import rclpy
    from rclpy.parameter import Parameter

    from ego2hands_ros.core.errors import Ego2HandsError
    from ego2hands_ros.nodes.segmentation_node import SegmentationNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        with pytest.raises(Ego2HandsError, match="image_transport must be one of raw, compressed"):
            SegmentationNode(
                context=ctx, parameter_overrides=[Parameter("image_transport", value="theora")]
            )
    finally:
        rclpy.try_shutdown(context=ctx)


# ----------------------------------------------------------------------------------------------
# pipeline
def _compressed_copy(src: Path, out: Path) -> int:
    """Write the sample bag's camera topics, images as JPEG on /camera/image_raw/compressed."""
    from ego2hands_ros.bags import BagReader, BagWriter, messages

    r = BagReader(src)
    n = 0
    with BagWriter(out) as w:
        w.add_topic("/camera/image_raw/compressed", "sensor_msgs/msg/CompressedImage")
        w.add_topic("/camera/camera_info", "sensor_msgs/msg/CameraInfo")
        for m in r.messages(["/camera/camera_info"]):
            w.write(m.topic, m.log_time_ns, m.data)
        for _, img in r.decoded(["/camera/image_raw"]):
            stamp = msgconv.stamp_ns(img.header)
            w.write(
                "/camera/image_raw/compressed",
                stamp,
                messages.compressed_image(
                    msgconv.image_to_array(img), stamp, img.header.frame_id, store=w.store
                ),
            )
            n += 1
    return n


@pytest.mark.ros
@pytest.mark.slow
def test_compressed_bag_through_pipeline(tmp_path: Path) -> None:
    """The sample bag re-encoded as CompressedImage, played into the four nodes: all publish.

    The nodes are separate processes with ``image_transport:=compressed``: every stage publishes,
    with the images' stamps, and hands are found.
    """
    if not SAMPLE.is_dir():
        pytest.skip("bags/sample is absent")
    pytest.importorskip("rclpy")
    from ego2hands_msgs.msg import HandPoses2D, HandTracks

    from ego2hands_ros.launcher import PipelineOptions, ProcessPipeline

    from .node_harness import TopicCollector

    bag = tmp_path / "compressed"
    n = _compressed_copy(SAMPLE, bag)
    stamps = set()
    from ego2hands_ros.bags import BagReader

    for _, m in BagReader(bag).decoded(["/camera/image_raw/compressed"]):
        stamps.add(msgconv.stamp_ns(m.header))
    assert len(stamps) == n
    pipe = ProcessPipeline(
        PipelineOptions(image_transport="compressed"), log_dir=tmp_path / "logs"
    )
    col = TopicCollector({"/hands/tracks": HandTracks, "/hands/poses2d": HandPoses2D})
    play = None
    try:
        pipe.start()
        play = subprocess.Popen(
            _cli(
                "bag",
                "play",
                str(bag),
                "-r",
                "0.3",
                "--wait-for-subscribers",
                "90",
                "--min-subscribers",
                "/camera/image_raw/compressed:=2",
                "/camera/camera_info:=1",
            ),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        play.wait(timeout=150)
        assert play.returncode == 0, play.stderr.read()
        alive = lambda: not pipe.failed()  # noqa: E731
        col.wait_since("/hands/tracks", 0.0, n, timeout=5, alive=alive)
        tracks = list(col.since("/hands/tracks", 0.0))
        poses = list(col.since("/hands/poses2d", 0.0))
        logs = {p.name: p.read_text()[-1500:] for p in (tmp_path / "logs").glob("*.log")}
        assert len(tracks) >= 5, f"only {len(tracks)}/{n} track messages; logs: {logs}"
        assert {msgconv.stamp_ns(m.header) for m in tracks} <= stamps
        assert sum(len(m.hands) for m in poses) > 0, "no hand found in any decoded frame"
        assert not pipe.failed()
    finally:
        if play is not None and play.poll() is None:
            play.send_signal(signal.SIGINT)
            play.wait(10)
        pipe.stop()
        col.close()
