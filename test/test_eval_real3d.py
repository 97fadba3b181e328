# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands eval real3d``: set readers, bad input, a few real images (need ../shared)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ego2hands_ros.cli.main import main
from ego2hands_ros.core.errors import InputError
from ego2hands_ros.evaluation.real3d_data import load_real3d_set

K = [[300.0, 0.0, 64.0], [0.0, 300.0, 64.0], [0.0, 0.0, 1.0]]


def _joints() -> list:
    rng = np.random.default_rng(0)
    return (rng.normal(0.0, 0.03, (21, 3)) + [0.0, 0.0, 0.5]).tolist()


def _write_set(root: Path, hands: list[dict], images: dict[str, bytes] | None = None) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    (root / "images").mkdir(exist_ok=True)
    for name, data in (images or {}).items():
        (root / name).write_bytes(data)
    (root / "annotations.json").write_text(json.dumps({"hands": hands}))
    return root


def _hand(name: str, **over) -> dict:
    h = {
        "file_name": name,
        "width": 128,
        "height": 128,
        "side": "left",
        "K": K,
        "joints_3d_m": _joints(),
    }
    h.update(over)
    return h


def _png(seed: int = 0) -> bytes:
    import cv2

    img = np.random.default_rng(seed).integers(0, 255, (128, 128, 3), dtype=np.uint8)
    return cv2.imencode(".png", img)[1].tobytes()


def test_reader_drops_and_counts_bad_entries(tmp_path: Path) -> None:
    zero_k = [[0.0, 0.0, 64.0], [0.0, 0.0, 64.0], [0.0, 0.0, 1.0]]
    s = load_real3d_set(
        _write_set(
            tmp_path / "s",
            [
                _hand("images/a.png"),
                _hand("images/b.png", K=zero_k),
                _hand("images/c.png", joints_3d_m=[[0, 0, 1]]),
                {"file_name": "images/d.png"},
                _hand("images/e.png", side="middle"),
                _hand("images/f.png", joints_3d_m=[[float("nan"), 0, 0.5]] * 21),
                _hand("images/g.png", joints_3d_m=[[0.0, 0.0, -0.5]] * 21),
                _hand("images/h.png", K="not a matrix"),
                _hand("images/i.png", K=[[300, 0, 64], [0, 300, 64], [0, 0, 2]]),
                _hand("images/j.png", K=[[300, 0], [0, 300]]),
                _hand("images/k.png", K=[[300, 0, 64, 0], [0, 300, 64, 0], [0, 0, 1, 0]]),
                _hand("images/l.png", joints_3d_m=None),
                "not an object",
            ],
        )
    )
    assert len(s.hands) == 1 and s.hands[0].side is not None
    assert sum(s.dropped.values()) == 12
    assert sum(n for k, n in s.dropped.items() if "K must have 9 values" in k) == 2
    assert any("K is singular" in k for k in s.dropped) and any("missing" in k for k in s.dropped)
    assert s.hands[0].keypoints.shape == (21, 2) and s.hands[0].size_px > 1


