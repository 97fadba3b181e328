# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 2: MediaPipe landmarks -> heatmaps/crops, crop fallback, HRNet, checkpoints, training."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Iterator

import cv2
import numpy as np
import pytest
import torch

from ego2hands_ros.core.errors import InputError, ModelLoadError
from ego2hands_ros.core.geometry.heatmaps import decode_heatmaps
from ego2hands_ros.core.pose2d import Pose2DConfig, create_pose_estimator
from ego2hands_ros.core.pose2d.model import HRNetHeatmap
from ego2hands_ros.core.types import HandDetection, HandSide

if TYPE_CHECKING:
    from ego2hands_ros.core.pose2d.backend import PoseEstimator

SMALL = "hrnet_w18_small"


def _det(side, box, kp=None, mask=None):
    return HandDetection(
        side=side,
        box=np.asarray(box, float),
        score=0.9,
        keypoints=kp,
        mask=mask,
        keypoint_confidence=None if kp is None else np.full(21, 0.9),
    )


def _fake_kp(cx=60.0, cy=50.0):
    rng = np.random.default_rng(0)
    return np.array([cx, cy]) + rng.uniform(-25, 25, (21, 2))


@pytest.fixture(scope="module")
def mp_pose() -> Iterator[PoseEstimator]:
    p = create_pose_estimator(Pose2DConfig())
    yield p
    p.close()


@pytest.mark.parametrize("side", [HandSide.LEFT, HandSide.RIGHT])
def test_mediapipe_heatmaps_decode_back_to_keypoints(
    mp_pose: PoseEstimator, side: HandSide
) -> None:
    kp = _fake_kp()
    img = np.zeros((100, 120, 3), np.uint8)
    (p,) = mp_pose(img, [_det(side, [35, 25, 85, 75], kp)])
    assert p.side == side and p.heatmaps.shape == (21, 56, 56) and p.heatmaps.dtype == np.float32
    uv, _ = decode_heatmaps(p.heatmaps)
    back = uv @ p.crop_to_image[:, :2].T + p.crop_to_image[:, 2]
    assert np.abs(back - kp).max() < 0.05 and np.allclose(p.keypoints, kp)
    # left hands are seen mirrored in the crop: the affine flips x
    assert (p.crop_to_image[0, 0] < 0) == (side == HandSide.LEFT)


def test_bad_detections_and_images(mp_pose: PoseEstimator) -> None:
    img = np.zeros((100, 120, 3), np.uint8)
    kp = _fake_kp()
    assert mp_pose(img, []) == []
    assert mp_pose(img, [_det(HandSide.RIGHT, [np.nan, 0, 10, 10], kp)]) == []
    assert (
        mp_pose(img, [_det(HandSide.RIGHT, [500, 500, 600, 600], kp)]) == []
    )  # crop outside the image
    assert mp_pose(img, [_det(HandSide.RIGHT, [30, 30, 30, 40], kp)]) == []  # zero width
    assert mp_pose(np.zeros((1, 1, 3), np.uint8), [_det(HandSide.RIGHT, [0, 0, 1, 1], kp)]) == []
    good = mp_pose(
        img,
        [_det(HandSide.RIGHT, [np.inf, 0, 9, 9], kp), _det(HandSide.LEFT, [35, 25, 85, 75], kp)],
    )
    assert [p.side for p in good] == [HandSide.LEFT]  # the bad one is skipped, the good one kept
    with pytest.raises(InputError, match="channels"):
        mp_pose(np.zeros((50, 50, 2), np.uint8), [_det(HandSide.RIGHT, [0, 0, 10, 10], kp)])
    with pytest.raises(InputError, match="uint8"):
        mp_pose(np.zeros((50, 50, 3), np.float64), [_det(HandSide.RIGHT, [0, 0, 10, 10], kp)])


def test_fallback_runs_mediapipe_on_the_crop(mp_pose: PoseEstimator, realdata: Path) -> None:
    from ego2hands_ros.core.pose2d.datasets import read_hand_json

    s = read_hand_json(realdata / "rhd" / "test_rhd.json")[2]
    img = cv2.cvtColor(cv2.imread(str(s.image)), cv2.COLOR_BGR2RGB)
    (p,) = mp_pose(img, [_det(s.side, s.box)])
    assert np.median(np.linalg.norm(p.keypoints - s.keypoints, axis=1)) < 8.0


def test_hrnet_needs_weights_and_valid_config() -> None:
    with pytest.raises(ModelLoadError, match="needs weights"):
        create_pose_estimator(Pose2DConfig(backend="hrnet"))
    with pytest.raises(InputError, match="unknown 2D pose backend"):
        create_pose_estimator(Pose2DConfig(backend="openpose"))
    with pytest.raises(InputError, match="variant"):
        create_pose_estimator(
            Pose2DConfig(backend="hrnet", variant="resnet50", allow_random_weights=True)
        )


