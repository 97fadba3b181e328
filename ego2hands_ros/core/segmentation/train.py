# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Training of the segmentation networks on Ego2Hands-layout data with the paper's composition.

Expected layout (the public Ego2Hands training release):

    <train_dir>/**/<name>.png          RGBA right-hand image, alpha = hand segmentation (> 128)
    <train_dir>/**/<name>_energy.png   grayscale hand energy (0..255, the arm excluded)
    <bg_dir>/**/*.jpg|*.png|*.jpeg     background images (no hands)

Files whose name contains "energy" or "vis" are not hand images. Each sample composes: a primary
right hand + a second right hand flipped horizontally (it becomes the left hand) + a random
background; both hands get a random translation, brightness change and random box blur; the
background a brightness change, a random flip and blur; the hand with more energy goes on top most
of the time; 10% of samples keep one hand only; a hand left with fewer than ``min_hand_pixels``
visible pixels is dropped from the labels. Labels: classes 0 background / 1 left / 2 right,
energies (background, left, right). Input: gray (+ Canny 25/100 edge), (x - 128) / 256, at
``height`` x ``width`` (288 x 512).
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..errors import InputError
from .model import LEFT_CLASS, RIGHT_CLASS

if TYPE_CHECKING:
    import torch

    from .model import SegOutput

IMAGE_EXT = (".png", ".jpg", ".jpeg")


def list_hand_files(train_dir: str | Path) -> list[tuple[Path, Path]]:
    """(hand RGBA png, energy png) pairs under ``train_dir``."""
    root = Path(train_dir)
    if not root.is_dir():
        raise InputError(f"Ego2Hands training folder {root} does not exist")
    pairs = []
    for p in sorted(root.rglob("*.png")):
        if "energy" in p.name or "vis" in p.name:
            continue
        e = p.with_name(p.stem + "_energy.png")
        if e.is_file():
            pairs.append((p, e))
    if not pairs:
        raise InputError(
            f"no <name>.png + <name>_energy.png pairs under {root} (see docs/vision.md for the "
            "layout)"
        )
    return pairs


def list_backgrounds(bg_dir: str | Path) -> list[Path]:
    root = Path(bg_dir)
    files = (
        sorted(p for p in root.rglob("*") if p.suffix.lower() in IMAGE_EXT)
        if root.is_dir()
        else []
    )
    if not files:
        raise InputError(f"no background images (*.jpg, *.png) under {root}")
    return files


def _brightness(
    img: np.ndarray, sel: np.ndarray | None, target: float, rng: random.Random
) -> np.ndarray:
    cur = float(img[sel].mean()) if sel is not None and sel.any() else float(img.mean())
    if cur <= 1e-3:
        return img
    return np.clip(img * ((target + rng.uniform(-10, 10)) / cur), 0, 255)


def _blur(img: np.ndarray, rng: random.Random, rate: float = 0.3) -> np.ndarray:
    import cv2

    if rng.random() < rate:
        k = rng.choice((3, 5, 7, 9, 11))
        img[..., :3] = cv2.blur(img[..., :3], (k, k))
    return img


def _translate(arrs: list[np.ndarray], rng: random.Random, frac: float = 0.25) -> list[np.ndarray]:
    import cv2

    h, w = arrs[0].shape[:2]
    m = np.float32([[1, 0, rng.uniform(-frac, frac) * w], [0, 1, rng.uniform(-frac, frac) * h]])
    return [
        cv2.warpAffine(
            a, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )
        for a in arrs
    ]


@dataclass
class ComposedSample:
    image: np.ndarray  # (H, W, 3) float32 0..255 RGB composite
    classes: np.ndarray  # (H, W) int64 0/1/2
    energy: np.ndarray  # (3, H, W) float32: background, left, right


