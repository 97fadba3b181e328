# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""ManoFit: initialisers, one-shot fits, tracking and robustness to bad input."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np
import pytest
import torch

from ego2hands_ros.core.errors import CalibrationError, FitError, InputError
from ego2hands_ros.core.manofit import (
    HandObservation,
    HandTracker,
    ManoFitConfig,
    fit_supervised,
    fit_unsupervised,
    init_translation,
)
from ego2hands_ros.core.manofit.synthetic import two_hand_sequence
from ego2hands_ros.core.types import CameraIntrinsics, HandSide

if TYPE_CHECKING:
    from ego2hands_ros.core.handmodel import HandModel
    from ego2hands_ros.core.manofit.synthetic import SyntheticFrame

torch.set_num_threads(1)

#: the synthetic keypoints follow the model's own skeleton, not MediaPipe's keypoint convention
OWN = ManoFitConfig(joint_offsets="none")

K = CameraIntrinsics.estimate(640, 480, 70.0)


@pytest.fixture(scope="module")
def clean(model: HandModel) -> list[SyntheticFrame]:
    return two_hand_sequence(model, 4, K, seed=3, sigma_px=0.0, sigma_3d=0.0)


@pytest.fixture(scope="module")
def noisy(model: HandModel) -> list[SyntheticFrame]:
    return two_hand_sequence(model, 30, K, seed=4, sigma_px=2.0, sigma_3d=0.05)


def _epe(a, b):
    return float(np.linalg.norm(a - b, axis=-1).mean())


@pytest.mark.parametrize("method", ["projection", "linear"])
def test_init_translation_recovers_root(clean: list[SyntheticFrame], method: str) -> None:
    f = clean[0]
    for o in f.observations:
        j = f.joints_gt[o.side]
        root = init_translation(o.keypoints_2d, j - j[9], K, method=method)
        assert np.linalg.norm(root - j[9]) < 1e-3


def test_init_translation_behind_camera_raises() -> None:
    pts = np.random.default_rng(0).normal(0, 0.03, (21, 3))
    uv = K.project(pts + [0, 0, 0.5])
    with pytest.raises(FitError, match="behind the camera"):
        # the same image explained by a hand mirrored through the camera centre
        init_translation(uv, -pts, K, method="linear")


def test_unsupervised_fit_noise_free(model: HandModel, clean: list[SyntheticFrame]) -> None:
    f = clean[1]
    res = fit_unsupervised(f.observations, K, model, OWN)
    for r in res:
        assert r.ok and r.state == "new", r.message
        assert _epe(r.joints, f.joints_gt[r.side]) < 0.004
        assert r.residual_2d_px < 1.0 and r.residual_3d < 0.05
        assert r.pose.shape == (45,) and r.transl.shape == (3,)
    json.dumps([r.to_dict() for r in res])


def test_left_hand_result_is_real_geometry(model: HandModel, clean: list[SyntheticFrame]) -> None:
    f = clean[0]
    left = [o for o in f.observations if o.side == HandSide.LEFT][0]
    r = fit_unsupervised([left], K, model, OWN)[0]
    # a left hand's joints are reported unmirrored; the parameters describe the mirrored right hand
    assert r.joints[9, 0] < 0 and r.transl[0] > 0
    out = (
        model(
            torch.zeros(1, 10),
            torch.tensor(r.pose[None]),
            torch.tensor(r.global_orient[None]),
            torch.tensor(r.transl[None]),
            is_left=True,
        )
        .joints[0]
        .double()
        .numpy()
    )
    assert np.abs(out - r.joints).max() < 1e-4


def test_unsupervised_without_canonical(model: HandModel, clean: list[SyntheticFrame]) -> None:
    f = clean[2]
    obs = [HandObservation(o.side, o.keypoints_2d, o.confidence, None) for o in f.observations]
    for r in fit_unsupervised(obs, K, model, OWN):
        assert r.ok and r.residual_2d_px < 3.0, r.message


def test_supervised_fit_with_subsets(model: HandModel, clean: list[SyntheticFrame]) -> None:
    f = clean[3]
    o = [o for o in f.observations if o.side == HandSide.RIGHT][0]
    gt = f.params_gt[HandSide.RIGHT]
    rng = np.random.default_rng(1)
    init = gt + np.concatenate(
        [rng.normal(0, 0.1, 3), rng.normal(0, 0.1, 45), rng.normal(0, 0.01, 3)]
    )
    for keep in ([0, 4, 8, 12, 16, 20], [9], list(range(21))):
        conf = np.zeros(21)
        conf[keep] = 1.0
        obs = HandObservation(o.side, o.keypoints_2d, conf, None)
        r = fit_supervised(obs, K, init[3:48], init[0:3], init[48:51], model, OWN)
        assert r.ok, r.message
        assert r.residual_2d_px < 2.0
    # all joints: the fit ends close to the truth
    assert _epe(r.joints, f.joints_gt[HandSide.RIGHT]) < 0.01


