# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 1's IMAGE-mode test-time augmentation (``tta_flip``, ``tta_angle``) on real hands."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np
import pytest

from ego2hands_ros.core.errors import InputError
from ego2hands_ros.core.mediapipe_hands import (
    MediaPipeHands,
    MediaPipeHandsConfig,
    MPHand,
    average_hands,
    tta_variants,
    undo_variant,
    variant_transform,
)
from ego2hands_ros.core.types import HandSide

if TYPE_CHECKING:
    from ego2hands_ros.evaluation.real3d_data import Real3DSet


def _hand(seed: int = 0) -> MPHand:
    rng = np.random.default_rng(seed)
    kp = rng.uniform(60, 180, (21, 2))
    world = rng.normal(0, 0.03, (21, 3))
    return MPHand(HandSide.LEFT, 0.8, kp, rng.normal(0, 5, 21), world, "Left")


def test_variants_and_bad_angles() -> None:
    assert tta_variants(False, 0.0) == []
    assert tta_variants(True, 0.0) == [(True, 0.0)]
    assert tta_variants(False, 10) == [(False, -10.0), (False, 10.0)]
    assert tta_variants(True, 10) == [(False, -10.0), (False, 10.0), (True, 0.0), (True, -10.0),
                                      (True, 10.0)]
    for bad in (-1.0, 46.0, float("nan"), "x", None):
        with pytest.raises(InputError, match="tta_angle"):
            tta_variants(True, bad)
    with pytest.raises(InputError, match="tta_angle"):
        MediaPipeHands(MediaPipeHandsConfig(tta_angle=90.0))


@pytest.mark.parametrize(
    "flip,angle,centre",
    [(True, 0.0, None), (False, 15.0, None), (True, -15.0, None), (True, 15.0, (90.0, 140.0))],
)
def test_undo_variant_inverts_the_transform(
    flip: bool, angle: float, centre: tuple[float, float] | None
) -> None:
    """A hand carried into a variant (pixels by the map, world by its linear part) comes back."""
    h = _hand()
    m = variant_transform(256, 200, flip, angle, centre)
    if centre is not None:  # the centre stays where it is (mirrored with the image)
        c = m @ [*centre, 1.0]
        np.testing.assert_allclose(c[:2], [256 - centre[0] if flip else centre[0], centre[1]])
    assert np.isclose(abs(np.linalg.det(m[:2, :2])), 1.0)
    kp = np.c_[h.keypoints, np.ones(21)] @ m[:2].T
    world = h.world.copy()
    world[:, :2] = h.world[:, :2] @ m[:2, :2].T
    seen = MPHand(HandSide(1 - h.side) if flip else h.side, h.score, kp, h.depth, world, h.label)
    back = undo_variant(seen, m, flip)
    np.testing.assert_allclose(back.keypoints, h.keypoints, atol=1e-9)
    np.testing.assert_allclose(back.world, h.world, atol=1e-12)
    np.testing.assert_array_equal(back.depth, h.depth)
    assert back.side == h.side
    if flip:  # the mirror: x -> w - x in pixels, x -> -x in the world frame
        np.testing.assert_allclose(variant_transform(256, 200, True, 0.0)[0], [-1, 0, 256])


def test_average_keeps_the_first_hands_identity() -> None:
    a, b = _hand(0), _hand(1)
    b.side, b.score, b.label = HandSide.RIGHT, 0.3, "Right"
    m = average_hands([a, b])
    assert (m.side, m.score, m.label) == (a.side, a.score, a.label)
    np.testing.assert_allclose(m.keypoints, (a.keypoints + b.keypoints) / 2)
    np.testing.assert_allclose(m.world, (a.world + b.world) / 2)
    assert average_hands([a]) is a


def _rgb(path: Path) -> np.ndarray:
    return np.ascontiguousarray(cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB))


@pytest.mark.shared
def test_augmented_real_hands(ge2019: Real3DSet) -> None:
    """On 16 real images: the same hands and sides, landmarks that agree, no VIDEO-mode change.

    The mirrored image's hand, mirrored back, lands on the plain image's (mean 1.6 px on the
    set; not mirroring its world landmarks back would leave them ~4 cm off); the augmented
    landmarks stay near the plain ones, and stamped frames are untouched.
    """
    from ego2hands_ros.evaluation.real3d import _match

    groups = list(ge2019.by_image().items())[::18][:16]
    with MediaPipeHands() as plain, MediaPipeHands(
        MediaPipeHandsConfig(tta_flip=True, tta_angle=12.0)
    ) as aug, MediaPipeHands(MediaPipeHandsConfig(tta_flip=True)) as flip:
        kp_err, world_err, raw_err, n = [], [], [], 0
        for path, gts in groups:
            img = _rgb(path)
            p, a = plain.detect(img), aug.detect(img)
            assert [h.side for h in p] == [h.side for h in a]
            np.testing.assert_allclose([h.score for h in p], [h.score for h in a], atol=1e-6)
            for x, y in zip(p, a):
                assert np.mean(np.linalg.norm(x.keypoints - y.keypoints, axis=1)) < 0.25 * max(
                    np.ptp(x.keypoints, axis=0)
                )
            mirrored = plain.detect(np.ascontiguousarray(img[:, ::-1]))
            m = variant_transform(img.shape[1], img.shape[0], True, 0.0)
            back = [undo_variant(h, m, True) for h in mirrored]
            for mi in _match(gts, [h.keypoints for h in p]).values():
                j = int(np.argmin([np.abs(b.keypoints - p[mi].keypoints).mean() for b in back]))
                kp_err.append(np.linalg.norm(back[j].keypoints - p[mi].keypoints, axis=1).mean())
                world_err.append(np.linalg.norm(back[j].world - p[mi].world, axis=1).mean())
                raw_err.append(np.linalg.norm(mirrored[j].world - p[mi].world, axis=1).mean())
                n += 1
            if p:
                f = flip.detect(img)
                assert len(f) == len(p)
            s_plain, s_aug = plain.detect(img, stamp_ns=10**9), aug.detect(img, stamp_ns=10**9)
            assert len(s_plain) == len(s_aug)  # VIDEO mode: never augmented
            for x, y in zip(s_plain, s_aug):
                np.testing.assert_allclose(x.keypoints, y.keypoints, atol=1e-6)
        assert n >= 12
        assert np.median(kp_err) < 4.0, kp_err
        assert np.median(world_err) < 0.5 * np.median(raw_err), (world_err, raw_err)
