# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""2D->3D conversion: COCO reading, acceptance, review sheets, resuming, Ray, evaluation.

COCO reading and its bad inputs, acceptance, review sheets, resumability, the Ray engine, and the
evaluation against ground-truth 3D.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest
import torch

from ego2hands_ros.core.errors import InputError
from ego2hands_ros.evaluation import conversion as cv

if TYPE_CHECKING:
    from ego2hands_ros.distributed import EngineConfig


def _model_hand(seed: int, side: str):
    """Model joints (21, 3) in metres for a random plausible pose in front of the camera."""
    from ego2hands_ros.core.handmodel import default_hand_model
    from ego2hands_ros.core.handmodel.limits import POSE_LOWER_NP, POSE_UPPER_NP

    rng = np.random.default_rng(seed)
    pose = rng.uniform(0.1, 0.4, 45) * (POSE_UPPER_NP - POSE_LOWER_NP) + POSE_LOWER_NP
    orient = np.array([1.2, 1.2, 1.2]) + rng.normal(0, 0.2, 3)
    transl = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.02, 0.05), rng.uniform(0.4, 0.6)])
    with torch.no_grad():
        j = default_hand_model()(
            torch.zeros(1, 10),
            torch.tensor(pose[None], dtype=torch.float32),
            torch.tensor(orient[None], dtype=torch.float32),
            torch.tensor(transl[None], dtype=torch.float32),
            is_left=side == "left",
        ).joints[0]
    return j.double().numpy()


K = np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]])


def _coco(tmp_path: Path, n: int = 4) -> Path:
    import cv2

    images, anns = [], []
    for i in range(n):
        side = "left" if i % 2 else "right"
        j = _model_hand(i, side)
        p = j @ K.T
        uv = p[:, :2] / p[:, 2:]
        name = f"im{i}.png"
        if i == n - 1:
            (tmp_path / name).write_bytes(b"not a png")  # an image that does not decode
        else:
            cv2.imwrite(str(tmp_path / name), np.full((240, 320, 3), 80, np.uint8))
        images.append({"id": i, "file_name": name, "width": 320, "height": 240, "K": K.tolist()})
        kp = np.concatenate([uv, np.full((21, 1), 2.0)], 1)
        anns.append(
            {"id": 10 + i, "image_id": i, "hand_type": side, "keypoints": kp.reshape(-1).tolist()}
        )
    anns.append({"id": 90, "image_id": 0, "hand_type": "right"})  # no keypoints
    few = np.zeros((21, 3))
    few[:3] = [[10, 10, 2], [20, 20, 2], [30, 30, 2]]
    anns.append(
        {"id": 91, "image_id": 0, "hand_type": "right", "keypoints": few.reshape(-1).tolist()}
    )
    anns.append({"id": 92, "image_id": 77, "keypoints": [0] * 63})  # unknown image
    anns.append({"id": 93, "image_id": 0, "keypoints": [1, 2, 3]})  # not 21 x 3
    path = tmp_path / "hands.json"
    path.write_text(json.dumps({"images": images, "annotations": anns}))
    return path


def test_load_coco_reports_each_bad_annotation(tmp_path: Path) -> None:
    loaded = cv.load_coco(_coco(tmp_path))
    assert [i.key for i in loaded.instances] == ["10", "11", "12", "13"]
    reasons = {r["key"]: r["reasons"][0] for r in loaded.rejected}
    assert reasons["90"] == "missing field 'keypoints'"
    assert reasons["91"].startswith("only 3 labelled joints")
    assert "77" in reasons["92"] and "not in 'images'" in reasons["92"]
    assert "21 x 3" in reasons["93"]
    assert np.allclose(loaded.instances[0].K, K)


@pytest.mark.parametrize(
    "doc, match",
    [
        ({"images": []}, "missing field 'annotations'"),
        ({"annotations": []}, "missing field 'images'"),
        ([1, 2], "expected a COCO object"),
    ],
)
def test_load_coco_missing_top_level_fields(tmp_path: Path, doc: dict | list, match: str) -> None:
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=match):
        cv.load_coco(p)