@pytest.mark.parametrize(
    "content, match",
    [
        (None, "no annotations.json"),
        ("{not json", "cannot read"),
        (json.dumps({"images": []}), "no 'hands' list"),
        (json.dumps({"hands": []}), "no usable hand"),
        (
            json.dumps({"hands": [_hand("images/a.png", K=[[0, 0, 0], [0, 0, 0], [0, 0, 1]])]}),
            "K is singular",
        ),
    ],
)
def test_reader_rejects_bad_sets_with_a_clear_error(
    tmp_path: Path, content: str | None, match: str, capsys: pytest.CaptureFixture[str]
) -> None:
    d = tmp_path / "bad"
    d.mkdir()
    if content is not None:
        (d / "annotations.json").write_text(content)
    with pytest.raises(InputError, match=match):
        load_real3d_set(d)
    # the CLI: one error line, exit 1, no traceback
    assert main(["eval", "real3d", "--data", str(d)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error:") and "Traceback" not in err


def test_cli_rejects_a_missing_folder_and_bad_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["eval", "real3d", "--data", str(tmp_path / "absent")]) == 1
    assert "is not a directory" in capsys.readouterr().err
    s = _write_set(tmp_path / "ok", [_hand("images/a.png")], {"images/a.png": _png()})
    assert main(["eval", "real3d", "--data", str(s), "--every", "0"]) == 1
    assert "--every" in capsys.readouterr().err
    assert main(["eval", "real3d", "--data", str(s), "--refine-passes", "-1"]) == 1
    assert "--refine-passes" in capsys.readouterr().err
    for bad in ("-1", "60", "nan"):
        assert main(["eval", "real3d", "--data", str(s), "--tta-angle", bad]) == 1
        err = capsys.readouterr().err
        assert err.startswith("error:") and "--tta-angle" in err and "Traceback" not in err
    assert main(["eval", "real3d", "--data", str(s), "--joint-offsets", str(tmp_path / "x")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error:") and "joint offsets" in err and "Traceback" not in err


def test_undecodable_and_missing_images_are_dropped_and_counted(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    s = _write_set(
        tmp_path / "imgs",
        [
            _hand("images/noise.png"),
            _hand("images/broken.jpg"),
            _hand("images/absent.png"),
            _hand("images/small.png", width=64),
        ],
        {
            "images/noise.png": _png(),
            "images/broken.jpg": b"\xff\xd8 not a jpeg",
            "images/small.png": _png(1),
        },
    )
    assert main(["eval", "real3d", "--data", str(s), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["dropped"] == {
        "image missing or not decodable": 2,
        "image size differs from the annotation": 1,
    }
    assert res["gt_hands"] == 1 and res["images"] == 1
    assert (
        res["detection_rate"] == 0.0 and res["mediapipe_detection_rate"] == 0.0
    )  # noise has no hand
    assert res["mpjpe_mm"] is None and res["cs_mpjpe_mm"] is None


@pytest.mark.shared
@pytest.mark.slow
def test_real_images_of_ge2019_and_rhd(
    shared_dir: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    ge = shared_dir / "realdata3d" / "ge2019_dev"
    rhd = shared_dir / "realdata" / "rhd"
    if not ge.is_dir() or not rhd.is_dir():
        pytest.skip("ge2019_dev or rhd is absent")
    assert (
        main(
            [
                "eval",
                "real3d",
                "--data",
                str(ge),
                str(rhd),
                "--every",
                "40",
                "--json",
                "--plots",
                str(tmp_path),
            ]
        )
        == 0
    )
    res = json.loads(capsys.readouterr().out)
    assert set(res["sets"]) == {"ge2019_dev", "rhd"}
    assert res["config"]["tta_flip"] is True and res["config"]["tta_angle"] == 12.0  # defaults
    ge_res = res["sets"]["ge2019_dev"]
    assert ge_res["gt_hands"] == 8 and res["sets"]["rhd"]["gt_hands"] == 1
    for key in (
        "detection_rate",
        "side_accuracy",
        "mpjpe_mm",
        "pa_mpjpe_mm",
        "cs_mpjpe_mm",
        "root_mm",
        "mpjpe_mm_median",
        "cs_mpjpe_mm_median",
        "root_mm_median",
        "mediapipe_detection_rate",
        "mediapipe_mpjpe_mm",
    ):
        assert key in res
    assert ge_res["detection_rate"] >= 0.75 and ge_res["mediapipe_detection_rate"] >= 0.75
    # the default configuration finds exactly MediaPipe's hands and keeps their sides
    assert ge_res["detection_rate"] == ge_res["mediapipe_detection_rate"]
    assert ge_res["side_accuracy"] >= 0.99
    # real hands, measured: root-relative ~20-30 mm, camera-space median ~30-50 mm on these 8; a
    # broken axis convention, a mirrored left hand or joints in the wrong order would give several
    # times more
    assert 5.0 < ge_res["mpjpe_mm"] < 35.0 and ge_res["mediapipe_mpjpe_mm"] < 35.0
    assert ge_res["cs_mpjpe_mm_median"] < 70.0 and ge_res["root_angle_deg"] < 3.0
    assert ge_res["pa_mpjpe_mm"] < ge_res["mpjpe_mm"]
    for m in ("stage3/network", "stage3/mediapipe", "stage3/fused", "manofit/none", "mediapipe"):
        assert ge_res["methods"][m]["n"] >= 6
    assert all(Path(p).stat().st_size > 10_000 for p in res["plots"])
