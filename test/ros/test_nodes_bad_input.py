# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage nodes under bad input: each bad message is dropped with one counted reason.

Nothing is published for it, and the next good message still produces output (the node is alive).

The nodes run in-process (one per module, own rclpy context) with a feeder node publishing test
messages.
"""

from __future__ import annotations

import itertools
import time
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterator

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from ego2hands_msgs.msg import (  # noqa: E402
    HandKeypoints2D,
    HandKeypoints3D,
    HandPoses2D,
    HandPoses3DCanonical,
    HandSegmentation,
    HandTracks,
)
from sensor_msgs.msg import CameraInfo, Image  # noqa: E402

from ego2hands_ros import msgconv  # noqa: E402
from ego2hands_ros.core.types import (  # noqa: E402
    CameraIntrinsics,
    HandPose2D,
    HandPose3DCanonical,
    HandSide,
)

from .node_harness import NodeHarness  # noqa: E402

if TYPE_CHECKING:
    from std_msgs.msg import Header

    from ego2hands_ros.core.manofit.synthetic import SyntheticFrame

F = msgconv.RclpyFactory()
K = CameraIntrinsics(400.0, 400.0, 320.0, 240.0, 640, 480)
_stamps = itertools.count(1_700_000_000_000_000_000, 33_000_000)


def next_stamp() -> int:
    return next(_stamps)


def hdr(stamp: int) -> Header:
    return msgconv.header(F, stamp, "cam")


@pytest.fixture(scope="module")
def frame() -> SyntheticFrame:
    """One synthetic two-hand frame: projected 2D keypoints + canonical joints (open hand)."""
    from ego2hands_ros.core.handmodel.model import default_hand_model
    from ego2hands_ros.core.manofit.synthetic import two_hand_sequence

    return two_hand_sequence(default_hand_model(), 1, K, seed=3, sigma_px=0.0, sigma_3d=0.0)[0]


def poses2d(stamp: int, frame: SyntheticFrame, nan: bool = False) -> HandPoses2D:
    poses = []
    for o in frame.observations:
        kp = o.keypoints_2d.copy()
        if nan:
            kp[5] = np.nan
        poses.append(HandPose2D(o.side, kp, np.ones(21), None, None, 0.9))
    return msgconv.poses2d_msg(F, hdr(stamp), poses, K.width, K.height)


def canonical(stamp: int, frame: SyntheticFrame) -> HandPoses3DCanonical:
    return msgconv.canonical_msg(
        F,
        hdr(stamp),
        [HandPose3DCanonical(o.side, o.canonical_3d, np.ones(21)) for o in frame.observations],
    )


def raw_image(
    stamp: int,
    encoding: str = "rgb8",
    w: int = 64,
    h: int = 48,
    step: int | None = None,
    nbytes: int | None = None,
) -> Image:
    step = w * 3 if step is None else step
    n = step * h if nbytes is None else nbytes
    return Image(
        header=hdr(stamp),
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=0,
        step=step,
        data=bytes(n),
    )


def _settle(h: NodeHarness, out_topic: str, quiet_s: float = 0.5, timeout_s: float = 10.0) -> None:
    """Wait until the node has no input pending and ``out_topic`` was quiet for ``quiet_s``."""
    t_end = time.monotonic() + timeout_s
    last, since = h.count(out_topic), time.monotonic()
    while time.monotonic() < t_end:
        time.sleep(0.05)
        n = h.count(out_topic)
        if n != last or getattr(h.node, "_pending", None) is not None:
            last, since = n, time.monotonic()
        elif time.monotonic() - since >= quiet_s:
            return


def expect_drop_then_alive(
    h: NodeHarness,
    out_topic: str,
    reason: str,
    send_bad: Callable[[], None],
    send_good: Callable[[], None],
) -> None:
    """send_bad() must add one count to ``reason``, publish nothing; send_good() must publish."""
    _settle(h, out_topic)  # a late output of an earlier test must not count as this test's
    before = dict(h.node.counts)
    n_out = h.count(out_topic)
    send_bad()
    assert h.wait_counts(
        reason, before.get(reason, 0) + 1
    ), f"{reason} not counted: {dict(h.node.counts)}"
    send_good()
    assert h.wait_for(
        out_topic, n_out + 1, timeout=20
    ), f"no output after a good message: {dict(h.node.counts)}"
    assert h.count(out_topic) == n_out + 1, "the bad message produced output"
    after = dict(h.node.counts)
    changed = {k for k in after if k.startswith("dropped_") and after[k] != before.get(k, 0)}
    assert changed == {reason}, f"unexpected drop reasons: {after} (before {before})"
    assert after[reason] == before.get(reason, 0) + 1


# ----------------------------------------------------------------------------------------------
# segmentation
@pytest.fixture(scope="module")
def seg() -> Iterator[NodeHarness]:
    from ego2hands_ros.nodes.segmentation_node import SegmentationNode

    with NodeHarness(SegmentationNode, outputs={"hands/segmentation": HandSegmentation}) as h:
        h.wait_connected({"camera/image_raw": Image})
        good = lambda: h.publish("camera/image_raw", Image, raw_image(next_stamp()))  # noqa: E731
        good()  # warm up (the first MediaPipe call is slow)
        assert h.wait_for("hands/segmentation", 1, timeout=30), dict(h.node.counts)
        h.good = good
        yield h


@pytest.mark.parametrize(
    "bad",
    [
        {"encoding": "yuv422_weird"},
        {"w": 0, "h": 0, "nbytes": 0},
        {"step": 100},  # rows of 100 bytes but 64x48 rgb8 needs 192
        {"nbytes": 1000},  # step is right but the data is short
    ],
    ids=["unknown_encoding", "zero_size", "step_too_small", "data_short"],
)
def test_segmentation_drops_bad_image(seg: NodeHarness, bad: dict) -> None:
    expect_drop_then_alive(
        seg,
        "hands/segmentation",
        "dropped_invalid",
        lambda: seg.publish("camera/image_raw", Image, raw_image(next_stamp(), **bad)),
        seg.good,
    )


def test_segmentation_drops_backwards_stamp(seg: NodeHarness) -> None:
    t = next_stamp()
    seg.publish("camera/image_raw", Image, raw_image(t))
    assert seg.wait_counts("published", seg.node.counts["published"] + 1)
    expect_drop_then_alive(
        seg,
        "hands/segmentation",
        "dropped_stamp_backwards",
        lambda: seg.publish("camera/image_raw", Image, raw_image(t - 10_000_000)),
        seg.good,
    )


# ----------------------------------------------------------------------------------------------
# canonical3d
@pytest.fixture(scope="module")
def can(tmp_path_factory: pytest.TempPathFactory, frame: SyntheticFrame) -> Iterator[NodeHarness]:
    from ego2hands_ros.core.canonical3d.model import Canonical3DNet
    from ego2hands_ros.core.canonical3d.weights import save_weights
    from ego2hands_ros.nodes.canonical3d_node import Canonical3DNode

    path = Path(tmp_path_factory.mktemp("c3d")) / "random_ego.pt"
    save_weights(path, Canonical3DNet(), "ego")
    with NodeHarness(
        Canonical3DNode,
        params={"weights": str(path)},
        outputs={"hands/canonical3d": HandPoses3DCanonical},
    ) as h:
        h.wait_connected({"hands/poses2d": HandPoses2D})
        h.good = lambda: h.publish("hands/poses2d", HandPoses2D, poses2d(next_stamp(), frame))
        yield h


def _with_heatmaps(msg, size: int, n_values: int, all_hands: bool = False):
    for k in range(len(msg.hands) if all_hands else 1):
        hand = msg.hands[k]
        msg.hands[k] = HandKeypoints2D(
            side=hand.side,
            score=hand.score,
            keypoints=hand.keypoints,
            confidence=hand.confidence,
            heatmap_size=size,
            heatmaps=F.f32_seq(np.full(n_values, 0.1, np.float32)),
            crop_to_image=hand.crop_to_image,
        )
    return msg


def test_canonical3d_good_output(can: NodeHarness) -> None:
    n = can.count("hands/canonical3d")
    can.good()
    assert can.wait_for("hands/canonical3d", n + 1, timeout=20)
    out = can.received["hands/canonical3d"][-1]
    assert sorted(h.side for h in out.hands) == [HandKeypoints3D.LEFT, HandKeypoints3D.RIGHT]
    assert all(np.all(np.isfinite(h.joints)) for h in out.hands)


@pytest.fixture(scope="module")
def can_hm(
    tmp_path_factory: pytest.TempPathFactory, frame: SyntheticFrame
) -> Iterator[NodeHarness]:
    """canonical3d_node fed the published heatmaps (input:=heatmaps)."""
    from ego2hands_ros.core.canonical3d.model import Canonical3DNet
    from ego2hands_ros.core.canonical3d.weights import save_weights
    from ego2hands_ros.nodes.canonical3d_node import Canonical3DNode

    path = Path(tmp_path_factory.mktemp("c3d_hm")) / "random_ego.pt"
    save_weights(path, Canonical3DNet(), "ego")
    with NodeHarness(
        Canonical3DNode,
        params={"weights": str(path), "input": "heatmaps"},
        outputs={"hands/canonical3d": HandPoses3DCanonical},
    ) as h:
        h.wait_connected({"hands/poses2d": HandPoses2D})

        def good() -> HandPoses2D:
            return _with_heatmaps(poses2d(next_stamp(), frame), 56, 21 * 56 * 56, all_hands=True)

        h.good = lambda: h.publish("hands/poses2d", HandPoses2D, good())
        yield h


@pytest.mark.parametrize(
    "size,n_values", [(56, 100), (40, 21 * 40 * 40)], ids=["56_with_100_values", "21x40x40"]
)
def test_canonical3d_drops_bad_heatmaps(
    can_hm: NodeHarness, frame: SyntheticFrame, size: int, n_values: int
) -> None:
    expect_drop_then_alive(
        can_hm,
        "hands/canonical3d",
        "dropped_invalid",
        lambda: can_hm.publish(
            "hands/poses2d",
            HandPoses2D,
            _with_heatmaps(poses2d(next_stamp(), frame), size, n_values),
        ),
        can_hm.good,
    )


def test_canonical3d_heatmap_input_without_heatmaps_is_dropped(
    can_hm: NodeHarness, frame: SyntheticFrame
) -> None:
    expect_drop_then_alive(
        can_hm,
        "hands/canonical3d",
        "dropped_invalid",
        lambda: can_hm.publish("hands/poses2d", HandPoses2D, poses2d(next_stamp(), frame)),
        can_hm.good,
    )


def test_canonical3d_keypoint_input_ignores_heatmaps(
    can: NodeHarness, frame: SyntheticFrame
) -> None:
    """With the default input (keypoints) heatmaps are not decoded: even malformed ones pass."""
    n = can.count("hands/canonical3d")
    can.publish(
        "hands/poses2d", HandPoses2D, _with_heatmaps(poses2d(next_stamp(), frame), 56, 100)
    )
    assert can.wait_for("hands/canonical3d", n + 1, timeout=20)


def test_canonical3d_drops_nan_keypoints(can: NodeHarness, frame: SyntheticFrame) -> None:
    expect_drop_then_alive(
        can,
        "hands/canonical3d",
        "dropped_invalid",
        lambda: can.publish("hands/poses2d", HandPoses2D, poses2d(next_stamp(), frame, nan=True)),
        can.good,
    )


def test_canonical3d_drops_backwards_stamp(can: NodeHarness, frame: SyntheticFrame) -> None:
    t = next_stamp()
    n = can.count("hands/canonical3d")
    can.publish("hands/poses2d", HandPoses2D, poses2d(t, frame))
    assert can.wait_for("hands/canonical3d", n + 1, timeout=20)
    expect_drop_then_alive(
        can,
        "hands/canonical3d",
        "dropped_stamp_backwards",
        lambda: can.publish("hands/poses2d", HandPoses2D, poses2d(t - 1, frame)),
        can.good,
    )


# ----------------------------------------------------------------------------------------------
# manofit
MANOFIT_OUT = {"hands/tracks": HandTracks}
MANOFIT_IN = {
    "hands/poses2d": HandPoses2D,
    "hands/canonical3d": HandPoses3DCanonical,
    "camera/camera_info": CameraInfo,
}


def publish_fit_inputs(
    h: NodeHarness,
    stamp: int,
    canonical_poses: list[HandPose3DCanonical],
    poses_2d: list[HandPose2D],
) -> None:
    """Publish one frame's stage-3 and stage-2 messages to a manofit_node harness."""
    h.publish(
        "hands/canonical3d",
        HandPoses3DCanonical,
        msgconv.canonical_msg(F, hdr(stamp), canonical_poses),
    )
    msg = msgconv.poses2d_msg(F, hdr(stamp), poses_2d, K.width, K.height)
    h.publish("hands/poses2d", HandPoses2D, msg)


