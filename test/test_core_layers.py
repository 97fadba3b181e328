# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The core's three layers: a shared layer, four sibling stages on top of it, and synth above them.

- The shared layer (types, camera, errors, joints, geometry, handmodel, metrics, image,
  checkpoints, mediapipe_hands, draw) imports no stage and not synth.
- Each stage package (segmentation, pose2d, canonical3d, manofit) imports only the shared layer and
  itself: never another stage, never synth.
- Nothing in core imports from outside core (nodes, msgconv, bags, cli, ...).
Function-level (lazy) imports count too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parents[1] / "ego2hands_ros" / "core"
PKG = "ego2hands_ros.core"
STAGES = ("segmentation", "pose2d", "canonical3d", "manofit")
ABOVE = ("synth",)


def _module_of(path: Path, core: Path) -> str:
    rel = path.relative_to(core).with_suffix("")
    parts = [p for p in rel.parts if p != "__init__"]
    return ".".join([PKG, *parts])


def _imports(path: Path, core: Path) -> list[str]:
    """Absolute names of every ego2hands_ros module ``path`` imports (relative ones resolved)."""
    mod = _module_of(path, core)
    package = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                name = ".".join(base + ([node.module] if node.module else []))
                # "from . import x" / "from .. import x" name submodules
                out += [f"{name}.{a.name}" for a in node.names] if not node.module else [name]
            elif node.module:
                out.append(node.module)
    return [n for n in out if n.split(".")[0] == "ego2hands_ros"]


def _part(name: str) -> str:
    """Name the top-level part of core holding an absolute name ('' for core, None outside)."""
    if not name.startswith(PKG):
        return "<outside core>"
    rest = name[len(PKG) :].lstrip(".")
    return rest.split(".")[0] if rest else ""


def _violations(core: Path = CORE) -> list[str]:
    bad = []
    for path in sorted(core.rglob("*.py")):
        own = _part(_module_of(path, core))
        for name in _imports(path, core):
            target = _part(name)
            if target in ("", own):
                continue
            where = f"{path.relative_to(core)} imports {name}"
            if target == "<outside core>":
                bad.append(where + " (core must not import outside core)")
            elif own in STAGES and (target in STAGES or target in ABOVE):
                bad.append(where + " (a stage may import only the shared layer)")
            elif own not in STAGES and own not in ABOVE and (target in STAGES or target in ABOVE):
                bad.append(where + " (the shared layer may not import a stage or synth)")
    return bad


def test_stages_depend_only_on_the_shared_layer() -> None:
    assert list(CORE.rglob("*.py")), "core package not found"
    bad = _violations()
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize(
    "src, expect",
    [
        ("from ..synth.sampler import x\n", "a stage may import only"),
        ("def f():\n    from ..pose2d.backend import heatmap_crop\n", "a stage may import only"),
        ("from ... import msgconv\n", "outside core"),
    ],
)
def test_the_rule_catches_violations(tmp_path: Path, src: str, expect: str) -> None:
    core = tmp_path / "core"
    (core / "canonical3d").mkdir(parents=True)
    (core / "canonical3d" / "probe.py").write_text(src)
    (core / "geometry").mkdir()
    (core / "geometry" / "ok.py").write_text(
        "from ..errors import InputError\nfrom . import crop\n"
    )
    bad = _violations(core)
    assert len(bad) == 1 and expect in bad[0], bad
