# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 1: input checks, MediaPipe on real images, energy -> box, networks, weights, training."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Iterator

import cv2
import numpy as np
import pytest
import torch

from ego2hands_ros.core.errors import InputError, ModelLoadError
from ego2hands_ros.core.segmentation import (
    SegmentationConfig,
    create_segmenter,
    energy_to_box,
    landmark_mask,
    one_per_side,
)
from ego2hands_ros.core.segmentation.model import CSMNet, ICNetSeg
from ego2hands_ros.core.types import HandDetection, HandSide

if TYPE_CHECKING:
    from ego2hands_ros.core.segmentation.backend import Segmenter


@pytest.fixture(scope="module")
def mp_seg() -> Iterator[Segmenter]:
    seg = create_segmenter(SegmentationConfig(with_masks=True))
    yield seg
    seg.close()


def _rgb(path) -> np.ndarray:
    return cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((0, 0, 3), np.uint8), "empty"),
        (np.zeros((40, 0, 3), np.uint8), "empty"),
        (np.zeros((40, 40, 5), np.uint8), "channels"),
        (np.zeros((40, 40, 3), np.float32), "uint8"),
        (np.zeros((2, 40, 40, 3), np.uint8), "shape"),
        ([[1, 2, 3]], "numpy array"),
    ],
)
def test_bad_images_raise_input_error(mp_seg: Segmenter, bad: object, match: str) -> None:
    with pytest.raises(InputError, match=match):
        mp_seg(bad)


@pytest.mark.parametrize("shape", [(1, 1, 3), (1, 1), (5, 300, 3)])
def test_tiny_images_give_no_hands(mp_seg: Segmenter, shape: tuple) -> None:
    assert mp_seg(np.zeros(shape, np.uint8)) == []


def test_gray_and_rgba_are_converted(mp_seg: Segmenter, realdata: Path) -> None:
    img = _rgb(realdata / "freihand" / "00017620.jpg")
    rgba = np.concatenate([img, np.full(img.shape[:2] + (1,), 255, np.uint8)], 2)
    assert [d.side for d in mp_seg(rgba)] == [HandSide.RIGHT]
    assert isinstance(mp_seg(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)), list)


def test_mediapipe_finds_right_hand_with_landmarks_and_mask(
    mp_seg: Segmenter, realdata: Path
) -> None:
    img = _rgb(realdata / "freihand" / "00017620.jpg")
    dets = mp_seg(img)
    assert len(dets) == 1 and dets[0].side == HandSide.RIGHT  # FreiHAND: right hands, unmirrored
    d = dets[0]
    assert (
        d.keypoints.shape == (21, 2) and d.mask.shape == img.shape[:2] and d.mask.dtype == np.uint8
    )
    x0, y0, x1, y1 = d.box
    assert np.all((d.keypoints >= [x0, y0]) & (d.keypoints <= [x1, y1]))
    kp = np.round(d.keypoints).astype(int)
    assert (d.mask[kp[:, 1], kp[:, 0]] == 255).mean() > 0.9  # the mask covers the landmarks
    assert d.energy.max() == pytest.approx(1.0) and d.energy[d.mask == 0].max() == 0.0


def test_handedness_on_rhd_left_and_right(mp_seg: Segmenter, realdata: Path) -> None:
    assert [d.side for d in mp_seg(_rgb(realdata / "rhd" / "00111.png"))] == [HandSide.LEFT]
    assert [d.side for d in mp_seg(_rgb(realdata / "rhd" / "11111.png"))] == [HandSide.RIGHT]


def test_mirrored_option_swaps_sides(realdata: Path) -> None:
    seg = create_segmenter(SegmentationConfig(image_mirrored=True))
    try:
        assert [d.side for d in seg(_rgb(realdata / "rhd" / "11111.png"))] == [HandSide.LEFT]
    finally:
        seg.close()


def test_video_mode_tracks_and_survives_backward_stamps(mp_seg: Segmenter, realdata: Path) -> None:
    img = _rgb(realdata / "rhd" / "11111.png")
    counts = [len(mp_seg(img, stamp_ns=t)) for t in (10**9, 10**9, 10**9 + 33_000_000, 5_000_000)]
    assert counts == [1, 1, 1, 1]


def test_missing_model_file_is_a_model_load_error(tmp_path: Path) -> None:
    with pytest.raises(ModelLoadError, match="does not exist"):
        create_segmenter(SegmentationConfig(weights=str(tmp_path / "nope.task")))


