# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Hand model layer: the open default model, the MANO pkl loader, joint limits.

from ego2hands_ros.core.handmodel import HandModel, HandModelOutput, default_hand_model,
load_mano_model
"""

from __future__ import annotations

from .model import HandModel, HandModelOutput, default_hand_model


def load_mano_model(path: str) -> HandModel:
    """Load MANO_RIGHT.pkl / MANO_LEFT.pkl (or a folder holding them); see :mod:`.mano_loader`."""
    from .mano_loader import load_mano_model as _load

    return _load(path)


__all__ = ["HandModel", "HandModelOutput", "default_hand_model", "load_mano_model"]