def _send_pair(h: NodeHarness, stamp: int, frame, nan: bool = False) -> None:
    h.publish("hands/canonical3d", HandPoses3DCanonical, canonical(stamp, frame))
    h.publish("hands/poses2d", HandPoses2D, poses2d(stamp, frame, nan=nan))


def _send_info(h: NodeHarness) -> None:
    h.publish("camera/camera_info", CameraInfo, msgconv.camera_info_msg(F, K, hdr(next_stamp())))


@pytest.fixture(scope="module")
def mano(frame: SyntheticFrame) -> Iterator[NodeHarness]:
    from ego2hands_ros.nodes.manofit_node import ManoFitNode

    with NodeHarness(ManoFitNode, params={"publish_annotated": False}, outputs=MANOFIT_OUT) as h:
        h.wait_connected(MANOFIT_IN)
        h.good = lambda: _send_pair(h, next_stamp(), frame)
        yield h


def test_manofit_drops_without_camera_info(mano: NodeHarness, frame: SyntheticFrame) -> None:
    # runs first in this module: the node has not seen a CameraInfo yet
    assert mano.node.intrinsics is None

    def good():
        _send_info(mano)
        while mano.node.intrinsics is None:  # the info is taken by the executor thread
            pass
        mano.good()

    expect_drop_then_alive(mano, "hands/tracks", "dropped_no_camera_info", mano.good, good)


