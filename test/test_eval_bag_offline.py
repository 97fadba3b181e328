# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The in-process pipeline runner of ``eval bag`` (offline and isolated modes), stand-in stages."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from ego2hands_ros.cli.main import main
from ego2hands_ros.core.geometry import heatmap_crop
from ego2hands_ros.core.types import HandPose2D, HandSide
from ego2hands_ros.evaluation import offline
from ego2hands_ros.evaluation.bag_eval import GT_TOPICS, read_sequence

from test_eval_bag import (
    SHIFT_PX,
    write_bag,
)  # noqa: E402 (test/ is on sys.path: rootdir-relative imports)

if TYPE_CHECKING:
    from ego2hands_ros.core.types import HandDetection
    from ego2hands_ros.evaluation.bag_eval import SequenceData


class ShiftPose:
    """2D stage stand-in: the detection's landmarks + a known shift; real heatmap crop affine."""

    def __call__(self, image: np.ndarray, dets: list[HandDetection]) -> list[HandPose2D]:
        out = []
        for d in dets:
            ct = heatmap_crop(d.box, HandSide(d.side), 1.25)
            out.append(
                HandPose2D(
                    side=HandSide(d.side),
                    keypoints=d.keypoints + SHIFT_PX,
                    confidence=np.ones(21),
                    crop_to_image=ct.crop_to_image,
                )
            )
        return out

    def close(self) -> None:
        pass


class RightOnlySegmenter:
    """Stage 1 stand-in: the GT detections of the right hand only (every left hand is missed)."""

    def __init__(self, gt: SequenceData) -> None:
        self.gt = gt

    def __call__(self, image: np.ndarray, stamp: int) -> list[HandDetection]:
        return [d for d in self.gt.detections.get(stamp, []) if d.side == HandSide.RIGHT]

    def close(self) -> None:
        pass


def _random_canonical(cfg):
    from ego2hands_ros.core.canonical3d import (
        Canonical3DConfig,
        Canonical3DEstimator,
        Canonical3DNet,
    )

    return Canonical3DEstimator(Canonical3DConfig(), net=Canonical3DNet())


def test_isolated_mode_feeds_ground_truth(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = write_bag(tmp_path / "iso", pred=False)
    monkeypatch.setattr(offline, "_make_pose", lambda cfg: ShiftPose())
    monkeypatch.setattr(offline, "_make_canonical", _random_canonical)
    out = tmp_path / "rep"
    assert (
        main(["eval", "bag", str(bag), "--isolated", "--json", "--no-progress", "--out", str(out)])
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    assert "Stage times" in (out / "report.md").read_text()
    assert d["mode"] == "isolated"
    s = d["sequences"][0]
    assert s["auc_2d"] == pytest.approx(0.75, abs=0.01)  # GT boxes in, 5 px shift out
    assert s["detection_rate"] == 1.0
    assert s["count_3d_canonical"] == 6 * 20 and 0.0 <= s["auc_3d_canonical"] <= 1.0
    # ManoFit ran on GT 2D + GT canonical (or was skipped with a note if unavailable).
    assert s["count_root_angle"] == 6 or any("tracks: not run" in n for n in s["notes"])


def test_offline_mode_propagates_missed_detections(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bag = write_bag(tmp_path / "off", pred=False)
    gt = read_sequence(bag, GT_TOPICS)
    monkeypatch.setattr(offline, "_make_segmenter", lambda cfg: RightOnlySegmenter(gt))
    monkeypatch.setattr(offline, "_make_pose", lambda cfg: ShiftPose())
    monkeypatch.setattr(offline, "_make_canonical", _random_canonical)
    monkeypatch.setattr(
        offline, "_make_tracker", lambda cfg: (_ for _ in ()).throw(ImportError("no tracker"))
    )
    run = offline.run_pipeline_on_bag(bag, progress=False)
    assert run.frames == 3
    assert "tracks" not in run.predictions.present
    assert any("tracks: not run" in n for n in run.notes)
    assert len(run.timings_ms["poses2d"]) == 3
    from ego2hands_ros.core.metrics.pose_eval import sequence_metrics
    from ego2hands_ros.evaluation.bag_eval import match_sequence

    m = sequence_metrics(match_sequence(gt, run.predictions))
    assert m.detection_rate == pytest.approx(0.5)
    assert m.auc("2d") == pytest.approx(0.5 * 0.75, abs=0.01)
    assert m.auc("root_angle") is None