class Ego2HandsComposer:
    """Random two-hand composites from Ego2Hands-layout data (see the module docstring)."""

    def __init__(
        self,
        train_dir: str | Path,
        bg_dir: str | Path,
        height: int = 288,
        width: int = 512,
        seed: int = 0,
        min_hand_pixels: int = 5000,
    ) -> None:
        self.hands = list_hand_files(train_dir)
        self.bgs = list_backgrounds(bg_dir)
        self.h, self.w = height, width
        self.rng = random.Random(seed)
        self.min_px = min_hand_pixels * (height * width) / (288 * 512)

    def _hand(self, flip: bool, brightness: float):
        import cv2

        img_p, e_p = self.hands[self.rng.randrange(len(self.hands))]
        rgba = cv2.imread(str(img_p), cv2.IMREAD_UNCHANGED)
        energy = cv2.imread(str(e_p), cv2.IMREAD_GRAYSCALE)
        if rgba is None or rgba.ndim != 3 or rgba.shape[2] != 4 or energy is None:
            raise InputError(
                f"{img_p} must be an RGBA png with an alpha mask and {e_p} a grayscale energy png"
            )
        rgba = cv2.resize(cv2.cvtColor(rgba, cv2.COLOR_BGRA2RGBA), (self.w, self.h)).astype(
            np.float32
        )
        energy = cv2.resize(energy, (self.w, self.h)).astype(np.float32) / 255.0
        if flip:
            rgba, energy = rgba[:, ::-1].copy(), energy[:, ::-1].copy()
        rgba, energy = _translate([rgba, energy], self.rng)
        seg = rgba[..., 3] > 128
        rgba[..., :3] = _brightness(rgba[..., :3], seg, brightness, self.rng)
        return _blur(rgba, self.rng), seg, energy

    def _background(self) -> np.ndarray:
        import cv2

        for _ in range(10):
            bg = cv2.imread(str(self.bgs[self.rng.randrange(len(self.bgs))]), cv2.IMREAD_COLOR)
            if bg is not None:
                break
        else:
            raise InputError("could not read any background image")
        bg = cv2.resize(cv2.cvtColor(bg, cv2.COLOR_BGR2RGB), (self.w, self.h)).astype(np.float32)
        bg = _brightness(bg, None, self.rng.uniform(35, 220), self.rng)
        if self.rng.random() < 0.5:
            bg = bg[:, ::-1].copy()
        return _blur(bg, self.rng)

    def sample(self) -> ComposedSample:
        b = self.rng.uniform(15, 240)
        left = self._hand(True, b)  # a right hand, flipped: the secondary (left) hand
        right = self._hand(False, b)
        mode = self.rng.randrange(10)
        use = {LEFT_CLASS: mode != 8, RIGHT_CLASS: mode != 9}
        order = (
            [LEFT_CLASS, RIGHT_CLASS]
            if left[2].sum() > right[2].sum()
            else [RIGHT_CLASS, LEFT_CLASS]
        )
        hands = {LEFT_CLASS: left, RIGHT_CLASS: right}
        img = self._background()
        classes = np.zeros((self.h, self.w), np.int64)
        energy = np.zeros((3, self.h, self.w), np.float32)
        for cls in order[::-1]:  # bottom hand first, top hand last
            if not use[cls]:
                continue
            rgba, seg, e = hands[cls]
            a = rgba[..., 3:4] / 255.0
            img = a * rgba[..., :3] + (1 - a) * img
            classes[seg] = cls
            energy[cls] = e
        for cls in (LEFT_CLASS, RIGHT_CLASS):
            if (classes == cls).sum() < self.min_px:
                classes[classes == cls] = 0
                energy[cls] = 0.0
        energy[0] = 1.0 - np.maximum(energy[1], energy[2])
        return ComposedSample(img.astype(np.float32), classes, energy)


def to_input(image: np.ndarray, edge: bool) -> np.ndarray:
    """Map (H, W, 3) float 0..255 RGB to (C, H, W) float32 network input.

    Gray + edge, (x - 128) / 256.
    """
    import cv2

    gray = cv2.cvtColor(np.clip(image, 0, 255).astype(np.uint8), cv2.COLOR_RGB2GRAY)
    chans = [gray] + ([cv2.Canny(gray, 25, 100)] if edge else [])
    return (np.stack(chans, 0).astype(np.float32) - 128.0) / 256.0


def seg_loss(
    outputs: list[SegOutput], classes: torch.Tensor, energy: torch.Tensor
) -> torch.Tensor:
    """Cross-entropy on classes + MSE on energies, every stage at its own resolution.

    The targets are resized to each stage.

    Args: outputs: list of SegOutput; classes (B, H, W) int64; energy (B, 3, H, W) float.
    """
    import torch.nn.functional as F

    total = 0.0
    for o in outputs:
        size = o.logits.shape[-2:]
        cls = F.interpolate(classes[:, None].float(), size=size, mode="nearest")[:, 0].long()
        e = F.interpolate(energy, size=size, mode="bilinear", align_corners=False)
        total = total + F.cross_entropy(o.logits, cls) + F.mse_loss(o.energy, e)
    return total


@dataclass(frozen=True)
class SegTrainConfig:
    arch: str = "ego2hands"
    height: int = 288
    width: int = 512
    edge: bool = True
    batch_size: int = 4
    steps: int = 1000
    lr: float = 1e-4
    lr_step: int = 10000  # halve the rate every lr_step steps
    seed: int = 0
    num_threads: int = 2


def train_segmentation(
    train_dir: str | Path,
    bg_dir: str | Path,
    out_path: str | Path,
    cfg: SegTrainConfig = SegTrainConfig(),
    log: Callable[[str], None] = print,
) -> list[float]:
    """Train and save a checkpoint. Returns the per-step losses."""
    import torch

    from .backend import CHECKPOINT_FORMAT
    from .model import build_seg_net
    from ..checkpoints import save_checkpoint

    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.num_threads)
    comp = Ego2HandsComposer(train_dir, bg_dir, cfg.height, cfg.width, cfg.seed)
    net = build_seg_net(cfg.arch, 2 if cfg.edge else 1).train()
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.StepLR(opt, cfg.lr_step, 0.5)
    losses = []
    for step in range(cfg.steps):
        samples = [comp.sample() for _ in range(cfg.batch_size)]
        x = torch.from_numpy(np.stack([to_input(s.image, cfg.edge) for s in samples]))
        cls = torch.from_numpy(np.stack([s.classes for s in samples]))
        en = torch.from_numpy(np.stack([s.energy for s in samples]))
        loss = seg_loss(net(x), cls, en)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        losses.append(loss.item())
        if log and (step % 50 == 0 or step == cfg.steps - 1):
            log(f"step {step + 1}/{cfg.steps} loss {losses[-1]:.4f}")
    save_checkpoint(
        out_path,
        net,
        CHECKPOINT_FORMAT,
        cfg.arch,
        {"height": cfg.height, "width": cfg.width, "edge": cfg.edge, "steps": cfg.steps},
    )
    return losses
