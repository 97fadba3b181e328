# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""End-to-end ``ego2hands eval bag`` on tiny bags written here: GT + predictions, known offsets."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ego2hands_ros import msgconv
from ego2hands_ros.bags.writer import BagWriter
from ego2hands_ros.cli.main import main
from ego2hands_ros.core.errors import BagError
from ego2hands_ros.core.metrics.pose_eval import ROOT
from ego2hands_ros.core.types import (
    CameraIntrinsics,
    HandDetection,
    HandPose2D,
    HandPose3DCanonical,
    HandSide,
)
from ego2hands_ros.evaluation.bag_eval import GT_TOPICS, PRED_TOPICS, evaluate_bag
from ego2hands_ros.core.manofit import HandFitResult

W, H = 64, 48
K = CameraIntrinsics(60.0, 60.0, 32.0, 24.0, W, H)
T0 = 1_700_000_000_000_000_000
DT = 33_333_333
N_FRAMES = 3
SHIFT_PX = np.array([3.0, 4.0])  # 5 px
SHIFT_KB = np.array([0.5, 0.0, 0.0])  # 0.5 key bones
SHIFT_R = 0.02  # 2 cm along the root ray


def _gt_hand(frame: int, side: HandSide) -> tuple[np.ndarray, np.ndarray]:
    """(joints (21, 3) m, canonical (21, 3)) of a synthetic hand."""
    rng = np.random.default_rng(10 * frame + int(side))
    j = rng.normal(0, 0.03, (21, 3)) + [(-0.08 if side == HandSide.LEFT else 0.08), 0.0, 0.45]
    can = j - j[ROOT]
    can = can / np.linalg.norm(j[ROOT] - j[0])
    return j, can


def _types(f, hdr, side, j, can, kp_shift=0.0, kb_shift=0.0, r_shift=0.0):
    kp = K.project(j) + kp_shift
    box = np.r_[kp.min(0) - 2, kp.max(0) + 2]
    joints = j + r_shift * j[ROOT] / np.linalg.norm(j[ROOT])
    return (
        HandDetection(
            side=side, box=box, score=1.0, keypoints=kp, keypoint_confidence=np.ones(21)
        ),
        HandPose2D(side=side, keypoints=kp, confidence=np.ones(21)),
        HandPose3DCanonical(side=side, joints=can + kb_shift),
        HandFitResult(
            side,
            int(side) + 1,
            "tracking",
            True,
            "",
            np.zeros(10),
            np.zeros(45),
            np.zeros(3),
            joints[0],
            joints,
        ),
    )


def write_bag(
    path: Path,
    gt: bool = True,
    pred: bool = True,
    missing_left_at: int | None = 2,
    stamp_offset: int = 0,
    nan_canonical_at: int | None = None,
) -> Path:
    f = msgconv.RosbagsFactory()
    with BagWriter(path) as w:
        topics = [
            ("/camera/image_raw", "sensor_msgs/msg/Image"),
            ("/camera/camera_info", "sensor_msgs/msg/CameraInfo"),
        ]
        kinds = (
            "ego2hands_msgs/msg/HandSegmentation",
            "ego2hands_msgs/msg/HandPoses2D",
            "ego2hands_msgs/msg/HandPoses3DCanonical",
            "ego2hands_msgs/msg/HandTracks",
        )
        if gt:
            topics += list(zip(GT_TOPICS.names(), kinds))
        if pred:
            topics += list(zip(PRED_TOPICS.names(), kinds))
        for t, k in topics:
            w.add_topic(t, k)
        for i in range(N_FRAMES):
            stamp = T0 + i * DT
            hdr = msgconv.header(f, stamp, "camera")
            w.write(
                "/camera/image_raw",
                stamp,
                msgconv.image_msg(f, np.zeros((H, W, 3), np.uint8), hdr),
            )
            w.write("/camera/camera_info", stamp, msgconv.camera_info_msg(f, K, hdr))
            hands = {s: _gt_hand(i, s) for s in (HandSide.LEFT, HandSide.RIGHT)}
            if gt:
                g = [_types(f, hdr, s, *hands[s]) for s in hands]
                _write_stages(f, w, GT_TOPICS, hdr, g)
            if pred:
                sides = [s for s in hands if not (i == missing_left_at and s == HandSide.LEFT)]
                p = [_types(f, hdr, s, *hands[s], SHIFT_PX, SHIFT_KB, SHIFT_R) for s in sides]
                if nan_canonical_at == i:
                    p[-1][2].joints[4] = np.nan
                ph = msgconv.header(f, stamp + stamp_offset, "camera")
                _write_stages(f, w, PRED_TOPICS, ph, p)
    return path


