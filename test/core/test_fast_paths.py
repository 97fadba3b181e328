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
    from ego2hands_ros.core.camera import ray_rotation_np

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


def _problem_cases(kin) -> list:
    """Fit problems of two hands near a known pose: (name, Problem, x0, free mask, iters)."""
    from dataclasses import replace

    from ego2hands_ros.core.manofit import lm

    rng = np.random.default_rng(13)
    x_true = np.zeros((2, 51))
    x_true[:, 0:3] = [[1.4, 0.1, 0.2], [1.2, -0.3, 0.1]]
    x_true[:, 3:48] = rng.normal(0.0, 0.15, (2, 45)) * lm.MASK_POSE[3:48]
    x_true[:, 48:51] = [[0.08, 0.02, 0.45], [-0.1, 0.05, 0.5]]
    x_true = lm.project(lm.Problem(kin, 1, 1, 0, 0, 1, None, None, None, None, None), x_true)
    scale = np.array([1.0, 1.1])
    j, _ = kin.forward(x_true, False, scale)
    fx = fy = 460.0
    obs = np.stack([fx * j[..., 0] / j[..., 2] + 320, fy * j[..., 1] / j[..., 2] + 240], -1)
    obs = obs + rng.normal(0.0, 3.0, obs.shape)
    w2d = rng.uniform(0.3, 1.0, (2, 21))
    w2d[0, [4, 8]] = 0.0  # two missing joints
    kb = float(np.linalg.norm(kin.joints_rest[9] - kin.joints_rest[0]))
    rel = (j - j[:, 9:10]) / (kb * scale[:, None, None])
    target = rel + rng.normal(0.0, 0.05, rel.shape)
    base = lm.Problem(
        kin,
        fx,
        fy,
        320.0,
        240.0,
        kb,
        obs,
        w2d,
        target,
        np.array([900.0, 700.0]),
        np.zeros(45),
        scale=scale,
    )
    x0 = x_true.copy()
    x0[:, 0:3] += [[0.3, -0.2, 0.1], [-0.2, 0.25, 0.0]]
    x0[:, 3:48] += rng.normal(0.0, 0.2, (2, 45)) * lm.MASK_POSE[3:48]
    x0[:, 48:51] += [[0.02, -0.01, 0.06], [-0.02, 0.01, -0.05]]
    full = lm.MASK_ORIENT | lm.MASK_POSE | lm.MASK_TRANSL
    return [
        ("2d+3d", base, x0, full, 15),
        ("3d only", replace(base, use_2d=False), x0, lm.MASK_ORIENT | lm.MASK_POSE, 12),
        ("translation", replace(base, target=None), x0, lm.MASK_TRANSL, 6),
        ("depth", replace(base, depth_target=np.array([0.47, np.nan]), w_depth=1e6), x0, full, 8),
        ("huber", replace(base, robust_px=2.0), x0, full, 8),
        ("prior", replace(base, target=None, prior_x=x_true, prior=0.5), x0, full, 8),
        ("pinky", replace(base, pinky_coupling=True), x0, full, 8),
        ("no scale", replace(base, scale=None), x0, full, 8),
        ("aligned 3d", replace(base, align_target=True), x0, full, 8),
    ]


