# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands fit``: one-image JSON and COCO conversion, atomic output, clear errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from ego2hands_ros.cli.main import main
from ego2hands_ros.core.handmodel import default_hand_model
from ego2hands_ros.core.manofit.synthetic import two_hand_sequence
from ego2hands_ros.core.types import CameraIntrinsics, HandSide

if TYPE_CHECKING:
    from ego2hands_ros.core.manofit.synthetic import SyntheticFrame

K = CameraIntrinsics.estimate(640, 480, 70.0)


@pytest.fixture(scope="module")
def frame() -> SyntheticFrame:
    return two_hand_sequence(default_hand_model(), 1, K, seed=5, sigma_px=0.5, sigma_3d=0.02)[0]


def test_fit_keypoints_json(tmp_path: Path, frame: SyntheticFrame) -> None:
    hands = []
    for o in frame.observations:
        hands.append(
            {
                "side": o.side.name.lower(),
                "keypoints_2d": o.keypoints_2d.tolist(),
                "canonical_3d": o.canonical_3d.tolist(),
            }
        )
    gt = frame.params_gt[HandSide.RIGHT]
    kp = frame.observations[1].keypoints_2d.tolist()
    for k in range(21):
        if k not in (0, 4, 8, 12, 16, 20):
            kp[k] = None  # supervised: wrist + tips only
    hands.append(
        {
            "side": "right",
            "keypoints_2d": kp,
            "init": {
                "pose": gt[3:48].tolist(),
                "global_orient": gt[0:3].tolist(),
                "transl": (gt[48:51] + 0.01).tolist(),
            },
        }
    )
    src = tmp_path / "in.json"
    src.write_text(json.dumps({"K": K.K.tolist(), "width": 640, "height": 480, "hands": hands}))
    out = tmp_path / "out.json"
    assert main(["fit", "keypoints", str(src), "-o", str(out)]) == 0
    res = json.loads(out.read_text())["hands"]
    assert [h["ok"] for h in res] == [True, True, True]
    for h, o in zip(res[:2], frame.observations):
        j = np.array(h["joints"])
        assert np.linalg.norm(j - frame.joints_gt[o.side], axis=-1).mean() < 0.01
        assert len(h["pose"]) == 45 and len(h["transl"]) == 3
    assert res[2]["residual_2d_px"] < 2.0
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")] == []
    # --joint-offsets moves the skeleton (the fitted joints change); a bad file is one error line
    moved = tmp_path / "moved.json"
    argv = ["fit", "keypoints", str(src), "-o", str(moved)]
    assert main([*argv, "--joint-offsets", "mediapipe"]) == 0
    res2 = json.loads(moved.read_text())["hands"]
    assert np.abs(np.array(res2[0]["joints"]) - np.array(res[0]["joints"])).max() > 1e-4
    assert main([*argv, "--joint-offsets", str(tmp_path / "nope.json")]) == 1


def test_fit_coco_file(
    tmp_path: Path, frame: SyntheticFrame, capsys: pytest.CaptureFixture[str]
) -> None:
    anns = []
    for n, o in enumerate(frame.observations):
        kp = np.concatenate([o.keypoints_2d, np.full((21, 1), 2.0)], 1).reshape(-1).tolist()
        anns.append(
            {"id": n + 1, "image_id": 7, "keypoints": kp, "hand_type": o.side.name.lower()}
        )
    src = tmp_path / "coco.json"
    src.write_text(
        json.dumps({"images": [{"id": 7, "width": 640, "height": 480}], "annotations": anns})
    )
    out = tmp_path / "sub" / "out.json"
    assert main(["fit", "coco", str(src), "-o", str(out), "--hfov", "70"]) == 0
    d = json.loads(out.read_text())
    assert d["summary"]["instances"] == 2 and d["summary"]["ok"] == 2
    assert all(i["residual_2d_px"] < 5.0 for i in d["instances"])
    assert "fitted 2/2" in capsys.readouterr().err


@pytest.mark.shared
def test_fit_coco_realdata(tmp_path: Path, realdata: Path) -> None:
    out = tmp_path / "fh.json"
    assert (
        main(["fit", "coco", str(realdata / "freihand" / "test_freihand.json"), "-o", str(out)])
        == 0
    )
    d = json.loads(out.read_text())
    assert d["summary"]["instances"] == 8 and d["summary"]["ok"] >= 6
    out = tmp_path / "cw.json"
    assert (
        main(["fit", "coco", str(realdata / "coco" / "test_coco_wholebody.json"), "-o", str(out)])
        == 0
    )
    d = json.loads(out.read_text())
    assert {i["side"] for i in d["instances"]} == {"left", "right"}


def test_fit_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["fit", "keypoints", str(bad)]) == 1
    assert "not valid JSON" in capsys.readouterr().err
    sing = tmp_path / "sing.json"
    sing.write_text(
        json.dumps(
            {"K": [[0, 0, 0], [0, 0, 0], [0, 0, 1]], "width": 640, "height": 480, "hands": []}
        )
    )
    assert main(["fit", "keypoints", str(sing)]) == 1
    assert "singular" in capsys.readouterr().err
    assert main(["fit", "coco", str(sing)]) == 1
    assert "needs -o" in capsys.readouterr().err
