# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""MANO3DHands sampler and synthetic heatmap inputs."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest
import torch

from ego2hands_ros.core.errors import InputError
from ego2hands_ros.core.handmodel.limits import POSE_LOWER_NP, POSE_UPPER_NP
from ego2hands_ros.core.synth.heatmaps import (
    HeatmapAugConfig,
    crop_image_keypoints,
    make_heatmap_batch,
)
from ego2hands_ros.core.synth.sampler import (
    ARCHETYPE_NAMES,
    hand_joints,
    interpolate_samples,
    sample_hand_poses,
    segment_distances,
    self_intersecting,
)

if TYPE_CHECKING:
    from ego2hands_ros.core.synth.sampler import HandPoseSample


@pytest.fixture(scope="module")
def ego() -> HandPoseSample:
    return sample_hand_poses(300, "ego", 7)


def test_seed_reproduces_and_differs(ego: HandPoseSample) -> None:
    again = sample_hand_poses(300, "ego", np.random.default_rng(7))
    for name in ("pose", "shape", "global_orient", "transl", "is_left", "joints", "archetype"):
        np.testing.assert_array_equal(getattr(ego, name), getattr(again, name))
    other = sample_hand_poses(300, "ego", 8)
    assert not np.allclose(other.pose, ego.pose)


def test_limits_shapes_and_joint_consistency(ego: HandPoseSample) -> None:
    assert (
        ego.pose.shape == (300, 45)
        and ego.shape.shape == (300, 10)
        and ego.joints.shape == (300, 21, 3)
    )
    assert np.all(ego.pose >= POSE_LOWER_NP - 1e-9) and np.all(ego.pose <= POSE_UPPER_NP + 1e-9)
    # the fixed axes stay at their fixed values, the free ones actually vary
    free = POSE_UPPER_NP > POSE_LOWER_NP
    assert np.all(ego.pose[:, free].std(0) > 0.01)
    j = hand_joints(ego.pose, ego.shape, ego.global_orient, ego.transl, ego.is_left)
    np.testing.assert_allclose(j, ego.joints, atol=1e-5)
    assert not self_intersecting(ego.joints).any()
    assert len(set(ego.archetype.tolist())) > 10 and ego.archetype.max() < len(ARCHETYPE_NAMES)


def test_ego_geometry(ego: HandPoseSample) -> None:
    mcp = ego.joints[:, 9]
    assert np.all((mcp[:, 2] >= 0.2 - 1e-9) & (mcp[:, 2] <= 0.6 + 1e-9))
    assert np.median(mcp[:, 1] / mcp[:, 2]) > 0.05  # lower field of view
    right, left = ~ego.is_left, ego.is_left
    assert np.median(mcp[right, 0]) > 0 > np.median(mcp[left, 0])  # each hand on its own side
    # palm normal (tip motion direction under flexion): mostly facing down / away for right hands
    j = ego.joints
    n = np.cross(j[:, 5] - j[:, 0], j[:, 17] - j[:, 0])
    n = n * np.where(ego.is_left, -1.0, 1.0)[:, None]
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    assert np.mean(n[:, 1] > 0) > 0.6


def test_third_view_orientation_is_spread() -> None:
    s = sample_hand_poses(400, "third", 1)
    d = s.joints[:, 9] - s.joints[:, 0]
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    assert np.all(np.abs(d.mean(0)) < 0.15)  # uniform directions average out
    assert np.all(s.joints[..., 2] > 0)
    with pytest.raises(InputError, match="unknown view"):
        sample_hand_poses(3, "top")


def test_segment_distance_and_intersection() -> None:
    p0, p1 = np.array([0.0, 0, 0]), np.array([1.0, 0, 0])
    assert segment_distances(
        p0, p1, np.array([0.5, 1, -1.0]), np.array([0.5, 1, 1.0])
    ) == pytest.approx(1.0)
    assert segment_distances(
        p0, p1, np.array([2.0, 0, 1]), np.array([3.0, 0, 1])
    ) == pytest.approx(np.sqrt(2))
    s = sample_hand_poses(1, "ego", 3)
    crossed = s.joints.copy()
    crossed[0, 6:9] = crossed[0, 10:13]  # index phalanges moved onto the middle finger's
    assert self_intersecting(crossed)[0] and not self_intersecting(s.joints)[0]


