# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The repository as a colcon workspace source: both packages build, the install space works.

Under ``src/``, ``colcon build`` finds and builds both ego2hands_msgs (msg_defs/) and ego2hands_ros
(ros/ego2hands_ros/), and the install space works on its own; setup.py refuses to build the
messages into a system Python's prefix.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
COLCON = Path(sys.executable).parent / "colcon"
NODES = ("segmentation_node", "pose2d_node", "canonical3d_node", "manofit_node")


def _copy_sources(dst: Path) -> None:
    """List the checkout's files as git does (tracked + untracked, not ignored), symlinks kept."""
    try:
        files = (
            subprocess.run(
                ["git", "ls-files", "-co", "--exclude-standard", "-z"],
                cwd=REPO,
                check=True,
                capture_output=True,
            )
            .stdout.decode()
            .split("\0")
        )
    except (OSError, subprocess.CalledProcessError):
        shutil.copytree(
            REPO,
            dst,
            symlinks=True,
            ignore=shutil.ignore_patterns(
                ".venv",
                "build",
                "install",
                "log",
                "out",
                "__pycache__",
                ".pytest_cache",
                "*.egg-info",
            ),
        )
        return
    for rel in filter(None, files):
        src = REPO / rel
        if not (src.exists() or src.is_symlink()):
            continue  # deleted in the working tree
        out = dst / rel
        out.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            out.symlink_to(os.readlink(src))
        else:
            shutil.copy2(src, out)


def _env() -> dict[str, str]:
    venv = str(Path(sys.executable).parent.parent)
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH", "COLCON_PREFIX_PATH")
    }
    # the pip ROS wheels (ament, rosidl) live in this venv: the workspace's underlay
    env.update(
        AMENT_PREFIX_PATH=venv,
        CMAKE_PREFIX_PATH=venv,
        PATH=str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", ""),
    )
    return env


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not COLCON.is_file():
        pytest.skip(f"{COLCON} is absent (colcon-common-extensions, requirements-nodeps.txt)")
    ws = tmp_path_factory.mktemp("ws")
    _copy_sources(ws / "src" / "ego2hands_ros")
    return ws


def test_colcon_finds_both_packages(workspace: Path) -> None:
    r = subprocess.run(
        [str(COLCON), "list"],
        cwd=workspace,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    found = {
        line.split("\t")[0]: line.split("\t")[2]
        for line in r.stdout.splitlines()
        if line.count("\t") == 2
    }
    assert found == {
        "ego2hands_msgs": "(ros.ament_cmake)",
        "ego2hands_ros": "(ros.ament_python)",
    }, r.stdout
    r = subprocess.run(
        [str(COLCON), "graph"],
        cwd=workspace,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    lines = [ln for ln in r.stdout.splitlines() if ln.strip()]
    assert lines[0].startswith("ego2hands_msgs") and lines[1].startswith(
        "ego2hands_ros"
    ), r.stdout  # msgs first


@pytest.mark.slow
def test_colcon_build_and_use_the_install_space(workspace: Path) -> None:
    import numpy

    inc = f"{sysconfig.get_paths()['include']};{numpy.get_include()}"
    stamp = Path(sys.prefix) / "share" / "ego2hands_msgs" / ".ego2hands_src_stamp"
    before = stamp.stat().st_mtime if stamp.exists() else None
    r = subprocess.run(
        [
            str(COLCON),
            "build",
            "--event-handlers",
            "console_direct-",
            "--cmake-args",
            f"-DE2H_PYTHON_INCLUDE_DIRS={inc}",
            f"-DPython3_EXECUTABLE={sys.executable}",
            "-DBUILD_TESTING=OFF",
        ],
        cwd=workspace,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=1500,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "2 packages finished" in r.stdout, r.stdout[-2000:]
    inst = workspace / "install"
    assert (
        inst / "ego2hands_msgs" / "share" / "ego2hands_msgs" / "msg" / "HandTrack.msg"
    ).is_file()
    share = inst / "ego2hands_ros" / "share" / "ego2hands_ros"
    assert (share / "package.xml").is_file() and (
        share / "launch" / "ego2hands.launch.py"
    ).is_file()
    assert (share / "config" / "segmentation_node.yaml").is_file()
    assert (
        inst
        / "ego2hands_ros"
        / "share"
        / "ament_index"
        / "resource_index"
        / "packages"
        / "ego2hands_ros"
    ).is_file()
    for n in NODES:  # where `ros2 run ego2hands_ros <node>` looks
        assert (inst / "ego2hands_ros" / "lib" / "ego2hands_ros" / n).is_file(), n
    # the venv's own ego2hands_msgs was not rebuilt by ego2hands_ros's setup.py
    assert (stamp.stat().st_mtime if stamp.exists() else None) == before
    # the sourced install space: both packages come from it; a message round-trips through rclpy
    code = (
        "import ego2hands_msgs.msg as m, ego2hands_ros, rclpy.serialization as s\n"
        "b = s.serialize_message(m.HandTrack(track_id=7))\n"
        "print(m.__file__); print(ego2hands_ros.__file__); print(s.deserialize_message(b, "
        "m.HandTrack).track_id)"
    )
    r = subprocess.run(
        ["bash", "-c", f". {inst}/setup.bash && python -c '{code}'"],
        cwd=workspace,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    msgs_file, pkg_file, track_id = r.stdout.split()[-3:]
    assert msgs_file.startswith(str(inst / "ego2hands_msgs")) and pkg_file.startswith(
        str(inst / "ego2hands_ros")
    )
    assert track_id == "7"
    # the installed node executable starts and checks its parameters (an out-of-range value: one
    # error line)
    node = inst / "ego2hands_ros" / "lib" / "ego2hands_ros" / "segmentation_node"
    r = subprocess.run(
        ["bash", "-c", f". {inst}/setup.bash && {node} --ros-args -p energy_threshold:=5.0"],
        cwd=workspace,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert (
        r.returncode == 1
        and "error: cannot start: parameter energy_threshold" in r.stdout + r.stderr
    )


def test_setup_py_refuses_a_system_python(tmp_path: Path) -> None:
    """Outside a venv, and with no ego2hands_msgs on AMENT_PREFIX_PATH, /usr is left alone.

    Building the package must not write the messages into the interpreter's prefix (/usr).
    """
    system = Path("/usr/bin/python3")
    if not system.is_file():
        pytest.skip("no system python3")
    check = subprocess.run(
        [str(system), "-c", "import setuptools, sys; assert sys.prefix == sys.base_prefix"],
        capture_output=True,
    )
    if check.returncode != 0:
        pytest.skip("the system python3 has no setuptools")
    src = tmp_path / "src"
    _copy_sources(src)
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("AMENT_PREFIX_PATH", "EGO2HANDS_SKIP_MSGS", "PYTHONPATH")
    }
    r = subprocess.run(
        [str(system), "setup.py", "build_py", "--build-lib", str(tmp_path / "lib")],
        cwd=src,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode != 0
    assert "refusing to build the messages into /usr" in r.stderr, r.stderr[-2000:]
