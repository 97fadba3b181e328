# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""ManoFit depth input: depth images, keypoint samples, the root-depth term, size from depth."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest

from ego2hands_ros.core.errors import InputError
from ego2hands_ros.core.manofit import (
    HandObservation,
    HandTracker,
    ManoFitConfig,
    fit_unsupervised,
)
from ego2hands_ros.core.manofit.depth import depth_to_metres, root_depth, sample_depth
from ego2hands_ros.core.manofit.synthetic import two_hand_sequence
from ego2hands_ros.core.types import CameraIntrinsics

if TYPE_CHECKING:
    from ego2hands_ros.core.handmodel import HandModel
    from ego2hands_ros.core.manofit.synthetic import SyntheticFrame


#: the synthetic keypoints follow the model's own skeleton, not MediaPipe's keypoint convention
OWN = ManoFitConfig(joint_offsets="none")

K = CameraIntrinsics.estimate(640, 480, 70.0)
SIZE = 1.15  # the hands of these tests are 15 % larger than the model's default


@pytest.fixture(scope="module")
def seq(model: HandModel) -> list[SyntheticFrame]:
    return two_hand_sequence(model, 12, K, seed=6, sigma_px=1.0, sigma_3d=0.03)


def _observations(frame, depth_noise: float = 0.003, seed: int = 0, samples=True):
    """Make the frame's hands SIZE times larger and farther (same image), with depth samples.

    The samples lie on the skin (1 cm in front of the joint centres) with Gaussian noise.
    """
    rng = np.random.default_rng(seed)
    obs, gt = [], {}
    for o in frame.observations:
        g = SIZE * frame.joints_gt[o.side]
        gt[o.side] = g
        d = g[:, 2] - 0.01 + rng.normal(0, depth_noise, 21) if samples is True else samples
        obs.append(
            HandObservation(o.side, o.keypoints_2d, np.ones(21), o.canonical_3d, depth_samples=d)
        )
    return obs, gt


def _no_depth(o: HandObservation) -> HandObservation:
    return HandObservation(o.side, o.keypoints_2d, o.confidence, o.canonical_3d)


# ---------------------------------------------------------------- depth images
def test_depth_to_metres_16uc1_and_32fc1() -> None:
    mm = np.array([[0, 450], [1000, 65535]], np.uint16)
    m = depth_to_metres(mm, "16UC1")
    assert m.dtype == np.float32 and np.isnan(m[0, 0])
    assert np.allclose(m[0, 1], 0.45) and np.allclose(m[1, 0], 1.0)
    f = np.array([[np.nan, 0.5], [0.0, -1.0]], np.float32)
    mf = depth_to_metres(f, "32FC1")
    assert np.isnan(mf[0, 0]) and np.isnan(mf[1, 0]) and np.isnan(mf[1, 1])
    assert mf[0, 1] == np.float32(0.5)
    assert np.allclose(depth_to_metres(mm, "mono16"), m, equal_nan=True)


@pytest.mark.parametrize(
    "data,enc,match",
    [
        (np.zeros((4, 4), np.uint16), "rgb8", "unsupported depth encoding"),
        (np.zeros((4, 4), np.float32), "16UC1", "uint16"),
        (np.zeros((4, 4), np.uint16), "32FC1", "float32"),
        (np.zeros((4, 4, 3), np.uint16), "16UC1", "non-empty"),
        (np.zeros((0, 4), np.float32), "32FC1", "non-empty"),
    ],
)
def test_depth_to_metres_rejects_bad_images(data: np.ndarray, enc: str, match: str) -> None:
    with pytest.raises(InputError, match=match):
        depth_to_metres(data, enc)


def test_sample_depth_takes_the_near_surface_and_skips_holes() -> None:
    d = np.full((20, 30), 2.0, np.float32)  # background 2 m
    d[5:15, 5:15] = 0.5  # the hand
    d[10, 10] = np.nan
    q = np.array([[10.0, 10.0], [14.6, 9.0], [25.0, 5.0], [-3.0, 4.0], [np.nan, 1.0], [3.0, 3.0]])
    s = sample_depth(d, q, window_px=5)
    assert s[0] == pytest.approx(0.5)  # the NaN hole is skipped
    assert s[1] == pytest.approx(0.5)  # on the hand's edge: the hand, not the background
    assert s[2] == pytest.approx(2.0)
    assert np.isnan(s[3]) and np.isnan(s[4])  # outside the image / NaN keypoint
    all_nan = np.full((20, 30), np.nan, np.float32)
    assert np.isnan(sample_depth(all_nan, q)).all()
    assert np.isnan(sample_depth(d, q, valid=np.zeros(6, bool))).all()


def test_root_depth_rejects_occluded_samples() -> None:
    rel = np.linspace(-0.03, 0.03, 21)
    s = 0.6 + rel - 0.01
    s[[3, 4, 8]] = 0.45  # three keypoints hidden behind the other hand
    s[12] = np.nan
    m = root_depth(s, rel, surface_offset=0.01)
    assert m is not None and m.z == pytest.approx(0.6, abs=1e-6) and m.inliers == 17
    assert root_depth(np.full(21, np.nan), rel) is None
    assert root_depth(s[:5], rel) is None  # shapes that do not match: no measurement


