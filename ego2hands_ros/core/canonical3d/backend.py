# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Inference API of stage 3: 2D keypoints / heatmaps of a hand crop -> 3D canonical joints.

Inputs are in the 56x56 heatmap pixels of the hand crop. By default they are taken as *unmirrored*
(the real image geometry): left hands are mirrored about the crop centre here (u -> 56 - u,
:func:`~ego2hands_ros.core.geometry.heatmaps.mirror_u`), run through the right-hand network, and
the x of the result negated back, so the returned joints are the real hand's geometry. Pass
``mirrored=True`` when a left hand's inputs are already in the right-hand view (e.g.
``HandPose2D.heatmaps`` from a crop made with ``square_crop_transform(mirror=True)``); then only
the output is un-mirrored.

``ray`` (B, 3) is the viewing ray through the crop centre in the (real, unmirrored) camera frame,
e.g. ``CameraIntrinsics.rays(crop_centres(HandPose2D.crop_to_image))``. The network regresses the
pose in the crop's viewing frame; the ray rotates it to camera axes. Without a ray the crop is
taken as centred on the optical axis (exact for a centred hand, off by the ray angle otherwise).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..camera import ray_rotation
from ..errors import InputError
from ..geometry.heatmaps import (
    CANONICAL_SIGMA,
    HEATMAP_SIZE,
    decode_heatmaps,
    heatmaps_from_keypoints,
    mirror_u,
)
from ..joints import NUM_KEYPOINTS
from .model import Canonical3DNet, normalise_canonical
from .weights import VIEWS, load_weights, resolve_weights_path
from .world import SOURCES

#: What stage 3 can be fed (Canonical3DConfig.input).
INPUTS = ("keypoints", "heatmaps")


@dataclass(frozen=True)
class Canonical3DConfig:
    """Defaults of stage 3 (the node declares its parameters from these).

    weights: .pt file (a bare name such as canonical3d_ego_realnoise.pt picks a committed file);
        None -> the committed default of ``view``.
    view: 'ego' (head-mounted camera) or 'third' (any orientation). device: torch device string.
    min_confidence: keypoints at or below this confidence (or heatmap peak) are treated as missing.
    num_threads: torch intra-op threads to use (None: leave torch's setting). source: 'network'
    (the paper's network on re-rendered 2D heatmaps), 'mediapipe' (MediaPipe's
        world landmarks, normalised; hands without them fall back to the network) or 'fused'
        (per-joint blend of both); see :mod:`.world` and docs/canonical3d.md for the measurement
        behind the default.
    """

    weights: "str | None" = None
    view: str = "ego"
    device: str = "cpu"
    min_confidence: float = 0.05
    num_threads: "int | None" = None
    fuse: bool = (
        # fold BatchNorm into the convolutions and use channels-last (about 1.7x faster on CPU)
        True
    )
    # run the (fused) network as a frozen TorchScript trace: the same outputs (checked when it is
    # built), about 2x faster at batch 1 on one thread (no per-module Python calls, weights packed
    # once); falls back to the eager network if tracing fails
    freeze: bool = True
    # What the network is fed: 'keypoints' (stage 2's keypoints re-rendered, the default: measured
    # as accurate as decoding the published heatmaps, see docs/canonical3d.md) or 'heatmaps'
    # (decode the heatmaps of hands/poses2d, which pose2d_node then must publish: publish_heatmaps
    # true). The name shadows the builtin only inside the class body; it is the public parameter.
    input: str = "keypoints"  # noqa: A003
    source: str = (
        "mediapipe"  # 'network', 'mediapipe' (MediaPipe world landmarks) or 'fused' (blend)
    )
    world_ray: bool = (
        True  # rotate MediaPipe's world landmarks from the crop's viewing frame (crop ray)
    )
    # 'mediapipe' and 'fused': weight of the image landmarks' relative depth (HandPose2D /
    # HandKeypoints2D landmark_depth) in each joint's depth, against the world landmarks' (0: the
    # world landmarks alone). Needs K; hands without the depth keep the world landmarks' own.
    # Measured on ge2019_dev (docs/real3d.md, "Two MediaPipe depths"): ManoFit root-relative error
    # 13.55 (0) -> 13.21 (0.25) -> 13.15 mm (0.5), camera-space 19.98 -> 19.94 -> 20.38 mm; on
    # HoloAssist video 0.5 made gopro's tracks jitter more (5.9 -> 8.0 mm), 0.25 none of them.
    image_depth_weight: float = 0.25

    def __post_init__(self) -> None:
        if not 0.0 <= float(self.image_depth_weight) <= 1.0:
            raise InputError(
                f"image_depth_weight must be in [0, 1], got {self.image_depth_weight}"
            )


