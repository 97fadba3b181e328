# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""More bad input for the stage nodes (issue 14), and nodes that cannot load their model.

4K frames, CameraInfo with K zero or NaN, CameraInfo of another size than the image, stamps jumping
hours forward; and nodes that cannot load their model at start-up (a corrupt weights file, a MANO
path that is a directory of junk) exit with one error line.

Run-time cases use in-process harnesses (as test_nodes_bad_input.py); start-up cases run the node
executables as a user would.
"""

from __future__ import annotations

import contextlib
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Iterator

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from ego2hands_msgs.msg import (  # noqa: E402
    HandPoses2D,
    HandPoses3DCanonical,
    HandSegmentation,
    HandTracks,
)
from sensor_msgs.msg import CameraInfo, Image  # noqa: E402

from ego2hands_ros import msgconv  # noqa: E402
from ego2hands_ros.core.types import CameraIntrinsics  # noqa: E402

from . import test_nodes_bad_input  # noqa: E402
from .node_harness import NodeHarness  # noqa: E402
from .test_nodes_bad_input import F, K, hdr, next_stamp, poses2d, raw_image  # noqa: E402

if TYPE_CHECKING:
    from ego2hands_ros.core.manofit.synthetic import SyntheticFrame

frame = test_nodes_bad_input.frame  # the fixture, shared with test_nodes_bad_input

HOURS_NS = 3 * 3600 * 10**9
REPO = Path(__file__).resolve().parents[2]


def _info(K_: CameraIntrinsics = K, k: list[float] | None = None) -> CameraInfo:
    msg = msgconv.camera_info_msg(F, K_, hdr(next_stamp()))
    if k is not None:
        msg.k = [float(v) for v in k]
    return msg


def _set_info(h: NodeHarness, msg: CameraInfo, bad: bool = False) -> None:
    """Publish a CameraInfo and wait until the node has taken it (or counted it as bad)."""
    before = h.node.counts["dropped_camera_info"]
    h.publish("camera/camera_info", CameraInfo, msg)
    if bad:
        assert h.wait_counts("dropped_camera_info", before + 1), dict(h.node.counts)
        return
    want = msgconv.camera_info_to_intrinsics(msg)
    for _ in range(500):
        if h.node.intrinsics == want:
            return
        time.sleep(0.01)
    raise AssertionError(f"the node never took the CameraInfo {want}")


BAD_K = {
    "zeros": [0.0] * 9,
    "nan": [math.nan] * 9,
    "nan_focal": [math.nan, 0.0, 320.0, 0.0, 400.0, 240.0, 0.0, 0.0, 1.0],
    "zero_focal": [0.0, 0.0, 320.0, 0.0, 0.0, 240.0, 0.0, 0.0, 1.0],
}


# ----------------------------------------------------------------------------------------
# segmentation
@pytest.fixture(scope="module")
def seg() -> Iterator[NodeHarness]:
    from ego2hands_ros.nodes.segmentation_node import SegmentationNode

    with NodeHarness(
        SegmentationNode, outputs={"hands/segmentation": HandSegmentation}, namespace="/faults_seg"
    ) as h:
        h.wait_connected({"camera/image_raw": Image})
        h.good = lambda stamp=None: h.publish(
            "camera/image_raw", Image, raw_image(stamp or next_stamp())  # noqa: E731
        )
        h.good()
        assert h.wait_for("hands/segmentation", 1, timeout=60), dict(h.node.counts)
        yield h


def test_segmentation_4k_frame(seg: NodeHarness) -> None:
    """A 3840x2160 rgb8 frame (24.9 MB) is processed like any other: output, its stamp and size."""
    rng = np.random.default_rng(1)
    img = rng.integers(0, 255, (2160, 3840, 3), dtype=np.uint8)
    t = next_stamp()
    n = seg.count("hands/segmentation")
    seg.publish("camera/image_raw", Image, msgconv.image_msg(F, img, hdr(t), "rgb8"))
    assert seg.wait_for("hands/segmentation", n + 1, timeout=90), dict(seg.node.counts)
    out = seg.received["hands/segmentation"][-1]
    assert msgconv.stamp_ns(out.header) == t
    assert (out.mask.width, out.mask.height) in ((3840, 2160), (0, 0)), (
        out.mask.width,
        out.mask.height,
    )
    seg.good()
    assert seg.wait_for("hands/segmentation", n + 2, timeout=30)


def test_segmentation_stamp_jumping_hours_forward(seg: NodeHarness) -> None:
    """One frame stamped 3 h ahead is accepted; output resumes within 3 frames, nothing crashes.

    The following normal frames are older than it, so the node drops them as going backwards (one
    warning) until the third in a row, then takes the stream as restarted and goes on.
    """
    t = next_stamp()
    seg.good(t)
    n = seg.count("hands/segmentation")
    assert seg.wait_for("hands/segmentation", n, timeout=30)
    seg.good(t + HOURS_NS)
    assert seg.wait_for("hands/segmentation", n + 1, timeout=30)
    back0 = seg.node.counts["dropped_stamp_backwards"]
    for i in range(1, 6):
        seg.publish("camera/image_raw", Image, raw_image(t + i * 33_000_000))
        time.sleep(0.3)  # one at a time: a newer input would replace a waiting one
    assert seg.wait_for("hands/segmentation", n + 2, timeout=30), dict(seg.node.counts)
    assert seg.node.counts["dropped_stamp_backwards"] - back0 == 2, dict(seg.node.counts)
    assert seg.node.counts["dropped_error"] == 0, dict(seg.node.counts)


# ----------------------------------------------------------------------------------------
# canonical3d
@pytest.fixture(scope="module")
def can(tmp_path_factory: pytest.TempPathFactory) -> Iterator[NodeHarness]:
    from ego2hands_ros.core.canonical3d.model import Canonical3DNet
    from ego2hands_ros.core.canonical3d.weights import save_weights
    from ego2hands_ros.nodes.canonical3d_node import Canonical3DNode

    path = Path(tmp_path_factory.mktemp("c3d")) / "random_ego.pt"
    save_weights(path, Canonical3DNet(), "ego")
    with NodeHarness(
        Canonical3DNode,
        params={"weights": str(path)},
        outputs={"hands/canonical3d": HandPoses3DCanonical},
        namespace="/faults_can",
    ) as h:
        h.wait_connected({"hands/poses2d": HandPoses2D, "camera/camera_info": CameraInfo})
        yield h


def _send_poses(h: NodeHarness, frame, stamp: int | None = None) -> None:
    h.publish("hands/poses2d", HandPoses2D, poses2d(stamp or next_stamp(), frame))


@pytest.mark.parametrize("bad", sorted(BAD_K))
def test_canonical3d_bad_k_is_dropped_and_the_last_good_one_kept(
    can: NodeHarness, frame: SyntheticFrame, bad: str
) -> None:
    _set_info(can, _info())
    good = can.node.intrinsics
    _set_info(can, _info(k=BAD_K[bad]), bad=True)
    assert can.node.intrinsics == good
    n = can.count("hands/canonical3d")
    _send_poses(can, frame)
    assert can.wait_for("hands/canonical3d", n + 1, timeout=30), dict(can.node.counts)


def test_canonical3d_camera_info_of_another_size(can: NodeHarness, frame: SyntheticFrame) -> None:
    """A 1280x720 CameraInfo with 640x480 keypoints: dropped until a matching CameraInfo arrives.

    The viewing rays would be wrong, so the input is dropped with a warning naming both sizes.
    """
    _set_info(can, _info(CameraIntrinsics(800.0, 800.0, 640.0, 360.0, 1280, 720)))
    bad0, n = can.node.counts["dropped_invalid"], can.count("hands/canonical3d")
    _send_poses(can, frame)
    assert can.wait_counts("dropped_invalid", bad0 + 1), dict(can.node.counts)
    assert can.count("hands/canonical3d") == n
    _set_info(can, _info())
    _send_poses(can, frame)
    assert can.wait_for("hands/canonical3d", n + 1, timeout=30), dict(can.node.counts)


# ---------------------------------------------------------------------------------------- manofit
@pytest.fixture(scope="module")
def mano() -> Iterator[NodeHarness]:
    from ego2hands_ros.nodes.manofit_node import ManoFitNode

    with NodeHarness(
        ManoFitNode,
        params={"publish_annotated": False},
        outputs={"hands/tracks": HandTracks},
        namespace="/faults_mano",
    ) as h:
        h.wait_connected(
            {
                "hands/poses2d": HandPoses2D,
                "hands/canonical3d": HandPoses3DCanonical,
                "camera/camera_info": CameraInfo,
            }
        )
        yield h


def _send_pair(h: NodeHarness, frame, stamp: int) -> None:
    from ego2hands_ros.core.types import HandPose3DCanonical

    can = msgconv.canonical_msg(
        F,
        hdr(stamp),
        [HandPose3DCanonical(o.side, o.canonical_3d, np.ones(21)) for o in frame.observations],
    )
    h.publish("hands/canonical3d", HandPoses3DCanonical, can)
    h.publish("hands/poses2d", HandPoses2D, poses2d(stamp, frame))


def _tracked(h: NodeHarness, frame, stamp: int) -> list:
    n = h.count("hands/tracks")
    _send_pair(h, frame, stamp)
    assert h.wait_for("hands/tracks", n + 1, timeout=30), dict(h.node.counts)
    return msgconv.tracks_from_msg(h.received["hands/tracks"][-1])


@pytest.mark.parametrize("bad", sorted(BAD_K))
def test_manofit_bad_k_is_dropped_and_the_last_good_one_kept(
    mano: NodeHarness, frame: SyntheticFrame, bad: str
) -> None:
    _set_info(mano, _info())
    _set_info(mano, _info(k=BAD_K[bad]), bad=True)
    tracks = _tracked(mano, frame, next_stamp())
    assert tracks and all(np.all(np.isfinite(t.joints)) for t in tracks)


def test_manofit_camera_info_of_another_size(mano: NodeHarness, frame: SyntheticFrame) -> None:
    _set_info(mano, _info(CameraIntrinsics(800.0, 800.0, 640.0, 360.0, 1280, 720)))
    bad0, n = mano.node.counts["dropped_invalid"], mano.count("hands/tracks")
    _send_pair(mano, frame, next_stamp())
    assert mano.wait_counts("dropped_invalid", bad0 + 1), dict(mano.node.counts)
    assert mano.count("hands/tracks") == n
    _set_info(mano, _info())
    assert _tracked(mano, frame, next_stamp())


def test_manofit_stamp_jumping_hours_forward(mano: NodeHarness, frame: SyntheticFrame) -> None:
    """A 3 h jump is a gap: the tracks restart (new ids, joints still right), tracking resumes.

    The frames after it, older than the jump, are dropped until the stream counts as restarted.
    """
    _set_info(mano, _info())
    t = next_stamp()
    before = {tr.side: tr.track_id for tr in _tracked(mano, frame, t)}
    jumped = _tracked(mano, frame, t + HOURS_NS)
    assert jumped and all(np.all(np.isfinite(tr.joints)) for tr in jumped)
    assert all(
        tr.track_id != before.get(tr.side) for tr in jumped
    ), "a 3 h gap must restart the tracks"
    err = max(np.linalg.norm(tr.joints - frame.joints_gt[tr.side], axis=1).mean() for tr in jumped)
    assert err < 0.03, err
    back0, n = mano.node.counts["dropped_stamp_backwards"], mano.count("hands/tracks")
    for i in range(1, 5):
        _send_pair(mano, frame, t + i * 33_000_000)
        time.sleep(0.3)
    assert mano.wait_for("hands/tracks", n + 2, timeout=30), dict(mano.node.counts)
    assert mano.node.counts["dropped_stamp_backwards"] - back0 == 2, dict(mano.node.counts)
    assert mano.node.counts["dropped_error"] == 0


# ---------------------------------------------------------------------------------------- start-up
def _junk_files(d: Path) -> dict[str, Path]:
    rng = np.random.default_rng(7)
    junk = d / "junk.pt"
    junk.write_bytes(rng.bytes(5000))
    cut = d / "cut.pt"
    cut.write_bytes(
        (REPO / "ego2hands_ros" / "weights" / "canonical3d_ego.pt").read_bytes()[:50_000]
    )
    task = d / "junk.task"
    task.write_bytes(b"PK\x03\x04" + rng.bytes(2000))
    mano_dir = d / "mano_junk"
    mano_dir.mkdir()
    (mano_dir / "MANO_RIGHT.pkl").write_bytes(rng.bytes(3000))
    (mano_dir / "notes.txt").write_text("not a model")
    (mano_dir / "sub").mkdir()
    empty = d / "mano_empty"
    empty.mkdir()
    (empty / "README").write_text("nothing here")
    return {"junk": junk, "cut": cut, "task": task, "mano_dir": mano_dir, "mano_empty": empty}


STARTUP_CASES = {
    "canonical3d_junk_weights": ("canonical3d_node", ["weights:={junk}"], "cannot read weights"),
    "canonical3d_truncated_weights": (
        "canonical3d_node",
        ["weights:={cut}"],
        "cannot read weights",
    ),
    "canonical3d_weights_is_a_directory": ("canonical3d_node", ["weights:={mano_dir}"], "weights"),
    "segmentation_junk_task": (
        "segmentation_node",
        ["weights:={task}"],
        "MediaPipe could not load",
    ),
    "segmentation_icnet_junk": (
        "segmentation_node",
        ["backend:=icnet", "weights:={junk}"],
        "cannot read weights",
    ),
    "pose2d_hrnet_junk": (
        "pose2d_node",
        ["backend:=hrnet", "weights:={junk}"],
        "cannot read weights",
    ),
    "manofit_mano_dir_of_junk": (
        "manofit_node",
        ["mano_path:={mano_dir}"],
        "not a readable MANO pkl",
    ),
    "manofit_mano_dir_without_models": (
        "manofit_node",
        ["mano_path:={mano_empty}"],
        "no MANO_RIGHT.pkl",
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(STARTUP_CASES))
def test_node_that_cannot_load_its_model_exits_with_one_error_line(
    tmp_path: Path, case: str
) -> None:
    node, params, needle = STARTUP_CASES[case]
    files = {k: str(v) for k, v in _junk_files(tmp_path).items()}
    cmd = [sys.executable, "-m", f"ego2hands_ros.nodes.{node}", "--ros-args"]
    for p in params:
        cmd += ["-p", p.format(**files)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    out = r.stdout + r.stderr
    assert r.returncode == 1, out[-3000:]
    assert "Traceback" not in out, out[-3000:]
    errors = [ln for ln in out.splitlines() if "error:" in ln]
    assert len(errors) == 1, out[-3000:]
    assert needle in errors[0], errors[0]
    # the one line is the whole message: nothing of it spills onto further lines
    assert out.strip().splitlines()[-1] == errors[0], out[-3000:]


@contextlib.contextmanager
def _failed_construction(node_cls: type) -> Iterator[object]:
    """``_construct(node_cls)`` re-raises its ``__init__``'s error; yield the destroyed node.

    ``node_cls`` appends itself to ``node_cls.made`` and raises Ego2HandsError("bad parameter").
    rclpy stays initialised while the caller inspects the node.
    """
    import rclpy

    from ego2hands_ros.core.errors import Ego2HandsError
    from ego2hands_ros.nodes.base import _construct

    own = not rclpy.ok()
    if own:
        rclpy.init()
    try:
        with pytest.raises(Ego2HandsError, match="bad parameter"):
            _construct(node_cls)
        (node,) = node_cls.made
        with pytest.raises(Exception):  # rclpy refuses every call on a destroyed node
            node.get_name()
        yield node
    finally:
        if own:
            rclpy.try_shutdown()


def test_a_node_failing_in_its_init_is_destroyed() -> None:
    """run_node releases a half-built node: its worker thread ends, its rclpy handle goes."""
    from ego2hands_ros.core.errors import Ego2HandsError
    from ego2hands_ros.nodes.base import StageNode

    class Broken(StageNode):
        made: list[StageNode] = []

        def __init__(self) -> None:
            super().__init__("broken_node")
            self.made.append(self)
            raise Ego2HandsError("bad parameter")

    with _failed_construction(Broken) as node:
        assert not node._worker.is_alive()


def test_a_node_failing_before_its_worker_exists_is_destroyed() -> None:
    """A failure after rclpy's Node.__init__ but before StageNode's worker: the handle goes too."""
    from rclpy.node import Node

    from ego2hands_ros.core.errors import Ego2HandsError

    class EarlyBroken(Node):
        made: list[Node] = []

        def __init__(self) -> None:
            super().__init__("early_broken_node")
            self.made.append(self)
            raise Ego2HandsError("bad parameter")

    with _failed_construction(EarlyBroken):
        pass