# ---------------------------------------------------------------- fits
def test_one_shot_fit_with_depth_gets_root_and_size(
    model: HandModel, seq: list[SyntheticFrame]
) -> None:
    obs, gt = _observations(seq[0])
    with_d = fit_unsupervised(obs, K, model, OWN)
    without = fit_unsupervised([_no_depth(o) for o in obs], K, model, OWN)
    for r, r0 in zip(with_d, without):
        g = gt[r.side]
        assert r.ok, r.message
        assert np.linalg.norm(r.joints[9] - g[9]) < 0.006
        assert np.linalg.norm(r0.joints[9] - g[9]) > 0.04  # from the 2D alone: 1/1.15 the depth
        assert np.linalg.norm(r.joints - g, axis=1).mean() < 0.012
        kb = np.linalg.norm(r.joints[0] - r.joints[9]) / model.key_bone_length()
        assert kb == pytest.approx(SIZE, abs=0.05) and r.hand_scale == pytest.approx(kb, abs=1e-6)
        assert r0.hand_scale == 1.0


def test_depth_without_size_estimate_still_pulls_the_root(
    model: HandModel, seq: list[SyntheticFrame]
) -> None:
    obs, gt = _observations(seq[1])
    cfg = ManoFitConfig(joint_offsets="none", depth_fit_scale=False)
    for r in fit_unsupervised(obs, K, model, cfg):
        assert np.linalg.norm(r.joints[9] - gt[r.side][9]) < 0.02


def test_tracking_with_depth(model: HandModel, seq: list[SyntheticFrame]) -> None:
    tr = HandTracker(model, OWN)
    err = []
    for n, f in enumerate(seq):
        obs, gt = _observations(f, seed=n)
        for r in tr.update(obs, K, f.stamp_ns):
            assert r.ok, r.message
            err.append(np.linalg.norm(r.joints[9] - gt[r.side][9]))
            if n > 0:  # tracked: the track's size estimate (median of the per-frame measurements)
                assert r.state == "tracking" and abs(r.hand_scale - SIZE) < 0.03, r.hand_scale
    assert np.median(err) < 0.01


@pytest.mark.parametrize(
    "samples,note",
    [
        (np.full(21, np.nan), "no depth measurement"),
        (np.zeros(21), "no depth measurement"),
        (np.full(21, np.inf), "no depth measurement"),
        (np.ones(5), "depth_samples ignored"),
        ("deep", "depth_samples ignored"),
    ],
)
def test_unusable_depth_samples_are_dropped_not_fatal(
    model: HandModel, seq: list[SyntheticFrame], samples: np.ndarray | str, note: str
) -> None:
    obs, gt = _observations(seq[2], samples=samples)
    plain = fit_unsupervised([_no_depth(o) for o in obs], K, model, OWN)
    for r, r0 in zip(fit_unsupervised(obs, K, model, OWN), plain):
        assert r.ok and note in r.message
        assert np.allclose(r.joints, r0.joints)  # the same fit as without depth


def test_bad_depth_settings_are_rejected() -> None:
    with pytest.raises(InputError, match="fast_w_depth"):
        ManoFitConfig(joint_offsets="none", fast_w_depth=-1.0)
    with pytest.raises(InputError, match="depth_min_joints"):
        ManoFitConfig(joint_offsets="none", depth_min_joints=0)


def test_depth_messages_decode_both_encodings_and_byte_orders() -> None:
    from types import SimpleNamespace

    from ego2hands_ros import msgconv

    mm = np.array([[0, 450, 1000], [2, 3, 65535]], np.uint16)
    m = SimpleNamespace(
        encoding="16UC1",
        height=2,
        width=3,
        step=8,
        is_bigendian=1,
        data=np.pad(mm.astype(">u2"), ((0, 0), (0, 1))).tobytes(),
    )  # padded rows
    d = msgconv.depth_image_to_metres(m)
    assert np.isnan(d[0, 0]) and d[0, 1] == pytest.approx(0.45)
    assert d[1, 2] == pytest.approx(65.535)
    f = np.array([[0.5, np.nan, -1.0]], np.float32)
    m32 = SimpleNamespace(
        encoding="32FC1", height=1, width=3, step=12, is_bigendian=0, data=f.tobytes()
    )
    d32 = msgconv.depth_image_to_metres(m32)
    assert d32[0, 0] == np.float32(0.5) and np.isnan(d32[0, 1:]).all()
    for bad, match in (
        ({"encoding": "bgr8"}, "unsupported depth encoding"),
        ({"width": 0}, "zero size"),
        ({"step": 4}, "step/data mismatch"),
        ({"data": b"\x00" * 5}, "step/data mismatch"),
    ):
        with pytest.raises(InputError, match=match):
            msgconv.depth_image_to_metres(SimpleNamespace(**{**vars(m32), **bad}))


def test_track_size_estimate_is_a_robust_median() -> None:
    from ego2hands_ros.core.manofit.size import HandScaleEstimate

    e = HandScaleEstimate(window=5)
    assert e.value is None
    # NaN, None and 7 (out of range) are ignored
    for v in (1.1, float("nan"), None, 7.0, 1.12, 0.6, 1.11, 1.09):
        e.update(v)
    assert e.count == 5 and e.value == pytest.approx(1.1)
