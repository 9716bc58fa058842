"""Text output of every command: one table renderer and one progress reporter, both from rich.

- `format_table` renders rows of cells as plain-text columns two spaces apart (no colour, no
  markup: ``[rad]`` in a cell stays ``[rad]``). With a ``width`` (a terminal's,
  `terminal_width`) a wide table is split into blocks of columns led by the first one (per
  joint rows stay rows) and long text wraps; without one nothing is split or wrapped, as files and
  pipes need.
- `Progress` draws a rich progress bar on stderr while a long command runs, and is silent
  when stderr is not a terminal or the ``CI`` environment variable is set.
- `plain_streams` makes stdout and stderr print in any encoding: a character the stream cannot
  encode is written in a plain spelling (`plain`: "—" as "-", "γ" as "gamma", "≤" as "<=", "²"
  as "^2", an accented letter without its accent, else "?"), never an error that loses what was
  computed (``PYTHONIOENCODING=ascii``, ``LC_ALL=C`` without UTF-8 mode).

A leaf module: any layer may use it (a design's table, the paper's tables, the command line).
"""

from __future__ import annotations

import codecs
import contextlib
import io
import os
import shutil
import sys
import unicodedata
from collections.abc import Sequence
from typing import Any

from rich.console import Console
from rich.table import Table
from rich.text import Text

__all__ = ["PLAIN", "Progress", "format_table", "plain", "plain_streams", "terminal_width"]

_UNLIMITED = 1_000_000


def terminal_width() -> int | None:
    """Columns of the terminal stdout writes to, or None when stdout is not a terminal (no wrapping)."""
    try:
        if not sys.stdout.isatty():
            return None
    except (AttributeError, ValueError):  # a closed or replaced stream
        return None
    return shutil.get_terminal_size().columns


def format_table(
    rows: Sequence[Sequence[Any]],
    align: str = "r",
    *,
    rule_after_header: bool = False,
    width: int | None = None,
    strip: bool | None = None,
    keys: int = 1,
) -> str:
    """Rows of cells as text columns two spaces apart (the first row is the header).

    A table wider than ``width`` is split into blocks of columns, each led by the ``keys`` first
    columns (the joint, say), one under the other, so that numbers are never cut; a block still too
    wide (a long text column) has its cells wrapped at word boundaries.

    Args:
        rows: the cells, row by row (``str()`` of each is shown as is).
        align: one ``'l'`` or ``'r'`` per column; a shorter string repeats its last letter.
        rule_after_header: a line of ``-`` under each header cell.
        width: the line length to fit in (a terminal's, `terminal_width`); None never splits
            nor wraps (files, pipes).
        strip: strip trailing spaces of each line; default when the last column is left-aligned.
        keys: the leading columns repeated in each block of a split table.
    """
    cells = [[str(c) for c in r] for r in rows]
    ncol = len(cells[0])
    align = (align + align[-1] * ncol)[:ncol]
    widths = [max(len(r[i]) for r in cells) for i in range(ncol)]
    if rule_after_header:
        cells.insert(1, ["-" * w for w in widths])
    if strip is None:
        strip = align[-1] == "l" or width is not None
    blocks = [list(range(ncol))]
    lead = list(range(min(max(int(keys), 1), ncol - 1)))
    if width is not None and sum(widths) + 2 * (ncol - 1) > width and ncol > len(lead) + 1:
        blocks = [list(lead)]
        for i in range(len(lead), ncol):
            used = sum(widths[j] + 2 for j in blocks[-1])
            if len(blocks[-1]) > len(lead) and used + widths[i] > width:
                blocks.append(list(lead))
            blocks[-1].append(i)
    return "\n\n".join(
        _render([[r[i] for i in block] for r in cells], [align[i] for i in block], width, strip) for block in blocks
    )


def _render(cells: list[list[str]], align: list[str], width: int | None, strip: bool) -> str:
    table = Table(box=None, show_header=False, show_edge=False, pad_edge=False, padding=(0, 1), expand=False)
    for a in align:
        table.add_column(justify="left" if a == "l" else "right", no_wrap=width is None, overflow="fold")
    for r in cells:
        table.add_row(*(Text(c) for c in r))
    out = io.StringIO()
    console = Console(
        file=out,
        width=width or _UNLIMITED,
        color_system=None,
        force_terminal=False,
        highlight=False,
        markup=False,
        emoji=False,
        soft_wrap=False,
        legacy_windows=False,
    )
    console.print(table)
    lines = out.getvalue().rstrip("\n").split("\n")
    return "\n".join(line.rstrip() for line in lines) if strip else "\n".join(lines)


