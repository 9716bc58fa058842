"""Where the real Panda log of Gaz et al. 2019 is: ``<repo>/../shared/data/panda-gaz-2019``, or
``$PIDROBUST_DATA/panda-gaz-2019`` (or ``$PIDROBUST_DATA`` itself when it holds the files). It is
never copied into the project (GPL-3.0 data): the tests that use it skip when it is absent."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LOG = "exciting_traj_1.npz"


def panda_folder() -> Path | None:
    """The folder holding ``exciting_traj_1.npz`` and ``published_model.json``, or None."""
    candidates = []
    if os.environ.get("PIDROBUST_DATA"):
        base = Path(os.environ["PIDROBUST_DATA"])
        candidates += [base / "panda-gaz-2019", base]
    candidates.append(ROOT.parent / "shared" / "data" / "panda-gaz-2019")
    return next((c for c in candidates if (c / LOG).is_file()), None)


def panda_log() -> Path:
    """The real log's path; skips the test when the data are absent."""
    folder = panda_folder()
    if folder is None:
        pytest.skip("the real Panda log (../shared/data/panda-gaz-2019, or $PIDROBUST_DATA) is absent")
    return folder / LOG
