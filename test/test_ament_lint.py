# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Run ament's linters (ros-jazzy-ament-flake8 / -pep257 wheels) with the project's configuration.

flake8: ament_flake8's own configuration plus two project conventions (test/lint/flake8.ini:
double quotes, PEP 8 import groups). pep257: the ament convention, except that a docstring's
summary starts on its first line (D212 checked, D213 not), as everywhere in this project.

The files listed in test/lint/*_clean.txt must pass (add a file there once it is clean); the
others are reported with their error counts, not failed, while they are cleaned up (other
engineers add files all the time). ament_copyright has no pip wheel (none on the registry): the
copyright header is checked by test/test_copyright.py instead.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LINT = REPO / "test" / "lint"
#: what is checked (ros/ holds only symlinks to these)
PATHS = ["ego2hands_ros", "launch", "setup.py", "test", "bags"]
PEP257_IGNORE = [
    "D100",
    "D101",
    "D102",
    "D103",
    "D104",
    "D105",
    "D106",
    "D107",
    "D203",
    "D213",
    "D404",
]

pytestmark = pytest.mark.slow


def _listed(name: str) -> set[str]:
    lines = (LINT / name).read_text().splitlines()
    return {ln.strip() for ln in lines if ln.strip() and not ln.startswith("#")}


def _by_file(output: str, pattern: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for line in output.splitlines():
        m = re.match(pattern, line)
        if m:
            out.setdefault(m.group(1), []).append(line)
    return out


def _check(found: dict[str, list[str]], clean_file: str) -> None:
    clean = {f for f in _listed(clean_file) if (REPO / f).is_file()}
    assert clean, f"test/lint/{clean_file} lists no existing file"
    broken = {f: errs[:3] for f, errs in found.items() if f in clean}
    print(
        f"{clean_file}: {len(clean)} files must be clean; {len(found)} other files have "
        f"{sum(len(e) for e in found.values())} errors"
    )
    assert not broken, f"files listed in test/lint/{clean_file} are no longer clean: {broken}"


def test_ament_flake8() -> None:
    pytest.importorskip("ament_flake8")
    cmd = [sys.executable, "-m", "ament_flake8.main", "--config", str(LINT / "flake8.ini"), *PATHS]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert "files checked" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    _check(_by_file(r.stdout, r"^(\S+\.py):\d+:\d+: [A-Z]+\d+ "), "flake8_clean.txt")


def test_ament_pep257() -> None:
    pytest.importorskip("ament_pep257")
    cmd = [sys.executable, "-m", "ament_pep257.main", "--ignore", *PEP257_IGNORE, "--", *PATHS]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert "checking" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    _check(_by_file(r.stdout + r.stderr, r"^(\S+\.py):\d+ "), "pep257_clean.txt")
