# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""HandTracker identity, side and smoothing rules on synthetic two-hand sequences.

Each test builds observations from the hand model's ground truth (``two_hand_sequence``) and then
edits them the way a real detector fails: misses, a wrong handedness label, both hands labelled the
same, hands crossing, a hand leaving the view and coming back.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
import pytest
import torch

from ego2hands_ros.core.manofit import HandObservation, HandTracker, ManoFitConfig
from ego2hands_ros.core.manofit.smoothing import OneEuroFilter, ParamSmoother, one_euro_lag_s
from ego2hands_ros.core.manofit.synthetic import two_hand_sequence
from ego2hands_ros.core.types import CameraIntrinsics, HandSide

if TYPE_CHECKING:
    from ego2hands_ros.core.handmodel import HandModel
    from ego2hands_ros.core.manofit.synthetic import SyntheticFrame

torch.set_num_threads(1)

#: the synthetic keypoints follow the model's own skeleton, not MediaPipe's keypoint convention
OWN = ManoFitConfig(joint_offsets="none")

K = CameraIntrinsics.estimate(640, 480, 70.0)
L, R = HandSide.LEFT, HandSide.RIGHT


@pytest.fixture(scope="module")
def seq(model: HandModel) -> list[SyntheticFrame]:
    return two_hand_sequence(model, 40, K, seed=5, sigma_px=1.0, sigma_3d=0.05)


def _obs(frame, side):
    return next(o for o in frame.observations if o.side == side)


def _relabel(o: HandObservation, side: HandSide, score: float = 0.97) -> HandObservation:
    return HandObservation(side, o.keypoints_2d, o.confidence, o.canonical_3d, score)


def _run(tracker, frames, edit=lambda n, obs: obs):
    """Feed frames (observations edited by ``edit``); returns per frame {true side: result}.

    A result is attributed to the true hand whose wrist (ground truth) is nearest to its joints.
    """
    out = []
    for n, f in enumerate(frames):
        res = tracker.update(edit(n, [_relabel(o, o.side) for o in f.observations]), K, f.stamp_ns)
        per = {}
        for r in res:
            if not r.ok:
                continue
            d = {s: np.linalg.norm(r.joints[0] - f.joints_gt[s][0]) for s in (L, R)}
            per[min(d, key=d.get)] = r
        out.append(per)
    return out


def _ids(out, side):
    return {per[side].track_id for per in out if side in per}


def test_both_hands_keep_one_id_each(model: HandModel, seq: list[SyntheticFrame]) -> None:
    out = _run(HandTracker(model, OWN), seq)
    assert all(len(per) == 2 for per in out)
    assert len(_ids(out, L)) == 1 and len(_ids(out, R)) == 1 and _ids(out, L) != _ids(out, R)
    assert all(per[s].side == s for per in out for s in (L, R))


def test_missed_frames_are_predicted_and_reassociated(
    model: HandModel, seq: list[SyntheticFrame]
) -> None:
    cfg = ManoFitConfig(joint_offsets="none", max_missed_frames=3)
    miss = range(10, 13)  # 3 frames without the left hand
    out = _run(
        HandTracker(model, cfg),
        seq,
        lambda n, obs: [o for o in obs if n not in miss or o.side == R],
    )
    for n in miss:
        r = out[n][L]
        assert r.state == "predicted" and r.ok and "predicted" in r.message
        # constant-velocity prediction stays near the hand for 3 frames (1/10 s at 30 fps)
        assert np.linalg.norm(r.joints[0] - seq[n].joints_gt[L][0]) < 0.03
    assert out[13][L].state == "tracking"
    assert len(_ids(out, L)) == 1 and len(_ids(out, R)) == 1


def test_hand_leaving_longer_than_n_gets_a_new_id(
    model: HandModel, seq: list[SyntheticFrame]
) -> None:
    cfg = ManoFitConfig(joint_offsets="none", max_missed_frames=2)
    gone = range(10, 20)
    tr = HandTracker(model, cfg)
    out = _run(tr, seq, lambda n, obs: [o for o in obs if n not in gone or o.side == R])
    assert [out[n].get(L) is not None for n in range(10, 13)] == [True, True, False]
    assert all(L not in out[n] for n in range(12, 20))
    before, after = {out[9][L].track_id}, {per[L].track_id for per in out[20:]}
    assert len(after) == 1 and after != before
    assert out[20][L].state == "new" and out[20][L].side == L
    assert len(_ids(out, R)) == 1  # the other hand is untouched