def test_interpolation_endpoints() -> None:
    a = sample_hand_poses(4, "ego", 11)
    b = sample_hand_poses(4, "ego", 12)
    b.is_left[:] = a.is_left
    b.joints[:] = hand_joints(b.pose, a.shape, b.global_orient, b.transl, a.is_left)
    np.testing.assert_allclose(interpolate_samples(a, b, 0.0).joints, a.joints, atol=1e-5)
    mid = interpolate_samples(a, b, 0.5)
    np.testing.assert_allclose(
        mid.joints[:, 9], 0.5 * (a.joints[:, 9] + b.joints[:, 9]), atol=1e-5
    )


def test_heatmap_batch(ego: HandPoseSample) -> None:
    j = torch.as_tensor(ego.joints[:50], dtype=torch.float32)
    left = torch.as_tensor(ego.is_left[:50])
    cfg = HeatmapAugConfig(drop_prob=1.0, max_drop=2)
    hb = make_heatmap_batch(j, left, torch.Generator().manual_seed(0), cfg)
    hb2 = make_heatmap_batch(j, left, torch.Generator().manual_seed(0), cfg)
    assert torch.equal(hb.heatmaps, hb2.heatmaps)
    assert hb.heatmaps.shape == (50, 21, 56, 56)
    assert torch.all((hb.uv > -5) & (hb.uv < 61))
    dropped = ~hb.visible
    assert (
        torch.all(dropped.sum(1) >= 1)
        and torch.all(dropped.sum(1) <= 2)
        and not dropped[:, [0, 9]].any()
    )
    assert torch.all(hb.heatmaps[dropped].amax(dim=(-1, -2)) == 0)
    torch.testing.assert_close(hb.canonical[:, 9], torch.zeros(50, 3))
    torch.testing.assert_close(torch.linalg.norm(hb.canonical[:, 0], dim=-1), torch.ones(50))
    # left hands become right hands: the target is the mirrored geometry
    from ego2hands_ros.core.canonical3d.model import normalise_canonical

    raw = normalise_canonical(j)
    i = int(np.flatnonzero(ego.is_left[:50])[0])
    torch.testing.assert_close(hb.canonical[i, :, 0], -raw[i, :, 0])


def test_crop_image_keypoints_mirror() -> None:
    uv = np.random.default_rng(0).uniform(100, 200, (2, 21, 2))
    a, ca = crop_image_keypoints(uv, mirror=np.array([False, True]))
    b, cb = crop_image_keypoints(uv)
    np.testing.assert_allclose(a[0], b[0])
    np.testing.assert_allclose(a[1, :, 0], 56 - b[1, :, 0])
    span = b.max(1) - b.min(1)
    np.testing.assert_allclose(span.max(-1), 56 / 1.5)


def test_archetype_selection_restricts_the_mixture() -> None:
    from ego2hands_ros.core.errors import InputError
    from ego2hands_ros.core.synth.sampler import (
        ARCHETYPE_NAMES,
        INTERACTION_ARCHETYPES,
        SamplerConfig,
        sample_hand_poses,
    )

    s = sample_hand_poses(300, "ego", 0, cfg=SamplerConfig(archetypes=INTERACTION_ARCHETYPES))
    names = {ARCHETYPE_NAMES[a] for a in s.archetype}
    assert names <= set(INTERACTION_ARCHETYPES) and len(names) >= 5
    only_free = sample_hand_poses(50, "ego", 0, cfg=SamplerConfig(archetypes=("free",)))
    assert {ARCHETYPE_NAMES[a] for a in only_free.archetype} == {"free"}
    import pytest

    with pytest.raises(InputError, match="unknown archetypes"):
        sample_hand_poses(5, "ego", 0, cfg=SamplerConfig(archetypes=("jazz_hands",)))
