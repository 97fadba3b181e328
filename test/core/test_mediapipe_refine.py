# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 1's IMAGE-mode landmark refinement (``refine_passes``): real hands, history, matching."""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np
import pytest

from ego2hands_ros.core.errors import InputError
from ego2hands_ros.core.mediapipe_hands import (
    MediaPipeHands,
    MediaPipeHandsConfig,
    MPHand,
    refine_hands,
)
from ego2hands_ros.core.types import HandSide

if TYPE_CHECKING:
    from ego2hands_ros.evaluation.real3d_data import Real3DSet


def _rgb(path) -> np.ndarray:
    return np.ascontiguousarray(cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB))


def _hand(centre: tuple[float, float], size: float = 40.0) -> MPHand:
    kp = np.random.default_rng(0).uniform(-0.5, 0.5, (21, 2)) * size + centre
    kp[0], kp[1] = np.add(centre, -size / 2), np.add(centre, size / 2)  # box side = size
    return MPHand(HandSide.LEFT, 0.9, kp, np.zeros(21), np.zeros((21, 3)), "Left")


def test_refine_hands_replaces_matches_keeps_lost_hands_and_ignores_new_ones() -> None:
    a, b = _hand((50, 50)), _hand((200, 50))
    a2 = _hand((58, 50))  # a, moved by 8 px (< half its size): its refinement
    far = _hand((400, 300))  # a hand the refine pass found elsewhere: not ours to add
    out = refine_hands([a, b], [far, a2])
    assert out[0] is a2 and out[1] is b and len(out) == 2
    assert refine_hands([a], [_hand((75, 50))])[0] is a  # 25 px away: over half its size (20)
    assert refine_hands([a], []) == [a]


def test_a_negative_pass_count_is_an_input_error() -> None:
    with pytest.raises(InputError, match="refine_passes"):
        MediaPipeHands(MediaPipeHandsConfig(refine_passes=-1))


@pytest.mark.shared
def test_refinement_lowers_the_apparent_size_error_of_real_hands(ge2019: Real3DSet) -> None:
    """Refinement lowers the apparent-size error of 48 real hands.

    Against the projected GT: the refined keypoints' apparent size (the depth cue of the fit) errs
    less, the same hands are found, and the 2D error does not grow.
    """
    from ego2hands_ros.evaluation.real3d import _match, size_error_2d

    groups = list(ge2019.by_image().items())[::6][:48]
    runs = {"plain": 0, "refined": MediaPipeHandsConfig().refine_passes}
    assert runs["refined"] >= 1  # the default refines
    found: dict[str, dict] = {k: {} for k in runs}
    for name, passes in runs.items():
        with MediaPipeHands(MediaPipeHandsConfig(refine_passes=passes)) as mp:
            for path, gts in groups:
                hands = mp.detect(_rgb(path))
                for gi, pi in _match(gts, [h.keypoints for h in hands]).items():
                    found[name][(path.name, gi)] = (hands[pi].keypoints, gts[gi].keypoints)
    keys = sorted(found["plain"])
    assert keys == sorted(found["refined"]) and len(keys) >= 40
    size = {n: np.array([size_error_2d(*f[k]) for k in keys]) for n, f in found.items()}
    err = {
        n: np.median([np.linalg.norm(np.subtract(*f[k]), axis=1).mean() for k in keys])
        for n, f in found.items()
    }
    # measured (2 passes): size error std 4.8 % -> 2.5 %, mean |error| 2.8 % -> 2.0 %
    assert np.std(size["refined"]) < 0.85 * np.std(size["plain"]), size
    assert np.mean(np.abs(size["refined"])) < np.mean(np.abs(size["plain"]))
    assert err["refined"] < err["plain"] + 0.3, err


@pytest.mark.shared
def test_a_refined_image_does_not_depend_on_the_image_before(ge2019: Real3DSet) -> None:
    (a, _), (b, _) = list(ge2019.by_image().items())[:2]
    with MediaPipeHands() as mp:
        first = mp.detect(_rgb(a))
        mp.detect(_rgb(b))
        again = mp.detect(_rgb(a))
        assert len(first) == len(again) >= 1
        for x, y in zip(first, again):
            np.testing.assert_allclose(x.keypoints, y.keypoints, atol=1e-6)
            np.testing.assert_allclose(x.world, y.world, atol=1e-6)
        mp.detect(_rgb(a), stamp_ns=10**9)  # stamped frames track: no IMAGE-mode refinement
        assert mp._video is not None
