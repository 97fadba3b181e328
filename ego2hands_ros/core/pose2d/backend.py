# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Stage 2 backends: (image, detections) -> one :class:`HandPose2D` per usable detection.

``mediapipe`` (default): the landmarks stage 1 already found (``HandDetection.keypoints``; no
second inference), or, for a detection without them, MediaPipe run on a crop around its box.
Heatmaps are rendered from the keypoints (Gaussian, sigma 2) in the 56x56 hand crop.

``hrnet``: HRNet (timm) on 224x224 crops, left hands mirrored, optional 4th channel with the other
hand's mask, sub-pixel decoding of the 56x56 maps. Runs only with user weights (none are public
here).

In both, the heatmap crop is the square ``crop_scale`` x the box's longer side around its centre,
in the right-hand view (left hands mirrored); ``crop_to_image`` maps heatmap (u, v, 1) to image
pixels. Detections with a NaN/empty box, or a box that lies outside the image, are skipped (no pose
for them).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..errors import InputError, ModelLoadError
from ..geometry.crop import heatmap_crop, square_crop_transform
from ..geometry.heatmaps import HEATMAP_SIZE, decode_heatmaps, render_heatmaps
from ..image import as_rgb_uint8, box_is_usable, too_small
from ..types import HandDetection, HandPose2D, HandSide

BACKENDS = ("mediapipe", "hrnet")
CHECKPOINT_FORMAT = "ego2hands_ros.pose2d/1"
INPUT_SIZE = 224


@dataclass(frozen=True)
class Pose2DConfig:
    """Defaults of stage 2 (the pose2d node declares its parameters from these)."""

    backend: str = "mediapipe"  # 'mediapipe' | 'hrnet'
    weights: "str | None" = None  # hrnet checkpoint; MediaPipe .task path for mediapipe
    crop_scale: float = 1.25  # crop side / longer box side
    heatmap_sigma: float = 2.0  # rendered heatmaps (mediapipe), training targets (hrnet)
    # MediaPipe fallback for detections without landmarks
    fallback_crop_scale: float = 2.0
    fallback_crop_size: int = 256
    min_detection_confidence: float = 0.3
    # HRNet
    variant: str = "hrnet_w32"  # timm name; hrnet_w18_small for quick tests
    use_other_mask: "bool | None" = None  # None: as the checkpoint (4 input channels -> True)
    num_maps: int = 22  # random-weight networks only (a checkpoint decides itself)
    allow_random_weights: bool = False  # benchmarks/tests only
    num_threads: "int | None" = None
    device: str = "cpu"


class PoseEstimator:
    """Base: ``pose(image_rgb, dets) -> list[HandPose2D]`` (order of the usable detections)."""

    name = "base"
    #: mediapipe backend: False leaves ``HandPose2D.heatmaps`` None instead of rendering the maps
    #: from the keypoints (pose2d_node: when it does not publish them, no stage reads them)
    render_heatmaps: bool = True

    def __init__(self, config: Pose2DConfig) -> None:
        self.config = config

    def __call__(self, image_rgb: np.ndarray, dets: Sequence[HandDetection]) -> list[HandPose2D]:
        img = as_rgb_uint8(image_rgb)
        if too_small(img) or not dets:
            return []
        h, w = img.shape[:2]
        usable = [d for d in dets if box_is_usable(d.box, w, h)]
        return self._estimate(img, usable, list(dets)) if usable else []

    def _estimate(
        self, image: np.ndarray, dets: list[HandDetection], all_dets: list[HandDetection]
    ) -> list[HandPose2D]:
        raise NotImplementedError

    def close(self) -> None:
        """Release resources."""


class MediaPipePose(PoseEstimator):
    name = "mediapipe"

    def __init__(self, config: Pose2DConfig) -> None:
        super().__init__(config)
        self._hands = None

    def _landmarker(self):
        if self._hands is None:
            from ..mediapipe_hands import MediaPipeHands, MediaPipeHandsConfig

            self._hands = MediaPipeHands(
                MediaPipeHandsConfig(
                    model_path=self.config.weights,
                    num_hands=2,
                    min_detection_confidence=self.config.min_detection_confidence,
                )
            )
        return self._hands

    def _landmarks_in_crop(
        self, image: np.ndarray, det: HandDetection
    ) -> tuple[np.ndarray, float, np.ndarray, np.ndarray] | None:
        c = self.config
        ct = square_crop_transform(det.box, c.fallback_crop_size, scale=c.fallback_crop_scale)
        hands = self._landmarker().detect(ct.warp(image))
        if not hands:
            return None
        centre = c.fallback_crop_size / 2.0
        best = min(
            hands,
            key=lambda hd: (
                hd.side != det.side,
                float(np.linalg.norm(hd.keypoints.mean(0) - centre)),
            ),
        )
        # the relative depth is in crop pixels: the crop's scale takes it to image pixels
        px = float(np.sqrt(abs(np.linalg.det(ct.crop_to_image[:, :2]))))
        return ct.to_image(best.keypoints), best.score, best.world, best.depth * px

    def _estimate(self, image, dets, all_dets):
        c = self.config
        out = []
        for d in dets:
            if (
                d.keypoints is not None
                and np.asarray(d.keypoints).shape == (21, 2)
                and np.all(np.isfinite(d.keypoints))
            ):
                kp = np.asarray(d.keypoints, float)
                conf = np.asarray(
                    (
                        d.keypoint_confidence
                        if d.keypoint_confidence is not None
                        else np.full(21, d.score)
                    ),
                    float,
                )
                score = float(d.score)
                world, depth = d.world_landmarks, d.landmark_depth
            else:
                found = self._landmarks_in_crop(image, d)
                if found is None:
                    continue
                kp, score, world, depth = found
                conf = np.full(21, score)
            ct = heatmap_crop(d.box, d.side, c.crop_scale)
            maps = (
                render_heatmaps(ct.to_crop(kp), HEATMAP_SIZE, c.heatmap_sigma)
                if self.render_heatmaps
                else None
            )
            out.append(
                HandPose2D(
                    side=d.side,
                    keypoints=kp,
                    confidence=conf,
                    heatmaps=maps,
                    crop_to_image=ct.crop_to_image,
                    score=score,
                    world_landmarks=world,
                    landmark_depth=depth,
                )
            )
        return out

    def close(self) -> None:
        if self._hands is not None:
            self._hands.close()


