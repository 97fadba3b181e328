# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Renderer and synthetic sequences: ray caster geometry, GT consistency, occlusion, seeds."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest
import torch

from ego2hands_ros.core.errors import InputError
from ego2hands_ros.core.synth.render import (
    hand_primitives,
    intersect_round_cone,
    rasterize_mesh,
    raycast,
)
from ego2hands_ros.core.synth.sequence import canonical_joints, render_sequence
from ego2hands_ros.core.types import CameraIntrinsics, HandSide

if TYPE_CHECKING:
    from ego2hands_ros.core.synth.sequence import SynthFrame


def _round_cone_sdf(
    p: np.ndarray, a: np.ndarray, b: np.ndarray, ra: float, rb: float
) -> np.ndarray:
    """Brute-force signed distance of points (N, 3) to the union of spheres along a -> b."""
    t = np.linspace(0.0, 1.0, 2001)
    c = a[None] + t[:, None] * (b - a)[None]
    r = ra + t * (rb - ra)
    d = np.linalg.norm(p[:, None, :] - c[None], axis=-1) - r[None]
    return d.min(axis=1)


def test_cylinder_hit_depth_and_normal() -> None:
    z, n = intersect_round_cone(
        np.zeros(3),
        np.array([[0.05, 0.0, 1.0]]),
        np.array([0.0, 0.0, 1.0]),
        np.array([0.1, 0.0, 1.0]),
        0.02,
        0.02,
    )
    assert z[0] == pytest.approx(0.98, abs=1e-9)
    np.testing.assert_allclose(n[0], [0.0, 0.0, -1.0], atol=1e-9)


def test_tapered_cone_hits_lie_on_the_surface() -> None:
    rng = np.random.default_rng(0)
    a, b, ra, rb = np.array([-0.03, 0.01, 0.5]), np.array([0.04, -0.02, 0.56]), 0.015, 0.006
    d = np.column_stack(
        [rng.uniform(-0.12, 0.12, 4000), rng.uniform(-0.1, 0.1, 4000), np.ones(4000)]
    )
    z, n = intersect_round_cone(np.zeros(3), d, a, b, ra, rb)
    hit = np.isfinite(z)
    assert 200 < hit.sum() < 4000
    p = d[hit] * z[hit, None]
    np.testing.assert_allclose(_round_cone_sdf(p, a, b, ra, rb), 0.0, atol=2e-5)
    # Nothing of the solid lies in front of the hit along the ray: a point 1 mm nearer is outside.
    assert np.all(
        _round_cone_sdf(
            p - d[hit] / np.linalg.norm(d[hit], axis=1, keepdims=True) * 1e-3, a, b, ra, rb
        )
        > 0
    )
    # Missed rays really miss: sample the ray densely.
    miss = np.nonzero(~hit)[0][:200]
    zs = np.linspace(0.3, 0.8, 400)
    for i in miss[:50]:
        assert np.all(_round_cone_sdf(d[i][None] * zs[:, None], a, b, ra, rb) > -1e-4)
    # Normals are unit and face the camera.
    np.testing.assert_allclose(np.linalg.norm(n[hit], axis=1), 1.0, atol=1e-9)
    assert np.all(np.einsum("ij,ij->i", n[hit], d[hit]) < 1e-9)


def _flat_hand(offset=(0.0, 0.0, 0.4), is_left=False) -> np.ndarray:
    from ego2hands_ros.core.handmodel import default_hand_model

    m = default_hand_model()
    # Palm towards the camera, fingers up: hand frame (-x fingers, -y palm) -> camera (-y, -z).
    orient = torch.tensor(
        [[-1.2092, -1.2092, -1.2092]]
    )  # rotation x->y, y->z, z->x (120 deg about (1,1,1))
    out = m(torch.zeros(1, 10), torch.zeros(1, 45), -orient, torch.zeros(1, 3), is_left=is_left)
    j = out.joints[0].double().numpy()
    return j - j[9] + np.asarray(offset)


