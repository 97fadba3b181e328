# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""HRNet heatmap network for 2D hand pose (timm's HRNet as the backbone).

Input (B, C, 224, 224), C = 3 (RGB, (x - 128) / 256) or 4 (plus the other hand's mask in {0, 1});
output (B, M, 56, 56) heatmaps from the stride-4 (highest-resolution) branch through a 1x1 conv,
M = 22 (background first, the authors' public layout) or 21. Module names follow the official pose
HRNet (``conv1`` ... ``stage4``, ``final_layer``), under ``backbone.``, so such checkpoints load by
name.
"""

from __future__ import annotations

import torch
from torch import nn

VARIANTS = ("hrnet_w32", "hrnet_w18_small", "hrnet_w18_small_v2", "hrnet_w18")


class HRNetHeatmap(nn.Module):
    def __init__(
        self, variant: str = "hrnet_w32", in_channels: int = 4, num_maps: int = 22
    ) -> None:
        super().__init__()
        import timm

        from ..errors import InputError

        if variant not in VARIANTS:
            raise InputError(f"unknown HRNet variant {variant!r}: choose one of {VARIANTS}")
        if in_channels not in (3, 4):
            raise InputError(
                "HRNet input channels must be 3 (RGB) or 4 (RGB + other-hand mask), got "
                f"{in_channels}"
            )
        if num_maps not in (21, 22):
            raise InputError(
                f"HRNet output maps must be 21 or 22 (background first), got {num_maps}"
            )
        self.variant, self.in_channels, self.num_maps = variant, in_channels, num_maps
        self.backbone = timm.create_model(
            variant,
            pretrained=False,
            features_only=True,
            feature_location="",
            out_indices=(1,),
            in_chans=in_channels,
        )
        width = self.backbone.feature_info.channels()[0]
        self.final_layer = nn.Conv2d(width, num_maps, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, M, H/4, W/4) heatmaps."""
        return self.final_layer(self.backbone(x)[0])


def to_project_keys(state: dict) -> dict:
    """Map official pose-HRNet key names to this module's.

    E.g. ``conv1.weight``, ``final_layer.weight``.
    """
    if any(k.startswith("backbone.") for k in state):
        return state
    return {(k if k.startswith("final_layer") else f"backbone.{k}"): v for k, v in state.items()}


#: The official pose HRNet's last module outputs only the highest-resolution branch: its
# checkpoints lack
#: the fusion layers towards the lower branches, which this network computes but never uses.
UNUSED_FUSE = r"backbone\.stage4\.\d+\.fuse_layers\.[1-9]"


def infer_layout(state: dict) -> tuple[int, int]:
    """(input channels, output maps) of a checkpoint in this module's key names."""
    conv1 = state.get("backbone.conv1.weight")
    final = state.get("final_layer.weight")
    from ..errors import ModelLoadError

    if conv1 is None or final is None:
        raise ModelLoadError(
            "checkpoint has no conv1.weight / final_layer.weight: not a pose HRNet state dict"
        )
    return int(conv1.shape[1]), int(final.shape[0])