def _plain_residuals(pb, x: np.ndarray, cols: np.ndarray) -> tuple:
    """Compute the ManoFit residuals and Jacobian term by term from the full Jacobian."""
    from ego2hands_ros.core.manofit import lm

    joints, jac = pb.kin.forward(x, True, pb.scale)
    if pb.pinky_coupling:
        jac[..., 3 + 23] -= jac[..., 3 + 21]
    jac = jac[..., cols]
    b = len(x)
    rs, js = [], []
    if pb.use_2d:
        z = np.maximum(joints[..., 2], 1e-4)
        u = pb.fx * joints[..., 0] / z + pb.cx
        v = pb.fy * joints[..., 1] / z + pb.cy
        sw = np.sqrt(pb.w2d)
        du = np.where(sw > 0, u - pb.obs[..., 0], 0.0)
        dv = np.where(sw > 0, v - pb.obs[..., 1], 0.0)
        if pb.robust_px > 0:
            sw = sw * lm.huber_factor(np.hypot(du, dv), pb.robust_px)
        rs.append(np.stack([sw * du, sw * dv], -1).reshape(b, 42))
        ju = pb.fx * (
            jac[:, :, 0] / z[..., None] - joints[..., 0, None] * jac[:, :, 2] / z[..., None] ** 2
        )
        jv = pb.fy * (
            jac[:, :, 1] / z[..., None] - joints[..., 1, None] * jac[:, :, 2] / z[..., None] ** 2
        )
        js.append((sw[..., None, None] * np.stack([ju, jv], 2)).reshape(b, 42, -1))
    if pb.target is not None:
        size = pb.kb * (np.ones(b) if pb.scale is None else pb.scale)
        s = np.sqrt(pb.w3d)[:, None, None]
        rel = (joints - joints[:, 9:10]) / size[:, None, None]
        target = lm.aligned_target(pb.target, rel) if pb.align_target else pb.target
        rs.append((s * (rel - target)).reshape(b, 63))
        js.append(
            (s[..., None] * (jac - jac[:, 9:10]) / size[:, None, None, None]).reshape(b, 63, -1)
        )
    if pb.depth_target is not None:
        has = np.isfinite(pb.depth_target)
        w = np.where(has, np.sqrt(pb.w_depth), 0.0)
        rs.append((w * (joints[:, 9, 2] - np.nan_to_num(pb.depth_target)))[:, None])
        js.append(w[:, None, None] * jac[:, 9:10, 2])
    reg = lm._REG_IDX
    rs.append(lm._REG_SW * (x[:, 3 + reg] - pb.reg_mean[reg]))
    jr = np.zeros((len(reg), 51))
    jr[np.arange(len(reg)), 3 + reg] = lm._REG_SW
    js.append(np.broadcast_to(jr[:, cols], (b, len(reg), len(cols))))
    if pb.prior_x is not None:
        sp = np.sqrt(pb.prior) / lm._PRIOR_SCALE
        rs.append(sp * (x - pb.prior_x))
        js.append(np.broadcast_to(np.diag(sp)[:, cols], (b, 51, len(cols))))
    return np.concatenate(rs, 1), np.concatenate(js, 1), joints


def _plain_solve(pb, x0: np.ndarray, free: np.ndarray, iters: int, stop_rel: float) -> tuple:
    """Levenberg-Marquardt as documented, the Jacobian and normal equations at every candidate."""
    from ego2hands_ros.core.manofit import lm

    free = free.copy()
    if pb.pinky_coupling:
        free[3 + 21] = False
    cols = np.flatnonzero(free)
    x = lm.project(pb, np.array(x0, np.float64))
    b = len(x)
    lam, done, its = np.full(b, 1e-3), np.zeros(b, bool), np.zeros(b, int)
    r, jm, joints = lm.residuals(pb, x, cols=cols)
    cost = (r * r).sum(1)
    rejected = 0
    for _ in range(iters):
        if done.all():
            break
        a = np.swapaxes(jm, 1, 2) @ jm
        g = (np.swapaxes(jm, 1, 2) @ r[..., None])[..., 0]
        d = np.arange(len(cols))
        damped = a.copy()
        damped[:, d, d] += lam[:, None] * (a[:, d, d] + 1e-6)
        step = np.linalg.solve(damped, -g[..., None])[..., 0]
        xn = x.copy()
        xn[:, cols] += np.where(done[:, None], 0.0, step)
        xn = lm.project(pb, xn)
        rn, jn, jointsn = lm.residuals(pb, xn, cols=cols)
        cn = (rn * rn).sum(1)
        better = (cn < cost) & ~done & np.isfinite(cn)
        rejected += int((~better & ~done).sum())
        its += ~done
        converged = better & ((cost - cn) / np.maximum(cost, 1e-12) < stop_rel)
        x = np.where(better[:, None], xn, x)
        r = np.where(better[:, None], rn, r)
        jm = np.where(better[:, None, None], jn, jm)
        joints = np.where(better[:, None, None], jointsn, joints)
        cost = np.where(better, cn, cost)
        lam = np.where(better, np.maximum(lam / 3.0, 1e-7), np.minimum(lam * 10.0, 1e7))
        done |= converged | (~better & (lam >= 1e7))
    return x, cost, lam, its, joints, rejected


def test_jacobian_over_columns_is_the_full_jacobians_columns() -> None:
    """KinematicsNP.pose + jacobian(cols) give forward()'s joints and its Jacobian's columns."""
    from ego2hands_ros.core.manofit import lm

    kin = default_hand_model().kinematics_np(np.zeros(10))
    rng = np.random.default_rng(14)
    x = rng.normal(0.0, 0.4, (3, 51))
    x[:, 48:51] = [0.05, 0.0, 0.4]
    s = np.array([0.9, 1.0, 1.2])
    j_ref, jac_ref = kin.forward(x, True, s)
    joints, posed = kin.pose(x, s)
    assert np.array_equal(joints, j_ref)
    assert np.array_equal(kin.jacobian(posed), jac_ref)
    masks = [
        lm.MASK_ORIENT | lm.MASK_POSE | lm.MASK_TRANSL,
        lm.MASK_ORIENT | lm.MASK_POSE,
        lm.MASK_TRANSL,
        lm.MASK_ORIENT,
        np.ones(51, bool),
    ]
    for mask in masks + [rng.uniform(size=51) > 0.5 for _ in range(5)]:
        cols = np.flatnonzero(mask)
        assert np.array_equal(kin.jacobian(posed, cols), jac_ref[..., cols])
        assert np.array_equal(kin.jacobian(posed, cols), jac_ref[..., cols])  # cached plan


