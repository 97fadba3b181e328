# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Backgrounds for synthetic hand images: procedural textures (always available) and photos.

Procedural kinds (all seeded by a ``numpy.random.Generator``):

* ``gradient``: two to four colour stops along a random direction;
* ``noise``: multi-octave value noise (random grids upsampled bicubically), coloured between two
  tones;
* ``stripes``: blurred stripes / checks at a random angle (desks, tiles, fabric);
* ``blobs``: soft ellipses over a gradient (a cluttered room out of focus);
* ``flat``: a few flat colour regions with crisp edges (posterised noise). It compresses about ten
  times better than the others in zstd-compressed bags, so the committed sample bag uses it.

``photo`` uses frames of image/video files given at run time (e.g. ``../shared/footage``, whose
media must not be committed except as its README allows), randomly cropped, scaled and flipped.

Colours avoid the skin hue band at skin-like saturation more often than not (``skin_avoid``), so
that the hands stay visible, as they usually are in real footage.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError

PROCEDURAL_KINDS: tuple[str, ...] = ("gradient", "noise", "stripes", "blobs", "flat")
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".webp")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm")


def random_colour(rng: np.random.Generator, skin_avoid: float = 0.7) -> np.ndarray:
    """Draw a (3,) float RGB 0-255 colour; ``skin_avoid`` is the chance of avoiding skin hues.

    The skin band is the orange hues.
    """
    for _ in range(10):
        h = rng.uniform(0, 180)
        s = rng.uniform(0, 255) ** 1.0
        v = rng.uniform(25, 245)
        skin_like = (h < 25 or h > 170) and 40 < s < 200
        if not skin_like or rng.random() > skin_avoid:
            break
    hsv = np.array([[[h, s, v]]], np.uint8)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0].astype(np.float32)


def _grid_noise(rng: np.random.Generator, h: int, w: int, cells: int) -> np.ndarray:
    g = rng.random((cells + 1, max(2, int(round((cells + 1) * w / h)))), dtype=np.float32)
    return cv2.resize(g, (w, h), interpolation=cv2.INTER_CUBIC)


def value_noise(
    rng: np.random.Generator,
    h: int,
    w: int,
    octaves: int = 4,
    base_cells: int = 3,
    persistence: float = 0.5,
) -> np.ndarray:
    """(h, w) float32 noise in [0, 1]."""
    out = np.zeros((h, w), np.float32)
    amp, total = 1.0, 0.0
    for o in range(octaves):
        out += amp * _grid_noise(rng, h, w, base_cells * 2**o)
        total += amp
        amp *= persistence
    out /= total
    lo, hi = float(out.min()), float(out.max())
    return (out - lo) / max(hi - lo, 1e-6)


