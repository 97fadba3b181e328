# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 1 backends: image -> at most one left and one right :class:`HandDetection`.

``mediapipe`` (default): MediaPipe's pretrained palm detector + landmark model, run once per frame;
its landmarks ride along in ``HandDetection.keypoints`` so stage 2 needs no second inference. Masks
and energies are approximations drawn from the landmarks (see :mod:`.postprocess`).

``ego2hands`` / ``icnet``: the paper's segmentation network family (:mod:`.model`) with user-given
weights: per-pixel classes give the masks, the energy maps give the boxes (energy > tau,
morphological close with kernel 3, largest blob).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..errors import InputError, ModelLoadError
from ..types import HandDetection, HandSide
from ..image import as_rgb_uint8, too_small
from .postprocess import energy_to_box, keypoint_box, landmark_mask

BACKENDS = ("mediapipe", "ego2hands", "icnet")
CHECKPOINT_FORMAT = "ego2hands_ros.segmentation/1"


@dataclass(frozen=True)
class SegmentationConfig:
    """Defaults of stage 1 (the segmentation node declares its parameters from these)."""

    backend: str = "mediapipe"  # 'mediapipe' | 'ego2hands' | 'icnet'
    weights: "str | None" = (
        None  # network checkpoint (ego2hands/icnet); MediaPipe .task path for mediapipe
    )
    energy_threshold: float = 0.5  # tau of the paper
    morph_kernel: int = 3  # kernel of the morphological step (paper: close, kernel 3)
    morph_op: str = "close"  # 'close' (paper) or 'open' (the public Ego2Hands code)
    min_hand_pixels: int = 64  # energy blobs smaller than this (in network pixels) are dropped
    # MediaPipe
    num_hands: int = 2
    min_detection_confidence: float = 0.5
    min_tracking_confidence: float = 0.5
    image_mirrored: bool = False  # selfie-mirrored input: swap MediaPipe's sides
    # Images without a stamp (IMAGE mode) get landmark passes re-run on the landmark-derived region
    # (MediaPipe's tracking step on the same image, ~1 landmarker run each; see docs/real3d.md);
    # stamped frames (the nodes) track between frames instead and are never refined
    refine_passes: int = 2  # unstamped images: extra landmark passes (0 = MediaPipe as it is)
    # Unstamped images: landmarks averaged with the mirrored image's (tta_flip) and the images
    # turned by +-tta_angle degrees (and, with the flip, the mirrored ones turned); each variant
    # costs one more IMAGE-mode run; see docs/real3d.md. Stamped frames are never augmented
    tta_flip: bool = True  # unstamped images: also run MediaPipe on the mirrored image
    tta_angle: float = 12.0  # unstamped images: also on the image turned by +-this (deg; 0 = no)
    box_margin: float = 0.15  # landmark box grown by this fraction of its longer side
    mask_finger_width: float = 0.22  # landmark-mask capsule width / hand size
    mask_dilate: float = 0.06  # landmark-mask dilation / hand size
    # mediapipe: draw approximate per-hand masks/energies from the landmarks (~3 ms per two-hand
    # frame). Off by default: no default stage reads them; turn on for a 4-channel HRNet or for
    # display
    with_masks: bool = False
    duplicate_side: str = (
        "reassign"  # two hands with one label: 'reassign' the weaker one, or 'drop' it
    )
    # Networks
    input_height: int = 288
    input_width: int = 512
    input_edge: bool = (
        True  # add the Canny edge channel (random-weight networks; a checkpoint decides itself)
    )
    allow_random_weights: bool = False  # benchmarks/tests only: run a network without weights
    num_threads: "int | None" = None  # torch CPU threads (None: leave torch's setting)
    device: str = "cpu"


