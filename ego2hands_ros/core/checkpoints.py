# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Checkpoint reading and writing shared by the networks (segmentation, 2D pose, stage 3).

Accepted files (``torch.load(..., weights_only=True)``): a bare state dict, or a dict holding one
under ``state_dict`` / ``model_state_dict`` / ``model`` / ``net``; ``module.`` prefixes
(DataParallel) are stripped. The project's own checkpoints are
``{"format": ..., "arch": ..., "meta": {...}, "state_dict": ...}`` written by
:func:`save_checkpoint`. Mismatches raise :class:`ModelLoadError` listing the first missing,
unexpected and wrongly shaped keys.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import ModelLoadError

if TYPE_CHECKING:
    import torch

_WRAPPER_KEYS = ("state_dict", "model_state_dict", "model", "net")


def torch_load(path: str | Path) -> Any:
    """Load a checkpoint with ``torch.load(path, weights_only=True)`` on the CPU.

    A file that is not a PyTorch checkpoint (junk, truncated, a pickle with code in it) raises a
    one-line :class:`ModelLoadError`.
    """
    import pickle

    import torch

    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - pickle/zip/EOF errors of many kinds
        text = str(err)
        if isinstance(err, pickle.UnpicklingError) or "Weights only load failed" in text:
            why = "not a PyTorch checkpoint, or one holding more than tensors (unpickling failed)"
        else:
            lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
            first = lines[0] if lines else type(err).__name__
            why = f"not a readable PyTorch checkpoint, truncated or corrupt? ({first})"
        raise ModelLoadError(
            f"cannot read weights file {path}: {why[:200]}. Is it a PyTorch "
            "state dict (saved with torch.save(model.state_dict(), ...))?"
        ) from err


def read_checkpoint(path: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """Load a checkpoint file: its state_dict ('module.' stripped) and the other entries."""
    p = Path(path).expanduser()
    if not p.is_file():
        raise ModelLoadError(
            f"weights file {p} does not exist: give the path of a .pth/.pt checkpoint"
        )
    obj = torch_load(p)
    extra: dict[str, Any] = {}
    if isinstance(obj, dict):
        for key in _WRAPPER_KEYS:
            if isinstance(obj.get(key), dict):
                extra = {k: v for k, v in obj.items() if k != key}
                obj = obj[key]
                break
    if not isinstance(obj, dict) or not obj or not all(isinstance(k, str) for k in obj):
        raise ModelLoadError(
            f"{p} holds no state dict (got {type(obj).__name__}): save model.state_dict()"
        )
    sd = {(k[7:] if k.startswith("module.") else k): v for k, v in obj.items()}
    return sd, extra


def load_state(
    model: torch.nn.Module,
    state: dict[str, Any],
    source: str,
    allow_missing: str | None = None,
) -> None:
    """Load ``state`` into ``model`` by name, raising ModelLoadError on any mismatch.

    ``allow_missing``: a regex of model keys the checkpoint may lack (e.g. unused branches).
    """
    import torch

    own = model.state_dict()
    missing = [
        k for k in own if k not in state and not (allow_missing and re.match(allow_missing, k))
    ]
    unexpected = [k for k in state if k not in own]
    shapes = [
        f"{k}: file {tuple(v.shape)} vs model {tuple(own[k].shape)}"
        for k, v in state.items()
        if k in own and isinstance(v, torch.Tensor) and tuple(v.shape) != tuple(own[k].shape)
    ]
    if missing or unexpected or shapes:
        parts = []
        if missing:
            parts.append(f"{len(missing)} missing keys (e.g. {', '.join(missing[:3])})")
        if unexpected:
            parts.append(f"{len(unexpected)} unexpected keys (e.g. {', '.join(unexpected[:3])})")
        if shapes:
            parts.append(f"{len(shapes)} shape mismatches (e.g. {'; '.join(shapes[:2])})")
        raise ModelLoadError(
            f"weights {source} do not match the {type(model).__name__} network: "
            f"{'; '.join(parts)}. Check the backend/variant and input channels in the config"
        )
    model.load_state_dict({k: v for k, v in state.items() if k in own}, strict=False)


def save_checkpoint(
    path: str | Path,
    model: torch.nn.Module,
    fmt: str,
    arch: str,
    meta: dict[str, Any] | None = None,
) -> Path:
    """Write the project's checkpoint layout (loadable with weights_only=True)."""
    import torch

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    torch.save(
        {"format": fmt, "arch": arch, "meta": dict(meta or {}), "state_dict": model.state_dict()},
        p,
    )
    return p