def test_occlusion_follows_depth() -> None:
    K = CameraIntrinsics.estimate(200, 160)
    far = _flat_hand((0.0, 0.0, 0.45))
    near = _flat_hand((0.03, 0.01, 0.38))
    alone_far = raycast(hand_primitives(far, HandSide.RIGHT, 0)[:-1], K)
    alone_near = raycast(hand_primitives(near, HandSide.RIGHT, 1)[:-1], K)
    both = raycast(
        hand_primitives(far, HandSide.RIGHT, 0)[:-1]
        + hand_primitives(near, HandSide.RIGHT, 1)[:-1],
        K,
    )
    overlap = (alone_far.hand >= 0) & (alone_near.hand >= 0)
    assert overlap.sum() > 300
    np.testing.assert_array_equal(both.depth, np.minimum(alone_far.depth, alone_near.depth))
    nearer = alone_near.depth < alone_far.depth
    assert np.all(both.hand[overlap & nearer] == 1)
    assert np.all(both.hand[overlap & ~nearer] == 0)
    # The order in which primitives are drawn does not matter.
    rev = raycast(
        hand_primitives(near, HandSide.RIGHT, 1)[:-1]
        + hand_primitives(far, HandSide.RIGHT, 0)[:-1],
        K,
    )
    np.testing.assert_array_equal(rev.hand, both.hand)


def test_thumb_side_of_a_right_hand() -> None:
    """A right hand, palm to the camera, fingers up, has its thumb on the image's right."""
    j = _flat_hand()
    assert j[12, 1] < j[0, 1]  # fingers up (y down)
    assert j[4, 0] > j[20, 0]  # thumb right of the pinky


def test_mesh_rasteriser_draws_a_sphere() -> None:
    K = CameraIntrinsics.estimate(160, 120)
    # Icosphere-ish: a UV sphere of radius 5 cm at 50 cm.
    th, ph = np.meshgrid(np.linspace(0, np.pi, 25), np.linspace(0, 2 * np.pi, 49), indexing="ij")
    v = (
        np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1).reshape(-1, 3)
        * 0.05
    )
    v[:, 2] += 0.5
    idx = np.arange(25 * 49).reshape(25, 49)
    f = np.concatenate(
        [
            np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:]], -1).reshape(-1, 3),
            np.stack([idx[:-1, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 3),
        ]
    )
    buf = rasterize_mesh(v, f, K, 0)
    area = (buf.hand == 0).sum()
    r_px = K.fx * 0.05 / np.sqrt(0.5**2 - 0.05**2)
    assert area == pytest.approx(np.pi * r_px**2, rel=0.05)
    cy, cx = int(K.cy), int(K.cx)
    assert buf.depth[cy, cx] == pytest.approx(0.45, abs=1e-3)
    assert buf.normal[cy, cx, 2] < -0.99
    with pytest.raises(InputError):
        rasterize_mesh(v - [0, 0, 1.0], f, K, 0)


@pytest.fixture(scope="module")
def frames() -> list[SynthFrame]:
    return list(render_sequence(6, width=192, height=144, seed=3, view="ego"))


def test_gt_matches_the_rendered_hands(frames: list[SynthFrame]) -> None:
    from ego2hands_ros.core.handmodel import default_hand_model

    model = default_hand_model()
    n_vis = 0
    for fr in frames:
        assert fr.image.shape == (144, 192, 3) and fr.image.dtype == np.uint8
        assert set(np.unique(fr.mask)) <= {0, 1, 2}
        assert [h.side for h in fr.hands] == [HandSide.LEFT, HandSide.RIGHT]
        for h in fr.hands:
            ys, xs = np.nonzero(fr.mask == h.label)
            assert xs.size == h.area_px
            if xs.size:
                assert xs.min() >= h.box[0] and xs.max() + 1 <= h.box[2]
                assert ys.min() >= h.box[1] and ys.max() + 1 <= h.box[3]
            vis = h.visible
            kp = h.keypoints_2d[vis]
            n_vis += int(vis.sum())
            rows, cols = np.floor(kp[:, 1]).astype(int), np.floor(kp[:, 0]).astype(int)
            assert np.all(fr.mask[rows, cols] == h.label)
            assert np.all((kp[:, 0] >= h.box[0]) & (kp[:, 0] <= h.box[2]))
            np.testing.assert_allclose(
                h.keypoints_2d, fr.intrinsics.project(h.joints_3d), atol=1e-9
            )
            # The parameters reproduce the joints through the hand model.
            t = lambda a: torch.as_tensor(a, dtype=torch.float32)[None]  # noqa: E731
            j = (
                model(
                    t(h.shape),
                    t(h.pose),
                    t(h.global_orient),
                    t(h.transl),
                    is_left=h.side == HandSide.LEFT,
                )
                .joints[0]
                .double()
                .numpy()
            )
            np.testing.assert_allclose(j, h.joints_3d, atol=2e-4)
            c = h.canonical
            np.testing.assert_allclose(c[9], 0.0, atol=1e-12)
            assert np.linalg.norm(c[0] - c[9]) == pytest.approx(1.0)
    assert n_vis > 40


