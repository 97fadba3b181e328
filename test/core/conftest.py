# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Fixtures shared by the core tests."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import pytest

from ego2hands_ros.core.handmodel import HandModel, default_hand_model

if TYPE_CHECKING:
    from ego2hands_ros.evaluation.real3d_data import Real3DSet


@pytest.fixture(scope="module")
def model() -> HandModel:
    """Return the open hand model, built once per test module."""
    return default_hand_model()


@pytest.fixture(scope="module")
def ge2019(shared_dir: Path) -> Real3DSet:
    """Return ../shared's ge2019_dev set (real hands with 3D and K); skip when it is absent."""
    from ego2hands_ros.evaluation.real3d_data import load_real3d_set

    d = shared_dir / "realdata3d" / "ge2019_dev"
    if not d.is_dir():
        pytest.skip(f"{d} is absent")
    return load_real3d_set(d)