def test_one_wrong_handedness_frame_changes_nothing(
    model: HandModel, seq: list[SyntheticFrame]
) -> None:
    def swap(n, obs):
        if n == 15:  # the detector swaps both labels (seen on gopro_20.gif frame 57)
            return [_relabel(o, HandSide(1 - o.side), 0.99) for o in obs]
        if n == 25:  # only the right hand is labelled left
            return [_relabel(o, L, 0.99) if o.side == R else o for o in obs]
        return obs

    out = _run(HandTracker(model, OWN), seq, swap)
    assert all(per[s].side == s for per in out for s in (L, R))
    assert len(_ids(out, L)) == 1 and len(_ids(out, R)) == 1
    # the swapped frame is still fitted as the track's side (measured, not predicted)
    assert out[15][L].state == "tracking" and out[15][R].state == "tracking"


def test_both_labelled_the_same_side_get_different_sides(
    model: HandModel, seq: list[SyntheticFrame]
) -> None:
    out = _run(HandTracker(model, OWN), seq, lambda n, obs: [_relabel(o, R, 0.9) for o in obs])
    assert all(len(per) == 2 and per[L].side != per[R].side for per in out)
    # the egocentric priors (image position, finger direction) decide which is which
    assert all(per[s].side == s for per in out[5:] for s in (L, R))


def test_a_wrong_label_from_the_first_frame_is_corrected(
    model: HandModel, seq: list[SyntheticFrame]
) -> None:
    cfg = ManoFitConfig(joint_offsets="none")
    out = _run(
        HandTracker(model, cfg),
        seq[:12],
        lambda n, obs: (
            [o for o in obs if o.side == R] if n else [_relabel(_obs(seq[0], R), L, 0.6)]
        ),
    )
    sides = [per[R].side for per in out]
    assert sides[-1] == R and len(_ids(out, R)) == 1


def _crossing(model, n_frames=40):
    """Move the right hand from the image's right to its left, the left hand the other way.

    One hand is above the other (translation lerp between the sequence's start positions).
    """
    frames = two_hand_sequence(
        model, n_frames, K, seed=9, sigma_px=0.5, sigma_3d=0.05, amplitude=0.0
    )
    out = []
    for n, f in enumerate(frames):
        t = n / (n_frames - 1)
        obs, gt = [], {}
        for o in f.observations:
            p = f.params_gt[o.side].copy()
            p[48] = (1 - t) * 0.12 + t * -0.12  # a left hand's x is mirrored: both cross
            p[49] += -0.06 if o.side == R else 0.06
            with torch.no_grad():
                pt = torch.tensor(p[None], dtype=torch.float32)
                j = (
                    model(
                        torch.zeros(1, 10),
                        pt[:, 3:48],
                        pt[:, 0:3],
                        pt[:, 48:51],
                        is_left=o.side == L,
                    )
                    .joints[0]
                    .double()
                    .numpy()
                )
            gt[o.side] = j
            kb = np.linalg.norm(j[0] - j[9])
            obs.append(HandObservation(o.side, K.project(j), np.ones(21), (j - j[9]) / kb, 0.95))
        out.append(replace(f, observations=obs, joints_gt=gt))
    return out


def test_crossing_hands_keep_their_ids(model: HandModel) -> None:
    frames = _crossing(model)

    # the detector also confuses the labels while the hands pass each other
    def confuse(n, obs):
        return [_relabel(o, HandSide(1 - o.side), 0.8) for o in obs] if 18 <= n <= 21 else obs

    for edit in (lambda n, obs: obs, confuse):
        out = _run(HandTracker(model, OWN), frames, edit)
        assert len(_ids(out, L)) == 1 and len(_ids(out, R)) == 1 and _ids(out, L) != _ids(out, R)
        assert all(per[s].side == s for per in out for s in per)
        assert sum(len(per) for per in out) >= 2 * len(frames) - 2