def fuse_for_inference(net: Canonical3DNet) -> Canonical3DNet:
    """Return a copy of ``net`` (eval mode) with every BatchNorm folded into its convolution.

    The copy uses channels-last memory format; its outputs are numerically the same (to ~1e-6).
    """
    import copy

    from torch.nn.utils.fusion import fuse_conv_bn_eval

    f = copy.deepcopy(net).eval()
    f.conv1, f.bn1 = fuse_conv_bn_eval(f.conv1, f.bn1), torch.nn.Identity()
    for layer in (f.layer1, f.layer2, f.layer3, f.layer4):
        for b in layer:
            b.conv1, b.bn1 = fuse_conv_bn_eval(b.conv1, b.bn1), torch.nn.Identity()
            b.conv2, b.bn2 = fuse_conv_bn_eval(b.conv2, b.bn2), torch.nn.Identity()
            if b.downsample is not None:
                b.downsample = torch.nn.Sequential(
                    fuse_conv_bn_eval(b.downsample[0], b.downsample[1])
                )
    return f.to(memory_format=torch.channels_last)


def freeze_for_inference(
    net: torch.nn.Module, device: torch.device, channels_last: bool, in_channels: int
) -> tuple[torch.nn.Module, bool]:
    """Return (module, frozen): ``net`` traced and frozen when the trace matches, else ``net``.

    The trace is made on a (1, C, 56, 56) input and frozen with ``torch.jit.freeze``; it is used
    when it gives the eager outputs (to 1e-5) on batches 1 and 3, else ``net`` itself and False
    come back. TorchScript is deprecated in favour of ``torch.compile``, which needs a C++
    toolchain and a long first call: the trace is kept while it works.
    """
    import warnings

    fmt = torch.channels_last if channels_last else torch.contiguous_format
    gen = torch.Generator().manual_seed(0)
    probe = [
        torch.rand(b, in_channels, HEATMAP_SIZE, HEATMAP_SIZE, generator=gen)
        .to(device)
        .contiguous(memory_format=fmt)
        for b in (1, 3)
    ]
    try:
        with warnings.catch_warnings(), torch.inference_mode():
            warnings.simplefilter("ignore")  # the deprecation notice of torch.jit
            traced = torch.jit.trace(net.eval(), probe[0], check_trace=False)  # checked below
            frozen = torch.jit.freeze(traced.eval())
            same = all(torch.allclose(frozen(x), net(x), rtol=1e-4, atol=1e-5) for x in probe)
    except Exception:  # any tracing trouble: the eager network is always right
        return net, False
    return (frozen, True) if same else (net, False)


def _as_bool(is_left, b: int) -> np.ndarray:
    if is_left is None:
        return np.zeros(b, bool)
    arr = np.asarray(is_left, bool).reshape(-1)
    if arr.size == 1 and b != 1:
        arr = np.repeat(arr, b)
    if arr.shape != (b,):
        raise InputError(f"is_left must have shape ({b},), got {np.asarray(is_left).shape}")
    return arr


