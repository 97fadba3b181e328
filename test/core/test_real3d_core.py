# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Issue 9 core pieces: 3D metrics in mm, world landmarks as a stage-3 source, stage-3 training.

3D metrics in mm (core.metrics.pose3d), MediaPipe world landmarks as a stage-3 source
(canonical3d.world), heavy-tailed 2D noise and fine-tuning in stage-3 training.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ego2hands_ros.core.canonical3d import Canonical3DConfig, Canonical3DEstimator
from ego2hands_ros.core.canonical3d.model import Canonical3DNet
from ego2hands_ros.core.canonical3d.poses import predict_canonical, predict_canonical_sources
from ego2hands_ros.core.canonical3d.world import canonical_from_world, fuse, world_is_usable
from ego2hands_ros.core.geometry.align import rotate_onto
from ego2hands_ros.core.handmodel.rotations import axis_angle_to_matrix_np
from ego2hands_ros.core.errors import InputError
from ego2hands_ros.core.metrics import pose3d
from ego2hands_ros.core.pose2d import heatmap_crop
from ego2hands_ros.core.types import CameraIntrinsics, HandPose2D, HandSide


def _hand(seed: int = 0) -> np.ndarray:
    """Draw a hand-sized random (21, 3) pose 0.5 m in front of the camera."""
    rng = np.random.default_rng(seed)
    return rng.normal(0.0, 0.04, (21, 3)) + [0.05, -0.02, 0.5]


