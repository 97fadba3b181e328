# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Run ament's linters (ros-jazzy-ament-flake8 / -pep257 wheels) with the project's configuration.

flake8: ament_flake8's own configuration plus the project conventions in test/lint/flake8.ini
(double quotes, PEP 8 import groups, E203 off for black). pep257: the ament convention, except
that a docstring's summary starts on its first line (D212 checked, D213 not), as everywhere in
this project.

Every Python file under :data:`PATHS` must pass both, except the files listed in
test/lint/pending.txt: files still being cleaned up, a list that only shrinks (a listed file that
passes both linters fails the test until its line is deleted). ament_copyright has no pip wheel
(none on the registry): the copyright header is checked by test/test_copyright.py instead.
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

pytestmark = pytest.mark.slow


def _pending() -> set[str]:
    lines = (LINT / "pending.txt").read_text().splitlines()
    return {ln.strip() for ln in lines if ln.strip() and not ln.startswith("#")}


def _by_file(output: str, pattern: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for line in output.splitlines():
        m = re.match(pattern, line)
        if m:
            out.setdefault(m.group(1), []).append(line)
    return out


def _flake8() -> dict[str, list[str]]:
    cmd = [sys.executable, "-m", "ament_flake8.main", "--config", str(LINT / "flake8.ini"), *PATHS]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert "files checked" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    return _by_file(r.stdout, FLAKE8_ERROR)


def _pep257() -> dict[str, list[str]]:
    cmd = [sys.executable, "-m", "ament_pep257.main", "--ignore", *PEP257_IGNORE, "--", *PATHS]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert "checking" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    return _by_file(r.stdout + r.stderr, PEP257_ERROR)


def _check(linter: str, found: dict[str, list[str]]) -> None:
    pending = _pending()
    broken = {f: errs[:3] for f, errs in sorted(found.items()) if f not in pending}
    print(
        f"{linter}: {len(found)} files with {sum(len(e) for e in found.values())} errors, "
        f"{len(found) - len(broken)} of them in test/lint/pending.txt ({len(pending)} listed)"
    )
    assert (
        not broken
    ), f"{linter} errors in {len(broken)} files not in test/lint/pending.txt: {broken}"


def test_pending_list_names_existing_files() -> None:
    gone = sorted(f for f in _pending() if not (REPO / f).is_file())
    assert not gone, f"test/lint/pending.txt names files that do not exist: {gone}"


@pytest.fixture(scope="module")
def flake8_errors() -> dict[str, list[str]]:
    pytest.importorskip("ament_flake8")
    return _flake8()


@pytest.fixture(scope="module")
def pep257_errors() -> dict[str, list[str]]:
    pytest.importorskip("ament_pep257")
    return _pep257()


def test_ament_flake8(flake8_errors: dict[str, list[str]]) -> None:
    _check("flake8", flake8_errors)


def test_ament_pep257(pep257_errors: dict[str, list[str]]) -> None:
    _check("pep257", pep257_errors)


def test_pending_list_only_names_files_that_still_fail(
    flake8_errors: dict[str, list[str]], pep257_errors: dict[str, list[str]]
) -> None:
    clean = sorted(f for f in _pending() if f not in flake8_errors and f not in pep257_errors)
    assert not clean, f"these files pass both linters now: delete them from pending.txt: {clean}"