class Canonical3DEstimator:
    """Loads the network once; thread-compatible for sequential calls."""

    def __init__(
        self, config: Canonical3DConfig = Canonical3DConfig(), net: Canonical3DNet | None = None
    ) -> None:
        if config.view not in VIEWS:
            raise InputError(f"unknown view {config.view!r}: expected one of {VIEWS}")
        if config.input not in INPUTS:
            raise InputError(f"unknown input {config.input!r}: expected one of {INPUTS}")
        if config.source not in SOURCES:
            raise InputError(f"unknown source {config.source!r}: expected one of {SOURCES}")
        self.config = config
        if config.num_threads:
            torch.set_num_threads(int(config.num_threads))
        self.device = torch.device(config.device)
        if net is None:
            path = resolve_weights_path(config.weights, config.view)
            net, info = load_weights(path)
            self.weights_path: "Path | None" = path
            self.info = info
        else:
            self.weights_path, self.info = None, {
                "format": "in-memory",
                "view": config.view,
                "meta": {},
            }
        #: the loaded network (project key layout); ``net`` is what inference runs (fused when
        # config.fuse)
        self.model = net.to(self.device).eval()
        self.net = fuse_for_inference(self.model) if config.fuse else self.model
        #: whether ``net`` is the frozen TorchScript trace (config.freeze and the trace worked)
        self.frozen = False
        if config.freeze:
            self.net, self.frozen = freeze_for_inference(
                self.net, self.device, config.fuse, self.model.config.in_channels
            )

    @torch.inference_mode()
    def _run(self, maps: torch.Tensor, is_left: np.ndarray, ray: np.ndarray | None) -> np.ndarray:
        x = maps.to(self.device).contiguous(memory_format=torch.channels_last)
        out = normalise_canonical(self.net(x).float()).cpu()
        if ray is not None:
            r = np.array(ray, dtype=np.float64, copy=True).reshape(-1, 3)
            if r.shape[0] != out.shape[0] or not np.all(np.isfinite(r)) or np.any(r[:, 2] <= 0):
                raise InputError(
                    f"ray must be (B, 3) finite with z > 0 for B={out.shape[0]}, got "
                    f"{np.asarray(ray).shape}"
                )
            r[is_left, 0] *= -1.0  # the ray of the mirrored (right-hand) view
            out = out @ ray_rotation(torch.as_tensor(r, dtype=torch.float32)).transpose(1, 2)
        out = out.numpy()
        out[is_left, :, 0] *= -1.0
        return out.astype(np.float32)

    def predict_from_keypoints(
        self,
        uv56: np.ndarray,
        confidence: np.ndarray | None = None,
        is_left: np.ndarray | None = None,
        mirrored: bool = False,
        ray: np.ndarray | None = None,
    ) -> np.ndarray:
        """Predict (B, 21, 3) float32 canonical joints (camera-aligned axes) from 2D keypoints.

        Input: (B, 21, 2) heatmap-pixel keypoints, with optional (B, 21) confidence and (B, 3)
        crop-centre rays.
        """
        uv = np.array(uv56, dtype=np.float32, copy=True)
        if uv.ndim == 2:
            uv = uv[None]
        if uv.ndim != 3 or uv.shape[1:] != (NUM_KEYPOINTS, 2):
            raise InputError(f"keypoints must have shape (B, 21, 2), got {np.asarray(uv56).shape}")
        left = _as_bool(is_left, uv.shape[0])
        if not mirrored:
            uv[left, :, 0] = mirror_u(uv[left, :, 0])
        conf = None
        if confidence is not None:
            conf = np.asarray(confidence, np.float32).reshape(uv.shape[0], -1)
        maps = heatmaps_from_keypoints(
            uv, conf, HEATMAP_SIZE, CANONICAL_SIGMA, self.config.min_confidence
        )
        return self._run(maps, left, ray)

    def predict_from_heatmaps(
        self,
        heatmaps: np.ndarray,
        is_left: np.ndarray | None = None,
        mirrored: bool = False,
        ray: np.ndarray | None = None,
    ) -> np.ndarray:
        """(B, 21, H, W) heatmaps of the crop -> (B, 21, 3) float32 canonical joints.

        The maps are decoded (sub-pixel argmax; peak = confidence) and re-rendered as sigma-4
        Gaussians in 56x56, as the public pipeline does, so any stage-2 map sharpness or size
        works.
        """
        m = np.asarray(heatmaps, np.float32)
        if m.ndim == 3:
            m = m[None]
        if m.ndim != 4 or m.shape[1] != NUM_KEYPOINTS:
            raise InputError(
                f"heatmaps must have shape (B, 21, H, W), got {np.asarray(heatmaps).shape}"
            )
        if not np.all(np.isfinite(m)):
            raise InputError("heatmaps contain NaN or inf")
        with np.errstate(divide="ignore", invalid="ignore"):  # empty maps: masked out by decode
            uv, score = decode_heatmaps(m)
        h, w = m.shape[-2:]
        uv = uv * np.array([HEATMAP_SIZE / w, HEATMAP_SIZE / h])
        return self.predict_from_keypoints(uv, score, is_left, mirrored, ray)