def _write_stages(f, w, topics, hdr, hands) -> None:
    stamp = msgconv.stamp_ns(hdr)
    w.write(
        topics.segmentation, stamp, msgconv.segmentation_msg(f, hdr, [h[0] for h in hands], W, H)
    )
    w.write(topics.poses2d, stamp, msgconv.poses2d_msg(f, hdr, [h[1] for h in hands], W, H))
    w.write(topics.canonical3d, stamp, msgconv.canonical_msg(f, hdr, [h[2] for h in hands]))
    w.write(topics.tracks, stamp, msgconv.tracks_msg(f, hdr, [h[3] for h in hands]))


# Five of six GT hands predicted with known offsets, one missed.
EXPECT = {
    "auc_2d": 5 / 6 * 0.75,
    "auc_3d_canonical": 5 / 6 * 0.5,
    "auc_root_angle": 5 / 6,
    "auc_root_radius": 5 / 6 * 0.8,
    "epe_global_cm": 2.0,
    "detection_rate": 5 / 6,
}


def _check(d: dict) -> None:
    for k, v in EXPECT.items():
        assert d[k] == pytest.approx(v, abs=0.01), k


def test_eval_bag_json_and_report_from_one_bag(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = write_bag(tmp_path / "seq1")
    out = tmp_path / "report"
    assert main(["eval", "bag", str(bag), "--json", "--out", str(out), "--no-progress"]) == 0
    d = json.loads(capsys.readouterr().out)
    _check(d)
    assert d["mode"] == "recorded"
    assert [s["name"] for s in d["sequences"]] == ["seq1"]
    _check(d["sequences"][0])
    assert d["sequences"][0]["root_error_cm"] == pytest.approx(2.0)
    for name in (
        "report.md",
        "report.json",
        "pck_2d.png",
        "pck_3d_canonical.png",
        "pck_root_angle.png",
        "pck_root_radius.png",
    ):
        assert (out / name).stat().st_size > 0, name
    assert json.loads((out / "report.json").read_text())["auc_2d"] == pytest.approx(d["auc_2d"])
    md = (out / "report.md").read_text()
    assert "| seq1 |" in md and "**Average**" in md
    assert not list(tmp_path.glob(".report.*"))  # temp folder moved into place


def test_eval_separate_prediction_bags_multi_sequence_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gts = [write_bag(tmp_path / f"gt{i}", pred=False) for i in range(2)]
    preds = [
        write_bag(tmp_path / f"pred{i}", gt=False, missing_left_at=(2 if i == 0 else None))
        for i in range(2)
    ]
    assert main(["eval", "bag", *map(str, gts), "--pred", *map(str, preds), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "| gt0 |" in text and "| gt1 |" in text and "Average" in text
    capsys.readouterr()
    assert (
        main(
            ["eval", "bag", *map(str, gts), "--pred", *map(str, preds), "--json", "--no-progress"]
        )
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    s0, s1 = d["sequences"]
    _check(s0)
    assert s1["auc_2d"] == pytest.approx(0.75, abs=0.01) and s1["detection_rate"] == 1.0
    assert d["mean"]["auc_2d"] == pytest.approx((s0["auc_2d"] + s1["auc_2d"]) / 2)
    assert d["pooled"]["detection_rate"] == pytest.approx(11 / 12)


def test_nan_predictions_count_as_wrong(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "nan", missing_left_at=None, nan_canonical_at=1)
    se = evaluate_bag(bag)
    e = se.errors_3d
    assert e.shape == (6, 20)
    assert np.isinf(e).all(axis=1).sum() == 1  # the whole NaN hand is wrong
    assert np.allclose(e[np.isfinite(e)], 0.5)
    assert any("counted as wrong" in n for n in se.notes)


def test_errors_missing_bag_no_gt_no_overlap(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["eval", "bag", str(tmp_path / "nope"), "--no-progress"]) == 1
    assert "does not exist" in capsys.readouterr().err
    no_gt = write_bag(tmp_path / "nogt", gt=False)
    assert main(["eval", "bag", str(no_gt), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert (
        "no ground-truth hand topics" in err
        and "/hands/gt/poses2d" in err
        and "/hands/gt/tracks" in err
    )
    shifted = write_bag(tmp_path / "shifted", stamp_offset=5)
    with pytest.raises(BagError, match="no prediction stamp matches"):
        evaluate_bag(shifted)
    gt_only = write_bag(tmp_path / "gtonly", pred=False)
    assert main(["eval", "bag", str(gt_only), "--pred", str(gt_only), "--no-progress"]) == 1
    assert "holds none of" in capsys.readouterr().err
    assert (
        main(["eval", "bag", str(gt_only), "--pred", str(gt_only), str(gt_only), "--no-progress"])
        == 1
    )
    assert "one bag per IN" in capsys.readouterr().err
