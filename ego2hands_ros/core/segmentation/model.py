# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The paper's segmentation network family: 3-class logits plus a 3-channel hand energy head.

Per-pixel logits for background, left and right; the energy head is a sigmoid.

- :class:`CSMNet` ("ego2hands"): the public Ego2Hands Convolutional Segmentation Machine layout
  (written here from its published description: grayscale + optional Canny edge input at 288x512,
  input (x - 128) / 256, a bottleneck encoder to 1/32, a deconvolution decoder, stage 1 at 1/4 and
  a refining stage 2 at 1/2 of the input that also sees stage 1's outputs). Module names follow
  that layout so its checkpoints load by name.
- :class:`ICNetSeg` ("icnet"): an ICNet-style cascade (the paper's choice): three input resolutions
  (1, 1/2, 1/4), a pyramid-pooled deep branch on the coarsest, cascade feature fusion to 1/8, and
  heads at 1/4 plus an auxiliary one at 1/16.

Both return a list of ``SegOutput`` (one per stage, coarse to fine); inference uses the last.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
import torch.nn.functional as F

NUM_CLASSES = 3  # background, left, right
LEFT_CLASS, RIGHT_CLASS = 1, 2


@dataclass
class SegOutput:
    logits: torch.Tensor  # (B, 3, h, w) class logits
    energy: torch.Tensor  # (B, 3, h, w) in [0, 1] (background, left, right)


class _Bottleneck(nn.Module):
    """1x1 -> 3x3 (stride) -> 1x1 (x4) residual block."""

    expansion = 4

    def __init__(
        self, cin: int, width: int, stride: int = 1, downsample: nn.Module | None = None
    ) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(cin, width, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        self.conv2 = nn.Conv2d(width, width, 3, stride=stride, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(width)
        self.conv3 = nn.Conv2d(width, width * 4, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(width * 4)
        self.relu = nn.ReLU()
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.relu(self.bn1(self.conv1(x)))
        y = self.relu(self.bn2(self.conv2(y)))
        y = self.relu(self.bn3(self.conv3(y)))
        skip = x if self.downsample is None else self.downsample(x)
        return self.relu(y + skip)


class _UpBottleneck(nn.Module):
    """Bottleneck whose middle conv is a stride-2 transposed conv when upsampling.

    Output width is width*expansion.
    """

    def __init__(
        self,
        cin: int,
        width: int,
        expansion: int = 2,
        stride: int = 1,
        upsample: nn.Module | None = None,
    ) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(cin, width, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        if stride == 1:
            self.conv2 = nn.Conv2d(width, width, 3, padding=1, bias=False)
        else:
            self.conv2 = nn.ConvTranspose2d(
                width, width, 3, stride=stride, padding=1, output_padding=1, bias=False
            )
        self.bn2 = nn.BatchNorm2d(width)
        self.conv3 = nn.Conv2d(width, width * expansion, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(width * expansion)
        self.relu = nn.ReLU()
        self.upsample = upsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.relu(self.bn1(self.conv1(x)))
        y = self.relu(self.bn2(self.conv2(y)))
        y = self.relu(self.bn3(self.conv3(y)))
        skip = x if self.upsample is None else self.upsample(x)
        return self.relu(y + skip)


def _tconv1x1(cin: int, cout: int, stride: int) -> nn.Sequential:
    return nn.Sequential(
        nn.ConvTranspose2d(
            cin, cout, 1, stride=stride, output_padding=1 if stride > 1 else 0, bias=False
        ),
        nn.BatchNorm2d(cout),
    )


class CSMNet(nn.Module):
    """Ego2Hands CSM layout. Input (B, 1 or 2, H, W), H and W multiples of 32 (288x512 by default).

    Outputs: stage 1 at (H/4, W/4), stage 2 at (H/2, W/2).
    """

    def __init__(
        self, in_channels: int = 2, num_classes: int = NUM_CLASSES, blocks: int = 3
    ) -> None:
        super().__init__()
        self.in_channels = in_channels
        self._c = 32
        self.relu = nn.ReLU()
        self.conv1 = nn.Conv2d(in_channels, 32, 7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(32)
        self.avgpool = nn.AvgPool2d(3, stride=2, padding=1)
        self.dlayer1 = self._down(32, blocks, 1)
        self.dlayer2 = self._down(64, blocks, 2)
        self.dlayer3 = self._down(128, blocks, 2)
        self.dlayer4 = self._down(256, blocks, 2)
        # stage 1
        self.uplayer1_1 = self._up(256, blocks, 2)
        self.uplayer2_1 = self._up(128, blocks, 2)
        mid = self._c
        self.uplayer_stage_1 = _UpBottleneck(mid, 32, 1, 2, _tconv1x1(mid, 32, 2))
        self.conv_seg_out_1 = nn.Conv2d(32, num_classes, 1, bias=False)
        self.conv_e_out_1 = nn.Conv2d(32, num_classes, 1, bias=False)
        # stage 2 (from the 1/8 features again, plus stage 1's logits and energies)
        self.uplayer1_2 = self._up(64, blocks, 2)
        self.post_cat_2 = nn.Conv2d(self._c + 2 * num_classes, 128, 1, bias=False)
        self.bn_2 = nn.BatchNorm2d(128)
        self._c = 128
        self.uplayer2_2 = self._up(32, blocks, 1)
        self.uplayer_stage_2 = _UpBottleneck(self._c, 32, 1, 2, _tconv1x1(self._c, 32, 2))
        self.conv_seg_out_2 = nn.Conv2d(32, num_classes, 1, bias=False)
        self.conv_e_out_2 = nn.Conv2d(32, num_classes, 1, bias=False)

    def _down(self, width: int, n: int, stride: int) -> nn.Sequential:
        ds = None
        if stride != 1 or self._c != width * 4:
            ds = nn.Sequential(
                nn.Conv2d(self._c, width * 4, 1, stride=stride, bias=False),
                nn.BatchNorm2d(width * 4),
            )
        layers = [_Bottleneck(self._c, width, stride, ds)]
        self._c = width * 4
        layers += [_Bottleneck(self._c, width) for _ in range(n - 1)]
        return nn.Sequential(*layers)

    def _up(self, width: int, n: int, stride: int) -> nn.Sequential:
        up = (
            _tconv1x1(self._c, width * 2, stride)
            if (stride != 1 or self._c != width * 2)
            else None
        )
        layers = [_UpBottleneck(self._c, width, 4) for _ in range(n - 1)]
        layers.append(_UpBottleneck(self._c, width, 2, stride, up))
        self._c = width * 2
        return nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> list[SegOutput]:
        x = self.avgpool(self.relu(self.bn1(self.conv1(x))))
        x = self.dlayer4(self.dlayer3(self.dlayer2(self.dlayer1(x))))
        mid = self.uplayer2_1(self.uplayer1_1(x))  # (B, 256, H/8, W/8)
        s1 = self.uplayer_stage_1(mid)
        seg1, e1 = self.conv_seg_out_1(s1), torch.sigmoid(self.conv_e_out_1(s1))
        y = torch.cat([self.uplayer1_2(mid), seg1, e1], dim=1)
        y = self.relu(self.bn_2(self.post_cat_2(y)))
        s2 = self.uplayer_stage_2(self.uplayer2_2(y))
        return [
            SegOutput(seg1, e1),
            SegOutput(self.conv_seg_out_2(s2), torch.sigmoid(self.conv_e_out_2(s2))),
        ]


def _cbr(cin: int, cout: int, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride=stride, padding=dilation, dilation=dilation, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class _CascadeFusion(nn.Module):
    """ICNet's cascade feature fusion of a coarse and a fine branch.

    Upsample the coarse branch x2, dilated conv, add the projected fine one.
    """

    def __init__(self, c_low: int, c_high: int, cout: int) -> None:
        super().__init__()
        self.low = nn.Sequential(
            nn.Conv2d(c_low, cout, 3, padding=2, dilation=2, bias=False), nn.BatchNorm2d(cout)
        )
        self.high = nn.Sequential(nn.Conv2d(c_high, cout, 1, bias=False), nn.BatchNorm2d(cout))

    def forward(self, low: torch.Tensor, high: torch.Tensor) -> torch.Tensor:
        low = F.interpolate(low, size=high.shape[-2:], mode="bilinear", align_corners=False)
        return F.relu(self.low(low) + self.high(high))


class ICNetSeg(nn.Module):
    """ICNet-style two-hand segmentation + energy. Input (B, C, H, W), H and W multiples of 32.

    Outputs: auxiliary at (H/16, W/16), main at (H/4, W/4).
    """

    def __init__(
        self, in_channels: int = 2, num_classes: int = NUM_CLASSES, width: int = 32
    ) -> None:
        super().__init__()
        w = width
        self.in_channels = in_channels
        self.shared = nn.Sequential(
            _cbr(in_channels, w, 2), _cbr(w, w), _cbr(w, 2 * w, 2)
        )  # /4 of its input
        self.mid = nn.Sequential(_cbr(2 * w, 2 * w, 2), _cbr(2 * w, 2 * w))  # /8 of its input
        self.deep = nn.Sequential(
            _cbr(2 * w, 4 * w), _cbr(4 * w, 4 * w, dilation=2), _cbr(4 * w, 4 * w, dilation=4)
        )
        self.pool_sizes = (1, 2, 3, 6)
        self.ppm_proj = nn.Sequential(
            nn.Conv2d(4 * w, 4 * w, 1, bias=False), nn.BatchNorm2d(4 * w), nn.ReLU(True)
        )
        self.high = nn.Sequential(
            _cbr(in_channels, w, 2), _cbr(w, w, 2), _cbr(w, 2 * w, 2)
        )  # full res -> /8
        self.cff_low = _CascadeFusion(4 * w, 2 * w, 2 * w)  # -> /16
        self.cff_high = _CascadeFusion(2 * w, 2 * w, 2 * w)  # -> /8
        self.aux_seg = nn.Conv2d(2 * w, num_classes, 1)
        self.aux_energy = nn.Conv2d(2 * w, num_classes, 1)
        self.head = _cbr(2 * w, 2 * w)
        self.seg = nn.Conv2d(2 * w, num_classes, 1)
        self.energy = nn.Conv2d(2 * w, num_classes, 1)

    def forward(self, x: torch.Tensor) -> list[SegOutput]:
        half = F.interpolate(x, scale_factor=0.5, mode="bilinear", align_corners=False)
        quarter = F.interpolate(x, scale_factor=0.25, mode="bilinear", align_corners=False)
        mid = self.mid(self.shared(half))  # (B, 2w, H/16, W/16)
        low = self.deep(self.mid(self.shared(quarter)))  # (B, 4w, H/32, W/32)
        pooled = low
        for s in self.pool_sizes:
            pooled = pooled + F.interpolate(
                F.adaptive_avg_pool2d(low, s),
                size=low.shape[-2:],
                mode="bilinear",
                align_corners=False,
            )
        low = self.ppm_proj(pooled)
        f16 = self.cff_low(low, mid)
        f8 = self.cff_high(f16, self.high(x))
        y = self.head(F.interpolate(f8, scale_factor=2.0, mode="bilinear", align_corners=False))
        return [
            SegOutput(self.aux_seg(f16), torch.sigmoid(self.aux_energy(f16))),
            SegOutput(self.seg(y), torch.sigmoid(self.energy(y))),
        ]


ARCHS = {"ego2hands": CSMNet, "icnet": ICNetSeg}


def build_seg_net(arch: str, in_channels: int) -> nn.Module:
    from ..errors import InputError

    if arch not in ARCHS:
        raise InputError(f"unknown segmentation network {arch!r}: choose one of {sorted(ARCHS)}")
    return ARCHS[arch](in_channels=in_channels)