def test_unknown_backend() -> None:
    with pytest.raises(InputError, match="unknown segmentation backend"):
        create_segmenter(SegmentationConfig(backend="yolo"))


def test_one_per_side_reassigns_or_drops() -> None:

    def mk(s: HandSide, sc: float) -> HandDetection:
        return HandDetection(side=s, box=np.array([0, 0, 10, 10.0]), score=sc)

    dets = [mk(HandSide.LEFT, 0.6), mk(HandSide.LEFT, 0.9)]
    out = one_per_side(dets, "reassign")
    assert [(d.side, d.score) for d in out] == [(HandSide.LEFT, 0.9), (HandSide.RIGHT, 0.6)]
    assert [(d.side, d.score) for d in one_per_side(dets, "drop")] == [(HandSide.LEFT, 0.9)]


def test_energy_to_box_threshold_and_close() -> None:
    e = np.zeros((50, 60), np.float32)
    e[10:20, 5:30] = 0.9
    e[15, 10] = 0.2  # a hole the close fills
    e[40, 50] = 0.9  # a speck, smaller blob than the hand
    box, blob = energy_to_box(e, tau=0.5, kernel=3)
    assert box.tolist() == [5, 10, 30, 20] and blob[15, 10]
    assert energy_to_box(e, tau=0.95) is None
    assert energy_to_box(np.full((8, 8), np.nan, np.float32)) is None


def test_landmark_mask_handles_nan_and_offimage() -> None:
    kp = np.random.default_rng(0).uniform(20, 60, (21, 2))
    m, e = landmark_mask(kp, 80, 80)
    assert m.max() == 255 and e.max() == pytest.approx(1.0)
    kp[3] = np.nan
    assert landmark_mask(kp, 80, 80)[0].max() == 0
    assert landmark_mask(np.full((21, 2), -500.0), 80, 80)[0].max() == 0


@pytest.mark.parametrize(
    "net, sizes", [(CSMNet, [(16, 32), (32, 64)]), (ICNetSeg, [(4, 8), (16, 32)])]
)
def test_network_output_shapes(net: type[torch.nn.Module], sizes: list[tuple[int, int]]) -> None:
    with torch.no_grad():
        outs = net(in_channels=2).eval()(torch.zeros(1, 2, 64, 128))
    assert [tuple(o.logits.shape[-2:]) for o in outs] == sizes
    assert all(
        o.logits.shape[1] == 3 and 0 <= float(o.energy.min()) <= float(o.energy.max()) <= 1
        for o in outs
    )


def test_network_backend_needs_weights() -> None:
    with pytest.raises(ModelLoadError, match="needs weights"):
        create_segmenter(SegmentationConfig(backend="icnet"))


def test_checkpoint_round_trip_and_mismatches(tmp_path: Path) -> None:
    from ego2hands_ros.core.checkpoints import save_checkpoint

    cfg = SegmentationConfig(
        backend="icnet", input_height=64, input_width=128, allow_random_weights=True
    )
    seg = create_segmenter(cfg)
    p = save_checkpoint(tmp_path / "icnet.pth", seg.net, "test", "icnet")
    loaded = create_segmenter(
        SegmentationConfig(backend="icnet", weights=str(p), input_height=64, input_width=128)
    )
    img = np.random.default_rng(1).integers(0, 255, (120, 160, 3), np.uint8)
    assert np.allclose(seg.infer(img)[1], loaded.infer(img)[1])
    dets = loaded(img)  # random weights: whatever it finds must be well-formed
    assert all(d.mask.shape == (120, 160) and d.energy.shape == (120, 160) for d in dets)
    with pytest.raises(ModelLoadError, match="'icnet' checkpoint"):
        create_segmenter(SegmentationConfig(backend="ego2hands", weights=str(p)))
    torch.save({"module." + k: v for k, v in seg.net.state_dict().items()}, tmp_path / "bare.pth")
    with pytest.raises(
        ModelLoadError, match="do not match the CSMNet"
    ):  # icnet weights, CSM layout
        create_segmenter(
            SegmentationConfig(backend="ego2hands", weights=str(tmp_path / "bare.pth"))
        )
    (tmp_path / "junk.pth").write_bytes(b"not a checkpoint")
    with pytest.raises(ModelLoadError, match="cannot read"):
        create_segmenter(SegmentationConfig(backend="icnet", weights=str(tmp_path / "junk.pth")))


