# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Training of the ``hrnet`` 2D pose backend on COCO-style hand keypoint sets (:mod:`.datasets`).

Each sample: a square crop of ``crop_scale`` x the GT hand box (random scale x[0.8, 1.25] and shift
+-0.1 of the side as augmentation), 224x224, left hands mirrored (hands of unknown side are taken
as they come); the 4th channel, when used, is the other annotated hand of the same image drawn as a
landmark mask (:func:`..geometry.masks.landmark_mask`), else zeros. Targets: Gaussian maps (sigma
2) at 56x56, background map first for the 22-map layout (1 - max of the others); loss: MSE weighted
by keypoint visibility. Adam, lr 1e-4 halved every 10k steps (the paper's schedule).
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..errors import InputError
from ..geometry.crop import square_crop_transform
from ..geometry.heatmaps import render_heatmaps
from ..geometry.masks import landmark_mask
from ..types import HandSide
from .backend import CHECKPOINT_FORMAT, INPUT_SIZE, normalise_crop
from .datasets import HandSample, find_sets, read_hand_json

if TYPE_CHECKING:
    import torch


@dataclass(frozen=True)
class Pose2DTrainConfig:
    variant: str = "hrnet_w32"
    use_other_mask: bool = True
    num_maps: int = 22
    crop_scale: float = 1.25
    input_size: int = INPUT_SIZE  # smaller for quick tests; heatmaps are input_size / 4
    sigma: float = 2.0
    batch_size: int = 16
    steps: int = 40000
    lr: float = 1e-4
    lr_step: int = 10000
    seed: int = 0
    num_threads: int = 2


class HandCrops:
    """Augmented training crops from COCO-style hand sets."""

    def __init__(self, data: str | Path, cfg: Pose2DTrainConfig) -> None:
        import cv2

        self.cfg = cfg
        self.samples: list[HandSample] = [
            s for j in find_sets(data).values() for s in read_hand_json(j)
        ]
        if not self.samples:
            raise InputError(f"no hand annotations under {data}")
        self.by_image: dict[Path, list[HandSample]] = {}
        for s in self.samples:
            self.by_image.setdefault(s.image, []).append(s)
        self._cache: dict[Path, np.ndarray] = {}
        self._cv2 = cv2
        self.rng = random.Random(cfg.seed)

    def _image(self, p: Path) -> np.ndarray:
        if p not in self._cache:
            img = self._cv2.imread(str(p), self._cv2.IMREAD_COLOR)
            if img is None:
                raise InputError(f"cannot read image {p}")
            if len(self._cache) > 256:
                self._cache.clear()
            self._cache[p] = self._cv2.cvtColor(img, self._cv2.COLOR_BGR2RGB)
        return self._cache[p]

    def item(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return one sample: input (C, S, S), target (M, S/4, S/4), weight (M,), all float32."""
        c, r = self.cfg, self.rng
        s = self.samples[r.randrange(len(self.samples))]
        img = self._image(s.image)
        size = c.input_size
        ct = square_crop_transform(
            s.box,
            size,
            scale=c.crop_scale * r.uniform(0.8, 1.25),
            mirror=s.side == HandSide.LEFT,
            shift=(r.uniform(-0.1, 0.1), r.uniform(-0.1, 0.1)),
        )
        x = normalise_crop(ct.warp(img))
        if c.use_other_mask:
            m = np.zeros((size, size), np.float32)
            for o in self.by_image[s.image]:
                if o is not s:
                    kp = np.where(o.visible[:, None], o.keypoints, np.nan)
                    full, _ = landmark_mask(kp, img.shape[0], img.shape[1])
                    m = np.maximum(m, (ct.warp(full) > 127).astype(np.float32))
            x = np.concatenate([x, m[None]], 0)
        hm = ct.rescaled(size // 4)
        maps = render_heatmaps(hm.to_crop(s.keypoints), size // 4, c.sigma, s.visible)
        w = s.visible.astype(np.float32)
        if c.num_maps == 22:
            maps = np.concatenate([1.0 - maps.max(0, keepdims=True), maps], 0)
            w = np.concatenate([[1.0], w]).astype(np.float32)
        return x.astype(np.float32), maps.astype(np.float32), w


def heatmap_loss(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Visibility-weighted MSE. pred, target (B, M, h, w); weight (B, M)."""
    return (((pred - target) ** 2).mean((-1, -2)) * weight).sum() / weight.sum().clamp(min=1.0)


def train_pose2d(
    data: str | Path,
    out_path: str | Path,
    cfg: Pose2DTrainConfig = Pose2DTrainConfig(),
    log: Callable[[str], None] = print,
) -> list[float]:
    """Train the HRNet heatmap network and save a checkpoint. Returns the per-step losses."""
    import torch

    from ..checkpoints import save_checkpoint
    from .model import HRNetHeatmap

    if cfg.input_size % 32:
        raise InputError(f"input_size must be a multiple of 32, got {cfg.input_size}")
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.num_threads)
    ds = HandCrops(data, cfg)
    net = HRNetHeatmap(cfg.variant, 4 if cfg.use_other_mask else 3, cfg.num_maps).train()
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.StepLR(opt, cfg.lr_step, 0.5)
    losses = []
    for step in range(cfg.steps):
        xs, ts, ws = zip(*(ds.item() for _ in range(cfg.batch_size)))
        loss = heatmap_loss(
            net(torch.from_numpy(np.stack(xs))),
            torch.from_numpy(np.stack(ts)),
            torch.from_numpy(np.stack(ws)),
        )
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        losses.append(loss.item())
        if log and (step % 50 == 0 or step == cfg.steps - 1):
            log(f"step {step + 1}/{cfg.steps} loss {losses[-1]:.5f}")
    save_checkpoint(
        out_path,
        net,
        CHECKPOINT_FORMAT,
        cfg.variant,
        {"num_maps": cfg.num_maps, "use_other_mask": cfg.use_other_mask, "steps": cfg.steps},
    )
    return losses
