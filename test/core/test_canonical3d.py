# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""3D canonical network: layout, checkpoint errors, training, inference API, metrics.

No hand model is needed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from ego2hands_ros.core.canonical3d import (
    PAPER_NET,
    Canonical3DConfig,
    Canonical3DEstimator,
    Canonical3DNet,
    Canonical3DNetConfig,
    load_weights,
    map_public_state_dict,
    save_weights,
)
from ego2hands_ros.core.synth.eval_canonical3d import reverse_fingers, score, tips_first
from ego2hands_ros.core.synth.train_canonical3d import TrainConfig, train
from ego2hands_ros.core.errors import ModelLoadError
from ego2hands_ros.core.geometry import heatmaps_from_keypoints

TINY = Canonical3DNetConfig(widths=(8, 8, 16, 16), fc_width=32)

# A flat right hand in key-bone units (x right = thumb side, y down = towards the wrist).
_TEMPLATE = np.array(
    [
        [0, 1.0, 0],
        [-0.35, 0.8, 0],
        [-0.55, 0.55, 0],
        [-0.7, 0.3, 0],
        [-0.8, 0.1, 0],
        [-0.25, 0.05, 0],
        [-0.28, -0.35, 0],
        [-0.3, -0.6, 0],
        [-0.32, -0.8, 0],
        [0, 0, 0],
        [0, -0.45, 0],
        [0, -0.72, 0],
        [0, -0.95, 0],
        [0.22, 0.03, 0],
        [0.24, -0.38, 0],
        [0.26, -0.63, 0],
        [0.28, -0.85, 0],
        [0.42, 0.12, 0],
        [0.46, -0.2, 0],
        [0.5, -0.4, 0],
        [0.53, -0.58, 0],
    ]
)