def test_public_csm_layout_loads_by_name(tmp_path: Path) -> None:
    """A CSM state dict saved under DataParallel ('module.' keys), as public code does, loads."""
    net = CSMNet(in_channels=1)
    torch.save(
        {"model_state_dict": {"module." + k: v for k, v in net.state_dict().items()}},
        tmp_path / "c.pth",
    )
    seg = create_segmenter(
        SegmentationConfig(backend="ego2hands", weights=str(tmp_path / "c.pth"))
    )
    assert seg.net.in_channels == 1 and not seg.edge


def _make_ego2hands_dir(root):
    rng = np.random.default_rng(0)
    hands, bgs = root / "train" / "subject0", root / "bg"
    hands.mkdir(parents=True)
    bgs.mkdir()
    for i in range(3):
        rgba = np.zeros((72, 128, 4), np.uint8)
        cx, cy = 40 + 10 * i, 36
        cv2.ellipse(rgba, (cx, cy), (14, 22), 15 * i, 0, 360, (60, 120, 200, 255), -1)
        cv2.rectangle(
            rgba, (cx + 8, cy - 30), (cx + 12, cy - 10), (60, 120, 200, 255), -1
        )  # a "finger"
        energy = np.zeros((72, 128), np.uint8)
        cv2.ellipse(energy, (cx, cy), (10, 16), 15 * i, 0, 360, 255, -1)
        cv2.imwrite(str(hands / f"{i:05d}.png"), rgba)
        cv2.imwrite(str(hands / f"{i:05d}_energy.png"), energy)
        cv2.imwrite(str(bgs / f"bg{i}.jpg"), rng.integers(0, 255, (90, 160, 3), np.uint8))
    return root / "train", bgs


def test_composition_and_training_lower_the_loss(tmp_path: Path) -> None:
    from ego2hands_ros.core.segmentation.train import (
        Ego2HandsComposer,
        SegTrainConfig,
        seg_loss,
        to_input,
        train_segmentation,
    )

    train_dir, bg_dir = _make_ego2hands_dir(tmp_path)
    comp = Ego2HandsComposer(train_dir, bg_dir, 64, 128, seed=3, min_hand_pixels=500)
    samples = [comp.sample() for _ in range(6)]
    assert any({1, 2} <= set(np.unique(s.classes)) for s in samples)  # both hands composed
    for s in samples:
        assert s.image.shape == (64, 128, 3) and np.allclose(s.energy[0], 1 - s.energy[1:].max(0))
    torch.manual_seed(0)
    net = ICNetSeg(in_channels=2).train()
    x = torch.from_numpy(np.stack([to_input(s.image, True) for s in samples]))
    cls = torch.from_numpy(np.stack([s.classes for s in samples]))
    en = torch.from_numpy(np.stack([s.energy for s in samples]))
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    losses = []
    for _ in range(15):
        loss = seg_loss(net(x), cls, en)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.7 * losses[0]
    out = tmp_path / "seg.pth"
    train_segmentation(
        train_dir,
        bg_dir,
        out,
        SegTrainConfig(arch="icnet", height=64, width=128, batch_size=2, steps=2),
        log=None,
    )
    seg = create_segmenter(
        SegmentationConfig(backend="icnet", weights=str(out), input_height=64, input_width=128)
    )
    assert isinstance(seg(np.zeros((64, 128, 3), np.uint8)), list)


def test_training_data_errors(tmp_path: Path) -> None:
    from ego2hands_ros.core.segmentation.train import Ego2HandsComposer

    with pytest.raises(InputError, match="does not exist"):
        Ego2HandsComposer(tmp_path / "none", tmp_path)
    (tmp_path / "t").mkdir()
    with pytest.raises(InputError, match="_energy.png"):
        Ego2HandsComposer(tmp_path / "t", tmp_path)


def test_mediapipe_masks_are_off_by_default(realdata: Path) -> None:
    """No default stage reads MediaPipe's landmark-drawn masks, so they are drawn only if asked."""
    seg = create_segmenter(SegmentationConfig())
    try:
        img = _rgb(realdata / "freihand" / "00017620.jpg")
        dets = seg(img)
    finally:
        seg.close()
    assert dets and all(d.mask is None and d.energy is None for d in dets)
    assert all(d.keypoints is not None and d.world_landmarks is not None for d in dets)
