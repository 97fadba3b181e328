# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Lifting helpers: bone directions from the 2D with the 3D pose's elevations; relative depths."""

from __future__ import annotations

import numpy as np
import pytest

from ego2hands_ros.core.errors import InputError
from ego2hands_ros.core.geometry.lifting import align_bones_to_keypoints, lift_relative_depth
from ego2hands_ros.core.joints import PARENTS

K = np.array([[400.0, 0.0, 320.0], [0.0, 410.0, 240.0], [0.0, 0.0, 1.0]])


def _hand(seed: int) -> np.ndarray:
    """Return a random 3D hand (21, 3) in metres, 0.5 m in front of the camera, off-centre."""
    rng = np.random.default_rng(seed)
    j = np.zeros((21, 3))
    for k in range(1, 21):
        j[k] = j[PARENTS[k]] + rng.normal(0, 1, 3) / 0.9 * 0.03
    return j - j[9] + np.array([rng.uniform(-0.15, 0.15), rng.uniform(-0.1, 0.1), 0.5])


def _project(j: np.ndarray) -> np.ndarray:
    p = j @ K.T
    return p[:, :2] / p[:, 2:]


def _canonical(j: np.ndarray) -> np.ndarray:
    c = j - j[9]
    return c / np.linalg.norm(c[0])


def _bones(c: np.ndarray) -> np.ndarray:
    return np.stack([c[k] - c[PARENTS[k]] for k in range(1, 21)])


def _rays(uv: np.ndarray) -> np.ndarray:
    r = np.c_[uv, np.ones(len(uv))] @ np.linalg.inv(K).T
    return r / np.linalg.norm(r, axis=1, keepdims=True)


def _elevations(c: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Each bone's sine of elevation: along the viewing ray through its parent's keypoint."""
    b = _bones(c)
    axis = _rays(uv)[list(PARENTS[1:])]
    return np.sum(b * axis, 1) / np.linalg.norm(b, axis=1)


def test_a_pose_consistent_with_its_keypoints_comes_back_unchanged() -> None:
    for seed in range(5):
        j = _hand(seed)
        out = align_bones_to_keypoints(_canonical(j), _project(j), K)
        assert np.allclose(out, _canonical(j), atol=1e-9)


def test_in_image_directions_come_from_the_2d_and_elevation_lengths_from_the_pose() -> None:
    j = _hand(7)
    uv = _project(j)
    rng = np.random.default_rng(1)
    # a wrong estimate of the same hand: every bone's direction and length perturbed
    wrong = _canonical(j) + 0.3 * rng.normal(0, 1, (21, 3))
    out = align_bones_to_keypoints(wrong, uv, K)
    # lengths (relative to the key bone) and elevations are the estimate's ...
    rel = np.linalg.norm(_bones(wrong), axis=1) / np.linalg.norm(wrong[0] - wrong[9])
    assert np.allclose(np.linalg.norm(_bones(out), axis=1), rel, atol=1e-9)
    assert np.allclose(_elevations(out, uv), _elevations(wrong, uv), atol=1e-9)
    # ... and each bone lies in the plane of its parent's and its child's viewing rays (so its
    # image lies on the line through the two keypoints)
    r = _rays(uv)
    for k in range(1, 21):
        normal = np.cross(r[PARENTS[k]], r[k])
        d = out[k] - out[PARENTS[k]]
        assert abs(d @ normal) < 1e-9 * np.linalg.norm(d) * np.linalg.norm(normal) + 1e-12, k
    assert (
        np.linalg.norm(out - _canonical(j), axis=1).mean()
        < np.linalg.norm(
            wrong / np.linalg.norm(wrong[0] - wrong[9]) - _canonical(j), axis=1
        ).mean()
    )


def test_bones_with_a_missing_keypoint_keep_the_pose_direction() -> None:
    j = _hand(3)
    uv = _project(j)
    wrong = _canonical(_hand(4))
    valid = np.ones(21, bool)
    valid[8] = False  # index tip unlabelled
    uv[12] = np.nan  # middle tip: NaN counts as missing too
    out = align_bones_to_keypoints(wrong, uv, K, valid)
    for tip in (8, 12):
        d_out = out[tip] - out[tip - 1]
        d_in = wrong[tip] - wrong[tip - 1]
        assert np.allclose(d_out / np.linalg.norm(d_out), d_in / np.linalg.norm(d_in), atol=1e-9)


@pytest.mark.parametrize(
    "canonical, keypoints, k, match",
    [
        (np.zeros((20, 3)), np.zeros((21, 2)), K, "expected"),
        (np.zeros((21, 3)), np.zeros((21, 3)), K, "expected"),
        (np.full((21, 3), np.nan), np.zeros((21, 2)), K, "finite"),
        (np.ones((21, 3)), np.zeros((21, 2)), np.zeros((3, 3)), "singular"),
        (np.ones((21, 3)), np.zeros((21, 2)), K, "zero wrist"),
    ],
)
def test_bad_input_is_a_clear_error(
    canonical: np.ndarray, keypoints: np.ndarray, k: np.ndarray, match: str
) -> None:
    with pytest.raises(InputError, match=match):
        align_bones_to_keypoints(canonical, keypoints, k)


def test_relative_depths_in_pixels_lift_to_the_true_pose() -> None:
    """Depth offsets in pixels at the hand's distance (MediaPipe's image z) give the 3D pose."""
    for seed in range(4):
        j = _hand(seed)
        d = (j[:, 2] - j[9, 2]) * K[0, 0] / j[9, 2]
        out = lift_relative_depth(_project(j), d, K)
        assert np.allclose(out, _canonical(j), atol=1e-9)
        assert np.allclose(lift_relative_depth(_project(j), d - d[0], K), out, atol=1e-12)
        # a wrong depth changes only the depth axis's share, not where the joints project
        bent = lift_relative_depth(_project(j), 1.5 * d, K)
        assert not np.allclose(bent, out, atol=1e-3)
        assert np.allclose(align_bones_to_keypoints(bent, _project(j), K), bent, atol=1e-9)


@pytest.mark.parametrize(
    "keypoints, depth, k, match",
    [
        (np.zeros((20, 2)), np.zeros(21), K, "expected"),
        (np.zeros((21, 2)), np.zeros((21, 1)), K, "expected"),
        (np.zeros((21, 2)), np.full(21, np.inf), K, "finite"),
        (np.zeros((21, 2)), np.zeros(21), np.zeros((3, 3)), "singular"),
        (np.zeros((21, 2)), np.r_[-1000.0, np.zeros(20)], K, "behind the camera"),
        (np.zeros((21, 2)), np.zeros(21), K, "zero wrist"),
    ],
)
def test_lift_relative_depth_bad_input_is_a_clear_error(
    keypoints: np.ndarray, depth: np.ndarray, k: np.ndarray, match: str
) -> None:
    with pytest.raises(InputError, match=match):
        lift_relative_depth(keypoints, depth, k)
