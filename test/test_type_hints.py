# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Every public function and method of ego2hands_ros has type hints on all parameters and a return.

Public: the function's name and the names of its enclosing classes do not start with ``_``, and it
is not nested in another function. ``self`` / ``cls`` (the first parameter of a method that is not
a staticmethod) need no annotation; ``*args`` and ``**kwargs`` do. Checked from the source (AST),
so nothing is imported. No module is exempt.
"""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "ego2hands_ros"

Function = ast.FunctionDef | ast.AsyncFunctionDef


def _is_static(fn: Function) -> bool:
    return any(isinstance(d, ast.Name) and d.id == "staticmethod" for d in fn.decorator_list)


def _missing(fn: Function, in_class: bool) -> list[str]:
    """Return what ``fn`` lacks: parameter names, ``*name`` / ``**name``, or ``return``."""
    a = fn.args
    positional = [*a.posonlyargs, *a.args]
    if in_class and not _is_static(fn) and positional:
        positional = positional[1:]
    out = [p.arg for p in [*positional, *a.kwonlyargs] if p.annotation is None]
    if a.vararg is not None and a.vararg.annotation is None:
        out.append("*" + a.vararg.arg)
    if a.kwarg is not None and a.kwarg.annotation is None:
        out.append("**" + a.kwarg.arg)
    if fn.returns is None:
        out.append("return")
    return out


def unhinted(source: str) -> list[str]:
    """Return ``name(line): missing, ...`` for each public function of ``source`` lacking hints."""
    found: list[str] = []

    def visit(body: list[ast.stmt], prefix: str, in_class: bool) -> None:
        for node in body:
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                visit(node.body, f"{prefix}{node.name}.", True)
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if not node.name.startswith("_"):
                    missing = _missing(node, in_class)
                    if missing:
                        found.append(f"{prefix}{node.name}({node.lineno}): {', '.join(missing)}")
            elif isinstance(node, (ast.If, ast.Try)):
                # definitions under `if TYPE_CHECKING:` / `try: ... except ImportError:`
                blocks = [node.body, node.orelse]
                if isinstance(node, ast.Try):
                    blocks += [h.body for h in node.handlers] + [node.finalbody]
                for block in blocks:
                    visit(block, prefix, in_class)

    visit(ast.parse(source).body, "", False)
    return found


def _files() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def test_checker_sees_missing_hints() -> None:
    src = (
        "class A:\n"
        "    def ok(self, x: int) -> int: ...\n"
        "    def bad(self, x, *args: int, **kw) -> None: ...\n"
        "    @staticmethod\n"
        "    def st(x) -> None: ...\n"
        "    def _private(self, x): ...\n"
        "class _Hidden:\n"
        "    def f(self, x): ...\n"
        "def f(a: int, *, b=1): ...\n"
        "def g() -> None:\n"
        "    def inner(x): ...\n"
    )
    assert unhinted(src) == ["A.bad(3): x, **kw", "A.st(5): x", "f(9): b, return"]


def test_public_functions_have_type_hints() -> None:
    files = _files()
    assert len(files) > 50, f"found only {len(files)} modules under {PACKAGE}"
    bad: dict[str, list[str]] = {}
    for path in files:
        found = unhinted(path.read_text(encoding="utf-8"))
        if found:
            bad[str(path.relative_to(REPO))] = found
    total = sum(len(v) for v in bad.values())
    assert not bad, f"{total} public functions lack type hints (parameters or return): {bad}"
