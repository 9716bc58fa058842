"""The documentation site's sources: the generated CLI reference, the nav, the figures it shows."""

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


def _hook():
    spec = importlib.util.spec_from_file_location("cli_reference", DOCS / "hooks" / "cli_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_cli_reference_has_every_command_and_sub_command():
    """The generated reference has a section with the --help of every command and analyze sub-command."""
    from pidrobust.cli.main import build_parser

    text = _hook().reference()
    commands = build_parser()._subparsers._group_actions[0].choices
    for name in commands:
        assert f"`pidrobust {name}`" in text, name
    for sub in ("gamma", "sampling", "attenuation", "montecarlo"):
        assert f"`pidrobust analyze {sub}`" in text
    assert "--format {ros2-control,json,yaml}" in text


def test_the_marker_is_replaced_and_other_pages_are_left_alone():
    """on_page_markdown replaces the marker only."""
    hook = _hook()
    assert hook.on_page_markdown("plain", None, None, None) == "plain"
    assert hook.MARKER not in hook.on_page_markdown(f"# CLI\n{hook.MARKER}\n", None, None, None)


def test_nav_lists_every_page_and_every_notebook():
    """mkdocs.yml's nav names every Markdown page of docs/ and every notebook; the figures exist."""
    yaml = pytest.importorskip("yaml")
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    listed = set()

    def walk(items):
        for item in items:
            for value in item.values():
                walk(value) if isinstance(value, list) else listed.add(value)

    walk(config["nav"])
    pages = {str(p.relative_to(DOCS)) for p in DOCS.glob("*.md")}
    notebooks = {f"notebooks/{p.name}" for p in (ROOT / "notebooks").glob("*.ipynb")}
    assert pages | notebooks <= listed
    for page in DOCS.glob("*.md"):
        for image in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", page.read_text()):
            assert (DOCS / image).is_file(), (page.name, image)
