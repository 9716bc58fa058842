"""Worker processes die with their parent; SIGTERM and SIGINT stop a command cleanly (Linux)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc; Linux only")


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(x) for x in f.read().split()]
    except FileNotFoundError:
        return []


def _wait(predicate, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


POOL = """
import os, time
from pidrobust.batch.runner import make_executor
pool = make_executor(2)
futures = [pool.submit(time.sleep, 60) for _ in range(2)]
time.sleep(1.0)
print(" ".join(str(p) for p in pool._processes), flush=True)
time.sleep(60)
"""


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_pool_workers_die_with_their_parent(sig):
    """Workers of make_executor are gone within seconds of their parent's death, even by SIGKILL."""
    parent = subprocess.Popen([sys.executable, "-c", POOL], stdout=subprocess.PIPE, text=True)
    workers = [int(p) for p in parent.stdout.readline().split()]
    assert len(workers) == 2 and all(_alive(w) for w in workers)
    parent.send_signal(sig)
    parent.wait(timeout=10)
    try:
        assert _wait(lambda: not any(_alive(w) for w in workers), 5), "orphaned workers"
    finally:
        for w in workers:
            if _alive(w):
                os.kill(w, signal.SIGKILL)


def test_sigterm_stops_a_command_and_its_workers(tmp_path):
    """SIGTERM during `analyze montecarlo --jobs 2` exits 143 with one line, workers stopped at once."""
    cmd = [sys.executable, "-m", "pidrobust", "analyze", "montecarlo", "--jobs", "2", "--samples", "40"]
    proc = subprocess.Popen([*cmd, "--duration", "5"], cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    assert _wait(lambda: len(_children(proc.pid)) >= 2, 60), "no workers started"
    workers = _children(proc.pid)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=30)[1]
    try:
        assert proc.returncode == 143, err
        assert err.strip().splitlines()[-1] == "pidrobust analyze montecarlo: terminated"
        assert "Traceback" not in err
        assert _wait(lambda: not any(_alive(w) for w in workers), 5)
    finally:
        for w in workers:
            if _alive(w):
                os.kill(w, signal.SIGKILL)


def test_ctrl_c_works_when_started_with_sigint_ignored(tmp_path):
    """A command started as a background job (SIGINT ignored) still stops on SIGINT, status 130."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "pidrobust", "simulate", "--duration", "200", "--dt", "1e-5", "--log-every", "1000"],
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )
    time.sleep(4)
    proc.send_signal(signal.SIGINT)
    try:
        err = proc.communicate(timeout=20)[1]
    finally:
        proc.kill()
    # 130, or ended by SIGINT itself (-2) when the interrupt lands in an import: a shell reports both as 130
    assert proc.returncode in (130, -signal.SIGINT), err
    assert err.strip().splitlines()[-1] == "pidrobust simulate: interrupted"


def test_an_interrupt_a_library_swallowed_still_reports_interrupted(monkeypatch, capsys):
    """A Ctrl-C that a library catches and turns into its own error (numba's compiler interrupted
    in a callback raises RuntimeError) still ends the command with status 130 and one line."""
    from pidrobust.cli import main as cli_main
    from pidrobust.cli import simulate as cli_simulate

    def swallowing(args):
        try:
            os.kill(os.getpid(), signal.SIGINT)  # the command's handler raises KeyboardInterrupt here ...
            time.sleep(2)
        except KeyboardInterrupt:
            pass  # ... which the library swallows
        raise RuntimeError("no compiled object yet for <Library 'step'>")

    monkeypatch.setattr(cli_simulate, "cmd_simulate", swallowing)
    assert cli_main.main(["simulate"]) == 130
    assert capsys.readouterr().err.strip() == "pidrobust simulate: interrupted"
    monkeypatch.setattr(cli_simulate, "cmd_simulate", lambda args: (_ for _ in ()).throw(RuntimeError("a bug")))
    with pytest.raises(RuntimeError, match="a bug"):  # without a signal, an error stays an error
        cli_main.main(["simulate"])