def test_hrnet_random_weights_outputs(tmp_path: Path) -> None:
    torch.manual_seed(0)
    pose = create_pose_estimator(
        Pose2DConfig(backend="hrnet", variant=SMALL, allow_random_weights=True)
    )
    img = np.random.default_rng(0).integers(0, 255, (120, 160, 3), np.uint8)
    mask = np.zeros((120, 160), np.uint8)
    mask[20:60, 80:120] = 255
    dets = [
        _det(HandSide.LEFT, [10, 10, 70, 80]),
        _det(HandSide.RIGHT, [80, 20, 120, 60], mask=mask),
        _det(HandSide.RIGHT, [np.nan, 1, 2, 3]),
    ]
    out = pose(img, dets)
    assert [p.side for p in out] == [HandSide.LEFT, HandSide.RIGHT]
    for p in out:
        assert p.keypoints.shape == (21, 2) and p.heatmaps.shape == (21, 56, 56)
        assert np.all(np.isfinite(p.keypoints)) and np.all(
            (p.confidence >= 0) & (p.confidence <= 1)
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            uv, _ = decode_heatmaps(p.heatmaps)
        assert np.allclose(uv @ p.crop_to_image[:, :2].T + p.crop_to_image[:, 2], p.keypoints)


def test_authors_checkpoint_layout_loads(tmp_path: Path) -> None:
    """Official pose-HRNet layout: names without 'backbone.', 22 maps, 3 channels.

    Its last module fuses only branch 0.
    """
    net = HRNetHeatmap(SMALL, in_channels=3, num_maps=22)
    sd = {k.replace("backbone.", "", 1): v for k, v in net.state_dict().items()}
    sd = {
        k: v
        for k, v in sd.items()
        if not k.startswith("stage4.0.fuse_layers.1")
        and not k.startswith("stage4.0.fuse_layers.2")
        and not k.startswith("stage4.0.fuse_layers.3")
    }
    torch.save({"state_dict": {"module." + k: v for k, v in sd.items()}}, tmp_path / "authors.pth")
    pose = create_pose_estimator(
        Pose2DConfig(backend="hrnet", variant=SMALL, weights=str(tmp_path / "authors.pth"))
    )
    assert not pose.uses_mask and pose.net.num_maps == 22
    x = torch.randn(1, 3, 64, 64)
    with torch.no_grad():
        assert torch.allclose(pose.net.eval()(x), net.eval()(x))
    with pytest.raises(ModelLoadError, match="use_other_mask"):
        create_pose_estimator(
            Pose2DConfig(
                backend="hrnet",
                variant=SMALL,
                weights=str(tmp_path / "authors.pth"),
                use_other_mask=True,
            )
        )
    del sd["layer1.0.conv1.weight"]
    torch.save(sd, tmp_path / "broken.pth")
    with pytest.raises(ModelLoadError, match="missing keys"):
        create_pose_estimator(
            Pose2DConfig(backend="hrnet", variant=SMALL, weights=str(tmp_path / "broken.pth"))
        )
    with pytest.raises(ModelLoadError, match="does not exist"):
        create_pose_estimator(Pose2DConfig(backend="hrnet", weights=str(tmp_path / "nope.pth")))


def _tiny_set(root):
    root.mkdir()
    rng = np.random.default_rng(0)
    images, anns = [], []
    for i in range(2):
        img = rng.integers(0, 255, (96, 96, 3), np.uint8)
        cv2.imwrite(str(root / f"{i}.jpg"), img)
        images.append({"file_name": f"{i}.jpg", "height": 96, "width": 96, "id": i})
        for j, cx in enumerate((36, 60)):
            kp = np.c_[np.array([cx, 48.0]) + rng.uniform(-15, 15, (21, 2)), np.ones(21)]
            anns.append(
                {
                    "image_id": i,
                    "id": 10 * i + j,
                    "keypoints": kp.reshape(-1).tolist(),
                    "bbox": [cx - 15, 33, 30, 30],
                }
            )
    (root / "test_tiny.json").write_text(
        json.dumps({"images": images, "annotations": anns, "info": {}})
    )
    return root


def test_training_lowers_the_loss(tmp_path: Path) -> None:
    from ego2hands_ros.core.pose2d.train import (
        HandCrops,
        Pose2DTrainConfig,
        heatmap_loss,
        train_pose2d,
    )

    data = _tiny_set(tmp_path / "tiny")
    cfg = Pose2DTrainConfig(variant=SMALL, input_size=64, batch_size=2, steps=1, seed=0)
    ds = HandCrops(data, cfg)
    items = [ds.item() for _ in range(6)]
    x, t, w = items[0]
    assert x.shape == (4, 64, 64) and t.shape == (22, 16, 16) and w.shape == (22,)
    assert (
        max(it[0][3].max() for it in items) == 1.0
    )  # the other annotated hand appears in the mask channel
    torch.manual_seed(0)
    net = HRNetHeatmap(SMALL, 4, 22).train()
    xs, ts, ws = (torch.from_numpy(np.stack(a)) for a in zip(*(ds.item() for _ in range(2))))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    losses = []
    for _ in range(4):
        loss = heatmap_loss(net(xs), ts, ws)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0]
    out = tmp_path / "p.pth"
    train_pose2d(data, out, cfg, log=None)
    pose = create_pose_estimator(Pose2DConfig(backend="hrnet", weights=str(out)))
    assert pose.net.variant == SMALL and pose.uses_mask
    assert (
        len(pose(np.zeros((96, 96, 3), np.uint8), [_det(HandSide.RIGHT, [10, 10, 50, 50])])) == 1
    )


def test_reassigned_detection_keeps_its_landmarks(mp_pose: PoseEstimator) -> None:
    kp = _fake_kp()
    d = replace(_det(HandSide.LEFT, [35, 25, 85, 75], kp), side=HandSide.RIGHT)
    (p,) = mp_pose(np.zeros((100, 120, 3), np.uint8), [d])
    assert p.side == HandSide.RIGHT and np.allclose(p.keypoints, kp)
