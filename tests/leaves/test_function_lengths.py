"""No function in src/ over 80 lines, at most three over 60 (the charter's "small functions").

A function's length is its body from the first statement after the docstring to its end, blank
lines not counted (comments are). ``python tests/leaves/test_function_lengths.py`` lists those
over 60.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src" / "pidrobust"
LONG, LONGEST, MOST_LONG = 60, 80, 3
#: Functions over 80 lines still waiting for their split (each named with what owns it): none.
WAITING: set[str] = set()


def lengths(root: Path = SRC) -> dict[str, int]:
    """``"file:function"`` -> its length in lines (module notes), every function and method under root."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        text = path.read_text()
        lines = text.splitlines()
        for node in ast.walk(ast.parse(text)):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            body = node.body
            first = body[0]
            if (
                len(body) > 1
                and isinstance(first, ast.Expr)
                and isinstance(getattr(first, "value", None), ast.Constant)
            ):
                first = body[1]
            n = sum(1 for i in range(first.lineno, node.end_lineno + 1) if lines[i - 1].strip())
            key = f"{path.relative_to(root)}:{node.name}"
            out[key] = max(n, out.get(key, 0))
    return out


def test_no_function_is_over_80_lines_and_at_most_three_over_60():
    """Every function of the package is at most 80 lines (but those WAITING), and at most three exceed 60."""
    found = lengths()
    longest = sorted(k for k, n in found.items() if n > LONGEST and k not in WAITING)
    assert not longest, f"over {LONGEST} lines: {longest}"
    long = sorted(k for k, n in found.items() if n > LONG and k not in WAITING)
    assert len(long) <= MOST_LONG, f"{len(long)} functions over {LONG} lines (at most {MOST_LONG}): {long}"


def test_the_count_reads_bodies_without_docstrings_or_blank_lines(tmp_path):
    """A function's docstring and blank lines do not count; its statements and comments do."""
    (tmp_path / "m.py").write_text('def f():\n    """Doc.\n\n    more."""\n    x = 1\n\n    # note\n    return x\n')
    assert lengths(tmp_path) == {"m.py:f": 3}


if __name__ == "__main__":
    for name, n in sorted(lengths().items(), key=lambda kv: -kv[1]):
        if n > LONG:
            print(n, name)