def test_cli_error_line_for_a_bad_coco_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from ego2hands_ros.cli.main import main

    p = tmp_path / "bad.json"
    p.write_text("{not json")
    assert main(["convert", str(p), "-o", str(tmp_path / "out"), "--workers", "0"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "not valid JSON" in err and "Traceback" not in err


def test_convert_accepts_clean_fits_writes_sheets_and_resumes(tmp_path: Path) -> None:
    coco = _coco(tmp_path)
    out = tmp_path / "out"
    loaded = cv.load_coco(coco)
    s = cv.convert(loaded, out, cv.ConversionConfig(chunk_size=2), cv_engine(0), progress=False)
    assert s["instances"] == 8 and s["fitted"] == 4
    recs = cv.read_records(out)
    for k in ("10", "11", "12", "13"):
        r = recs[k]
        assert r["fit"] is not None and len(r["fit"]["pose"]) == 45
        # exact 2D of the model itself: the fit must explain it to a few pixels
        assert r["residual_2d_px"] < 3.0, r
        assert r["accepted"], r["reasons"]
    assert s["rejection_reasons"] == {
        "missing_field": 1,
        "too_few_joints": 1,
        "bad_keypoints": 1,
        "unknown_image": 1,
    }
    sheets = sorted(p.name for p in (out / "review").glob("*.png"))
    assert sheets == ["accepted_001.png", "rejected_001.png"]
    verdicts = json.loads((out / "verdicts.json").read_text())
    assert verdicts["10"]["auto"] == "accepted" and verdicts["90"]["auto"] == "rejected"
    assert json.loads((out / "conversion.json").read_text())["accepted"] == 4
    # resumable: drop two records and leave a torn line as a killed run would; only those two run
    # again
    lines = (out / "instances.jsonl").read_text().splitlines()
    keep = [ln for ln in lines if json.loads(ln)["key"] not in ("11", "12")]
    (out / "instances.jsonl").write_text("\n".join(keep) + '\n{"key": "11", "fit')
    s2 = cv.convert(loaded, out, cv.ConversionConfig(chunk_size=2), cv_engine(0), progress=False)
    assert s2["converted_now"] == 2 and s2["instances"] == 8 and s2["accepted"] == 4
    assert len(cv.read_records(out)) == 8


def cv_engine(workers: int) -> EngineConfig:
    from ego2hands_ros.distributed import EngineConfig

    return EngineConfig(workers=workers)


def test_a_resumed_conversion_redoes_what_another_configuration_made(tmp_path: Path) -> None:
    loaded = cv.load_coco(_coco(tmp_path))
    out = tmp_path / "out"
    cfg = cv.ConversionConfig(canonical="none", shape=False, chunk_size=2)
    assert cv.convert(loaded, out, cfg, cv_engine(0), False, False)["converted_now"] == 4
    recs = cv.read_records(out)
    assert {recs[k]["config_id"] for k in ("10", "11", "12", "13")} == {cv.config_id(cfg)}
    # the chunk size changes no fit: nothing to redo
    same = dataclasses.replace(cfg, chunk_size=3)
    assert cv.config_id(same) == cv.config_id(cfg)
    assert cv.convert(loaded, out, same, cv_engine(0), False, False)["converted_now"] == 0
    # any other option does: every instance again (the newer lines win; load rejections stay)
    other = dataclasses.replace(cfg, max_residual_2d=0.3)
    s = cv.convert(loaded, out, other, cv_engine(0), False, False)
    assert s["converted_now"] == 4 and s["instances"] == 8
    assert cv.config_id(cfg, "some/MANO_RIGHT.pkl") != cv.config_id(cfg)
    # a record of an older version (no config_id) is redone too
    lines = (out / cv.RECORDS).read_text().splitlines()
    old = [json.loads(x) for x in lines]
    for r in old:
        r.pop("config_id", None)
    (out / cv.RECORDS).write_text("".join(json.dumps(r) + "\n" for r in old))
    assert cv.convert(loaded, out, other, cv_engine(0), False, False)["converted_now"] == 4


def test_output_folder_that_cannot_be_written(tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    loaded = cv.load_coco(_coco(tmp_path))
    with pytest.raises(InputError, match="cannot create output folder"):
        cv.convert(loaded, blocker / "out", progress=False, engine=cv_engine(0))


def test_paper_protocol_epe_ignores_scale_and_root() -> None:
    g = _model_hand(3, "right")
    assert cv.paper_protocol_epe((g - g[9]) * 1.3 + [0.1, 0.2, 0.3], g) == pytest.approx(
        0.0, abs=1e-9
    )
    assert cv.paper_protocol_epe(g + [0.0, 0.0, 0.01] * (np.arange(21) == 4)[:, None], g) > 0


def test_config_rejects_bad_values() -> None:
    with pytest.raises(InputError, match="canonical"):
        cv.ConversionConfig(canonical="magic")
    with pytest.raises(InputError, match="max_residual_2d"):
        cv.ConversionConfig(max_residual_2d=0)
    with pytest.raises(InputError, match="dataset_prior_sigma_rel"):
        cv.ConversionConfig(dataset_prior_sigma_rel=float("nan"))
    with pytest.raises(InputError, match="dataset_prior_pass1_sigma_rel"):
        cv.ConversionConfig(dataset_prior_pass1_sigma_rel=0)
    with pytest.raises(InputError, match="shape_sigma_rel"):
        cv.ConversionConfig(shape_sigma_rel=-0.01)
    for w in (-0.1, 1.01, float("nan")):
        with pytest.raises(InputError, match="mediapipe_depth"):
            cv.ConversionConfig(mediapipe_depth=w)


@pytest.mark.slow
def test_ray_engine_gives_the_same_records_as_in_process(tmp_path: Path) -> None:
    loaded = cv.load_coco(_coco(tmp_path))
    a = cv.convert(
        loaded,
        tmp_path / "a",
        cv.ConversionConfig(chunk_size=1),
        cv_engine(0),
        progress=False,
        review=False,
    )
    b = cv.convert(
        loaded,
        tmp_path / "b",
        cv.ConversionConfig(chunk_size=1),
        cv_engine(2),
        progress=False,
        review=False,
    )
    assert a["accepted"] == b["accepted"] == 4
    ra, rb = cv.read_records(tmp_path / "a"), cv.read_records(tmp_path / "b")
    for k in ("10", "11", "12", "13"):
        assert np.allclose(ra[k]["fit"]["joints"], rb[k]["fit"]["joints"], atol=1e-6)


def test_eval_conversion_on_real_hands(
    shared_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from ego2hands_ros.cli.main import main

    data = shared_dir / "realdata3d" / "ge2019_dev"
    if not data.is_dir():
        pytest.skip(f"{data} is absent")
    assert (
        main(
            [
                "eval",
                "conversion",
                "--data",
                str(data),
                "--limit",
                "12",
                "--workers",
                "0",
                "--json",
                "--no-progress",
            ]
        )
        == 0
    )
    res = json.loads(capsys.readouterr().out)
    assert res["hands"] == 12
    assert 0.0 < res["epe_cm"] < 3.0 and res["camera_epe_cm"] >= res["epe_cm"] * 0.5
    assert 0.0 <= res["accepted_fraction"] <= 1.0 and res["instances_per_s"] > 0


def test_mediapipe_source_falls_back_to_the_network_on_an_undecodable_image(
    tmp_path: Path,
) -> None:
    loaded = cv.load_coco(_coco(tmp_path))
    broken = [i for i in loaded.instances if i.key == "13"]
    recs = cv.ConvertWorker(cv.ConversionConfig(canonical="mediapipe"))(broken)
    assert "does not decode" in recs[0]["notes"][0] and recs[0]["canonical_3d"] is not None
    assert recs[0]["fit"] is not None


def test_shape_stage_is_recorded_and_can_be_turned_off(tmp_path: Path) -> None:
    loaded = cv.load_coco(_coco(tmp_path))
    inst = [i for i in loaded.instances if i.key in ("10", "11")]
    with_shape = cv.ConvertWorker(cv.ConversionConfig(canonical="none"))(inst)
    without = cv.ConvertWorker(cv.ConversionConfig(canonical="none", shape=False))(inst)
    for a, b in zip(with_shape, without):
        assert np.all(np.asarray(b["fit"]["shape"]) == 0.0)
        shape = np.asarray(a["fit"]["shape"])
        assert shape.shape == (10,) and np.all(np.isfinite(shape))
        # exact 2D of a default-shape hand: the shape stage must not make the fit worse
        assert a["residual_2d_px"] <= b["residual_2d_px"] + 0.05 and a["accepted"]


def test_convert_and_eval_conversion_share_their_options() -> None:
    """Check that both commands parse the shared options to ConversionConfig's defaults."""
    import argparse

    from ego2hands_ros.cli import _pack_args, convert, eval_conversion

    d = cv.ConversionConfig()
    common = [
        "--view", "ego", "--solver", "adam", "--no-shape", "--max-residual-2d", "0.3",
        "--max-residual-3d", "0.4", "--chunk", "5", "--address", "auto", "--limit", "7",
        "--no-dataset-prior", "--mediapipe-depth", "0.25", "--offset-rounds", "1",
    ]  # fmt: skip
    for mod, argv in ((convert, ["x.json", "-o", "out"]), (eval_conversion, ["--data", "d"])):
        parser = argparse.ArgumentParser()
        mod.add_arguments(parser)
        a = parser.parse_args(argv)
        assert (a.view, a.solver, a.no_shape, a.chunk, a.address) == (
            d.view, d.solver, False, d.chunk_size, None
        )  # fmt: skip
        assert (a.max_residual_2d, a.max_residual_3d) == (d.max_residual_2d, d.max_residual_3d)
        assert a.mediapipe_depth == d.mediapipe_depth == 0.5
        assert a.offset_rounds == d.dataset_offset_rounds == 3
        assert d.dataset_prior is True
        assert _pack_args.dataset_prior_from_args(a, d) is True
        assert (
            _pack_args.dataset_prior_from_args(parser.parse_args(argv + ["--no-shape"]), d)
            is False
        )
        assert parser.parse_args(argv + ["--dataset-prior"]).dataset_prior is True
        with pytest.raises(InputError, match="--dataset-prior needs the shape stage"):
            _pack_args.dataset_prior_from_args(
                parser.parse_args(argv + ["--dataset-prior", "--no-shape"]), d
            )
        b = parser.parse_args(argv + common)
        got = (b.view, b.solver, b.no_shape, b.chunk, b.address)
        assert got == ("ego", "adam", True, 5, "auto")
        assert (b.max_residual_2d, b.max_residual_3d, b.limit) == (0.3, 0.4, 7)
        assert b.mediapipe_depth == 0.25 and b.offset_rounds == 1
        assert _pack_args.conversion_config_from_args(b).dataset_offset_rounds == 1
        assert b.dataset_prior is False and _pack_args.dataset_prior_from_args(b, d) is False


@pytest.mark.parametrize(
    "bad",
    [
        ["--chunk", "0"],
        ["--max-residual-2d", "-1"],
        ["--limit", "0"],
        ["--limit", "-3"],
        ["--mediapipe-depth", "-0.1"],
        ["--mediapipe-depth", "1.5"],
        ["--mediapipe-depth", "nan"],
        ["--offset-rounds", "-1"],
        ["--offset-rounds", "11"],
    ],
)
def test_bad_shared_option_values_give_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], bad: list[str]
) -> None:
    from ego2hands_ros.cli.main import main

    coco = _coco(tmp_path)
    out = tmp_path / "out"
    assert main(["convert", str(coco), "-o", str(out), "--workers", "0", *bad]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err and not out.exists()


def test_bad_given_canonical_poses_are_rejected_with_a_reason(tmp_path: Path) -> None:
    canon = tmp_path / "canon.json"
    bad = {"10": [1, 2, 3], "11": [[float("nan")] * 3] * 21, "12": "abc", "13": [[1, 1, 1]] * 21}
    canon.write_text(json.dumps(bad))
    loaded = cv.load_coco(_coco(tmp_path), canonical_file=canon)
    assert not loaded.instances
    why = {r["key"]: r["reasons"][0] for r in loaded.rejected}
    for key in bad:
        assert "canonical pose (--canonical-file)" in why[key]
        assert cv.reason_category(why[key]) == "bad_canonical"


def test_given_canonical_pose_check_is_stage_three_s_own() -> None:
    from ego2hands_ros.core.canonical3d.world import world_is_usable

    good = np.arange(63, dtype=float).reshape(21, 3) / 63.0
    assert np.array_equal(cv._canonical_pose(good.reshape(-1).tolist()), good)  # flat is fine
    assert np.array_equal(cv._canonical_pose(good.tolist()), good)
    zero_kb = good.copy()
    zero_kb[9] = zero_kb[0]
    for raw in (good, zero_kb, np.full((21, 3), np.inf), good[:20], "abc", None):
        usable = cv._canonical_pose(raw) is not None
        try:
            shaped = np.asarray(raw, float).reshape(21, 3)
        except (TypeError, ValueError):
            assert not usable
            continue
        assert usable == world_is_usable(shaped)


def _rotated_in_image(c: np.ndarray, uv: np.ndarray, seed: int) -> np.ndarray:
    """``c`` with every bone turned about its parent keypoint's viewing ray (elevation kept)."""
    from scipy.spatial.transform import Rotation

    from ego2hands_ros.core.joints import PARENTS

    rng = np.random.default_rng(seed)
    rays = np.c_[uv, np.ones(21)] @ np.linalg.inv(K).T
    out = np.zeros((21, 3))
    for k in range(1, 21):
        axis = rays[PARENTS[k]] / np.linalg.norm(rays[PARENTS[k]])
        turn = Rotation.from_rotvec(axis * rng.uniform(-0.6, 0.6))
        out[k] = out[PARENTS[k]] + turn.apply(c[k] - c[PARENTS[k]])
    return out - out[9]


def test_align_2d_keeps_only_the_depth_of_the_canonical_input(tmp_path: Path) -> None:
    """A canonical pose wrong only within the image plane is fitted as well as the true one."""
    loaded = cv.load_coco(_coco(tmp_path))
    insts = [i for i in loaded.instances if i.key in ("10", "11", "12")]
    for n, inst in enumerate(insts):
        j = _model_hand(n, inst.side)
        true = (j - j[9]) / np.linalg.norm(j[0] - j[9])
        inst.canonical = _rotated_in_image(true, inst.keypoints, n)
        inst.joints_gt = j
    errs = {}
    for align in (True, False):
        cfg = cv.ConversionConfig(canonical="given", align_2d=align, shape=False)
        recs = cv.ConvertWorker(cfg)(insts)
        if align:  # the aligned input is the true canonical pose
            for r, inst in zip(recs, insts):
                j = inst.joints_gt
                true = (j - j[9]) / np.linalg.norm(j[0] - j[9])
                assert np.allclose(np.asarray(r["canonical_3d"], float), true, atol=1e-5)
        errs[align] = cv.ground_truth_errors(recs, insts)["fitted"]["epe_cm"]
    assert errs[True] < 0.5 * errs[False], errs


def test_mediapipe_detects_each_image_once_for_all_its_hands(tmp_path: Path) -> None:
    """Two hands annotated on one image (COCO-WholeBody style) cost one MediaPipe detection."""
    loaded = cv.load_coco(_coco(tmp_path))
    a = [i for i in loaded.instances if i.key == "10"][0]
    b = cv.Instance(**{**a.__dict__, "key": "10:copy"})  # a second hand on the same image
    c = [i for i in loaded.instances if i.key == "11"][0]
    worker = cv.ConvertWorker(cv.ConversionConfig(canonical="mediapipe"))
    calls: list[int] = []
    detect = worker.mediapipe.detect
    worker.mediapipe.detect = lambda img: calls.append(1) or detect(img)
    recs = worker([a, b, c])
    assert len(calls) == 2 and all(r["fit"] is not None for r in recs)
    worker([a])  # still cached
    assert len(calls) == 2


def _fake_mediapipe(worker: cv.ConvertWorker, inst: cv.Instance, depth_error: float) -> tuple:
    """Let ``worker``'s MediaPipe 'find' ``inst``'s hand: world landmarks with wrong depths.

    The image landmarks are exact (the keypoints, and depths from the true pose). Returns the
    true canonical pose and the world landmarks' canonical pose (both camera axes).
    """
    from ego2hands_ros.core.camera import ray_rotation_np
    from ego2hands_ros.core.mediapipe_hands import MPHand
    from ego2hands_ros.core.types import HandSide

    j = inst.joints_gt
    true = (j - j[9]) / np.linalg.norm(j[0] - j[9])
    rng = np.random.default_rng(5)
    wrong = true.copy()
    wrong[:, 2] = depth_error * true[:, 2] + rng.normal(0, 0.1, 21)  # flattened, noisy depths
    wrong = (wrong - wrong[9]) / np.linalg.norm(wrong[0] - wrong[9])
    ray = cv._crop_rays(inst.keypoints, inst.confidence, inst.K, 1.5)[1]
    world = 0.08 * wrong @ ray_rotation_np(ray[None])[0]  # canonical_from_world turns it back
    hand = MPHand(
        HandSide.parse(inst.side),
        0.9,
        inst.keypoints.copy(),
        (j[:, 2] - j[9, 2]) * inst.K[0, 0] / j[9, 2] + 3.0,
        world,
        inst.side.title(),
    )
    worker.mediapipe.detect = lambda img: [hand]
    worker._detected.clear()
    return true, wrong, hand


def test_mediapipe_image_depth_is_blended_into_the_world_landmarks(tmp_path: Path) -> None:
    """mediapipe_depth: each joint's depth is the weighted mean of the two landmark sets'."""
    from ego2hands_ros.core.geometry.lifting import align_bones_to_keypoints

    loaded = cv.load_coco(_coco(tmp_path))
    inst = [i for i in loaded.instances if i.key == "10"][0]
    inst.joints_gt = _model_hand(0, inst.side)
    poses, errs = {}, {}
    for w in (0.0, 0.5, 1.0):
        worker = cv.ConvertWorker(cv.ConversionConfig(canonical="mediapipe", mediapipe_depth=w))
        true, wrong, _ = _fake_mediapipe(worker, inst, 0.4)
        notes: list[str] = []
        poses[w] = worker.mediapipe_pose(inst, notes)
        assert not notes
        final = worker.canonical_poses([inst])[0][0]  # aligned to the 2D, as it is fitted
        errs[w] = float(np.abs(final - true).mean())
    assert np.allclose(poses[0.0], wrong, atol=1e-5)  # 0: the world landmarks as before
    align = lambda c: align_bones_to_keypoints(c, inst.keypoints, inst.K)  # noqa: E731
    assert np.allclose(poses[1.0][:, :2], align(wrong)[:, :2], atol=1e-5)
    assert np.allclose(poses[1.0][:, 2], true[:, 2], atol=1e-5)  # exact image depth
    assert np.allclose(poses[0.5][:, 2], 0.5 * (poses[1.0][:, 2] + align(wrong)[:, 2]))
    assert errs[1.0] < errs[0.5] < errs[0.0], errs


def test_a_bad_image_landmark_depth_keeps_the_world_landmarks(tmp_path: Path) -> None:
    loaded = cv.load_coco(_coco(tmp_path))
    inst = [i for i in loaded.instances if i.key == "10"][0]
    inst.joints_gt = _model_hand(0, inst.side)
    worker = cv.ConvertWorker(cv.ConversionConfig(canonical="mediapipe"))
    _, wrong, hand = _fake_mediapipe(worker, inst, 0.4)
    hand.depth[4] = np.nan
    notes: list[str] = []
    pose = worker.mediapipe_pose(inst, notes)
    assert np.allclose(pose, wrong, atol=1e-5)
    assert notes and "image-landmark depth not used" in notes[0]
    assert worker([inst])[0]["notes"] == notes  # the record says so too


@pytest.mark.parametrize(
    "option, expected",
    [
        (("--mediapipe-depth", "2"), "error: mediapipe_depth must be in [0, 1]"),
        (("--limit", "0"), "error: --limit must be >= 1"),
    ],
)
def test_eval_conversion_refuses_a_bad_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], option: tuple[str, str], expected: str
) -> None:
    from ego2hands_ros.cli.main import main

    (tmp_path / "annotations.json").write_text(json.dumps({"hands": []}))
    assert main(["eval", "conversion", "--data", str(tmp_path), *option]) == 1
    err = capsys.readouterr().err
    assert err.startswith(expected) and "Traceback" not in err


def test_fused_source_blends_mediapipe_and_the_network_else_falls_back(tmp_path: Path) -> None:
    from ego2hands_ros.core.canonical3d.world import fuse
    from ego2hands_ros.core.geometry.lifting import align_bones_to_keypoints

    loaded = cv.load_coco(_coco(tmp_path))
    insts = [i for i in loaded.instances if i.key in ("10", "11")]
    worker = cv.ConvertWorker(cv.ConversionConfig(canonical="fused"))
    net = worker.network_poses(insts)
    mp = (_model_hand(5, "right") - _model_hand(5, "right")[9]) / 0.09  # stands in for MediaPipe
    worker.mediapipe_pose = lambda inst, notes: mp if inst.key == "10" else None
    poses, notes = worker.canonical_poses(insts)
    want = align_bones_to_keypoints(fuse(net[0][None], mp[None])[0], insts[0].keypoints, K)
    assert np.allclose(poses[0], want, atol=1e-6)
    # no MediaPipe hand: the network's pose, aligned
    assert np.allclose(
        poses[1], align_bones_to_keypoints(net[1], insts[1].keypoints, K), atol=1e-6
    )


def test_dataset_prior_mean_counts_only_accepted_fitted_shapes() -> None:
    recs = [
        {"accepted": True, "fit": {"shape": [1.0] * 10}},
        {"accepted": True, "fit": {"shape": [3.0] * 10}},
        {"accepted": False, "fit": {"shape": [50.0] * 10}},  # rejected: left out
        {"accepted": False, "fit": None},
    ]
    mean, n = cv.dataset_prior_mean(recs)
    assert n == 2 and np.allclose(mean, 2.0)
    assert cv.dataset_prior_mean(recs[2:]) == (None, 0)


def test_pass_two_prior_is_the_mean_of_pass_one_accepted_shapes(tmp_path: Path) -> None:
    loaded = cv.load_coco(_coco(tmp_path))
    out = tmp_path / "out"
    cfg = cv.ConversionConfig(canonical="network", chunk_size=2, dataset_prior=True)
    s = cv.convert(loaded, out, cfg, cv_engine(0), progress=False, review=False)
    pass1 = cv.read_records(out / cv.PASS1)
    shapes = [r["fit"]["shape"] for r in pass1.values() if r.get("accepted")]
    prior = json.loads((out / cv.PRIOR).read_text())
    assert prior["n"] == len(shapes) == 4 and s["dataset_prior"]["id"] == prior["id"]
    assert np.allclose(prior["mean"], np.mean(shapes, 0), atol=1e-8)
    # the worker's prior keeps the uniform scale: pass 1's shapes already have the default's
    w = cv.RefitWorker(cfg, np.asarray(prior["mean"]))
    assert np.allclose(w.prior, prior["mean"], atol=1e-6)
    recs = cv.read_records(out)
    assert all(recs[k]["dataset_prior"] == prior["id"] for k in ("10", "11", "12", "13"))
    assert s["instances"] == 8 and s["accepted"] == 4
    # resumable: a rerun converts nothing; a record of another prior (or none) is redone
    assert cv.convert(loaded, out, cfg, cv_engine(0), False, False)["converted_now"] == 0
    stale = dict(recs["11"], dataset_prior=None)
    (out / cv.RECORDS).write_text(
        (out / cv.RECORDS).read_text() + json.dumps(stale) + '\n{"key": "12", "fi'
    )
    assert cv.convert(loaded, out, cfg, cv_engine(0), False, False)["converted_now"] == 1
    assert cv.read_records(out)["11"]["dataset_prior"] == prior["id"]


def _same_proportions(n: int, shape: np.ndarray, noise: float) -> "cv.LoadResult":
    """Make n hands of one non-default shape: exact 2D, canonical poses with Gaussian noise.

    ``noise``: per coordinate, key-bone units (as a 3D canonical estimate errs).
    """
    from ego2hands_ros.core.handmodel import default_hand_model
    from ego2hands_ros.core.handmodel.limits import POSE_LOWER_NP, POSE_UPPER_NP

    model = default_hand_model()
    loaded = cv.LoadResult()
    for i in range(n):
        rng = np.random.default_rng(100 + i)
        pose = rng.uniform(0.1, 0.4, 45) * (POSE_UPPER_NP - POSE_LOWER_NP) + POSE_LOWER_NP
        orient = np.array([1.2, 1.2, 1.2]) + rng.normal(0, 0.3, 3)
        with torch.no_grad():
            j = model(
                torch.tensor(shape[None], dtype=torch.float32),
                torch.tensor(pose[None], dtype=torch.float32),
                torch.tensor(orient[None], dtype=torch.float32),
                torch.tensor([[0.0, 0.0, 0.5]], dtype=torch.float32),
            ).joints[0]
        p = j.double().numpy() @ K.T
        inst = cv.Instance(f"h{i}", "right", p[:, :2] / p[:, 2:], np.ones(21), K, 320, 240)
        c = j.double().numpy() - j[9].double().numpy()
        inst.canonical = c / np.linalg.norm(c[0]) + rng.normal(0, noise, (21, 3))
        loaded.instances.append(inst)
    return loaded


def test_dataset_prior_recovers_a_shared_non_default_shape_better(tmp_path: Path) -> None:
    from ego2hands_ros.core.handmodel import default_hand_model
    from ego2hands_ros.core.manofit.shape import ShapeBasis

    basis = ShapeBasis(default_hand_model())
    space, _ = basis.proportion_space()
    true = 2.5 * space[0] - 2.0 * space[1] + 1.5 * space[2]  # proportions only
    loaded = _same_proportions(8, true, 0.05)
    cfg = cv.ConversionConfig(canonical="given", chunk_size=4, dataset_prior=True)
    cv.convert(loaded, tmp_path, cfg, cv_engine(0), progress=False, review=False)

    def error(folder: Path) -> float:
        """Mean joint distance (key bones) of the fitted rest skeletons to the true one."""
        recs = cv.read_records(folder).values()
        ref = basis.rel_kb(true)
        return float(
            np.mean(
                [
                    np.linalg.norm(basis.rel_kb(r["fit"]["shape"]) - ref, axis=-1).mean()
                    for r in recs
                ]
            )
        )

    e1, e2 = error(tmp_path / cv.PASS1), error(tmp_path)
    assert e2 < 0.93 * e1, (e1, e2)  # measured 0.080 -> 0.069 key bones


def test_weak_pass_one_prior_shrinks_the_dataset_mean_less(tmp_path: Path) -> None:
    """Pass 1 (dataset_prior_pass1_sigma_rel) fits with a weaker prior than a plain conversion.

    Each shape is pulled less towards the default shape, so the mean shape's component along
    the hands' true shared proportions is nearer the true one (the mean is less shrunk).
    """
    from ego2hands_ros.core.handmodel import default_hand_model
    from ego2hands_ros.core.manofit.shape import ShapeBasis

    basis = ShapeBasis(default_hand_model())
    space, _ = basis.proportion_space()
    true = 2.5 * space[0] - 2.0 * space[1] + 1.5 * space[2]
    loaded = _same_proportions(6, true, 0.02)
    cfg = cv.ConversionConfig(canonical="given", chunk_size=3)
    assert cfg.dataset_prior_pass1_sigma_rel < 0.02  # ManoFitConfig.shape_sigma_rel
    cv.convert(loaded, tmp_path / "two", cfg, cv_engine(0), progress=False, review=False)
    plain = dataclasses.replace(cfg, dataset_prior=False)
    cv.convert(loaded, tmp_path / "one", plain, cv_engine(0), progress=False, review=False)
    summary1 = json.loads((tmp_path / "two" / cv.PASS1 / cv.SUMMARY).read_text())
    assert summary1["config"]["shape_sigma_rel"] == cfg.dataset_prior_pass1_sigma_rel

    def along_true(folder: Path) -> float:
        """Return the mean shape's component along the true one, as a fraction (1 = unbiased)."""
        mean, n = cv.dataset_prior_mean(cv.read_records(folder).values())
        assert n == 6
        return float(mean @ true / (true @ true))

    weak, default = along_true(tmp_path / "two" / cv.PASS1), along_true(tmp_path / "one")
    assert default < 0.85 and abs(1 - weak) < 0.5 * abs(1 - default), (weak, default)