def test_refit_keeps_the_id(model: HandModel, seq: list[SyntheticFrame]) -> None:
    # every tracked frame is also fitted from scratch (and the better one kept): ids never change
    out = _run(
        HandTracker(
            model, ManoFitConfig(joint_offsets="none", reinit_rms_px=0.0, reinit_relative=0.0)
        ),
        seq[:10],
    )
    assert len(_ids(out, L)) == 1 and len(_ids(out, R)) == 1
    assert all(per[s].state == "tracking" for per in out[1:] for s in (L, R))


def test_side_confidence_and_predicted_state_are_published(
    model: HandModel, seq: list[SyntheticFrame]
) -> None:
    tr = HandTracker(model, OWN)
    res = tr.update(seq[0].observations, K, seq[0].stamp_ns)
    assert all(0.5 < r.side_confidence <= 1.0 for r in res)
    res = tr.update([], K, seq[1].stamp_ns)
    assert sorted(r.state for r in res) == ["predicted", "predicted"]


def test_smoothing_reduces_jitter(model: HandModel) -> None:
    still = two_hand_sequence(model, 40, K, seed=2, sigma_px=2.0, sigma_3d=0.05, amplitude=0.0)
    spread = {}
    for on in (False, True):
        tr = HandTracker(model, ManoFitConfig(joint_offsets="none", smoothing=on))
        w = np.array(
            [
                [r.joints[0] for r in tr.update(f.observations, K, f.stamp_ns) if r.side == R][0]
                for f in still
            ]
        )[10:]
        spread[on] = float(np.linalg.norm(w - w.mean(0), axis=1).mean())
    assert spread[True] < 0.6 * spread[False], spread


def test_one_euro_filter_lag_and_rest() -> None:
    f = OneEuroFilter(1.5, 0.0, 1.0)
    assert np.allclose([f(np.array([2.0]), t / 30) for t in range(20)], 2.0)  # a constant passes
    f.reset()
    v, fps = 0.2, 30.0
    ys = [f(np.array([v * n / fps]), n / fps)[0] for n in range(300)]
    lag = (v * 299 / fps - ys[-1]) / v
    # discrete-time first-order low-pass: lag tau - dt/... within 1 frame of 1 / (2 pi fc)
    assert abs(lag - one_euro_lag_s(v, 1.5, 0.0)) < 1.0 / fps
    # speed raises the cutoff: less lag with beta
    f = OneEuroFilter(1.5, 20.0, 1.0)
    ys = [f(np.array([v * n / fps]), n / fps)[0] for n in range(300)]
    assert (v * 299 / fps - ys[-1]) / v < 0.5 * lag


def test_param_smoother_handles_the_axis_angle_wrap() -> None:
    s = ParamSmoother(1.5, 0.5, 20.0)
    x = np.zeros(51)
    outs = []
    for n, ang in enumerate(np.linspace(np.pi - 0.05, np.pi + 0.05, 11)):
        x[0:3] = [0.0, 0.0, ang] if ang <= np.pi else [0.0, 0.0, ang - 2 * np.pi]
        outs.append(s(x, n / 30)[0:3])
    # the smoothed rotation stays near the z-axis half turn (no flip through the identity)
    assert all(abs(np.linalg.norm(o) - np.pi) < 0.1 for o in outs)


def test_lost_threshold_scales_with_the_hand_size(model: HandModel) -> None:
    """A big hand (long focal length) with 12 px keypoint noise fits with ~17 px RMS: it is kept.

    That is above the 15 px of lost_rms_px, but a small fraction of its ~350 px size.
    """
    zoom = CameraIntrinsics(1500.0, 1500.0, 320.0, 240.0, 640, 480)
    frames = two_hand_sequence(model, 8, zoom, seed=1, sigma_px=12.0, sigma_3d=0.05, amplitude=0.2)
    for rel, lost_expected in (
        (ManoFitConfig(joint_offsets="none").lost_rms_rel, False),
        (0.0, True),
    ):
        tr = HandTracker(model, ManoFitConfig(joint_offsets="none", lost_rms_rel=rel))
        states = [r.state for f in frames for r in tr.update(f.observations, zoom, f.stamp_ns)]
        assert ("lost" in states or "predicted" in states) == lost_expected, states