def test_residuals_match_the_term_by_term_computation() -> None:
    """lm.residuals (evaluate + residual_jacobian) against the terms written out plainly."""
    from ego2hands_ros.core.manofit import lm

    kin = default_hand_model().kinematics_np(np.zeros(10))
    for name, pb, x0, free, _ in _problem_cases(kin):
        cols = np.flatnonzero(free)
        r, jm, joints = lm.residuals(pb, x0, cols=cols)
        r_ref, jm_ref, j_ref = _plain_residuals(pb, x0, cols)
        assert np.array_equal(joints, j_ref), name
        assert np.allclose(r, r_ref, rtol=1e-10, atol=1e-9), name
        assert np.allclose(jm, jm_ref, rtol=1e-10, atol=1e-9), name
        r2, none, _ = lm.residuals(pb, x0, jacobian=False, cols=cols)
        assert none is None and np.array_equal(r2, r), name


def test_solve_taking_jacobians_only_on_accepted_steps_changes_nothing() -> None:
    """lm.solve's lazy Jacobian and kept normal equations give the plain LM's iterates exactly."""
    from ego2hands_ros.core.manofit import lm

    kin = default_hand_model().kinematics_np(np.zeros(10))
    rejected = 0
    for name, pb, x0, free, iters in _problem_cases(kin):
        for stop_rel in (1e-4, 0.0):
            got = lm.solve(pb, x0, free, iters, stop_rel=stop_rel)
            *ref, rej = _plain_solve(pb, x0, free, iters, stop_rel)
            rejected += rej
            assert np.array_equal(got[3], ref[3]), name  # the same iterations per hand
            for a, b in zip(got, ref):
                assert np.allclose(a, b, rtol=1e-12, atol=1e-12), name
    assert rejected > 10  # the cases do exercise rejected steps (the path that skips work)


def test_negated_skew_is_exactly_minus_skew() -> None:
    from ego2hands_ros.core.handmodel.rotations import neg_skew_np, skew_np

    v, w = np.random.default_rng(15).normal(0.0, 2.0, (2, 4, 30, 3))
    assert np.array_equal(neg_skew_np(v), -skew_np(v))
    assert np.allclose((neg_skew_np(v) @ w[..., None])[..., 0], -np.cross(v, w), atol=1e-12)


def test_tracker_reusing_its_residuals_publishes_the_same_results() -> None:
    """Solver.result given the tracker's own 2D RMS builds what it computes itself."""
    from ego2hands_ros.core.manofit import HandTracker, ManoFitConfig
    from ego2hands_ros.core.manofit.synthetic import two_hand_sequence
    from ego2hands_ros.core.manofit.tracker import _rms
    from ego2hands_ros.core.types import CameraIntrinsics

    model = default_hand_model()
    intr = CameraIntrinsics.estimate(640, 480, hfov_deg=70.0)
    frames = two_hand_sequence(model, 8, intr, seed=16, sigma_px=3.0, sigma_3d=0.05)
    tr = HandTracker(model, ManoFitConfig())
    calls = []
    real = tr.solver.result

    def checked(prep, i, x, joints, *args, residual_2d=None, **kw):
        a = real(prep, i, x, joints, *args, residual_2d=residual_2d, **kw)
        b = real(prep, i, x, joints, *args, **kw)
        calls.append(residual_2d is not None)
        assert a.residual_2d_px == b.residual_2d_px == _rms(joints, prep, i, intr)
        assert a.residual_3d == b.residual_3d and np.array_equal(a.joints, b.joints)
        return a

    tr.solver.result = checked
    for f in frames:
        tr.update(f.observations, intr, f.stamp_ns)
    assert any(calls)  # the tracked hands' RMS was passed in