def normalise_crop(crop: np.ndarray) -> np.ndarray:
    """Map (224, 224, 3) uint8 RGB to (3, 224, 224) float32, (x - 128) / 256.

    This is the authors' input contract.
    """
    return (crop.astype(np.float32).transpose(2, 0, 1) - 128.0) / 256.0


class HRNetPose(PoseEstimator):
    name = "hrnet"

    def __init__(self, config: Pose2DConfig) -> None:
        super().__init__(config)
        import torch

        from ..checkpoints import load_state, read_checkpoint
        from .model import UNUSED_FUSE, HRNetHeatmap, infer_layout, to_project_keys

        if config.num_threads:
            torch.set_num_threads(int(config.num_threads))
        variant = config.variant
        if config.weights:
            state, extra = read_checkpoint(config.weights)
            state = to_project_keys(state)
            in_ch, maps = infer_layout(state)
            variant = extra.get("arch") or variant
            if config.use_other_mask is not None and config.use_other_mask != (in_ch == 4):
                raise ModelLoadError(
                    f"{config.weights} takes {in_ch} input channels but use_other_mask="
                    f"{config.use_other_mask}: set use_other_mask={in_ch == 4} or leave it unset"
                )
            self.net = HRNetHeatmap(variant, in_ch, maps)
            load_state(self.net, state, str(config.weights), allow_missing=UNUSED_FUSE)
        elif config.allow_random_weights:
            use_mask = True if config.use_other_mask is None else config.use_other_mask
            self.net = HRNetHeatmap(variant, 4 if use_mask else 3, config.num_maps)
        else:
            raise ModelLoadError(
                "the 'hrnet' 2D pose backend needs weights (no pretrained ones ship with the "
                "project): set weights to a checkpoint (the authors' 22-map layout or one from "
                "`ego2hands train pose2d`), or use backend='mediapipe'"
            )
        self.device = torch.device(config.device)
        self.net.to(self.device).eval()

    @property
    def uses_mask(self) -> bool:
        return self.net.in_channels == 4

    def _estimate(self, image, dets, all_dets):
        import torch

        c = self.config
        h, w = image.shape[:2]
        batch, crops = [], []
        for d in dets:
            ct = square_crop_transform(
                d.box, INPUT_SIZE, scale=c.crop_scale, mirror=d.side == HandSide.LEFT
            )
            x = normalise_crop(ct.warp(image))
            if self.uses_mask:
                other = [
                    o
                    for o in all_dets
                    if o is not d
                    and o.side != d.side
                    and o.mask is not None
                    and np.asarray(o.mask).shape == (h, w)
                ]
                m = (
                    ct.warp(np.asarray(other[0].mask, np.uint8))
                    if other
                    else np.zeros((INPUT_SIZE,) * 2, np.uint8)
                )
                x = np.concatenate([x, (m > 127).astype(np.float32)[None]], 0)
            batch.append(x)
            crops.append(ct.rescaled(HEATMAP_SIZE))
        with torch.inference_mode():
            maps = self.net(torch.from_numpy(np.stack(batch)).to(self.device)).cpu().numpy()
        if maps.shape[1] == 22:
            maps = maps[:, 1:]  # drop the background map
        with np.errstate(divide="ignore", invalid="ignore"):  # flat maps of untrained nets
            uv, peak = decode_heatmaps(maps)
        out = []
        for d, ct, m, u, p in zip(dets, crops, maps, uv, peak):
            conf = np.clip(p, 0.0, 1.0)
            out.append(
                HandPose2D(
                    side=d.side,
                    keypoints=ct.to_image(u),
                    confidence=conf,
                    heatmaps=m.astype(np.float32),
                    crop_to_image=ct.crop_to_image,
                    score=float(conf.mean()),
                )
            )
        return out


_FACTORY: dict[str, Callable[[Pose2DConfig], PoseEstimator]] = {
    "mediapipe": MediaPipePose,
    "hrnet": HRNetPose,
}


def create_pose_estimator(config: Pose2DConfig = Pose2DConfig()) -> PoseEstimator:
    """Build the stage 2 backend named by ``config.backend``."""
    if config.backend not in _FACTORY:
        raise InputError(
            f"unknown 2D pose backend {config.backend!r}: choose one of {list(BACKENDS)}"
        )
    if not config.crop_scale > 0:
        raise InputError(f"crop_scale must be positive, got {config.crop_scale}")
    return _FACTORY[config.backend](config)