class Segmenter:
    """Base class: ``seg(image_rgb, stamp_ns=None) -> list[HandDetection]``."""

    name = "base"

    def __init__(self, config: SegmentationConfig) -> None:
        self.config = config

    def __call__(self, image_rgb: np.ndarray, stamp_ns: int | None = None) -> list[HandDetection]:
        img = as_rgb_uint8(image_rgb)
        if too_small(img):
            return []
        return one_per_side(self._detect(img, stamp_ns), self.config.duplicate_side)

    def _detect(self, image: np.ndarray, stamp_ns: int | None) -> list[HandDetection]:
        raise NotImplementedError

    def close(self) -> None:
        """Release resources (MediaPipe graphs)."""


def one_per_side(dets: list[HandDetection], policy: str = "reassign") -> list[HandDetection]:
    """At most one left and one right hand, best score first.

    With ``policy='reassign'`` a second hand of an already taken side moves to the free side (two
    hands in view are, in egocentric use, one left and one right); with 'drop' it is discarded.
    """
    out: dict[HandSide, HandDetection] = {}
    for d in sorted(dets, key=lambda d: -d.score):
        if d.side not in out:
            out[d.side] = d
        elif policy == "reassign" and HandSide(1 - d.side) not in out:
            out[HandSide(1 - d.side)] = replace(d, side=HandSide(1 - d.side))
    return [out[s] for s in (HandSide.LEFT, HandSide.RIGHT) if s in out]


class MediaPipeSegmenter(Segmenter):
    """MediaPipe HandLandmarker: IMAGE mode without stamps, VIDEO (tracking) mode with them."""

    name = "mediapipe"

    def __init__(self, config: SegmentationConfig) -> None:
        super().__init__(config)
        from ..mediapipe_hands import MediaPipeHands, MediaPipeHandsConfig

        self.hands = MediaPipeHands(
            MediaPipeHandsConfig(
                model_path=config.weights,
                num_hands=config.num_hands,
                min_detection_confidence=config.min_detection_confidence,
                min_tracking_confidence=config.min_tracking_confidence,
                image_mirrored=config.image_mirrored,
                refine_passes=config.refine_passes,
                tta_flip=config.tta_flip,
                tta_angle=config.tta_angle,
            )
        )

    def _detect(self, image: np.ndarray, stamp_ns: int | None) -> list[HandDetection]:
        h, w = image.shape[:2]
        c = self.config
        dets = []
        for hand in self.hands.detect(image, stamp_ns):
            kp = hand.keypoints
            box = keypoint_box(kp, w, h, c.box_margin)
            if box[2] - box[0] < 1 or box[3] - box[1] < 1:
                continue  # hand entirely outside the frame
            mask = energy = None
            if c.with_masks:
                mask, energy = landmark_mask(kp, h, w, c.mask_finger_width, c.mask_dilate)
            dets.append(
                HandDetection(
                    side=hand.side,
                    box=box,
                    score=hand.score,
                    mask=mask,
                    energy=energy,
                    keypoints=kp.copy(),
                    keypoint_confidence=np.full(21, hand.score),
                    world_landmarks=hand.world.copy(),
                    landmark_depth=hand.depth.copy(),
                )
            )
        return dets

    def close(self) -> None:
        self.hands.close()


def _preprocess_gray(image: np.ndarray, height: int, width: int, edge: bool) -> np.ndarray:
    """Map (H, W, 3) uint8 RGB to (C, height, width) float32 network input.

    Gray (+ Canny 25/100 edge), (x - 128) / 256.
    """
    import cv2

    small = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
    gray = cv2.cvtColor(small, cv2.COLOR_RGB2GRAY)
    chans = [gray]
    if edge:
        chans.append(cv2.Canny(gray, 25, 100))
    return (np.stack(chans, 0).astype(np.float32) - 128.0) / 256.0


