# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands eval pose2d`` on the real labelled samples (skips where ../shared is absent)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ego2hands_ros.cli.main import main


def test_eval_json_on_rhd(
    realdata: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert (
        main(
            ["eval", "pose2d", "--data", str(realdata / "rhd"), "--json", "--plots", str(tmp_path)]
        )
        == 0
    )
    res = json.loads(capsys.readouterr().out)
    assert {"auc_px", "detection_rate", "handedness_accuracy", "sets", "gt_box"} <= set(res)
    assert list(res["sets"]) == ["rhd"] and res["hands"] == 3
    assert res["detection_rate"] == pytest.approx(1.0)
    assert res["handedness_accuracy"] == pytest.approx(
        1.0
    )  # 2 left + 1 right, all right after the mapping
    assert res["auc_px"] > 0.6 and res["auc_norm"] > 0.5  # RHD reordered to the 21 order
    assert (tmp_path / "pck_px.png").stat().st_size > 1000


def test_eval_all_sets_table(realdata: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", "pose2d", "--data", str(realdata)]) == 0
    out = capsys.readouterr().out
    for name in ("coco", "freihand", "onehand10k", "panoptic", "rhd", "ALL"):
        assert name in out


def test_eval_bad_data_dir(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", "pose2d", "--data", str(tmp_path / "none")]) == 1
    assert "error:" in capsys.readouterr().err