def _edit_left(edit_kp, bad):
    """Return an ``_run`` edit: the left hand's keypoints become ``edit_kp(kp, n)`` on ``bad``."""

    def edit(n, obs):
        if n not in bad:
            return obs
        return [
            (
                HandObservation(
                    o.side, edit_kp(np.asarray(o.keypoints_2d, float), n), o.confidence
                )
                if o.side == L
                else o
            )
            for o in obs
        ]

    return edit


def test_a_roughly_explained_hand_keeps_its_track(
    model: HandModel, seq: list[SyntheticFrame]
) -> None:
    """A hand fitted too roughly to publish for longer than max_missed_frames keeps its id.

    The left hand's keypoints get 5 % (of the hand's size) noise for 8 frames, as an occluded hand
    at a crossing: its fits (~5 % RMS) are rejected by a lost rule set to 3 % here, but they are
    far below keep_rms_rel (13 %). Before keep_rms_rel every rejected fit counted as a miss: the
    track was dropped after 3 frames and the hand came back with a new id.
    """
    rng = np.random.default_rng(3)
    noise = {n: rng.normal(0.0, 0.05, (21, 2)) for n in range(10, 18)}

    def rough(kp, n):
        return kp + noise[n] * np.linalg.norm(kp.max(0) - kp.min(0))

    edit = _edit_left(rough, noise)
    cfg = ManoFitConfig(
        joint_offsets="none", lost_rms_px=0.0, lost_rms_rel=0.03, max_missed_frames=3
    )
    out = _run(HandTracker(model, cfg), seq, edit)
    for n in noise:
        r = out[n][L]
        assert r.state == "predicted" and "track kept" in r.message, (n, r.message)
        # the track follows the rough fits: its prediction stays on the moving hand
        assert np.linalg.norm(r.joints[0] - seq[n].joints_gt[L][0]) < 0.03
    assert out[18][L].state == "tracking"
    assert len(_ids(out, L)) == 1 and len(_ids(out, R)) == 1
    # the old rule (every rejection a miss): dropped after 3 frames, a new id when it fits again
    old = _run(HandTracker(model, replace(cfg, keep_rms_rel=0.0)), seq, edit)
    assert [L in old[n] for n in range(10, 18)] == [True] * 3 + [False] * 5
    assert len(_ids(old, L)) == 2


def test_keypoints_no_hand_explains_still_lose_the_track(
    model: HandModel, seq: list[SyntheticFrame]
) -> None:
    """The left hand's keypoints scrambled (joints permuted, same place and spread): not a hand.

    The fits (~27 % RMS of the hand's size) are above keep_rms_rel, so every frame counts as a
    miss: the track is predicted from its last good fit (not moved to the garbage) for
    max_missed_frames frames, then dropped; the hand back later gets a new id. Back within
    those frames it keeps its id and is fitted from its prediction (no re-fit from scratch).
    """
    perm = np.random.default_rng(0).permutation(21)
    cfg = ManoFitConfig(joint_offsets="none", max_missed_frames=3)
    for bad, kept in ((range(10, 13), True), (range(10, 17), False)):
        out = _run(HandTracker(model, cfg), seq, _edit_left(lambda kp, n: kp[perm], bad))
        for n in range(10, 13):
            r = out[n][L]
            assert r.state == "predicted" and "fit rejected" in r.message
            assert f"{n - 9} of max_missed_frames=3" in r.message
            assert np.linalg.norm(r.joints[0] - seq[n].joints_gt[L][0]) < 0.03
        assert all(L not in out[n] for n in bad[3:])
        back = out[bad[-1] + 1][L]
        assert (len(_ids(out, L)) == 1) == kept and len(_ids(out, R)) == 1
        if kept:
            assert back.state == "tracking" and "from scratch" not in back.message, back.message
        else:
            assert back.state == "new"


@pytest.mark.parametrize("value", [-0.1, float("nan"), float("inf")])
def test_keep_rms_rel_must_be_a_fraction(value: float) -> None:
    from ego2hands_ros.core.errors import InputError

    with pytest.raises(InputError, match="keep_rms_rel"):
        ManoFitConfig(joint_offsets="none", keep_rms_rel=value)