def _mix(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    return a[None, None] * (1.0 - t[..., None]) + b[None, None] * t[..., None]


def _coords(h: int, w: int, angle: float) -> np.ndarray:
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    return (x * np.cos(angle) + y * np.sin(angle)) / max(h, w)


def procedural_background(
    rng: np.random.Generator, height: int, width: int, kind: str | None = None
) -> np.ndarray:
    """(H, W, 3) uint8 RGB procedural background of ``kind`` (random kind when None)."""
    if kind is None:
        kind = PROCEDURAL_KINDS[int(rng.integers(len(PROCEDURAL_KINDS)))]
    if kind not in PROCEDURAL_KINDS:
        raise InputError(f"unknown background kind {kind!r}: expected one of {PROCEDURAL_KINDS}")
    h, w = int(height), int(width)
    if kind == "gradient":
        t = _coords(h, w, rng.uniform(0, 2 * np.pi))
        t = (t - t.min()) / max(float(t.max() - t.min()), 1e-6)
        n = int(rng.integers(2, 5))
        stops = [random_colour(rng) for _ in range(n)]
        img = np.zeros((h, w, 3), np.float32)
        seg = np.minimum((t * (n - 1)).astype(int), n - 2)
        local = t * (n - 1) - seg
        for i in range(n - 1):
            m = seg == i
            img[m] = stops[i] * (1 - local[m, None]) + stops[i + 1] * local[m, None]
    elif kind == "noise":
        t = value_noise(
            rng, h, w, octaves=int(rng.integers(2, 6)), base_cells=int(rng.integers(2, 6))
        )
        img = _mix(random_colour(rng), random_colour(rng), t)
    elif kind == "stripes":
        period = rng.uniform(0.03, 0.2)
        t = _coords(h, w, rng.uniform(0, np.pi))
        s = (np.sin(2 * np.pi * t / period) > rng.uniform(-0.5, 0.5)).astype(np.float32)
        if rng.random() < 0.4:
            t2 = _coords(h, w, rng.uniform(0, np.pi))
            s = np.abs(s - (np.sin(2 * np.pi * t2 / period) > 0).astype(np.float32))
        s = cv2.GaussianBlur(s, (0, 0), rng.uniform(0.5, 4.0))
        img = _mix(random_colour(rng), random_colour(rng), s)
    elif kind == "blobs":
        t = _coords(h, w, rng.uniform(0, 2 * np.pi))
        t = (t - t.min()) / max(float(t.max() - t.min()), 1e-6)
        img = _mix(random_colour(rng), random_colour(rng), t)
        for _ in range(int(rng.integers(4, 14))):
            layer = np.zeros((h, w), np.float32)
            c = (int(rng.uniform(0, w)), int(rng.uniform(0, h)))
            ax = (int(rng.uniform(0.03, 0.3) * w), int(rng.uniform(0.03, 0.3) * h))
            cv2.ellipse(layer, c, ax, rng.uniform(0, 180), 0, 360, 1.0, -1)
            layer = cv2.GaussianBlur(layer, (0, 0), rng.uniform(2, 15))
            col = random_colour(rng)
            img = img * (1 - layer[..., None]) + col[None, None] * layer[..., None]
    else:  # flat
        t = value_noise(rng, h, w, octaves=2, base_cells=int(rng.integers(2, 4)))
        levels = int(rng.integers(3, 6))
        q = np.minimum((t * levels).astype(int), levels - 1)
        cols = np.stack([random_colour(rng) for _ in range(levels)])
        img = cols[q]
    return np.clip(img, 0, 255).astype(np.uint8)


@dataclass
class PhotoSource:
    """Image and video files to draw background photos from (read lazily, few frames per video)."""

    paths: list[Path]
    frames_per_video: int = 8

    @classmethod
    def from_dir(cls, root: str | Path) -> PhotoSource:
        root = Path(root)
        if not root.is_dir():
            raise InputError(f"background folder {root} does not exist")
        files = sorted(
            p for p in root.rglob("*") if p.suffix.lower() in IMAGE_SUFFIXES + VIDEO_SUFFIXES
        )
        if not files:
            raise InputError(f"no images or videos under {root} to use as backgrounds")
        return cls(files)

    def sample(self, rng: np.random.Generator, height: int, width: int) -> np.ndarray:
        """Return (H, W, 3) uint8 RGB: a random crop of a random photo/frame, resized to fit."""
        for _ in range(5):
            p = self.paths[int(rng.integers(len(self.paths)))]
            img = self._read(p, rng)
            if img is not None:
                break
        else:
            raise InputError(f"could not read any background photo from {len(self.paths)} files")
        ih, iw = img.shape[:2]
        scale = rng.uniform(0.6, 1.0)
        ch = int(min(ih, iw * height / width) * scale)
        cw = int(ch * width / height)
        y0 = int(rng.integers(0, max(ih - ch, 0) + 1))
        x0 = int(rng.integers(0, max(iw - cw, 0) + 1))
        crop = img[y0 : y0 + ch, x0 : x0 + cw]
        out = cv2.resize(crop, (width, height), interpolation=cv2.INTER_AREA)
        if rng.random() < 0.5:
            out = out[:, ::-1]
        return np.ascontiguousarray(out)

    def _read(self, path: Path, rng: np.random.Generator) -> np.ndarray | None:
        if path.suffix.lower() in IMAGE_SUFFIXES:
            bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        else:
            cap = cv2.VideoCapture(str(path))
            n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
            if n > 0:
                cap.set(cv2.CAP_PROP_POS_FRAMES, int(rng.integers(n)))
            ok, bgr = cap.read()
            cap.release()
            if not ok:
                bgr = None
        if bgr is None or bgr.size == 0:
            return None
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def random_background(
    rng: np.random.Generator,
    height: int,
    width: int,
    kinds: tuple[str, ...] | None = None,
    photos: PhotoSource | None = None,
    photo_prob: float = 0.4,
) -> np.ndarray:
    """Draw a background of one of ``kinds`` (default: procedural) or a photo (``photo_prob``)."""
    if photos is not None and rng.random() < photo_prob:
        return photos.sample(rng, height, width)
    kinds = kinds or PROCEDURAL_KINDS
    return procedural_background(rng, height, width, kinds[int(rng.integers(len(kinds)))])
