# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Every Python file of the project carries the copyright and SPDX licence header.

This is the check ``ament_copyright`` does in a ROS workspace. ament_copyright has no pip wheel
(the registry has none, unlike ament_flake8 / ament_pep257, see test_ament_lint.py), so the
project checks its own header here, and more strictly: the exact two lines below at the top of the
file (after a shebang line), the SPDX identifier equal to package.xml's ``<license>``, and LICENSE
being the Apache License 2.0 text itself.

Files under third_party/ keep their own upstream notices and must not be stamped with ours; the
project vendors no Python code (third_party/ holds tf2_msgs' interface definition only).
"""

from __future__ import annotations

import hashlib
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
HEADER = ["# Copyright 2026 The ego2hands_ros authors", "# SPDX-License-Identifier: Apache-2.0"]
#: sha256 of the Apache License 2.0 text (www.apache.org/licenses/LICENSE-2.0.txt) with every run
#: of whitespace collapsed to one space; the same digest as the LICENSE files of the colcon wheels
APACHE_2_0_NORMALISED_SHA256 = "0ffddef9e48f8a09aed5caf2d44f7ba1c1be2d9b8e0a6f693b1635b2d5566645"
#: searched when the tree is not a git checkout (an sdist, a copied source tree)
FALLBACK_ROOTS = ["ego2hands_ros", "launch", "test", "bags", "setup.py"]


def _tracked(pattern: str) -> list[str]:
    """Return the repository's regular files matching a git pathspec (symlinks left out)."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-s", "--", pattern],
            cwd=REPO,
            capture_output=True,
            text=True,
            check=True,
            timeout=60,
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return []
    files = []
    for line in out.splitlines():
        meta, path = line.split("\t", 1)
        if not meta.startswith("120000"):
            files.append(path)
    return files


def _python_files() -> list[str]:
    """Return the project's .py files: git-tracked ones, or a walk when git is unavailable."""
    files = _tracked("*.py")
    if not files:
        found: list[Path] = []
        for root in FALLBACK_ROOTS:
            p = REPO / root
            found += [p] if p.is_file() else sorted(p.rglob("*.py"))
        files = [str(f.relative_to(REPO)) for f in found if not f.is_symlink()]
    launch = [str(p.relative_to(REPO)) for p in sorted((REPO / "launch").glob("*.py"))]
    return sorted(set(files) | set(launch))


def _header_lines(path: Path) -> list[str]:
    lines = path.read_text(encoding="utf-8").splitlines()
    if lines and lines[0].startswith("#!"):
        lines = lines[1:]
    return lines[: len(HEADER)]


def test_header_helper_sees_what_it_should(tmp_path: Path) -> None:
    good = tmp_path / "good.py"
    good.write_text("#!/usr/bin/env python3\n" + "\n".join(HEADER) + '\n\n"""Doc."""\n')
    assert _header_lines(good) == HEADER
    bad = tmp_path / "bad.py"
    bad.write_text('"""Doc."""\n' + "\n".join(HEADER) + "\n")
    assert _header_lines(bad) != HEADER


def test_every_python_file_has_the_header() -> None:
    files = [f for f in _python_files() if not f.startswith("third_party/")]
    assert len(files) > 100, f"found only {len(files)} .py files: is the checkout complete?"
    missing = [f for f in files if _header_lines(REPO / f) != HEADER]
    assert not missing, (
        f"{len(missing)} files lack the two-line header {HEADER} at the top (after a shebang): "
        f"{missing[:20]}"
    )


def test_spdx_id_is_the_package_licence() -> None:
    licences = [e.text for e in ET.parse(REPO / "package.xml").getroot().findall("license")]
    spdx = HEADER[1].split(":", 1)[1].strip()
    assert licences == [spdx], f"package.xml declares {licences}, the headers say {spdx}"


def test_license_file_is_the_apache_2_0_text() -> None:
    text = (REPO / "LICENSE").read_text(encoding="utf-8")
    digest = hashlib.sha256(" ".join(text.split()).encode()).hexdigest()
    assert digest == APACHE_2_0_NORMALISED_SHA256, "LICENSE is not the Apache License 2.0 text"


def test_third_party_keeps_its_own_notices() -> None:
    third = _tracked("third_party/*") or [
        str(p.relative_to(REPO)) for p in (REPO / "third_party").rglob("*") if p.is_file()
    ]
    if not third:
        pytest.skip("no third_party/ in this tree")
    stamped = [f for f in third if HEADER[0] in (REPO / f).read_text(errors="replace")]
    assert not stamped, f"third-party files carry the project's header: {stamped}"
    for xml in (f for f in third if f.endswith("package.xml")):
        licences = [e.text for e in ET.parse(REPO / xml).getroot().findall("license")]
        assert licences and all(licences), f"{xml} declares no upstream licence"
