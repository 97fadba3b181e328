# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The speed-ups give the same numbers as the straightforward code they replaced.

Each fast path (issue 12: the in-process pipeline cost) is compared with a reference computed the
plain way: scipy's rotation conversions, per-joint kinematics, the eager stage-3 network, a
separate Gaussian per map, the tracker re-checking its inputs.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ego2hands_ros.core.geometry.frames import _matrix_to_quat
from ego2hands_ros.core.geometry.heatmaps import render_heatmaps
from ego2hands_ros.core.handmodel import default_hand_model
from ego2hands_ros.core.manofit.smoothing import quat_to_rotvec, rotvec_to_quat

SPECIAL = [
    np.eye(3),
    np.diag([1.0, -1.0, -1.0]),
    np.diag([-1.0, 1.0, -1.0]),
    np.diag([-1.0, -1.0, 1.0]),
    Rotation.from_rotvec([0.0, 0.0, np.pi / 2]).as_matrix(),
    Rotation.from_rotvec([np.pi - 1e-9, 0.0, 0.0]).as_matrix(),
]


def test_matrix_to_quat_is_scipys_including_the_sign() -> None:
    mats = list(Rotation.random(3000, random_state=4).as_matrix()) + SPECIAL
    for m in mats:
        q = _matrix_to_quat(tuple(map(tuple, m)))
        assert np.allclose(q, Rotation.from_matrix(m).as_quat(), atol=1e-12)


def test_rotvec_quaternion_conversions_are_scipys() -> None:
    rng = np.random.default_rng(5)
    vs = [np.zeros(3), np.array([1e-9, 0, 0]), np.array([0, 3e-7, -2e-7]), np.array([np.pi, 0, 0])]
    vs += list(rng.normal(0.0, 1.5, (2000, 3)))
    for v in vs:
        q = rotvec_to_quat(v)
        assert np.allclose(q, Rotation.from_rotvec(v).as_quat(), atol=1e-12)
        assert np.allclose(quat_to_rotvec(q), Rotation.from_quat(q).as_rotvec(), atol=1e-12)
        assert np.allclose(quat_to_rotvec(-q), Rotation.from_quat(q).as_rotvec(), atol=1e-12)


def _reference_joints(kin, x: np.ndarray) -> np.ndarray:
    """Joints of one hand by walking the tree joint by joint (Rodrigues with scipy)."""
    from ego2hands_ros.core.handmodel.kinematics import LEVEL_NATIVE, LEVELS
    from ego2hands_ros.core.joints import PARENTS

    rot = Rotation.from_rotvec(x[0:3]).as_matrix()
    world = {0: rot}
    pos = {0: np.zeros(3)}
    native = {k: n for s in range(3) for k, n in zip(LEVELS[s], LEVEL_NATIVE[s])}
    for s in range(4):
        for k in LEVELS[s]:
            p = PARENTS[k]
            pos[k] = pos[p] + world[p] @ (kin.joints_rest[k] - kin.joints_rest[p])
            if k in native:
                n = native[k]
                aa = x[3 + 3 * (n - 1) : 6 + 3 * (n - 1)] + kin.hands_mean[3 * (n - 1) : 3 * n]
                f = kin.rest_frames[k]
                world[k] = world[p] @ f @ Rotation.from_rotvec(aa).as_matrix() @ f.T
    return np.stack([pos[k] for k in range(21)]) + x[48:51]


def test_kinematics_matches_a_joint_by_joint_walk_and_scales_per_hand() -> None:
    kin = default_hand_model().kinematics_np(np.zeros(10))
    rng = np.random.default_rng(6)
    x = rng.normal(0.0, 0.5, (4, 51))
    x[:, 48:51] = [0.1, -0.05, 0.5]
    x[0, 3:6] = -kin.hands_mean[0:3]  # a joint at exactly zero rotation (series branch)
    j, jac = kin.forward(x, True)
    for n in range(len(x)):
        assert np.allclose(j[n], _reference_joints(kin, x[n]), atol=1e-12)
        j1, jac1 = kin.forward(x[n : n + 1], True)  # batch of one: the same rows
        assert np.allclose(j1[0], j[n], atol=1e-15) and np.allclose(jac1[0], jac[n], atol=1e-15)
    s = np.array([0.8, 1.0, 1.1, 1.3])
    js, jacs = kin.forward(x, True, s)
    t = x[:, None, 48:51]
    assert np.allclose(js, t + s[:, None, None] * (j - t), atol=1e-14)
    assert np.allclose(jacs[..., :48], s[:, None, None, None] * jac[..., :48], atol=1e-14)
    assert np.allclose(jacs[..., 48:51], np.broadcast_to(np.eye(3), (4, 21, 3, 3)))
    jn, none = kin.forward(x, False, s)
    assert none is None and np.allclose(jn, js, atol=1e-15)


def test_heatmaps_are_one_gaussian_per_visible_keypoint() -> None:
    rng = np.random.default_rng(7)
    uv = rng.uniform(-5.0, 60.0, (2, 21, 2))
    uv[0, 3] = np.nan
    visible = rng.uniform(size=(2, 21)) > 0.2
    maps = render_heatmaps(uv, 56, 2.0, visible)
    assert maps.dtype == np.float32 and maps.shape == (2, 21, 56, 56)
    yy, xx = np.mgrid[0:56, 0:56]
    for b in range(2):
        for k in range(21):
            if not visible[b, k] or not np.all(np.isfinite(uv[b, k])):
                assert not maps[b, k].any()
                continue
            u, v = uv[b, k]
            ref = np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * 2.0**2))
            assert np.allclose(maps[b, k], ref, atol=2e-6)


