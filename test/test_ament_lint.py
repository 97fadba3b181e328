"""Run ament's linters (ros-jazzy-ament-flake8 / -pep257 wheels) with the project's configuration.

flake8: ament_flake8's own configuration plus two project conventions (test/lint/flake8.ini:
double quotes, PEP 8 import groups). pep257: the ament convention, except that a docstring's
summary starts on its first line (D212 checked, D213 not), as everywhere in this project.

Files that do not pass yet are listed in test/lint/*_pending.txt (a ratchet): every other file
must be clean, and a listed file that has become clean must leave the list. ament_copyright has
no pip wheel (none on the registry), so there is no copyright check here.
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
PEP257_IGNORE = ["D100", "D101", "D102", "D103", "D104", "D105", "D106", "D107", "D203", "D213",
                 "D404"]

pytestmark = pytest.mark.slow


def _pending(name: str) -> set[str]:
    lines = (LINT / name).read_text().splitlines()
    return {ln.strip() for ln in lines if ln.strip() and not ln.startswith("#")}


def _by_file(output: str, pattern: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for line in output.splitlines():
        m = re.match(pattern, line)
        if m:
            out.setdefault(m.group(1), []).append(line)
    return out


def _check(found: dict[str, list[str]], pending_file: str) -> None:
    pending = _pending(pending_file)
    new = {f: errs[:3] for f, errs in found.items() if f not in pending}
    assert not new, f"lint errors in files not listed in test/lint/{pending_file}: {new}"
    fixed = sorted(f for f in pending if f not in found and (REPO / f).is_file())
    assert not fixed, f"now clean, remove from test/lint/{pending_file}: {fixed}"
    gone = sorted(f for f in pending if not (REPO / f).is_file())
    assert not gone, f"no longer exist, remove from test/lint/{pending_file}: {gone}"


def test_ament_flake8() -> None:
    pytest.importorskip("ament_flake8")
    cmd = [sys.executable, "-m", "ament_flake8.main", "--config", str(LINT / "flake8.ini"), *PATHS]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert "files checked" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    _check(_by_file(r.stdout, r"^(\S+\.py):\d+:\d+: [A-Z]+\d+ "), "flake8_pending.txt")


def test_ament_pep257() -> None:
    pytest.importorskip("ament_pep257")
    cmd = [sys.executable, "-m", "ament_pep257.main", "--ignore", *PEP257_IGNORE, "--", *PATHS]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert "checking" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    _check(_by_file(r.stdout + r.stderr, r"^(\S+\.py):\d+ "), "pep257_pending.txt")