def test_tracker_tracks_both_hands(model: HandModel, noisy: list[SyntheticFrame]) -> None:
    tr = HandTracker(model, OWN)
    errs, ids = [], set()
    for n, f in enumerate(noisy):
        res = tr.update(f.observations, K, f.stamp_ns)
        assert len(res) == 2
        for r in res:
            assert r.ok, r.message
            assert r.state == ("new" if n == 0 else "tracking")
            ids.add((r.side, r.track_id))
            errs.append(_epe(r.joints, f.joints_gt[r.side]))
    assert len(ids) == 2
    assert np.median(errs) < 0.012


def test_tracker_loses_and_reinitialises(model: HandModel, noisy: list[SyntheticFrame]) -> None:
    cfg = ManoFitConfig(joint_offsets="none", max_missed_frames=1)
    tr = HandTracker(model, cfg)
    f = noisy
    tr.update(f[0].observations, K, f[0].stamp_ns)
    right = [o for o in f[1].observations if o.side == HandSide.RIGHT]
    tid = tr.tracks[HandSide.LEFT]
    tr.update(right, K, f[1].stamp_ns)
    tr.update(right, K, f[2].stamp_ns)
    assert HandSide.LEFT not in tr.tracks
    res = tr.update(f[3].observations, K, f[3].stamp_ns)
    left = [r for r in res if r.side == HandSide.LEFT][0]
    assert left.state == "new" and left.track_id != tid
    # a stamp going backwards restarts all tracks
    res = tr.update(f[4].observations, K, f[0].stamp_ns)
    assert all(r.state == "new" for r in res)
    tr.reset()
    assert tr.tracks == {}


def test_adam_solver_reference(model: HandModel, clean: list[SyntheticFrame]) -> None:
    f = clean[0]
    res = fit_unsupervised(
        f.observations, K, model, ManoFitConfig(joint_offsets="none", solver="adam")
    )
    for r in res:
        assert r.ok, r.message
        assert _epe(r.joints, f.joints_gt[r.side]) < 0.02


def test_adam_tracker_keeps_solver_state(model: HandModel, clean: list[SyntheticFrame]) -> None:
    """The paper's tracking keeps the Adam state across frames: a new track stores it for the next.

    The project's re-fit rule (``reinit_rms_px``) is off here: the public schedule's early stops
    leave more than its 6 px, and a re-fit would start a new state (the paper re-fits only on
    reappearance).
    """
    tr = HandTracker(
        model, ManoFitConfig(joint_offsets="none", solver="adam", reinit_rms_px=float("inf"))
    )
    first = tr.update(clean[0].observations, K, 0)
    assert all(r.ok and r.state == "new" for r in first), [r.message for r in first]
    assert all(t.adam_state for t in tr._tracks), "new tracks must carry their Adam state"
    second = tr.update(clean[1].observations, K, 33_000_000)
    for r in second:
        # (its accuracy is the bench's business: the paper's early stops leave ~3.5 cm on average)
        assert (
            r.ok
            and r.state == "tracking"
            and r.track_id == first[[f.side for f in first].index(r.side)].track_id
        )
    assert all(t.adam_state for t in tr._tracks)


def test_bad_input_never_raises(model: HandModel, noisy: list[SyntheticFrame]) -> None:
    tr = HandTracker(model, OWN)
    good = noisy[0].observations[1]
    nan = HandObservation(HandSide.LEFT, np.full((21, 2), np.nan), np.ones(21), None)
    inf = HandObservation(HandSide.RIGHT, np.full((21, 2), np.inf), None, None)
    res = tr.update([nan], K, 0)
    assert not res[0].ok and res[0].state == "failed" and "NaN/inf" in res[0].message
    res = tr.update([inf], K, 1)
    assert not res[0].ok and "valid 2D joints" in res[0].message
    few = HandObservation(HandSide.RIGHT, good.keypoints_2d, np.r_[np.ones(3), np.zeros(18)], None)
    assert "only 3 valid" in tr.update([few], K, 2)[0].message
    shape = HandObservation(HandSide.RIGHT, np.zeros((20, 2)), None, None)
    assert "shape (21, 2)" in tr.update([shape], K, 3)[0].message
    # partial NaNs: those joints are dropped, the fit still works
    part = good.keypoints_2d.copy()
    part[[4, 8]] = np.nan
    r = tr.update([HandObservation(HandSide.RIGHT, part, np.ones(21), good.canonical_3d)], K, 4)[0]
    assert r.ok, r.message
    # bad canonical: ignored with a note
    r = tr.update(
        [HandObservation(HandSide.RIGHT, good.keypoints_2d, None, np.full((21, 3), np.nan))], K, 5
    )[0]
    assert "canonical_3d ignored" in r.message
    # duplicate side in one frame
    res = tr.update([good, good], K, 6)
    assert sum(r.ok for r in res) == 1 and any("duplicate" in r.message for r in res)
    # intrinsics that are not usable
    assert "CameraIntrinsics" in tr.update([good], None, 7)[0].message
    with pytest.raises(CalibrationError):
        CameraIntrinsics.from_K(np.zeros((3, 3)), 640, 480)