def test_ray_rotation_numpy_is_the_torch_one() -> None:
    import torch

    from ego2hands_ros.core.camera import ray_rotation
    from ego2hands_ros.core.canonical3d.world import ray_rotation_np

    rng = np.random.default_rng(8)
    rays = np.c_[rng.normal(0.0, 0.5, (200, 2)), np.ones(200)]
    rays[0] = [0.0, 0.0, 1.0]  # on the axis: the identity
    rays[1] = [1e-10, 0.0, 2.0]
    ref = ray_rotation(torch.as_tensor(rays)).numpy()
    assert np.allclose(ray_rotation_np(rays), ref, atol=1e-12)
    assert np.allclose(ray_rotation_np(rays[:1]), np.eye(3))


def test_frozen_stage3_network_gives_the_eager_outputs() -> None:
    from ego2hands_ros.core.canonical3d import Canonical3DConfig, Canonical3DEstimator
    from ego2hands_ros.core.canonical3d.model import Canonical3DNet

    import torch

    torch.manual_seed(0)
    net = Canonical3DNet()
    frozen = Canonical3DEstimator(Canonical3DConfig(num_threads=1), net=net)
    eager = Canonical3DEstimator(Canonical3DConfig(num_threads=1, freeze=False), net=net)
    assert frozen.frozen and not eager.frozen
    rng = np.random.default_rng(9)
    for b in (1, 2, 5):
        uv = rng.uniform(5.0, 50.0, (b, 21, 2))
        conf = rng.uniform(0.0, 1.0, (b, 21))
        left = rng.uniform(size=b) > 0.5
        ray = np.c_[rng.normal(0.0, 0.3, (b, 2)), np.ones(b)]
        a = frozen.predict_from_keypoints(uv, conf, left, ray=ray)
        e = eager.predict_from_keypoints(uv, conf, left, ray=ray)
        assert a.shape == (b, 21, 3) and np.allclose(a, e, atol=1e-5)


def test_frozen_stage3_falls_back_to_eager_when_tracing_fails(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import torch

    from ego2hands_ros.core.canonical3d import Canonical3DConfig, Canonical3DEstimator
    from ego2hands_ros.core.canonical3d.model import Canonical3DNet

    def broken(*_a, **_k):
        raise RuntimeError("no tracing here")

    monkeypatch.setattr(torch.jit, "trace", broken)
    est = Canonical3DEstimator(Canonical3DConfig(num_threads=1), net=Canonical3DNet())
    assert not est.frozen and isinstance(est.net, torch.nn.Module)
    out = est.predict_from_keypoints(np.full((1, 21, 2), 28.0), None, np.zeros(1, bool))
    assert out.shape == (1, 21, 3) and np.all(np.isfinite(out))


@pytest.mark.parametrize("flip_side", [False, True])
def test_tracker_reusing_its_checked_inputs_changes_nothing(flip_side: bool) -> None:
    """Skipping the second input check (no side changed) gives the re-checking tracker's results.

    Run with and without a detector that mislabels one hand for a while (the re-check path).
    """
    from ego2hands_ros.core.manofit import HandTracker, ManoFitConfig
    from ego2hands_ros.core.manofit.synthetic import two_hand_sequence
    from ego2hands_ros.core.types import CameraIntrinsics, HandSide

    class Rechecking(HandTracker):
        def _fit_inputs(self, observations, check, owner, intrinsics, reuse=True):
            return super()._fit_inputs(observations, check, owner, intrinsics, reuse=False)

    model = default_hand_model()
    intr = CameraIntrinsics.estimate(640, 480, hfov_deg=70.0)
    frames = two_hand_sequence(model, 12, intr, seed=11, sigma_px=2.0, sigma_3d=0.05)
    fast, slow = HandTracker(model, ManoFitConfig()), Rechecking(model, ManoFitConfig())
    for n, f in enumerate(frames):
        obs = list(f.observations)
        if flip_side and 4 <= n < 9:  # a detector that mislabels one hand for a while
            o = obs[0]
            obs[0] = type(o)(
                HandSide(1 - HandSide(o.side)),
                o.keypoints_2d,
                o.confidence,
                o.canonical_3d,
                0.99,
            )
        a, b = fast.update(obs, intr, f.stamp_ns), slow.update(obs, intr, f.stamp_ns)
        assert [(r.side, r.state, r.track_id, r.message) for r in a] == [
            (r.side, r.state, r.track_id, r.message) for r in b
        ]
        for ra, rb in zip(a, b):
            if ra.joints is not None:
                assert np.array_equal(ra.joints, rb.joints)


def test_pose2d_without_heatmaps_gives_the_same_keypoints() -> None:
    """pose2d_node skips rendering the maps when it does not publish them; nothing else changes."""
    from ego2hands_ros.core.pose2d import Pose2DConfig, create_pose_estimator
    from ego2hands_ros.core.types import HandDetection, HandSide

    rng = np.random.default_rng(12)
    kp = rng.uniform(200.0, 320.0, (21, 2))
    det = HandDetection(
        HandSide.LEFT,
        np.array([190.0, 190.0, 330.0, 330.0]),
        0.9,
        keypoints=kp,
        keypoint_confidence=np.full(21, 0.8),
        world_landmarks=rng.normal(0.0, 0.03, (21, 3)),
    )
    img = np.zeros((480, 640, 3), np.uint8)
    est = create_pose_estimator(Pose2DConfig(backend="mediapipe"))
    (with_maps,) = est(img, [det])
    est.render_heatmaps = False
    (without,) = est(img, [det])
    assert with_maps.heatmaps is not None and with_maps.heatmaps.shape == (21, 56, 56)
    assert without.heatmaps is None
    for name in ("keypoints", "confidence", "crop_to_image", "world_landmarks"):
        assert np.array_equal(getattr(with_maps, name), getattr(without, name))
    assert with_maps.side == without.side and with_maps.score == without.score