class NetworkSegmenter(Segmenter):
    """The paper's network family (``ego2hands`` CSM layout or ``icnet``)."""

    def __init__(self, config: SegmentationConfig) -> None:
        super().__init__(config)
        import torch

        from .model import build_seg_net
        from ..checkpoints import load_state, read_checkpoint

        if config.num_threads:
            torch.set_num_threads(int(config.num_threads))
        self.name = config.backend
        if config.input_height % 32 or config.input_width % 32:
            raise InputError(
                f"network input size must be multiples of 32, got "
                f"{config.input_height}x{config.input_width}"
            )
        if config.weights:
            state, extra = read_checkpoint(config.weights)
            if extra.get("arch") and extra["arch"] != config.backend:
                raise ModelLoadError(
                    f"{config.weights} is a '{extra['arch']}' checkpoint, but backend is "
                    f"'{config.backend}': set backend='{extra['arch']}'"
                )
            convs = [v for v in state.values() if getattr(v, "ndim", 0) == 4]
            if not convs:
                raise ModelLoadError(f"{config.weights} holds no convolution weights")
            in_ch = int(convs[0].shape[1])
            if in_ch not in (1, 2):
                raise ModelLoadError(
                    f"{config.weights}: first conv takes {in_ch} channels, the segmentation "
                    f"networks take 1 (gray) or 2 (gray + edge)"
                )
            self.net = build_seg_net(config.backend, in_ch)
            load_state(self.net, state, str(config.weights))
        elif config.allow_random_weights:
            self.net = build_seg_net(config.backend, 2 if config.input_edge else 1)
        else:
            raise ModelLoadError(
                f"the '{config.backend}' segmentation backend needs weights: set weights to a "
                f"checkpoint (train one with `ego2hands train segmentation`), or use "
                f"backend='mediapipe' (pretrained, bundled)"
            )
        self.edge = self.net.in_channels == 2
        self.device = torch.device(config.device)
        self.net.to(self.device).eval()

    def infer(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Run the network: class probabilities and energies, (3, h, w) float32 each.

        Both are at the network's resolution.
        """
        import torch

        c = self.config
        x = torch.from_numpy(_preprocess_gray(image, c.input_height, c.input_width, self.edge))[
            None
        ]
        with torch.inference_mode():
            out = self.net(x.to(self.device))[-1]
            prob = torch.softmax(out.logits, 1)[0].cpu().numpy()
            energy = out.energy[0].cpu().numpy()
        return prob, energy

    def _detect(self, image: np.ndarray, stamp_ns: int | None) -> list[HandDetection]:
        import cv2

        from .model import LEFT_CLASS, RIGHT_CLASS

        c = self.config
        h, w = image.shape[:2]
        prob, energy = self.infer(image)
        hn, wn = energy.shape[1:]
        classes = np.argmax(prob, 0)
        sx, sy = w / wn, h / hn
        dets = []
        for side, cls in ((HandSide.LEFT, LEFT_CLASS), (HandSide.RIGHT, RIGHT_CLASS)):
            found = energy_to_box(
                energy[cls], c.energy_threshold, c.morph_kernel, c.morph_op, c.min_hand_pixels
            )
            if found is None:
                continue
            box_n, blob = found
            box = np.array([box_n[0] * sx, box_n[1] * sy, box_n[2] * sx, box_n[3] * sy])
            score = float(energy[cls][blob].mean())
            mask = cv2.resize(
                (classes == cls).astype(np.uint8) * 255, (w, h), interpolation=cv2.INTER_NEAREST
            )
            e_full = cv2.resize(energy[cls], (w, h), interpolation=cv2.INTER_LINEAR)
            dets.append(HandDetection(side=side, box=box, score=score, mask=mask, energy=e_full))
        return dets


_FACTORY: dict[str, Callable[[SegmentationConfig], Segmenter]] = {
    "mediapipe": MediaPipeSegmenter,
    "ego2hands": NetworkSegmenter,
    "icnet": NetworkSegmenter,
}


def create_segmenter(config: SegmentationConfig = SegmentationConfig()) -> Segmenter:
    """Build the stage 1 backend named by ``config.backend``."""
    if config.backend not in _FACTORY:
        raise InputError(
            f"unknown segmentation backend {config.backend!r}: choose one of {list(BACKENDS)}"
        )
    if config.duplicate_side not in ("reassign", "drop"):
        raise InputError(
            f"duplicate_side must be 'reassign' or 'drop', got {config.duplicate_side!r}"
        )
    return _FACTORY[config.backend](config)