def test_hand_behind_the_camera(model: HandModel, clean: list[SyntheticFrame]) -> None:
    f = clean[0]
    o = f.observations[1]
    j = f.joints_gt[o.side]
    behind = j * np.array([1.0, 1.0, -1.0])
    uv = K.project(behind)
    tr = HandTracker(model, OWN)
    res = tr.update([HandObservation(o.side, uv, np.ones(21), o.canonical_3d)], K, 0)
    r = res[0]
    assert isinstance(r.ok, bool)
    if r.ok:
        assert np.all(r.joints[:, 2] > 0)
    else:
        assert r.message


def test_config_validation() -> None:
    with pytest.raises(InputError, match="solver"):
        ManoFitConfig(joint_offsets="none", solver="sgd")


def test_adam_converged_schedule_tracks_accurately(
    model: HandModel, clean: list[SyntheticFrame]
) -> None:
    """The converged schedule (the paper's counts every frame, no early stop) is the reference.

    On clean input it must track well, keep its state, and run far more iterations than the public
    one.
    """
    from ego2hands_ros.core.manofit.adam import converged_config

    conv = HandTracker(model, converged_config(OWN))
    pub = HandTracker(
        model, ManoFitConfig(joint_offsets="none", solver="adam", reinit_rms_px=float("inf"))
    )
    for n, f in enumerate(clean[:2]):
        rc = conv.update(f.observations, K, n * 33_000_000)
        rp = pub.update(f.observations, K, n * 33_000_000)
    for r in rc:
        assert r.ok and r.state == "tracking", r.message
        assert _epe(r.joints, clean[1].joints_gt[r.side]) < 0.01
    assert min(r.iterations for r in rc) == sum(
        ManoFitConfig(joint_offsets="none").adam_iters_convert
    )
    assert max(r.iterations for r in rp) < min(r.iterations for r in rc)
    assert all(t.adam_state for t in conv._tracks)


def test_adam_schedule_is_checked() -> None:
    with pytest.raises(InputError, match="adam_schedule"):
        ManoFitConfig(joint_offsets="none", adam_schedule="fastest")


def test_realistic_sequence(model: HandModel) -> None:
    from ego2hands_ros.core.manofit.synthetic import (
        RealisticNoise,
        model_with_shape,
        realistic_sequence,
    )

    a = realistic_sequence(model, 40, K, seed=7, noise=RealisticNoise(sigma_px=2.0))
    b = realistic_sequence(model, 40, K, seed=7, noise=RealisticNoise(sigma_px=6.0))
    # an integer noise level is the same as its float (occluded fingers scale it in place)
    c = realistic_sequence(model, 40, K, seed=7, noise=RealisticNoise(sigma_px=6))
    for fb, fc in zip(b, c):
        for ob, oc in zip(fb.observations, fc.observations):
            np.testing.assert_array_equal(ob.keypoints_2d, oc.keypoints_2d)
    # one person per sequence, the same for every noise level of a seed, and not the solvers' shape
    # 0
    assert np.abs(a[0].shape_gt).max() > 0.1
    np.testing.assert_array_equal(a[0].shape_gt, b[-1].shape_gt)
    for fa, fb in zip(a, b):
        for s in fa.joints_gt:
            np.testing.assert_array_equal(fa.joints_gt[s], fb.joints_gt[s])
    # the truth is the model with that shape
    shaped = model_with_shape(model, a[0].shape_gt)
    p = a[5].params_gt[HandSide.RIGHT]
    with torch.no_grad():
        j = (
            shaped(
                torch.zeros(1, 10),
                torch.tensor(p[None, 3:48], dtype=torch.float32),
                torch.tensor(p[None, 0:3], dtype=torch.float32),
                torch.tensor(p[None, 48:51], dtype=torch.float32),
                is_left=False,
            )
            .joints[0]
            .double()
            .numpy()
        )
    np.testing.assert_allclose(j, a[5].joints_gt[HandSide.RIGHT], atol=1e-5)
    obs = [o for f in a for o in f.observations]
    assert 0 < 80 - len(obs) < 10  # hands missed in some frames
    conf = np.stack([o.confidence for o in obs])
    assert 0.02 < np.mean(conf == 0) < 0.1  # dropped joints
    assert np.any((conf > 0) & (conf < 1))  # occluded fingers
    err = []
    for f in a:
        for o in f.observations:
            g = f.joints_gt[o.side]
            g = (g - g[9]) / np.linalg.norm(g[0] - g[9])
            np.testing.assert_allclose(o.canonical_3d[9], 0, atol=1e-12)
            assert np.linalg.norm(o.canonical_3d[0]) == pytest.approx(1.0)
            err.append(np.linalg.norm(o.canonical_3d - g, axis=1)[np.arange(21) != 9].mean())
    # calibrated to the real stage 3 on ge2019_dev: 0.31 key bones mean joint error
    assert 0.24 < np.mean(err) < 0.38
