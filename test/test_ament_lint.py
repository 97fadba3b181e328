# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Run ament's linters (ros-jazzy-ament-flake8 / -pep257 wheels) with the project's configuration.

flake8: ament_flake8's own configuration plus the project conventions in test/lint/flake8.ini
(double quotes, PEP 8 import groups, E203 off for black). pep257: the ament convention, except
that a docstring's summary starts on its first line (D212 checked, D213 not), as everywhere in
this project.

Every Python file under :data:`PATHS` must pass both, new files included: there is no list of
exceptions. ament_copyright has no pip wheel (none on the registry): the copyright header is
checked by test/test_copyright.py instead.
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
FLAKE8_ERROR = r"^(\S+\.py):\d+:\d+: [A-Z]+\d+ "
PEP257_ERROR = r"^(\S+\.py):\d+ "


def _by_file(output: str, pattern: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for line in output.splitlines():
        m = re.match(pattern, line)
        if m:
            out.setdefault(m.group(1), []).append(line)
    return out


def _flake8(paths: list[str], cwd: Path = REPO) -> dict[str, list[str]]:
    cmd = [sys.executable, "-m", "ament_flake8.main", "--config", str(LINT / "flake8.ini"), *paths]
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=600)
    assert "files checked" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    return _by_file(r.stdout, FLAKE8_ERROR)


def _pep257(paths: list[str], cwd: Path = REPO) -> dict[str, list[str]]:
    cmd = [sys.executable, "-m", "ament_pep257.main", "--ignore", *PEP257_IGNORE, "--", *paths]
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=600)
    assert "checking" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    return _by_file(r.stdout + r.stderr, PEP257_ERROR)


def _check(linter: str, found: dict[str, list[str]]) -> None:
    broken = {f: errs[:3] for f, errs in sorted(found.items())}
    total = sum(len(e) for e in found.values())
    assert not broken, f"{linter}: {total} errors in {len(broken)} files: {broken}"


def test_the_output_parsers_see_real_errors(tmp_path: Path) -> None:
    pytest.importorskip("ament_flake8")
    pytest.importorskip("ament_pep257")
    bad = tmp_path / "bad.py"
    bad.write_text(
        'def f() -> None:\n    """Not imperative, and no period"""\n    x = ' + "1" * 99 + "\n"
    )
    assert any(" E501 " in e for e in _flake8(["bad.py"], tmp_path).get("bad.py", []))
    assert any("D400" in e for e in _pep257(["bad.py"], tmp_path).get("bad.py", []))


def test_ament_flake8() -> None:
    pytest.importorskip("ament_flake8")
    _check("flake8", _flake8(PATHS))


def test_ament_pep257() -> None:
    pytest.importorskip("ament_pep257")
    _check("pep257", _pep257(PATHS))
