# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""``ego2hands eval bag FOLDER``: one task per bag through Ray, the same table as in process."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ego2hands_ros.cli.main import main
from test_eval_bag import write_bag


def test_folder_of_bags_through_ray_matches_in_process(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "bags"
    folder.mkdir()
    write_bag(folder / "seq_a")
    write_bag(folder / "seq_b", missing_left_at=None)
    assert main(["eval", "bag", str(folder), "--json", "--no-progress", "--workers", "2"]) == 0
    ray_run = json.loads(capsys.readouterr().out)
    assert main(["eval", "bag", str(folder), "--json", "--no-progress", "--workers", "0"]) == 0
    local = json.loads(capsys.readouterr().out)
    assert [s["name"] for s in ray_run["sequences"]] == ["seq_a", "seq_b"]
    assert ray_run["sequences"] == local["sequences"] and ray_run["mean"] == local["mean"]


def test_folder_without_bags_is_an_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "empty").mkdir()
    assert main(["eval", "bag", str(tmp_path / "empty"), "--no-progress"]) == 1
    assert "neither a bag nor a folder of bags" in capsys.readouterr().err


def test_a_bag_without_ground_truth_among_several_names_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "bags"
    folder.mkdir()
    write_bag(folder / "good")
    write_bag(folder / "nogt", gt=False)
    assert main(["eval", "bag", str(folder), "--no-progress", "--workers", "0"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "nogt" in err