def _rot(axis: np.ndarray, deg: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(np.radians(deg) * np.asarray(axis, float)).as_matrix()


def test_root_relative_and_camera_space_errors_of_a_shifted_hand() -> None:
    g = _hand()
    p = g + [0.01, 0.0, 0.0]
    assert pose3d.mpjpe_rr_mm(p, g)[0] == pytest.approx(0.0, abs=1e-9)
    assert pose3d.cs_mpjpe_mm(p, g)[0] == pytest.approx(10.0)
    dist, ang, rad = pose3d.root_error_mm(p, g)
    assert dist[0] == pytest.approx(10.0) and ang[0] > 0.5


def test_root_error_splits_into_angle_and_radius() -> None:
    g = _hand()
    r = g[9] / np.linalg.norm(g[9])
    p = g + 0.02 * r  # 20 mm further along the root's ray: no angle error
    dist, ang, rad = pose3d.root_error_mm(p, g)
    assert (
        dist[0] == pytest.approx(20.0)
        and rad[0] == pytest.approx(20.0)
        and ang[0] == pytest.approx(0, abs=1e-5)
    )


def test_pa_mpjpe_removes_rotation_scale_translation_and_mpjpe_does_not() -> None:
    g = _hand(1)
    c = g - g[9]
    p = 1.2 * c @ _rot([0.3, 1.0, 0.2], 25).T + [0.1, 0.0, 0.3]
    assert pose3d.pa_mpjpe_mm(p, g)[0] == pytest.approx(0.0, abs=1e-6)
    assert pose3d.mpjpe_rr_mm(p, g)[0] > 5.0
    # canonical errors ignore scale only
    assert np.nanmax(pose3d.canonical_errors(c * 0.7 + g[9], g)) < 1e-9
    assert np.nanmax(pose3d.canonical_errors(p, g)) > 0.05


def test_missed_hand_is_nan_and_best_scale_undoes_a_size_error() -> None:
    g = np.stack([_hand(2), _hand(3)])
    p = g * 0.9
    p[1] = np.nan
    s = pose3d.best_scale_about_camera(p, g)
    assert s[0] == pytest.approx(1 / 0.9) and np.isnan(s[1])
    assert np.isnan(pose3d.mpjpe_rr_mm(p, g)[1]) and np.isnan(pose3d.pa_mpjpe_mm(p, g)[1])
    assert np.isnan(pose3d.root_error_mm(p, g)[1][1])
    with pytest.raises(ValueError, match=r"\(N, 21, 3\)"):
        pose3d.cs_mpjpe_mm(np.zeros((2, 20, 3)), g)


def test_canonical_from_world_centres_scales_and_rotates_by_the_ray() -> None:
    w = _hand(4) - [0.05, -0.02, 0.5]
    c = canonical_from_world(w)[0]
    assert np.allclose(c[9], 0) and np.linalg.norm(c[0] - c[9]) == pytest.approx(1.0, abs=1e-6)
    assert np.allclose(canonical_from_world(w, np.array([[0.0, 0.0, 1.0]]))[0], c, atol=1e-6)
    tilted = canonical_from_world(w, np.array([[0.3, 0.0, 1.0]]))[0]
    expect = c @ _rot([0, 1, 0], np.degrees(np.arctan2(0.3, 1.0))).T
    assert np.allclose(tilted, expect, atol=1e-5)
    for bad in (np.zeros((21, 3)), np.full((21, 3), np.nan), np.zeros((20, 3))):
        assert not world_is_usable(bad)
        with pytest.raises(InputError):
            canonical_from_world(bad)
    with pytest.raises(InputError, match="ray"):
        canonical_from_world(w, np.array([[0.0, 0.0, -1.0]]))


def test_fuse_is_a_per_joint_blend_in_mediapipes_orientation() -> None:
    a = canonical_from_world(_hand(5))
    b = canonical_from_world(_hand(6))
    assert np.allclose(fuse(b, a, np.ones(21)), a, atol=1e-6)
    # weight 0: the network's pose, turned onto MediaPipe's (its shape kept, a proper rotation)
    only_b = fuse(b, a, np.zeros(21))
    assert np.allclose(only_b, rotate_onto(b, a), atol=1e-6)
    dist = lambda p: np.linalg.norm(p[0][:, None] - p[0][None], axis=-1)  # noqa: E731
    assert np.allclose(dist(only_b), dist(b), atol=1e-5)
    assert np.sum((only_b - a) ** 2) < np.sum((b - a) ** 2)
    # a network pose that differs from MediaPipe's only by its global orientation changes nothing
    turned = np.einsum("ij,bkj->bki", axis_angle_to_matrix_np(np.array([0.4, -0.3, 0.2])), a)
    assert np.allclose(fuse(turned, a, np.full(21, 0.3)), a, atol=1e-5)
    m = fuse(b, a, np.full(21, 0.5))[0]
    assert np.allclose(m[9], 0) and np.linalg.norm(m[0]) == pytest.approx(1.0, abs=1e-6)
    with pytest.raises(InputError, match="21"):
        fuse(b, a, np.ones(20))


def _poses(world: np.ndarray | None) -> tuple[list[HandPose2D], CameraIntrinsics]:
    K = CameraIntrinsics(500.0, 500.0, 320.0, 240.0, 640, 480)
    kp = np.random.default_rng(7).uniform(250, 330, (21, 2))
    box = np.array([kp[:, 0].min(), kp[:, 1].min(), kp[:, 0].max(), kp[:, 1].max()])
    poses = [
        HandPose2D(
            side,
            kp,
            np.ones(21),
            crop_to_image=heatmap_crop(box, side, 1.25).crop_to_image,
            world_landmarks=world,
        )
        for side in (HandSide.RIGHT, HandSide.LEFT)
    ]
    return poses, K


def test_sources_give_mediapipe_network_or_fused_joints_and_say_which() -> None:
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    est = Canonical3DEstimator(Canonical3DConfig(), net=Canonical3DNet())
    w = _hand(8) - [0.05, -0.02, 0.5]
    poses, K = _poses(w)
    out = predict_canonical_sources(est, poses, K)
    net = [h.joints for h in out["network"]]
    for h in out["mediapipe"]:
        assert h.source == "mediapipe"
    # the two hands see the same crop-centre ray, so MediaPipe's joints (real geometry) are
    # identical
    assert np.allclose(out["mediapipe"][0].joints, out["mediapipe"][1].joints)
    assert not np.allclose(out["mediapipe"][0].joints, net[0], atol=1e-2)
    for f, n, m in zip(out["fused"], net, out["mediapipe"]):
        assert (
            f.source == "fused"
            and not np.allclose(f.joints, n)
            and not np.allclose(f.joints, m.joints)
        )
    one = predict_canonical(est, poses, K, source="mediapipe")
    assert np.allclose(one[0].joints, out["mediapipe"][0].joints)
    # world_ray=False keeps MediaPipe's axes as they come (the crop here is off-axis: they differ)
    est_nr = Canonical3DEstimator(Canonical3DConfig(world_ray=False), net=Canonical3DNet())
    flat = predict_canonical(est_nr, poses, K, source="mediapipe")
    assert np.allclose(flat[0].joints, canonical_from_world(w)[0], atol=1e-6)
    assert not np.allclose(flat[0].joints, one[0].joints, atol=1e-3)
    # no world landmarks: every source falls back to the network and says so
    poses_nw, _ = _poses(None)
    for s in ("mediapipe", "fused"):
        got = predict_canonical(est, poses_nw, K, source=s)
        assert [h.source for h in got] == ["network", "network"]
        assert np.allclose(got[0].joints, net[0], atol=1e-5)
    with pytest.raises(InputError, match="source"):
        predict_canonical(est, poses, K, source="magic")
    with pytest.raises(InputError, match="source"):
        Canonical3DEstimator(Canonical3DConfig(source="magic"), net=Canonical3DNet())


def test_outlier_noise_is_opt_in_and_keeps_the_old_batches() -> None:
    torch = pytest.importorskip("torch")
    from dataclasses import replace

    from ego2hands_ros.core.synth.heatmaps import HeatmapAugConfig, make_heatmap_batch

    joints = torch.as_tensor(np.stack([_hand(s) for s in range(8)]), dtype=torch.float32)
    left = torch.zeros(8, dtype=torch.bool)
    base = HeatmapAugConfig(drop_prob=0.0)
    a = make_heatmap_batch(joints, left, torch.Generator().manual_seed(1), base)
    b = make_heatmap_batch(
        joints,
        left,
        torch.Generator().manual_seed(1),
        replace(base, outlier_prob=0.0, outlier_px=5.0),
    )
    assert torch.equal(a.uv, b.uv)  # unset outliers draw nothing: committed runs stay reproducible
    c = make_heatmap_batch(
        joints,
        left,
        torch.Generator().manual_seed(1),
        replace(base, outlier_prob=1.0, outlier_px=5.0),
    )
    d = (c.uv - a.uv).norm(dim=-1)
    assert float(d.median()) > 2.0 and torch.equal(c.canonical, a.canonical)


def test_fine_tuning_starts_from_the_given_weights(tmp_path: Path) -> None:
    torch = pytest.importorskip("torch")
    from ego2hands_ros.core.canonical3d.model import Canonical3DNetConfig
    from ego2hands_ros.core.synth.train_canonical3d import TrainConfig, train
    from ego2hands_ros.core.canonical3d.weights import save_weights
    from ego2hands_ros.core.errors import ModelLoadError

    tiny = Canonical3DNetConfig(widths=(8, 8, 16, 16), fc_width=32)
    torch.manual_seed(3)
    start = Canonical3DNet(tiny)
    path = save_weights(tmp_path / "start.pt", start, "ego", half=False)

    def source(n, view, rng):
        return np.stack([_hand(int(s)) for s in rng.integers(0, 1000, n)]), np.zeros(n, bool)

    cfg = TrainConfig(steps=1, batch_size=4, warmup=1, net=tiny, lr=1e-9, init=str(path))
    res = train(cfg, tmp_path / "run", source=source, progress=False)
    got = dict(res.net.named_parameters())
    for k, v in start.named_parameters():  # (BatchNorm's running statistics move with one step)
        assert torch.allclose(got[k], v, atol=1e-4), k
    fresh = train(
        TrainConfig(steps=1, batch_size=4, warmup=1, net=tiny, lr=1e-9, seed=5),
        tmp_path / "run0",
        source=source,
        progress=False,
    )
    assert not torch.allclose(
        dict(fresh.net.named_parameters())["fc_out.weight"], start.fc_out.weight
    )
    other = TrainConfig(
        steps=1,
        batch_size=4,
        net=Canonical3DNetConfig(widths=(8, 8, 16, 32), fc_width=32),
        init=str(path),
    )
    with pytest.raises(ModelLoadError, match="network shape"):
        train(other, tmp_path / "run2", source=source, progress=False)


def test_train_cli_rejects_bad_noise_options(capsys: pytest.CaptureFixture[str]) -> None:
    from ego2hands_ros.cli.main import main

    for argv in (["--outlier-prob", "2"], ["--noise-px", "-1"], ["--init", "/nonexistent.pt"]):
        assert main(["train", "canonical3d", "--steps", "1", *argv]) == 1
        assert capsys.readouterr().err.startswith("error:")


def test_committed_fine_tuned_weights_load_by_name_and_carry_their_record() -> None:
    import json

    from ego2hands_ros.core.canonical3d.weights import WEIGHTS_DIR, resolve_weights_path

    est = Canonical3DEstimator(Canonical3DConfig(weights="canonical3d_ego_realnoise.pt"))
    assert est.weights_path == WEIGHTS_DIR / "canonical3d_ego_realnoise.pt"
    rec = json.loads((WEIGHTS_DIR / "canonical3d_ego_realnoise.json").read_text())
    assert (
        rec["command"].startswith("ego2hands train canonical3d")
        and "--outlier-prob" in rec["command"]
    )
    assert rec["train_config"]["aug"]["outlier_prob"] == 0.1
    assert resolve_weights_path(None, "ego") == WEIGHTS_DIR / "canonical3d_ego.pt"
    from ego2hands_ros.core.errors import ModelLoadError

    with pytest.raises(ModelLoadError, match="not found"):
        Canonical3DEstimator(Canonical3DConfig(weights="no_such_weights.pt"))
