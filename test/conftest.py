"""Shared fixtures: paths to ../shared (optional), a private ROS domain per test session."""

from __future__ import annotations

import os
import random
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("EGO2HANDS_SHARED", REPO.parent / "shared"))

# Keep test traffic on loopback and away from other runs (see ../shared/notes/ros-from-pip.md).
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(40, 99)))


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """../shared, or skip the test where it is absent (a user's machine has none)."""
    if not SHARED.is_dir():
        pytest.skip(f"{SHARED} is absent")
    return SHARED


@pytest.fixture(scope="session")
def realdata(shared_dir: Path) -> Path:
    p = shared_dir / "realdata"
    if not p.is_dir():
        pytest.skip(f"{p} is absent")
    return p


@pytest.fixture(scope="session")
def footage(shared_dir: Path) -> Path:
    p = shared_dir / "footage"
    if not p.is_dir():
        pytest.skip(f"{p} is absent")
    return p