def test_manofit_tracks_good_frames(mano: NodeHarness, frame: SyntheticFrame) -> None:
    _send_info(mano)
    n = mano.count("hands/tracks")
    for _ in range(3):
        mano.good()
        assert mano.wait_for("hands/tracks", n + 1, timeout=30)
        n += 1
    tracks = msgconv.tracks_from_msg(mano.received["hands/tracks"][-1])
    assert sorted(t.side for t in tracks) == [HandSide.LEFT, HandSide.RIGHT]
    for t in tracks:
        assert np.all(np.isfinite(t.joints)) and np.all(t.joints[:, 2] > 0.1), t.joints
        err = np.linalg.norm(t.joints - frame.joints_gt[t.side], axis=1).mean()
        assert err < 0.03, f"{t.side.name} mean joint error {err:.3f} m on noise-free input"


def test_manofit_drops_nan_keypoints(mano: NodeHarness, frame: SyntheticFrame) -> None:
    _send_info(mano)
    expect_drop_then_alive(
        mano,
        "hands/tracks",
        "dropped_invalid",
        lambda: _send_pair(mano, next_stamp(), frame, nan=True),
        mano.good,
    )


def test_manofit_drops_backwards_stamp(mano: NodeHarness, frame: SyntheticFrame) -> None:
    _send_info(mano)
    t = next_stamp()
    n = mano.count("hands/tracks")
    _send_pair(mano, t, frame)
    assert mano.wait_for("hands/tracks", n + 1, timeout=30)
    expect_drop_then_alive(
        mano,
        "hands/tracks",
        "dropped_stamp_backwards",
        lambda: _send_pair(mano, t - 1, frame),
        mano.good,
    )