class Progress:
    """A progress bar on stderr (rich): ``label ━━━━━╺━━━ done/total elapsed``, redrawn in place.

    Silent unless stderr is a terminal and the ``CI`` environment variable is unset. Call it as
    ``progress(done, total)`` or ``progress(done, total, label)`` (the signature every runner's
    ``progress`` callback has); `close` (or leaving the ``with`` block) ends the bar.

    Args:
        bar_width: the bar's width in characters (default rich's 40).
    """

    def __init__(self, bar_width: int = 0):
        self.bar_width = bar_width
        self.interactive = sys.stderr.isatty() and not os.environ.get("CI")
        self._bar = None
        self._task = None

    def __call__(self, done: int, total: int, label: str | None = None) -> None:
        if not self.interactive:
            return
        if self._bar is None:
            from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
            from rich.progress import Progress as RichProgress

            self._bar = RichProgress(
                TextColumn("{task.description}", markup=False),
                BarColumn(bar_width=self.bar_width or 40),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                console=Console(file=sys.stderr, highlight=False),
            )
            self._task = self._bar.add_task(label or "", total=total, completed=done)
            self._bar.start()
        self._bar.update(self._task, completed=done, total=total, description=label or "")

    def close(self) -> None:
        """Stop the bar and leave it drawn, the cursor on a new line (nothing when none was drawn)."""
        if self._bar is not None:
            self._bar.refresh()
            self._bar.stop()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


#: Plain spellings of characters that output may hold, for a stream that cannot encode them.
PLAIN = {
    "\u2014": "-",  # em dash
    "\u2013": "-",  # en dash
    "\u2212": "-",  # minus
    "\u2026": "...",
    "\u2018": "'",
    "\u2019": "'",
    "\u201c": '"',
    "\u201d": '"',
    "\u2264": "<=",
    "\u2265": ">=",
    "\u2260": "!=",
    "\u2248": "~",
    "\u00b1": "+/-",
    "\u00d7": "x",
    "\u00b7": "*",
    "\u2192": "->",
    "\u2190": "<-",
    "\u221e": "inf",
    "\u221a": "sqrt",
    "\u222b": "integral",
    "\u2016": "||",
    "\u00b0": " deg",
    "\u00b2": "^2",
    "\u00b3": "^3",
    "\u00b9": "^1",
    "\u207b": "^-",
    "\u00b5": "u",  # micro sign
    "\u03bc": "u",  # mu (as in us)
    "\u2501": "-",  # rich's progress bar
    "\u257a": "-",
    "\u2578": "-",
    "\u2022": "*",
    "\u2713": "ok",
    "\u2717": "x",
}
_GREEK = "alpha beta gamma delta epsilon zeta eta theta iota kappa lambda mu nu xi omicron pi rho sigma sigma tau upsilon phi chi psi omega"
for _i, _name in enumerate(_GREEK.split()):
    if _name != "mu":
        PLAIN.setdefault(chr(0x3B1 + _i), _name)  # α ... ω
        PLAIN.setdefault(chr(0x391 + _i), _name.capitalize())  # Α ... Ω
del _i, _name


def plain(text: str) -> str:
    """``text`` in ASCII: each character of `PLAIN` in its plain spelling, an accented letter
    without its accent (NFKD), anything else as ``?``."""
    out = []
    for ch in text:
        if ord(ch) < 128:
            out.append(ch)
        elif ch in PLAIN:
            out.append(PLAIN[ch])
        else:
            base = unicodedata.normalize("NFKD", ch).encode("ascii", "ignore").decode()
            out.append(base or "?")
    return "".join(out)


def _plain_errors(exc: UnicodeError):
    """The codec error handler ``pidrobust.plain``: what a stream cannot encode, spelled plainly."""
    if not isinstance(exc, UnicodeEncodeError):
        raise exc
    return plain(exc.object[exc.start : exc.end]), exc.end


codecs.register_error("pidrobust.plain", _plain_errors)

#: Error handlers `plain_streams` replaces: Python's defaults for stdout (strict) and stderr.
_DEFAULT_ERRORS = ("strict", "backslashreplace", "surrogateescape")


@contextlib.contextmanager
def plain_streams(*streams):
    """Within the block, ``streams`` (default stdout and stderr) write what their encoding cannot
    encode in a plain spelling (`plain`) instead of raising UnicodeEncodeError; the streams' own
    settings come back after. A handler the user chose (``PYTHONIOENCODING=ascii:replace``) stays."""
    streams = streams or (sys.stdout, sys.stderr)
    changed = []
    for stream in streams:
        errors = getattr(stream, "errors", None)
        if errors in _DEFAULT_ERRORS and hasattr(stream, "reconfigure"):
            with contextlib.suppress(ValueError, OSError, io.UnsupportedOperation):  # closed, or not reconfigurable
                stream.reconfigure(errors="pidrobust.plain")
                changed.append((stream, errors))
    try:
        yield
    finally:
        for stream, errors in changed:
            with contextlib.suppress(ValueError, OSError):
                stream.reconfigure(errors=errors)
