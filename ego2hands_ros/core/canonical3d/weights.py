# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Loading and saving 3D canonical network weights (project format and authors' public layout).

Project format (``torch.save`` of a plain dict, loadable with ``weights_only=True``)::

    {"format": "ego2hands.canonical3d/1", "net": Canonical3DNetConfig.to_dict(), "view": "ego",
     "state_dict": {name: tensor (float16 or float32)}, "meta": {...training record...}}

Authors' public layout (AlextheEngineer/3DHandsForAll, ``resnet_pose.resnet9``):
``{"state_dict": {...}}`` saved from ``torch.nn.DataParallel``, so every key starts with
``module.``; otherwise the key names are the torchvision ResNet ones (``conv1``, ``bn1``,
``layerN.0.{conv1,bn1,conv2,bn2,downsample.0,downsample.1}``) plus ``fc1``, ``fc2``, ``fc_out``
(512 -> 512 -> 512 -> 63, no activation between them), with 21 input maps. Our
:class:`~.model.Canonical3DNet` uses the same names, so :func:`map_public_state_dict` only unwraps
and strips prefixes; the widths are read from the shapes. Not known from the public code: the exact
output normalisation of their checkpoints (root joint, scale, axes), so a public checkpoint loads
but is not guaranteed to follow this project's canonical convention.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import torch

from ..checkpoints import torch_load
from ..errors import ModelLoadError
from .model import PAPER_NET, Canonical3DNet, Canonical3DNetConfig

FORMAT = "ego2hands.canonical3d/1"
WEIGHTS_DIR = Path(__file__).resolve().parents[2] / "weights"
VIEWS = ("ego", "third")


def default_weights_path(view: str) -> Path:
    """Return the committed weights of a view: ``ego2hands_ros/weights/canonical3d_<view>.pt``."""
    if view not in VIEWS:
        raise ModelLoadError(f"unknown view {view!r}: expected one of {VIEWS}")
    return WEIGHTS_DIR / f"canonical3d_{view}.pt"


def resolve_weights_path(weights: str | Path | None, view: str) -> Path:
    """Return the weights file of a config (None: the view's default).

    ``weights`` is taken as a path, or, for a bare file name that is not a file here, as the
    committed file of that name (e.g. ``canonical3d_ego_realnoise.pt``).
    """
    if not weights:
        return default_weights_path(view)
    p = Path(weights).expanduser()
    if not p.exists() and str(weights) == p.name and (WEIGHTS_DIR / p.name).is_file():
        return WEIGHTS_DIR / p.name
    return p


def map_public_state_dict(obj: Mapping) -> dict[str, torch.Tensor]:
    """Map the authors' public checkpoint (or any DataParallel / wrapped dict) to our key layout.

    Unwraps ``{"state_dict": ...}`` / ``{"model": ...}`` and strips ``module.`` prefixes.
    """
    sd = obj
    for key in ("state_dict", "model"):
        if isinstance(sd, Mapping) and key in sd and isinstance(sd[key], Mapping):
            sd = sd[key]
    out: dict[str, torch.Tensor] = {}
    for k, v in sd.items():
        name = k[len("module.") :] if k.startswith("module.") else k
        out[name] = v
    return out


def infer_net_config(
    state_dict: Mapping[str, torch.Tensor], fc_activation: bool
) -> Canonical3DNetConfig:
    """Read widths / fc width / channel counts from the tensor shapes."""
    try:
        widths = tuple(int(state_dict[f"layer{i}.0.conv1.weight"].shape[0]) for i in range(1, 5))
        fc_width = int(state_dict["fc1.weight"].shape[0])
        in_ch = int(state_dict["conv1.weight"].shape[1])
        nj = int(state_dict["fc_out.weight"].shape[0]) // 3
    except KeyError as err:
        raise ModelLoadError(
            f"checkpoint lacks key {err.args[0]!r}: not a canonical3d ResNet state dict"
        ) from err
    return Canonical3DNetConfig(
        widths=widths,
        fc_width=fc_width,
        fc_activation=fc_activation,
        in_channels=in_ch,
        num_joints=nj,
    )


def check_state_dict(
    net: torch.nn.Module, state_dict: Mapping[str, torch.Tensor], source: str = "checkpoint"
) -> None:
    """Raise :class:`ModelLoadError` naming the first missing/unexpected/mismatching key.

    The message gives both shapes of a mismatching key.
    """
    expected = net.state_dict()
    for k, v in expected.items():
        if k not in state_dict:
            raise ModelLoadError(f"{source}: missing key {k!r} (expected shape {tuple(v.shape)})")
        got = tuple(state_dict[k].shape)
        if got != tuple(v.shape):
            raise ModelLoadError(
                f"{source}: key {k!r} has shape {got}, the model expects {tuple(v.shape)}"
            )
    for k in state_dict:
        if k not in expected:
            raise ModelLoadError(
                f"{source}: unexpected key {k!r} (shape {tuple(state_dict[k].shape)})"
            )


def load_state_dict_checked(
    net: Canonical3DNet, state_dict: Mapping[str, torch.Tensor], source: str = "checkpoint"
) -> None:
    """Shape-check, cast to the model's dtypes and load."""
    check_state_dict(net, state_dict, source)
    ref = net.state_dict()
    net.load_state_dict({k: v.to(ref[k].dtype) for k, v in state_dict.items()})


def save_weights(
    path: str | Path, net: Canonical3DNet, view: str, meta: dict | None = None, half: bool = True
) -> Path:
    """Save ``net`` in the project format (floating tensors as float16 when ``half``)."""
    sd = {
        k: (v.detach().half() if half and v.is_floating_point() else v.detach()).cpu().clone()
        for k, v in net.state_dict().items()
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(
        {
            "format": FORMAT,
            "net": net.config.to_dict(),
            "view": view,
            "state_dict": sd,
            "meta": dict(meta or {}),
        },
        path,
    )
    return path


def load_weights(
    path: str | Path, expect: Canonical3DNetConfig | None = None
) -> tuple[Canonical3DNet, dict]:
    """Load a project or public checkpoint into a fresh network (eval mode).

    Parameters
    ----------
    path
        .pt file.
    expect
        if given, the network is built with this config and the checkpoint must match it.

    Returns
    -------
        (net, info) where info has "format" ("ego2hands" or "public"), "view" and "meta".

    """
    path = Path(path)
    if not path.is_file():
        raise ModelLoadError(
            f"weights file {path} not found: pass an existing .pt file "
            f"(train one with `ego2hands train canonical3d`)"
        )
    obj = torch_load(path)
    if not isinstance(obj, Mapping):
        raise ModelLoadError(f"weights {path} hold a {type(obj).__name__}, expected a dict")
    if obj.get("format") == FORMAT:
        sd = obj["state_dict"]
        cfg = Canonical3DNetConfig.from_dict(obj["net"])
        info = {"format": "ego2hands", "view": obj.get("view"), "meta": obj.get("meta", {})}
    else:
        sd = map_public_state_dict(obj)
        cfg = infer_net_config(sd, fc_activation=PAPER_NET.fc_activation)
        info = {"format": "public", "view": None, "meta": {}}
    if expect is not None:
        cfg = expect
    net = Canonical3DNet(cfg)
    load_state_dict_checked(net, sd, source=str(path))
    net.eval()
    return net, info