# ----------------------------------------------------------------------------------------------
# the warning
def test_one_clear_warning_per_reason(seg: NodeHarness, capfd: pytest.CaptureFixture[str]) -> None:
    """A burst of bad images logs one 'dropping message: ...' line naming the problem.

    All of them are counted.
    """
    seg.node._warned.clear()  # forget earlier warnings (they are throttled per reason)
    n0 = seg.node.counts["dropped_invalid"]
    for i in range(
        3
    ):  # one at a time: a newer input replaces a still-waiting one (counted as stale)
        seg.publish("camera/image_raw", Image, raw_image(next_stamp(), encoding="yuv422_weird"))
        assert seg.wait_counts("dropped_invalid", n0 + i + 1)
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if "dropping message" in ln]
    assert len(lines) == 1, err
    assert "unsupported image encoding 'yuv422_weird'" in lines[0] and "WARN" in lines[0], lines[0]


def test_manofit_markers_carry_the_mano_mesh(tmp_path: Path, frame: SyntheticFrame) -> None:
    """With a MANO file (here a small fake with MANO's keys), markers include the fitted mesh."""
    import sys as _sys
    from pathlib import Path as _Path

    from visualization_msgs.msg import Marker, MarkerArray

    from ego2hands_ros.nodes.manofit_node import ManoFitNode

    _sys.path.insert(0, str(_Path(__file__).resolve().parents[1] / "core"))
    from test_handmodel_mano import _fake_mano, _write

    pkl = tmp_path / "MANO_RIGHT.pkl"
    _write(pkl, _fake_mano())
    with NodeHarness(
        ManoFitNode,
        params={"publish_annotated": False, "mano_path": str(pkl)},
        outputs={"hands/tracks": HandTracks, "hands/markers": MarkerArray},
        namespace="/mesh_test",
    ) as h:  # apart from the module's `mano` harness, still alive
        h.wait_connected(MANOFIT_IN)
        h.wait_matched(h.node.marker_pub)
        _send_info(h)
        while h.node.intrinsics is None:
            pass
        _send_pair(h, next_stamp(), frame)
        # the two topics may arrive in either order
        assert h.wait_for("hands/markers", 1, timeout=30) and h.wait_for(
            "hands/tracks", 1, timeout=30
        )
        tracks = msgconv.tracks_from_msg(h.received["hands/tracks"][-1])
        markers = h.received["hands/markers"][-1].markers
    ok = [t for t in tracks if t.state in ("new", "tracking")]
    meshes = [m for m in markers if m.type == Marker.TRIANGLE_LIST]
    assert ok and len(meshes) == len(ok)
    assert all(len(m.points) == 50 * 3 and m.header.frame_id == "cam" for m in meshes)


