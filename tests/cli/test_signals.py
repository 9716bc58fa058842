"""Ctrl-C and SIGTERM end every command at any moment, every time (issue 23): a signal that lands
inside numba's compiler (which swallowed the KeyboardInterrupt: the sweep ran on and exited 0)
is delivered again once the compiler is left.

Each try starts the command in a fresh process and sends the signal at a random moment (seeded:
the same moments every run) from its start-up (imports, compilation, typing of typed lists) to
its last steps; the command must end with 130 (SIGINT) or 143 (SIGTERM), within seconds. A
signal while Python still imports the package (before ``main`` installs its handlers) ends it
the default way (killed by the signal; for SIGINT with Python's KeyboardInterrupt traceback).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import pidrobust

SRC = str(Path(pidrobust.__file__).parents[1])

#: A sweep of the paper arm (mimic joints: several rows make a numba typed list), 15 s or more:
#: the signal always comes before its end.
SWEEP = "[base]\nduration = 60\n[grid]\ngamma = [0.02, 0.025, 0.03, 0.035]\nkv = [20.0, 25.0]\n"

#: (command, signal) of each try; the moment of each is drawn below.
TRIES = [("sweep", signal.SIGINT)] * 6 + [("sweep", signal.SIGTERM)] * 3 + [("simulate", signal.SIGINT)] * 2
EXPECTED = {signal.SIGINT: 130, signal.SIGTERM: 143}
MOMENTS = np.random.default_rng(23).uniform(0.1, 4.0, size=len(TRIES))


def _start(command: str, tmp: Path) -> subprocess.Popen:
    if command == "sweep":
        (tmp / "s.toml").write_text(SWEEP)
        argv = ["sweep", str(tmp / "s.toml"), "--out", str(tmp / "out")]
    else:
        argv = ["simulate", "--duration", "200", "--out", str(tmp / "run.npz")]
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.Popen(
        [sys.executable, "-m", "pidrobust", *argv],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # our Ctrl-C never reaches pytest
    )


@pytest.mark.parametrize(
    "command, signum, moment",
    [(c, s, float(m)) for (c, s), m in zip(TRIES, MOMENTS, strict=True)],
    ids=[f"{c}-{signal.Signals(s).name}-{m:.2f}s" for (c, s), m in zip(TRIES, MOMENTS, strict=True)],
)
def test_a_signal_at_any_moment_ends_the_command(command, signum, moment, tmp_path):
    """The command ends with 128 + the signal's number, with one line on stderr, whatever it was doing."""
    process = _start(command, tmp_path)
    try:
        time.sleep(moment)
        if process.poll() is not None:
            pytest.skip(f"the command ended before {moment:.2f} s (status {process.returncode})")
        process.send_signal(signum)
        try:
            _, err = process.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{command} still running 60 s after {signal.Signals(signum).name} at {moment:.2f} s")
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    if process.returncode == -signum and "pidrobust/cli/" not in err:
        return  # the signal came while Python imported the package, before main() took it: the default ending
    assert process.returncode == EXPECTED[signum], err[-3000:]
    assert "Traceback" not in err, err[-3000:]
    assert err.strip().splitlines()[-1].endswith("interrupted" if signum == signal.SIGINT else "terminated"), err
