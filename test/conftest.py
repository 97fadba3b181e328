# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Shared fixtures: paths to ../shared (optional), a private ROS domain per test session."""

from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Callable, Iterator

import numpy as np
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


@pytest.fixture()
def small_bag(tmp_path: Path) -> Path:
    """Write a 10-frame bag of 64x48 images + CameraInfo, stamps 0.1 s apart from t = 100 s."""
    from ego2hands_ros.bags import BagWriter, messages
    from ego2hands_ros.core.types import CameraIntrinsics

    out = tmp_path / "small"
    K = CameraIntrinsics(50.0, 50.0, 32.0, 24.0, 64, 48)
    rng = np.random.default_rng(0)
    with BagWriter(out) as w:
        w.add_topic("/camera/image_raw", "sensor_msgs/msg/Image")
        w.add_topic("/camera/camera_info", "sensor_msgs/msg/CameraInfo")
        for i in range(10):
            t = 100_000_000_000 + i * 100_000_000
            img = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
            w.write("/camera/image_raw", t, messages.image(img, t, "cam", store=w.store))
            w.write("/camera/camera_info", t, messages.camera_info(K, t, "cam", store=w.store))
    return out


@pytest.fixture()
def small_tmpfs(tmp_path: Path) -> Iterator[Callable[[str], Path]]:
    """Mount a tmpfs inside tmp_path: a disk that fills (root and mount(8) only; else skipped).

    ``small_tmpfs("4m")`` mounts a tmpfs of that size and returns its directory (unmounted at
    teardown).
    """
    import shutil
    import subprocess

    mounted: list[Path] = []

    def mount(size: str) -> Path:
        if os.geteuid() != 0 or shutil.which("mount") is None:
            pytest.skip("mounting a tmpfs needs root and mount(8)")
        d = tmp_path / f"disk{len(mounted)}"
        d.mkdir()
        r = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(d)],
            capture_output=True,
            text=True,
        )
        if r.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
        mounted.append(d)
        return d

    yield mount
    for d in mounted:
        subprocess.run(["umount", str(d)], check=False)
