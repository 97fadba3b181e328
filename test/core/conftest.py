# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Fixtures shared by the core tests."""

from __future__ import annotations

import pytest

from ego2hands_ros.core.handmodel import HandModel, default_hand_model


@pytest.fixture(scope="module")
def model() -> HandModel:
    """Return the open hand model, built once per test module."""
    return default_hand_model()
