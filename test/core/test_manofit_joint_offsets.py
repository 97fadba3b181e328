# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""ManoFit's joint_offsets (the open model moved to MediaPipe's keypoints) and its calibration."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from ego2hands_ros.core.errors import InputError
from ego2hands_ros.core.handmodel import default_hand_model
from ego2hands_ros.core.handmodel.limits import POSE_LOWER_NP, POSE_UPPER_NP
from ego2hands_ros.core.manofit import HandTracker, ManoFitConfig
from ego2hands_ros.core.manofit.offsets import MEDIAPIPE_OFFSETS_FILE, resolve_joint_offsets
from ego2hands_ros.evaluation.offsets_calibration import (
    CalibrationHand,
    calibrate,
    collect_hands,
)

REPO = Path(__file__).resolve().parents[2]
K = np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]])


def test_the_packaged_calibration_is_valid_and_says_where_it_came_from() -> None:
    doc = json.loads(MEDIAPIPE_OFFSETS_FILE.read_text())
    off = resolve_joint_offsets("mediapipe")
    assert off.shape == (6, 3) and np.allclose(off, doc["offsets_m"]) and np.allclose(off[2], 0)
    assert 0 < np.abs(off).max() < 0.02
    assert doc["command"].startswith("ego2hands calibrate offsets") and doc["hands"] >= 100
    assert all("footage" in s or s.endswith((".gif", ".mp4", ".jpg")) for s in doc["sources"])
    assert MEDIAPIPE_OFFSETS_FILE.parent.name == "data"  # setup.py ships data/*
    assert '"data/*"' in (REPO / "setup.py").read_text()


def test_the_open_model_is_moved_by_default_and_kept_with_none() -> None:
    # the default: stage 2's default keypoints are MediaPipe's (docs/real3d.md)
    assert ManoFitConfig().joint_offsets == "mediapipe"
    moved = HandTracker(None, ManoFitConfig()).model.rest_joints_np()
    plain = HandTracker(None, ManoFitConfig(joint_offsets="none")).model.rest_joints_np()
    base = default_hand_model()
    assert np.allclose(plain, base.rest_joints_np())
    expect = base.with_joint_offsets(resolve_joint_offsets("mediapipe")).rest_joints_np()
    assert np.allclose(moved, expect) and not np.allclose(moved, plain)
    given = HandTracker(base, ManoFitConfig(joint_offsets="mediapipe")).model
    assert np.allclose(given.rest_joints_np(), expect)  # a given open model is moved too
    assert HandTracker(base, ManoFitConfig(joint_offsets="none")).model is base
    base.has_mesh = True  # a MANO model's joints come from its mesh: fitted as it is
    assert HandTracker(base, ManoFitConfig(joint_offsets="mediapipe")).model is base


def test_a_calibration_file_is_read(tmp_path: Path) -> None:
    off = np.zeros((6, 3))
    off[1] = [0.002, 0.0, -0.001]
    path = tmp_path / "mine.json"
    path.write_text(json.dumps({"offsets_m": off.tolist()}))
    tracker = HandTracker(None, ManoFitConfig(joint_offsets=str(path)))
    assert np.allclose(
        tracker.model.rest_joints_np(),
        default_hand_model().with_joint_offsets(off).rest_joints_np(),
    )


@pytest.mark.parametrize(
    "content, match",
    [
        (None, "cannot be read"),
        ("{not json", "not readable JSON"),
        ('{"mean": [0]}', "offsets_m"),
        ('{"offsets_m": [[0, 0, 0]]}', "6 x 3"),
        (
            '{"offsets_m": [[NaN, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]]}',
            "6 x 3",
        ),
    ],
)
def test_bad_joint_offsets_are_a_clear_error(tmp_path: Path, content, match: str) -> None:
    path = tmp_path / "bad.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(InputError, match=match):
        ManoFitConfig(joint_offsets=str(path))


@pytest.mark.parametrize("bad", ["", 3, None])
def test_joint_offsets_must_be_a_name_or_a_path(bad: object) -> None:
    with pytest.raises(InputError, match="joint_offsets"):
        ManoFitConfig(joint_offsets=bad)