def test_manofit_annotated_image_only_while_subscribed(frame: SyntheticFrame) -> None:
    """hands/annotated: the camera images are subscribed while someone listens; frames come out."""
    import time as _time

    from ego2hands_ros.nodes.manofit_node import ManoFitNode

    with NodeHarness(
        ManoFitNode,
        params={"publish_annotated": True},
        outputs={"hands/tracks": HandTracks, "hands/annotated": Image},
        namespace="/annotated_test",
    ) as h:
        h.wait_connected(MANOFIT_IN)
        deadline = _time.monotonic() + 10
        while h.node._image_sub is None and _time.monotonic() < deadline:
            _time.sleep(0.05)
        assert (
            h.node._image_sub is not None
        ), "the image subscription should follow the annotated subscriber"
        h.wait_connected({"camera/image_raw": Image})
        _send_info(h)
        while h.node.intrinsics is None:
            pass
        stamp = next_stamp()
        img = np.zeros((K.height, K.width, 3), np.uint8)
        h.publish("camera/image_raw", Image, msgconv.image_msg(F, img, hdr(stamp)))
        _time.sleep(0.2)
        _send_pair(h, stamp, frame)
        assert h.wait_for("hands/annotated", 1, timeout=30)
        out = msgconv.image_to_array(h.received["hands/annotated"][-1])
        assert out.shape == img.shape and out.any(), "skeletons are drawn on the image"
        assert msgconv.stamp_ns(h.received["hands/annotated"][-1].header) == stamp
