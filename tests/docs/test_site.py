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


# ---------------------------------------------------------------------- the built site
#: Sphinx roles that mkdocstrings would print raw
SPHINX_ROLES = re.compile(r":(meth|func|data|class|mod|attr|exc|obj):(`|<code>)")


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The site built as CI builds it (``mkdocs build --strict``, every notebook executed)."""
    import subprocess
    import sys

    pytest.importorskip("mkdocs_jupyter", reason="the docs tools are not installed (pip install '.[test]')")
    pytest.importorskip("mkdocstrings", reason="the docs tools are not installed (pip install '.[test]')")
    out = tmp_path_factory.mktemp("site")
    env = {**__import__("os").environ, "NO_MKDOCS_2_WARNING": "1"}
    run = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet", "--site-dir", str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr[-4000:]
    return out


def _notebook_pages(site):
    return {p.stem: site / "notebooks" / p.stem / "index.html" for p in sorted((ROOT / "notebooks").glob("*.ipynb"))}


def _recorded_commands(page: str) -> list[bytes]:
    """The Meshcat commands of the first recorded view (an iframe srcdoc) of a page."""
    import base64
    import html

    start = page.index('<iframe srcdoc="') + len('<iframe srcdoc="')
    srcdoc = html.unescape(page[start : page.index('"', start)])
    commands = re.search(r"var commands = (\[.*?\]);", srcdoc, re.S).group(1)
    return [base64.b64decode(c) for c in re.findall(r'"([A-Za-z0-9+/=]+)"', commands)]


def test_site_notebook_pages_show_their_outputs(site):
    """Every notebook page carries its executed outputs: PNG figures, and no widget placeholder."""
    for name, path in _notebook_pages(site).items():
        page = path.read_text(encoding="utf-8")
        assert page.count("data:image/png;base64,") >= 1, f"{name}: no figure"
        assert "application/vnd.jupyter.widget-view+json" not in page, f"{name}: a widget view needing a CDN"
        assert "Traceback (most recent call last)" not in page and 'class="ansi-red-fg"' not in page, name


def test_site_meshcat_views_are_recorded_and_playable(site):
    """The Meshcat notebooks' pages hold self-contained views whose scene includes an animation."""
    pages = _notebook_pages(site)
    for name, views in (("02_meshcat_view", 3), ("05_interactive_tuning", 3)):
        page = pages[name].read_text(encoding="utf-8")
        assert page.count("<iframe srcdoc=") >= views, name
        assert "MeshCat.Viewer" in page, name
        assert any(b"set_animation" in c for c in _recorded_commands(page)), f"{name}: the view does not animate"


def test_site_tuner_page_shows_metrics_and_stability(site):
    """The tuner's page shows its metrics table (simulated beside predicted) and the stability check."""
    page = _notebook_pages(site)["05_interactive_tuning"].read_text(encoding="utf-8")
    assert page.count("pidrobust-metrics") >= 3 and "predicted max |e|" in page
    assert "largest stable period" in page


def test_site_api_reference_has_no_raw_sphinx_roles(site):
    """Docstrings render on the API page: no raw :meth:`...` / :func:`...` / :data:`...` roles."""
    text = (site / "api" / "index.html").read_text(encoding="utf-8")
    raw = sorted(set(m.group(0) for m in SPHINX_ROLES.finditer(text)))
    assert not raw, f"raw Sphinx roles on the API page: {raw}"
