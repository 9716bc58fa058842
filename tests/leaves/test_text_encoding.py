"""Text files are UTF-8 whatever the locale: every text read or write in pidrobust names its
encoding (under ``LC_ALL=C`` without UTF-8 mode Python's default is ASCII, which refused a "—"
in the paper's report and would refuse a URDF comment with an accent)."""

from __future__ import annotations

import ast
from pathlib import Path

import pidrobust

SRC = Path(pidrobust.__file__).parent


def _text_calls_without_encoding(tree: ast.AST) -> list[int]:
    """Lines of read_text / write_text / open(...) in text mode without an ``encoding=``."""
    lines = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call) or any(k.arg == "encoding" for k in node.keywords):
            continue
        func = node.func
        if isinstance(func, ast.Attribute) and func.attr in ("read_text", "write_text"):
            lines.append(node.lineno)
        elif isinstance(func, ast.Name) and func.id == "open":
            mode = (
                node.args[1] if len(node.args) > 1 else next((k.value for k in node.keywords if k.arg == "mode"), None)
            )
            if not (isinstance(mode, ast.Constant) and "b" in str(mode.value)):
                lines.append(node.lineno)
    return lines


def test_every_text_file_is_read_and_written_as_utf8():
    """No read_text / write_text / text-mode open() without encoding= in the package."""
    missing = {
        str(path.relative_to(SRC)): found
        for path in sorted(SRC.rglob("*.py"))
        if (found := _text_calls_without_encoding(ast.parse(path.read_text(encoding="utf-8"))))
    }
    assert not missing, missing
