"""Every test file imports what it uses, so that it passes alone and in any order.

Ruff's F821 catches a name used and never bound; what it cannot see is an attribute chain through
the package, ``pidrobust.studies.paper.cases.trajectory()``, that works only when an earlier file
happened to import ``pidrobust.studies.paper.cases``. This check reads each test file's syntax tree
(no import, no collection: a fraction of a second for the whole suite): the longest prefix of such a
chain that names a module of the package must be imported in that file (``import <module>`` or an
import of a module below it). Top-level names of ``pidrobust`` (its façade, imported on first use)
need nothing more, and an import loads the packages above it: ``from pidrobust.studies import paper``
imports ``pidrobust.studies.paper``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1]
SRC = TESTS.parent / "src"


def _is_module(dotted: str) -> bool:
    path = SRC.joinpath(*dotted.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def _chain(node: ast.Attribute) -> list[str] | None:
    """``["pidrobust", "a", "b"]`` for ``pidrobust.a.b``, or None for a chain not rooted at the name."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name) and node.id == "pidrobust":
        return ["pidrobust", *reversed(parts)]
    return None


def unimported_modules(source: str) -> set[str]:
    """The package modules that ``source`` reaches through an attribute chain without importing them."""
    tree = ast.parse(source)
    modules: set[str] = set()  # what the file's imports load: each module and, below it, a module imported from it
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            modules.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            modules.add(node.module)
            modules.update(f"{node.module}.{a.name}" for a in node.names if _is_module(f"{node.module}.{a.name}"))
    imported = {".".join(m.split(".")[:i]) for m in modules for i in range(1, m.count(".") + 2)}
    missing = set()
    for node in ast.walk(tree):
        chain = _chain(node) if isinstance(node, ast.Attribute) else None
        if chain is None:
            continue
        prefixes = [".".join(chain[:i]) for i in range(len(chain), 2, -1)]  # deeper than pidrobust.<top>
        module = next((p for p in prefixes if _is_module(p)), None)
        if module is not None and module not in imported:
            missing.add(module)
    return {m for m in missing if not any(other.startswith(m + ".") for other in missing)}  # the deepest only


FILES = sorted(TESTS.rglob("*.py"))


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(TESTS)))
def test_file_imports_what_it_uses(path):
    """A test file (conftest included) imports every package module it reaches as an attribute."""
    missing = unimported_modules(path.read_text())
    assert not missing, f"{path.relative_to(TESTS)} uses {sorted(missing)} without importing them"


def test_the_check_sees_a_chain_not_imported():
    """The check fails on a chain whose module is not imported, and passes once it is."""
    used = "import pidrobust\n\ndef f():\n    return pidrobust.studies.paper.cases.trajectory()\n"
    assert unimported_modules(used) == {"pidrobust.studies.paper.cases"}
    assert unimported_modules("import pidrobust.studies.paper.cases\n" + used) == set()
    assert unimported_modules("import pidrobust\npidrobust.load_robot('paper')\n") == set()