def _hand(seed: int, model) -> CalibrationHand:
    """Make a hand whose keypoints are ``model``'s projections, with its exact canonical pose."""
    rng = np.random.default_rng(seed)
    pose = rng.uniform(0.1, 0.4, 45) * (POSE_UPPER_NP - POSE_LOWER_NP) + POSE_LOWER_NP
    orient = np.array([1.2, 1.2, 1.2]) + rng.normal(0, 0.5, 3)
    transl = np.array([rng.uniform(-0.04, 0.04), rng.uniform(-0.03, 0.03), rng.uniform(0.4, 0.6)])
    left = bool(seed % 2)
    with torch.no_grad():
        j = (
            model(
                torch.zeros(1, 10),
                torch.tensor(pose[None], dtype=torch.float32),
                torch.tensor(orient[None], dtype=torch.float32),
                torch.tensor(transl[None], dtype=torch.float32),
                is_left=left,
            )
            .joints[0]
            .double()
            .numpy()
        )
    p = j @ K.T
    c = j - j[9]
    return CalibrationHand(
        "synthetic",
        seed,
        left,
        p[:, :2] / p[:, 2:],
        np.ones(21),
        c / np.linalg.norm(c[0]),
        K,
        320,
        240,
    )


def test_calibration_finds_a_keypoint_convention() -> None:
    true = np.zeros((6, 3))
    true[5] = [0.0, 0.006, 0.0]
    true[1] = [0.003, 0.0, 0.0]
    hands = [_hand(i, default_hand_model().with_joint_offsets(true)) for i in range(24)]
    out = calibrate(hands, rounds=3)
    assert [r["round"] for r in out["rounds"]] == [1, 2, 3] and out["hands"] == 24
    est = np.asarray(out["offsets_m"])
    assert est[5, 1] > 0.3 * true[5, 1] and est[1, 0] > 0.3 * true[1, 0], np.round(est * 1e3, 1)
    assert out["rms_2d_px_after"] < out["rounds"][0]["rms_2d_px_before"]
    with pytest.raises(InputError, match="at least"):
        calibrate(hands[:3], rounds=1)
    with pytest.raises(InputError, match="rounds"):
        calibrate(hands, rounds=0)


def test_collect_and_calibrate_on_the_committed_real_bag() -> None:
    """Run it on real egocentric frames (the committed bags/holoassist, CDLA-Permissive-2.0)."""
    hands, used = collect_hands([REPO / "bags" / "holoassist"], every=4, max_frames=60)
    assert used == {"holoassist": 15} and len(hands) >= 10
    assert all(np.isfinite(h.canonical).all() and h.keypoints.shape == (21, 2) for h in hands)
    out = calibrate(hands, rounds=1)
    assert np.isfinite(out["offsets_m"]).all() and np.abs(out["offsets_m"]).max() <= 0.02


def test_cli_writes_the_file_and_refuses_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import cv2

    from ego2hands_ros.cli.main import main

    blank = tmp_path / "blank"
    blank.mkdir()
    for i in range(3):
        cv2.imwrite(str(blank / f"{i}.png"), np.full((120, 160, 3), 90, np.uint8))
    for argv, match in (
        ([str(tmp_path / "nope.mp4")], "does not exist"),
        ([str(blank)], "hands fitted"),
        ([str(blank), "--rounds", "0"], "--rounds"),
        ([str(blank), "--every", "0"], "every"),
    ):
        out = tmp_path / "o.json"
        assert main(["calibrate", "offsets", *argv, "-o", str(out), "--no-progress"]) == 1
        err = capsys.readouterr().err
        assert err.startswith("error: ") and match in err and "Traceback" not in err, err
        assert not out.exists()
    out = tmp_path / "cal.json"
    bag = str(REPO / "bags" / "holoassist")
    argv = ["calibrate", "offsets", bag, "-o", str(out), "--every", "5", "--max-frames", "60"]
    assert main([*argv, "--rounds", "1", "--no-progress"]) == 0
    doc = json.loads(out.read_text())
    assert doc["sources"] == {"holoassist": 12} and doc["command"].startswith(
        "ego2hands calibrate"
    )
    ManoFitConfig(joint_offsets=str(out))  # ManoFit reads it