def test_invisible_keypoints_are_occluded_or_outside(frames: list[SynthFrame]) -> None:
    seen_occluded = False
    for fr in frames:
        for h in fr.hands:
            kp = h.keypoints_2d
            inside = (kp[:, 0] >= 0) & (kp[:, 0] < 192) & (kp[:, 1] >= 0) & (kp[:, 1] < 144)
            hidden = inside & ~h.visible
            if np.any(hidden):
                rows, cols = np.floor(kp[hidden, 1]).astype(int), np.floor(kp[hidden, 0]).astype(
                    int
                )
                # Either another label is there, or the surface there is well in front of the
                # joint.
                other = fr.mask[rows, cols] != h.label
                front = fr.depth[rows, cols] < h.joints_3d[hidden, 2] - 0.012
                assert np.all(other | front)
                seen_occluded = True
    assert seen_occluded


def test_seed_reproducible_and_distinct() -> None:
    a = [f.image for f in render_sequence(2, width=96, height=72, seed=11)]
    b = [f.image for f in render_sequence(2, width=96, height=72, seed=11)]
    c = [f.image for f in render_sequence(2, width=96, height=72, seed=12)]
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert any(np.abs(x.astype(int) - y).mean() > 5 for x, y in zip(a, c))


def test_motion_is_smooth() -> None:
    fr = list(render_sequence(12, width=128, height=96, seed=5, view="third"))
    j = np.stack([f.hands[1].joints_3d for f in fr])
    step = np.linalg.norm(np.diff(j, axis=0), axis=-1).max(
        axis=-1
    )  # per frame, worst joint, metres
    assert step.max() < 0.05  # < 5 cm per 33 ms frame
    assert step.sum() > 0.005  # and it moves
    stamps = [f.stamp_ns for f in fr]
    assert np.all(np.diff(stamps) == pytest.approx(1e9 / 30, abs=1))


def test_bad_arguments() -> None:
    with pytest.raises(InputError, match="n_frames"):
        next(render_sequence(0))
    with pytest.raises(InputError, match="view"):
        next(render_sequence(1, view="side"))
    with pytest.raises(InputError, match="joints"):
        hand_primitives(np.zeros((20, 3)), HandSide.LEFT, 0)


def test_canonical_joints_shape() -> None:
    j = np.random.default_rng(0).normal(size=(4, 21, 3))
    c = canonical_joints(j)
    assert c.shape == (4, 21, 3)
    np.testing.assert_allclose(np.linalg.norm(c[:, 0] - c[:, 9], axis=-1), 1.0)


def test_ambient_occlusion_darkens_a_crease_not_a_flat_surface() -> None:
    from ego2hands_ros.core.synth.render import ambient_occlusion

    K = CameraIntrinsics.estimate(96, 72, 60.0)
    depth = np.full((72, 96), np.inf, np.float32)
    depth[20:52, 20:76] = 0.40  # a flat plate facing the camera
    depth[20:52, 46:50] = 0.42  # a groove 2 cm deep, 4 px wide, in its middle
    occ = ambient_occlusion(depth, K, radius_m=0.02)
    assert occ.shape == depth.shape and occ.dtype == np.float32
    assert occ[36, 48] > 0.3  # inside the groove: its walls are in front of it
    assert occ[36, 28] == pytest.approx(0.0, abs=1e-6)  # flat part: nothing in front
    assert np.all(occ[~np.isfinite(depth)] == 0) and occ.max() <= 1.0
    assert not np.any(ambient_occlusion(np.full((8, 8), np.inf, np.float32), K))
