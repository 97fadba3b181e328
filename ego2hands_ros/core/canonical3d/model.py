# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The 3D canonical pose network: a compact ResNet (one BasicBlock per stage) + 3 FC layers.

Input: 21 Gaussian heatmaps (B, 21, 56, 56) of a right hand (left hands mirrored by the caller).
Output: (B, 21, 3) root-relative joints, middle MCP (joint 9) centred, divided by the key bone
(wrist -> middle MCP), in camera-aligned axes (x right, y down, z forward).

The state-dict layout follows the torchvision-style ResNet that the authors' public 3D model uses
(``conv1``, ``bn1``, ``layer1.0.conv1`` ... ``layer4.0.downsample.1``, ``fc1``, ``fc2``,
``fc_out``), so the same class holds the paper's widths (64..512, fc 512, no activation between the
fc layers, as in the public code) and the narrower default the project trains on a CPU (see
:data:`DEFAULT_NET`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

from ..joints import KEY_BONE, MIDDLE_MCP, NUM_KEYPOINTS


@dataclass(frozen=True)
class Canonical3DNetConfig:
    """Shape of the network: what changes the state-dict shapes, plus the fc activation.

    widths: channels of conv1/layer1 and of layers 2..4 (the paper: 64, 128, 256, 512). fc_width:
    width of fc1 and fc2 (the paper: 512). fc_activation: ReLU between the fc layers (the public
    code has none).
    """

    widths: tuple[int, int, int, int] = (32, 64, 128, 256)
    fc_width: int = 256
    fc_activation: bool = True
    in_channels: int = NUM_KEYPOINTS
    num_joints: int = NUM_KEYPOINTS

    def to_dict(self) -> dict:
        d = asdict(self)
        d["widths"] = list(self.widths)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Canonical3DNetConfig:
        d = dict(d)
        d["widths"] = tuple(int(w) for w in d.get("widths", cls.widths))
        known = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in d.items() if k in known})


#: The project's shipped size (trained on 2 shared CPU cores; see docs/canonical3d.md).
DEFAULT_NET = Canonical3DNetConfig()
#: The paper's / public code's size (ResNet widths 64..512, fc 512 -> 512 -> 512 -> 63, linear fc
# stack).
PAPER_NET = Canonical3DNetConfig(widths=(64, 128, 256, 512), fc_width=512, fc_activation=False)


class BasicBlock(nn.Module):
    """Two 3x3 convolutions with a residual connection.

    The shortcut gets a 1x1 conv + BN when the shapes change.
    """

    def __init__(self, cin: int, cout: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = None
        if stride != 1 or cin != cout:
            self.downsample = nn.Sequential(
                nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout)
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        identity = x if self.downsample is None else self.downsample(x)
        return self.relu(out + identity)


class Canonical3DNet(nn.Module):
    """heatmaps (B, C=21, H, W) -> canonical joints (B, 21, 3); see the module docstring."""

    def __init__(self, config: Canonical3DNetConfig = DEFAULT_NET) -> None:
        super().__init__()
        self.config = config
        w = config.widths
        self.conv1 = nn.Conv2d(config.in_channels, w[0], 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(w[0])
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        self.layer1 = nn.Sequential(BasicBlock(w[0], w[0], 1))
        self.layer2 = nn.Sequential(BasicBlock(w[0], w[1], 2))
        self.layer3 = nn.Sequential(BasicBlock(w[1], w[2], 2))
        self.layer4 = nn.Sequential(BasicBlock(w[2], w[3], 2))
        self.avgpool = nn.AdaptiveAvgPool2d(1)
        self.fc1 = nn.Linear(w[3], config.fc_width)
        self.fc2 = nn.Linear(config.fc_width, config.fc_width)
        self.fc_out = nn.Linear(config.fc_width, config.num_joints * 3)
        self.fc_act = nn.ReLU(inplace=True) if config.fc_activation else nn.Identity()
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)

    def forward(self, heatmaps: torch.Tensor) -> torch.Tensor:
        """Regress raw joints (B, 21, 3) from heatmaps (B, 21, H, W) (not re-centred)."""
        x = self.maxpool(self.relu(self.bn1(self.conv1(heatmaps))))
        x = self.layer4(self.layer3(self.layer2(self.layer1(x))))
        x = torch.flatten(self.avgpool(x), 1)
        x = self.fc_act(self.fc1(x))
        x = self.fc_act(self.fc2(x))
        return self.fc_out(x).view(-1, self.config.num_joints, 3)


def normalise_canonical(joints: torch.Tensor, eps: float = 1e-6) -> torch.Tensor:
    """Re-centre on the middle MCP and rescale to a unit key bone: (B, 21, 3) -> (B, 21, 3).

    Works on ground truth in metres and on raw network output alike.
    """
    centred = joints - joints[:, MIDDLE_MCP : MIDDLE_MCP + 1]
    key = torch.linalg.norm(joints[:, KEY_BONE[1]] - joints[:, KEY_BONE[0]], dim=-1)
    return centred / key.clamp_min(eps)[:, None, None]
