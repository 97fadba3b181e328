# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands eval stage3-input``: the measurement behind stage 3's input choice."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ego2hands_ros.cli.main import main


def test_rendered_part_scores_every_input(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", "stage3-input", "--n", "64", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    r = out["rendered"]
    assert r["n"] == 64 and set(r["epe"]) == {"keypoints", "heatmaps", "heatmaps_raw"}
    # decoding sigma-2 renders of the keypoints recovers them: the two paths agree closely
    assert abs(r["epe"]["keypoints"] - r["epe"]["heatmaps"]) < 0.01
    assert (
        out["message_bytes_per_hand"]["with_heatmaps"]
        > 400 * out["message_bytes_per_hand"]["without"]
    )


def test_bad_real_set_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["eval", "stage3-input", "--n", "8", "--data", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "annotations.json" in err and "Traceback" not in err
    (tmp_path / "annotations.json").write_text("{not json")
    assert main(["eval", "stage3-input", "--n", "8", "--data", str(tmp_path)]) == 1
    assert "malformed" in capsys.readouterr().err
    assert main(["eval", "stage3-input", "--n", "0"]) == 1


@pytest.mark.shared
def test_real_photos(shared_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = shared_dir / "realdata3d" / "ge2019_dev"
    if not data.is_dir():
        pytest.skip(f"{data} is absent")
    assert (
        main(["eval", "stage3-input", "--n", "8", "--data", str(data), "--limit", "6", "--json"])
        == 0
    )
    real = json.loads(capsys.readouterr().out)["real"]
    assert real["total"] == 6 and 1 <= real["found"] <= 6
    assert (
        real["epe"]["keypoints"] < 0.6
    )  # key bones; 0.31 over all 283 found hands (docs/canonical3d.md)
