"""``pidrobust tune``: the interactive tuner (`pidrobust.viz.tuner.Tuner`) as a page in the browser.

    pidrobust tune --robot paper                        # the paper's case 1
    pidrobust tune --robot ur5 --dt 5e-4 --torque-limit urdf --no-browser --port 8870
    pidrobust tune --spec tuned.toml                    # go on from a saved setting

The options are ``pidrobust simulate``'s (the spec grammar, `pidrobust.cli.simulate.spec_from_args`):
they are the tuner's scenario and its sliders' starting values (`Tuner.from_spec`). The page is a
notebook of one cell rendered by Voila (``pip install 'pidrobust[app]'``): the widget only, no code.
Voila listens on 127.0.0.1 only, on ``--port`` (default: a free one), and the printed URL carries a
token; the kernel runs in the directory ``pidrobust tune`` was started in, where the page's Save
buttons write. Ctrl-C (status 130) or SIGTERM (143) stops Voila, its kernel and the kernel's
Meshcat server; none outlives the command (`pidrobust._processes.stop_tree`; each dies with its
parent if this command is killed).
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pidrobust.cli.common import count
from pidrobust.cli.simulate import add_scenario_options, spec_from_args

__all__ = ["notebook", "register"]

#: How long Voila may take to listen [s].
START_TIMEOUT = 60.0
LOOPBACK = "127.0.0.1"


def register(sub) -> None:
    """Add ``pidrobust tune`` to the sub-command parsers ``sub``."""
    p = sub.add_parser(
        "tune",
        help="the interactive tuner as a browser page (Voila, 127.0.0.1 only): sliders, live 3D, Save",
        description="Serve the interactive tuner of one scenario as a page (Voila on 127.0.0.1, a token in "
        "the printed URL): the law's gains, the control period, friction, payload and disturbance as sliders, "
        "the run's figure, metrics and Meshcat view redrawn at each move, Save buttons for the spec (TOML) and "
        "the ros2_control gains. The options are simulate's. Serves until Ctrl-C or SIGTERM.",
    )
    add_scenario_options(p, metrics_after=False)
    p.add_argument(
        "--port", type=count(65535, 0), default=0, help="the page's port on 127.0.0.1 (default 0: a free port)"
    )
    p.add_argument("--no-browser", action="store_true", help="print the URL only; do not open a browser")
    p.set_defaults(func=cmd_tune)


def notebook(spec: dict, workdir: str | os.PathLike) -> dict:
    """The notebook (nbformat 4, as a dict) whose one cell shows the tuner of ``spec``, run in ``workdir``."""
    spec_json = json.dumps(spec, default=lambda x: x.tolist() if isinstance(x, np.ndarray) else str(x))
    source = (
        "import json, os\n"
        f"os.chdir({str(workdir)!r})  # where the Save buttons write\n"
        "from pidrobust.viz.tuner import Tuner\n"
        f"tuner = Tuner.from_spec(json.loads({spec_json!r}))\n"
        "tuner.widget"
    )
    return {
        "cells": [
            {
                "cell_type": "code",
                "execution_count": None,
                "id": "tuner",
                "metadata": {},
                "outputs": [],
                "source": source,
            }
        ],
        "metadata": {
            "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
            "language_info": {"name": "python"},
        },
        "nbformat": 4,
        "nbformat_minor": 5,
    }


def _free_port() -> int:
    with socket.socket() as s:
        s.bind((LOOPBACK, 0))
        return s.getsockname()[1]


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex((LOOPBACK, port)) == 0


def cmd_tune(args: argparse.Namespace) -> int:
    """Serve the tuner page until interrupted; returns the exit status (130 / 143 come from main)."""
    from pidrobust._processes import die_with_parent, stop_tree
    from pidrobust.exceptions import ParameterError, ViewerError
    from pidrobust.io.scenario_spec import build_scenario
    from pidrobust.viz.tuner import Tuner

    spec = spec_from_args(args)
    Tuner.spec_settings(spec)  # a bad value fails here, with one line, not in the page
    build_scenario(spec)
    try:
        import ipywidgets  # noqa: F401
        import voila  # noqa: F401
    except ImportError as exc:
        raise ParameterError(
            f"pidrobust tune needs Voila and ipywidgets ({exc}): pip install 'pidrobust[app]'"
        ) from None
    port = args.port or _free_port()
    if args.port and _listening(port):
        raise ParameterError(f"port {port} on {LOOPBACK} is taken; give another --port (or none: a free one)")
    token = secrets.token_urlsafe(24)
    with tempfile.TemporaryDirectory(prefix="pidrobust-tune-") as tmp:
        page = Path(tmp) / "pidrobust-tuner.ipynb"
        page.write_text(json.dumps(notebook(spec, os.getcwd())), encoding="utf-8")
        env = {**os.environ, "JUPYTER_RUNTIME_DIR": str(Path(tmp) / "runtime"), "MPLBACKEND": "Agg"}
        cmd = [
            sys.executable,
            "-m",
            "voila",
            str(page),
            "--no-browser",
            f"--Voila.ip={LOOPBACK}",
            f"--port={port}",
            "--Voila.port_retries=0",
            f"--token={token}",
            "--show_tracebacks=True",
        ]
        parent = os.getpid()
        with open(Path(tmp) / "voila.log", "w+b") as log:
            # its own session: a Ctrl-C reaches this command, which stops the tree in order
            proc = subprocess.Popen(
                cmd,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
                start_new_session=True,
                preexec_fn=lambda: die_with_parent(parent),
            )
            try:
                _wait_listening(proc, port, log)
                url = f"http://{LOOPBACK}:{port}/?token={token}"
                print(f"pidrobust tuner of {spec['robot']!r} ({spec['controller']}): {url}")
                print("serving on 127.0.0.1 only; press Ctrl-C to stop", flush=True)
                if not args.no_browser:
                    import webbrowser

                    webbrowser.open(url, new=2)
                while proc.poll() is None:
                    time.sleep(0.2)
                raise ViewerError(f"Voila exited unexpectedly (status {proc.returncode}); its log: {_tail(log)!r}")
            finally:
                stop_tree(proc)


def _wait_listening(proc: subprocess.Popen, port: int, log) -> None:
    from pidrobust.exceptions import ViewerError

    deadline = time.monotonic() + START_TIMEOUT
    while not _listening(port):
        if proc.poll() is not None or time.monotonic() > deadline:
            state = (
                f"exit status {proc.returncode}"
                if proc.poll() is not None
                else f"not listening after {START_TIMEOUT:g} s"
            )
            raise ViewerError(f"Voila did not start ({state}); its log: {_tail(log)!r}")
        time.sleep(0.1)


def _tail(log, limit: int = 1500) -> str:
    log.flush()
    log.seek(0)
    return log.read().decode(errors="replace").strip()[-limit:]
