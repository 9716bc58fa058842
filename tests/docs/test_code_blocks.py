"""Every fenced code block of the README and of docs/ runs: a documented command that fails is a bug.

Shell blocks (```bash / sh / shell) run line by line (``a && b`` as its parts) and python blocks
as scripts, each in a fresh process, in a scratch directory that links the repository's
``examples/``, ``urdf/``, ``src/``, ``tests/``, ``notebooks/`` and ``pyproject.toml`` (so
``examples/my_arm.urdf`` and the ruff / import-linter configuration are found and nothing is
written into the repository). To keep the run short and self-contained:

- a ``pidrobust`` command whose parser has ``--duration`` runs with ``--duration 0.5`` when the
  line gives none (a long horizon is the command's default, not what the line shows; ``view``
  only with ``--case``), and the commands of :data:`SHORTER` get the options listed there;
- lines matching :data:`SKIP` are not run, each for the reason stated there;
- ``ruff format`` runs as ``ruff format --check`` (the test must not rewrite the sources);
- in python blocks ``input()`` returns at once (the live Meshcat example waits for Enter);
- a shell line that appears in several documents runs once.

A block preceded by ``<!-- docs-test: skip REASON -->`` is skipped with that reason.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
LINKED = ("examples", "urdf", "src", "tests", "notebooks", "benchmarks", "pyproject.toml")
SHELL = {"bash", "sh", "shell"}
PYTHON = {"python", "py"}
SHORT_DURATION = "0.5"

#: Commands whose defaults take long on a busy 2-core machine -> options that make them short,
#: appended when the line gives none of them (the defaults are measured in the README instead).
SHORTER: dict[str, str] = {
    "analyze sampling": "--gammas none --rtol 0.05 --periods 500",
    "analyze attenuation": "--signals 3 --search-starts 1 --search-steps 2 --power-steps 2",
}

#: Shell lines that are not run, with the reason.
SKIP: list[tuple[str, str]] = [
    (r"^pip install\b", "installs the project: CI (.ci/run) has installed it into this environment"),
    (r"^python -m pytest\b", "the test suite itself"),
    (r"^python benchmarks/bench\.py\b", "minutes of interleaved timing; its figures are in the README's Speed table"),
    (r"^pidrobust view\b(?!.*--html)", "serves the viewer until Ctrl-C (the --html lines run)"),
    (r"^pidrobust tune\b", "serves the tuner page until Ctrl-C (tests/notebooks/test_tuner_browser.py runs it)"),
    (r"^mkdocs serve\b", "serves the site until Ctrl-C (tests/docs/test_site.py builds it with --strict)"),
    (r"^mkdocs build\b", "tests/docs/test_site.py builds the site with mkdocs build --strict and checks its pages"),
    (r"^git clone\b", "needs the network"),
    (r"^cd\b", "the scratch directory stands for the clone"),
]

#: Shell commands that already exited 0 in this session (a line repeated in README and docs runs once).
_PASSED: set[str] = set()

_FENCE = re.compile(r"^(?P<indent> *)```(?P<lang>[\w+-]*)[^\n]*\n(?P<body>.*?)^(?P=indent)```\s*$", re.M | re.S)
_MARK = re.compile(r"<!--\s*docs-test:\s*skip\s+(?P<reason>.*?)\s*-->\s*$")


def _blocks():
    for doc in DOCUMENTS:
        text = doc.read_text(encoding="utf-8")
        for m in _FENCE.finditer(text):
            lang = m["lang"].lower()
            if lang not in SHELL | PYTHON:
                continue
            line = text.count("\n", 0, m.start()) + 1
            before = text[: m.start()].rstrip().splitlines()
            mark = _MARK.search(before[-1]) if before else None
            body = "\n".join(x[len(m["indent"]) :] for x in m["body"].splitlines())
            yield pytest.param(
                lang, body, mark["reason"] if mark else None, id=f"{doc.relative_to(ROOT)}:{line}:{lang}"
            )


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    d = tmp_path_factory.mktemp("docs-blocks")
    for name in LINKED:
        if (ROOT / name).exists():
            (d / name).symlink_to(ROOT / name)
    return d


def _env():
    env = dict(os.environ, MPLBACKEND="Agg", CI="1", PYTHONPATH=str(ROOT / "src"))
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    return env


def _duration_commands() -> set[str]:
    """'simulate', 'analyze gamma', ...: the pidrobust commands that take --duration."""
    from pidrobust.cli.main import build_parser

    found = set()

    def walk(parser, prefix):
        for action in parser._actions:
            if "--duration" in action.option_strings:
                found.add(prefix)
            choices = getattr(action, "choices", None)
            if isinstance(choices, dict):
                for name, sub in choices.items():
                    walk(sub, f"{prefix} {name}".strip())

    walk(build_parser(), "")
    return found


def shell_commands(body: str) -> list[tuple[str, str | None]]:
    """The commands of a shell block, each with None (run it) or the reason it is skipped."""
    out = []
    durations = _duration_commands()
    for raw in body.splitlines():
        line = raw.split("  #", 1)[0].strip() if "  #" in raw else raw.strip()
        if not line or line.startswith("#"):
            continue
        for part in (p.strip() for p in line.split("&&")):
            reason = next((why for pattern, why in SKIP if re.search(pattern, part)), None)
            if reason is None and part.startswith("pidrobust "):
                words = shlex.split(part)
                command = " ".join(w for w in words[1:3] if not w.startswith("-"))
                takes = command in durations or command.split(" ")[0] in durations
                if words[1] == "view" and "--case" not in words:
                    takes = False  # view's --duration is that of a --case run
                if "--duration" not in words and takes:
                    part += f" --duration {SHORT_DURATION}"
                extra = SHORTER.get(command)
                if extra and not set(extra.split()) & set(words):
                    part += f" {extra}"
            if re.match(r"^ruff format\b", part) and "--check" not in part:
                part = part.replace("ruff format", "ruff format --check", 1)
            out.append((part, reason))
    return out


@pytest.mark.parametrize("lang, body, skip_reason", list(_blocks()))
def test_code_block_runs(lang, body, skip_reason, scratch):
    """The block runs to exit status 0 (shell lines one by one; a python block as one script)."""
    if skip_reason:
        pytest.skip(skip_reason)
    if lang in PYTHON:
        prelude = "import builtins\nbuiltins.input = lambda *a, **k: ''\n"
        proc = subprocess.run(
            [sys.executable, "-c", prelude + body], cwd=scratch, env=_env(), capture_output=True, text=True, timeout=600
        )
        assert proc.returncode == 0, f"python block failed:\n{body}\n--- stderr:\n{proc.stderr[-3000:]}"
        return
    ran = 0
    for command, reason in shell_commands(body):
        if reason is not None:
            continue
        if command in _PASSED:  # the same line in another document: it ran already
            ran += 1
            continue
        proc = subprocess.run(command, shell=True, cwd=scratch, env=_env(), capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, f"{command!r} exited {proc.returncode}:\n{proc.stderr[-3000:]}"
        _PASSED.add(command)
        ran += 1
    if not ran:
        pytest.skip("; ".join(sorted({r for _, r in shell_commands(body) if r})))


def test_every_skip_states_a_reason():
    """Each skip rule names why, and the README's own blocks are found (the extraction works)."""
    assert all(len(why) > 10 for _, why in SKIP)
    ids = [p.id for p in _blocks()]
    assert sum(i.startswith("README.md") for i in ids) >= 8