def fake_source(n: int, view: str, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random rotations of a noisy flat hand, 0.1 m key bone, 0.4 m in front of the camera."""
    from scipy.spatial.transform import Rotation

    rot = Rotation.random(n, random_state=rng).as_matrix()
    if view == "ego":  # a narrower set of orientations
        rot = Rotation.from_rotvec(rng.normal(0, 0.4, (n, 3))).as_matrix()
    j = _TEMPLATE[None] + rng.normal(0, 0.05, (n, 21, 3))
    j = np.einsum("nij,nkj->nki", rot, j) * 0.1 + np.array([0, 0, 0.4])
    return j, rng.random(n) < 0.5


def test_layout_matches_public_key_names() -> None:
    sd = Canonical3DNet(PAPER_NET).state_dict()
    assert sd["conv1.weight"].shape == (64, 21, 7, 7)
    assert sd["layer4.0.downsample.0.weight"].shape == (512, 256, 1, 1)
    assert sd["fc1.weight"].shape == (512, 512) and sd["fc_out.weight"].shape == (63, 512)
    assert "layer1.0.downsample.0.weight" not in sd  # 64 -> 64 at stride 1 needs no shortcut conv


def test_public_checkpoint_layout_loads(tmp_path: Path) -> None:
    net = Canonical3DNet(PAPER_NET)
    public = {"state_dict": {"module." + k: v for k, v in net.state_dict().items()}, "epoch": 3}
    assert set(map_public_state_dict(public)) == set(net.state_dict())
    torch.save(public, tmp_path / "public.pth")
    loaded, info = load_weights(tmp_path / "public.pth")
    assert info["format"] == "public" and loaded.config.widths == (64, 128, 256, 512)
    x = torch.rand(2, 21, 56, 56)
    net.eval()
    assert torch.allclose(loaded(x), net(x), atol=1e-5)


def test_wrong_shapes_give_clear_error(tmp_path: Path) -> None:
    save_weights(tmp_path / "tiny.pt", Canonical3DNet(TINY), "ego")
    with pytest.raises(
        ModelLoadError,
        match=r"key 'conv1.weight' has shape \(8, 21, 7, 7\).*expects \(32, 21, 7, 7\)",
    ):
        load_weights(tmp_path / "tiny.pt", expect=Canonical3DNetConfig())
    sd = Canonical3DNet(TINY).state_dict()
    sd["fc_out.weight"] = torch.zeros(60, 32)
    torch.save({"state_dict": sd}, tmp_path / "bad.pt")
    with pytest.raises(ModelLoadError, match=r"'fc_out.weight' has shape \(60, 32\).*\(63, 32\)"):
        load_weights(tmp_path / "bad.pt", expect=TINY)
    with pytest.raises(ModelLoadError, match="not found"):
        load_weights(tmp_path / "missing.pt")


def test_save_load_roundtrip_half(tmp_path: Path) -> None:
    net = Canonical3DNet(TINY).eval()
    p = save_weights(tmp_path / "w.pt", net, "third", {"note": "x"})
    loaded, info = load_weights(p)
    assert info["view"] == "third" and info["meta"]["note"] == "x"
    x = torch.rand(3, 21, 56, 56)
    assert torch.allclose(loaded(x), net(x), atol=2e-2)


def test_training_lowers_loss_and_resumes(tmp_path: Path) -> None:
    torch.set_num_threads(1)
    cfg = TrainConfig(
        view="ego", steps=60, batch_size=16, warmup=5, ckpt_every=30, net=TINY, lr=3e-3
    )
    res = train(
        cfg, tmp_path, source=fake_source, progress=False, log_every=10, max_steps_this_run=30
    )
    assert res.steps_done == 30 and (tmp_path / "ckpt_last.pt").exists()
    res2 = train(cfg, tmp_path, source=fake_source, progress=False, log_every=10)
    assert res2.steps_done == 60 and len(res2.losses) == 6
    assert np.mean(res2.losses[-2:]) < 0.8 * res2.losses[0], res2.losses
    with pytest.raises(ModelLoadError, match="another configuration"):
        train(
            TrainConfig(view="ego", steps=61, batch_size=16, net=TINY),
            tmp_path,
            source=fake_source,
            progress=False,
        )


def _estimator() -> Canonical3DEstimator:
    torch.manual_seed(0)
    return Canonical3DEstimator(Canonical3DConfig(view="ego"), net=Canonical3DNet(TINY))


def test_left_hands_are_mirrored_and_unmirrored() -> None:
    est = _estimator()
    uv = np.random.default_rng(1).uniform(8, 48, (2, 21, 2)).astype(np.float32)
    right = est.predict_from_keypoints(uv, None, [False, False])
    flipped = uv.copy()
    flipped[..., 0] = 56 - flipped[..., 0]  # mirror about the crop centre (geometry.mirror_u)
    left = est.predict_from_keypoints(flipped, None, [True, True])
    assert left.shape == (2, 21, 3) and left.dtype == np.float32
    np.testing.assert_allclose(left[..., 0], -right[..., 0], atol=1e-5)
    np.testing.assert_allclose(left[..., 1:], right[..., 1:], atol=1e-5)
    # already-mirrored input: only the output is un-mirrored
    pre = est.predict_from_keypoints(uv, None, [True, True], mirrored=True)
    np.testing.assert_allclose(pre, left, atol=1e-5)
    np.testing.assert_allclose(right[:, 9], 0, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(right[:, 0] - right[:, 9], axis=-1), 1, atol=1e-5)


def test_heatmap_and_keypoint_paths_agree() -> None:
    est = _estimator()
    uv = np.random.default_rng(2).uniform(8, 48, (3, 21, 2)).astype(np.float32)
    conf = np.ones((3, 21), np.float32)
    conf[0, 5] = 0.0  # dropped joint -> empty map
    maps = heatmaps_from_keypoints(uv, conf).numpy()
    assert maps[0, 5].max() == 0
    a = est.predict_from_keypoints(uv, conf, [False, True, False])
    b = est.predict_from_heatmaps(maps, [False, True, False])
    np.testing.assert_allclose(a, b, atol=2e-3)
    with pytest.raises(Exception, match="shape"):
        est.predict_from_keypoints(np.zeros((2, 20, 2)), None, [False, False])


def test_score_and_rhd_order_helpers() -> None:
    rng = np.random.default_rng(0)
    gt = rng.normal(size=(5, 21, 3))
    assert score(gt, gt).auc == pytest.approx(1.0)
    assert score(gt + 2.0, gt).auc == pytest.approx(0.0)
    hands = fake_source(4, "third", rng)[0]
    raw = reverse_fingers(hands, np.ones(4, bool))
    assert tips_first(raw).all() and not tips_first(hands).any()
    np.testing.assert_allclose(reverse_fingers(raw, tips_first(raw)), hands)


@pytest.mark.shared
def test_rhd_sample_order(realdata: Path) -> None:
    from ego2hands_ros.core.synth.eval_canonical3d import load_rhd

    rhd = realdata / "rhd"
    if not rhd.is_dir():
        pytest.skip("no rhd sample")
    j3, k2, left, K = load_rhd(rhd)
    assert j3.shape == (len(left), 21, 3) and k2.shape == (len(left), 21, 2)
    assert not tips_first(j3).any()
    key = np.linalg.norm(j3[:, 9] - j3[:, 0], axis=-1)
    assert np.all((key > 50) & (key < 130))  # mm


@pytest.mark.parametrize("view", ["ego", "third"])
def test_committed_weights_load_and_score(view: str) -> None:
    from ego2hands_ros.core.synth.eval_canonical3d import make_test_set, predict_test_set
    from ego2hands_ros.core.canonical3d.weights import default_weights_path
    from ego2hands_ros.core.synth.heatmaps import HeatmapAugConfig

    path = default_weights_path(view)
    if not path.exists():
        pytest.skip(f"{path} not trained yet")
    assert path.stat().st_size < 5e6
    est = Canonical3DEstimator(Canonical3DConfig(view=view))
    assert est.info["format"] == "ego2hands" and est.info["view"] == view
    joints, left = make_test_set(view, 400)
    pred, gt = predict_test_set(est, joints, left, HeatmapAugConfig())
    # well above an untrained network (~0.06) and the mean-pose baseline; the full figures are in
    # the docs
    assert score(pred, gt).auc > 0.7


def test_ray_rotates_output_to_camera_axes() -> None:
    from ego2hands_ros.core.camera import CameraIntrinsics, ray_rotation
    from ego2hands_ros.core.geometry import crop_centres

    est = _estimator()
    uv = np.random.default_rng(3).uniform(8, 48, (2, 21, 2)).astype(np.float32)
    plain = est.predict_from_keypoints(uv, None, [False, True])
    np.testing.assert_allclose(
        est.predict_from_keypoints(uv, None, [False, True], ray=[[0, 0, 1.0]] * 2),
        plain,
        atol=1e-6,
    )
    ray = np.array([[0.3, -0.1, 1.0], [0.3, -0.1, 1.0]])
    rot = est.predict_from_keypoints(uv, None, [False, True], ray=ray)
    r = ray_rotation(
        torch.tensor([[0.3, -0.1, 1.0], [-0.3, -0.1, 1.0]])
    ).numpy()  # left: mirrored ray
    expect_right = plain[0] @ r[0].T
    np.testing.assert_allclose(rot[0], expect_right, atol=1e-5)
    left_view = plain[1] * [-1, 1, 1]  # back to the network's (mirrored) output
    np.testing.assert_allclose(rot[1], (left_view @ r[1].T) * [-1, 1, 1], atol=1e-5)
    # a crop centred at the principal point has the optical axis as its ray
    a = np.array([[[2.0, 0, 100 - 56], [0, 2.0, 80 - 56]]])
    K = CameraIntrinsics(500.0, 500.0, 100.0, 80.0, 200, 160)
    np.testing.assert_allclose(K.rays(crop_centres(a)), [[0, 0, 1]])
    with pytest.raises(Exception, match="ray"):
        est.predict_from_keypoints(uv, None, [False, True], ray=[[0, 0, -1.0]] * 2)


def test_fused_inference_matches_plain() -> None:
    from ego2hands_ros.core.canonical3d.backend import fuse_for_inference

    torch.manual_seed(1)
    net = Canonical3DNet(TINY)
    net.train()
    net(torch.rand(8, 21, 56, 56))  # move BN running statistics away from the identity
    net.eval()
    x = torch.rand(3, 21, 56, 56)
    with torch.no_grad():
        torch.testing.assert_close(fuse_for_inference(net)(x), net(x), atol=1e-4, rtol=1e-4)