def test_tracker_residual_and_size_helpers_are_the_plain_formulas() -> None:
    """_rms, _hand_px and prepare's _norm give numpy's projection / norm arithmetic exactly."""
    from ego2hands_ros.core.manofit.prepare import Prepared, _norm
    from ego2hands_ros.core.manofit.tracker import _hand_px, _rms
    from ego2hands_ros.core.types import CameraIntrinsics

    intr = CameraIntrinsics.estimate(640, 480, hfov_deg=70.0)
    rng = np.random.default_rng(17)
    n = 40
    obs = rng.uniform(0.0, 640.0, (n, 21, 2))
    w2d = np.where(rng.uniform(size=(n, 21)) > 0.3, rng.uniform(0.2, 1.0, (n, 21)), 0.0)
    w2d[0] = 0.0  # no valid joint: the empty value
    prep = Prepared(
        np.ones(n, bool), [""] * n, [None] * n, obs, w2d, np.zeros((n, 21, 3)), np.zeros(n, bool)
    )
    for i in range(n):
        j = rng.normal(0.0, 0.1, (21, 3)) + [0.0, 0.0, 0.5]
        j[3, 2] = -0.01  # behind the camera: z is clamped to 1e-9 first
        z = np.maximum(j[:, 2], 1e-9)
        uv = intr.project(np.stack([j[:, 0], j[:, 1], z], -1))
        w = w2d[i] > 0
        ref = float(np.sqrt(np.mean(np.sum((uv[w] - obs[i][w]) ** 2, -1)))) if w.any() else None
        for empty in (float("inf"), float("nan")):
            got = _rms(j, prep, i, intr, empty)
            assert got == ref if ref is not None else got is empty
        pts = obs[i][w]
        ref_px = (
            max(float(np.linalg.norm(pts.max(0) - pts.min(0))), 10.0) if len(pts) > 1 else 10.0
        )
        assert _hand_px(pts) == ref_px
        for v in (obs[i, 5] - obs[i, 9], j[0] - j[9], rng.normal(0.0, 1.0, 4)):
            assert _norm(v) == float(np.linalg.norm(v))


def test_wrap_axis_angle_keeps_small_angles_and_wraps_large_ones() -> None:
    from ego2hands_ros.core.handmodel.rotations import (
        axis_angle_to_matrix_np,
        wrap_axis_angle_np,
    )

    rng = np.random.default_rng(18)
    aa = rng.normal(0.0, 2.5, (500, 3))
    out = wrap_axis_angle_np(aa)
    small = np.linalg.norm(aa, axis=-1) <= np.pi
    assert small.any() and (~small).any()
    assert np.array_equal(out[small], aa[small])
    assert np.all(np.linalg.norm(out, axis=-1) <= np.pi + 1e-12)
    assert np.allclose(axis_angle_to_matrix_np(out), axis_angle_to_matrix_np(aa), atol=1e-9)


def test_hand_scale_estimate_keeps_the_median_of_its_window() -> None:
    """The cached median is always the median of the last ``window`` valid measurements."""
    from ego2hands_ros.core.manofit.config import SCALE_RANGE
    from ego2hands_ros.core.manofit.size import HandScaleEstimate

    rng = np.random.default_rng(19)
    est, kept = HandScaleEstimate(5), []
    assert est.value is None
    for m in list(rng.uniform(0.8, 1.2, 12)) + [float("nan"), None, 50.0, 1.05]:
        est.update(m)
        if m is not None and np.isfinite(m) and SCALE_RANGE[0] <= m <= SCALE_RANGE[1]:
            kept = (kept + [float(m)])[-5:]
        assert est.value == float(np.median(kept))
        assert est.value == est.value  # asked twice between updates: the same figure


def test_param_smoother_is_a_one_euro_filter_of_the_quaternion_and_the_rest() -> None:
    """Compare ParamSmoother with the plain computation (scipy quaternions, np.linalg.norm)."""
    from ego2hands_ros.core.manofit.smoothing import OneEuroFilter, ParamSmoother

    rng = np.random.default_rng(20)
    sm = ParamSmoother(1.0, 0.5, 2.0, 1.0)
    ref = OneEuroFilter(1.0, np.r_[np.full(49, 0.5), np.full(3, 2.0)], 1.0)
    q_prev = None
    x = rng.normal(0.0, 0.5, 51)
    for n in range(40):
        x = x + rng.normal(0.0, 0.05, 51)
        x[0:3] = rng.normal(0.0, 1.5, 3) if n % 10 == 0 else x[0:3]  # jumps: hemisphere flips
        q = Rotation.from_rotvec(x[0:3]).as_quat()
        if q_prev is not None and q @ q_prev < 0:
            q = -q
        q_prev = q
        y = ref(np.concatenate([q, x[3:51]]), n / 30.0)
        want = np.concatenate(
            [Rotation.from_quat(y[0:4] / np.linalg.norm(y[0:4])).as_rotvec(), y[4:]]
        )
        got = sm(x, n / 30.0)
        assert np.allclose(got[3:], want[3:], atol=1e-12)
        assert np.allclose(
            Rotation.from_rotvec(got[0:3]).as_matrix(),
            Rotation.from_rotvec(want[0:3]).as_matrix(),
            atol=1e-9,
        )
