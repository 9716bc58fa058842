"""A Meshcat server that listens on 127.0.0.1 only and dies with the process that started it.

meshcat 0.3.2's own server (``meshcat-server``, ``meshcat.Visualizer()``) serves HTTP and
websockets on every interface and outlives its parent. `MeshcatServer` starts meshcat's
own ``ZMQWebSocketBridge`` (same handlers, same viewer files) in a child process, with:

- the HTTP / websocket socket bound to ``127.0.0.1`` by us before the bridge is built, trying the
  next port while one is taken; the ZeroMQ socket on ``tcp://127.0.0.1:<ephemeral port>``;
- Linux ``PR_SET_PDEATHSIG`` (SIGKILL when the parent dies, even by SIGKILL) plus a poll of the
  parent pid every 0.5 s (other systems, and the moment before the signal is armed);
- ``close()`` on exit (``atexit``), on garbage collection and as a context manager.

``PR_SET_PDEATHSIG`` fires when the *thread* that started the child exits: start servers from a
thread that lives as long as you need them (the main thread, a notebook cell).

This file is also the child's program: the parent runs it by path (``runpy``), so the child
imports only the standard library, tornado, zmq and meshcat, not pidrobust or Pinocchio.
"""

from __future__ import annotations

import atexit
import json
import os
import selectors
import signal
import subprocess
import sys
import tempfile
import threading
import time
import types
import weakref

LOOPBACK = "127.0.0.1"
DEFAULT_PORT = 7000
DEFAULT_PORT_TRIES = 100
_PR_SET_PDEATHSIG = 1
_PARENT_POLL_SECONDS = 0.5


class MeshcatServer:
    """A running loopback-only Meshcat server (a child process).

    Args:
        port: the first HTTP port to try; the next ones are tried while taken (``tries`` in all).
            0 lets the system pick a free port.
        tries: how many consecutive ports to try, >= 1.
        timeout: how long to wait for the server to start [s].

    Attributes:
        port: the HTTP / websocket port it listens on (127.0.0.1).
        web_url: the viewer page, ``http://127.0.0.1:<port>/static/``.
        zmq_url: where `meshcat.Visualizer` sends commands (``tcp://127.0.0.1:<n>``).
        pid: the server's process id.
        requested_port: the ``port`` argument.

    Raises:
        ParameterError: bad ``port`` / ``tries`` / ``timeout``.
        ViewerError: the server did not start (no free port, meshcat missing, timeout).
    """

    def __init__(self, port: int = DEFAULT_PORT, *, tries: int = DEFAULT_PORT_TRIES, timeout: float = 20.0):
        from pidrobust.exceptions import ParameterError

        if not isinstance(port, int) or isinstance(port, bool) or not 0 <= port <= 65535:
            raise ParameterError(f"port must be an integer in [0, 65535] (0: any free port), got {port!r}")
        if not isinstance(tries, int) or tries < 1:
            raise ParameterError(f"tries must be an integer >= 1, got {tries!r}")
        if not timeout > 0:
            raise ParameterError(f"timeout must be > 0 [s], got {timeout!r}")
        self.requested_port = port
        self._log = tempfile.TemporaryFile()
        self._lock = threading.Lock()
        self._closed = False
        cmd = [
            sys.executable,
            "-u",
            "-c",
            "import runpy, sys; sys.argv = sys.argv[1:]; runpy.run_path(sys.argv[0], run_name='__main__')",
            os.path.abspath(__file__),
            "--port",
            str(port),
            "--tries",
            str(tries),
            "--parent-pid",
            str(os.getpid()),
        ]
        self._proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=self._log,
            close_fds=True,
            # Own session: a Ctrl-C in a notebook (sent to the kernel's process group) leaves it
            # running; it still dies with its parent (PR_SET_PDEATHSIG, parent poll).
            start_new_session=True,
        )
        self.pid = self._proc.pid
        try:
            info = self._read_startup_line(timeout)
        except BaseException:
            self._terminate()
            raise
        self.port = int(info["port"])
        self.web_url = str(info["web_url"])
        self.zmq_url = str(info["zmq_url"])
        _LIVE_SERVERS.add(self)

    # ------------------------------------------------------------------ startup
    def _read_startup_line(self, timeout: float) -> dict:
        from pidrobust.exceptions import ViewerError

        deadline = time.monotonic() + timeout
        buffer = b""
        with selectors.DefaultSelector() as sel:
            sel.register(self._proc.stdout, selectors.EVENT_READ)
            while b"\n" not in buffer:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise ViewerError(
                        f"the Meshcat server did not start within {timeout:g} s; its log: {self._log_tail()!r}"
                    )
                if sel.select(timeout=min(remaining, 0.2)):
                    chunk = os.read(self._proc.stdout.fileno(), 65536)
                    if not chunk:  # the child closed stdout: it exited
                        self._proc.wait(timeout=5)
                        break
                    buffer += chunk
                elif self._proc.poll() is not None:
                    break
        self._proc.stdout.close()
        line = buffer.split(b"\n", 1)[0]
        try:
            info = json.loads(line)
        except ValueError:
            info = None
        if not isinstance(info, dict) or "error" in info or "web_url" not in info:
            reason = info["error"] if isinstance(info, dict) and "error" in info else self._log_tail()
            raise ViewerError(
                f"the Meshcat server did not start (exit status {self._proc.poll()}): {reason}. "
                "Check that meshcat is installed (pip install meshcat) and that a port is free."
            )
        return info

    def _log_tail(self, limit: int = 2000) -> str:
        try:
            self._log.seek(0)
            return self._log.read().decode(errors="replace").strip()[-limit:]
        except (OSError, ValueError):
            return ""

    # ------------------------------------------------------------------ state
    @property
    def alive(self) -> bool:
        """True while the server process runs."""
        return not self._closed and self._proc.poll() is None

    @property
    def log(self) -> str:
        """What the server wrote to its standard error (connections, errors), last 2000 characters."""
        return self._log_tail()

    def __repr__(self) -> str:
        state = "running" if self.alive else "closed"
        return f"MeshcatServer({self.web_url!r}, pid={self.pid}, {state})"

    # ------------------------------------------------------------------ shutdown
    def close(self, timeout: float = 3.0) -> None:
        """Stop the server (SIGTERM, then SIGKILL after ``timeout`` [s]); safe to call twice."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self._terminate(timeout)
        _LIVE_SERVERS.discard(self)

    def _terminate(self, timeout: float = 3.0) -> None:
        if self._proc.poll() is None:
            try:
                self._proc.terminate()
                self._proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait(timeout=timeout)
            except ProcessLookupError:
                pass
        if self._proc.stdout is not None and not self._proc.stdout.closed:
            self._proc.stdout.close()
        self._log.close()

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        if getattr(self, "_proc", None) is not None and not getattr(self, "_closed", True):
            self.close()


_LIVE_SERVERS: weakref.WeakSet[MeshcatServer] = weakref.WeakSet()


@atexit.register
def _close_all_servers() -> None:
    for server in list(_LIVE_SERVERS):
        server.close()


# ---------------------------------------------------------------------- the child process
#: Host names the viewer answers: a page served from any other name (DNS rebinding) gets 403.
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")


def loopback_host(host: str | None) -> bool:
    """Whether an HTTP ``Host:`` header names this machine's loopback (with or without a port)."""
    if not host:
        return False
    host = host.strip().lower()
    if host.startswith("["):  # [::1]:7000
        name = host[1 : host.find("]")] if "]" in host else ""
    else:
        name = host.rsplit(":", 1)[0] if host.count(":") == 1 else host
    return name in LOOPBACK_HOSTS or name.endswith(".localhost")


def _loopback_only(handler_class):
    """A subclass of a tornado handler that answers 403 unless the Host header is loopback."""

    class LoopbackOnly(handler_class):
        def prepare(self):
            if not loopback_host(self.request.host):
                self.set_status(403)
                self.finish("forbidden: this viewer answers only http://127.0.0.1 or http://localhost")
                return None
            return super().prepare()

    LoopbackOnly.__name__ = f"LoopbackOnly{handler_class.__name__}"
    return LoopbackOnly


def _arm_parent_death_signal(parent_pid: int) -> None:
    """Ask Linux to SIGKILL this process when its parent dies; exit now if it already has."""
    if sys.platform.startswith("linux"):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(0)


def _bind_loopback(port: int, tries: int):
    """Listening sockets on 127.0.0.1 for the first free port in [port, port + tries)."""
    from tornado.netutil import bind_sockets

    last_error = None
    candidates = [0] if port == 0 else range(port, min(port + tries, 65536))
    for candidate in candidates:
        try:
            return bind_sockets(candidate, address=LOOPBACK)
        except OSError as exc:
            last_error = exc
    raise OSError(f"no free port on {LOOPBACK} in [{port}, {port + tries}): {last_error}")


def _child_arguments(argv: list[str]) -> dict[str, int]:
    """``--port N --tries N --parent-pid N`` (written by `MeshcatServer`, never by a user)."""
    names = ("--port", "--tries", "--parent-pid")
    values = dict(zip(argv[::2], argv[1::2], strict=False))
    if len(argv) != 2 * len(names) or set(values) != set(names):
        raise SystemExit(f"usage: python -m pidrobust.viz._server {' '.join(n + ' N' for n in names)}; got {argv}")
    return {name[2:].replace("-", "_"): int(values[name]) for name in names}


def _child_main(argv: list[str]) -> int:
    args = types.SimpleNamespace(**_child_arguments(argv))
    _arm_parent_death_signal(args.parent_pid)

    def report(payload: dict) -> None:
        sys.stdout.write(json.dumps(payload) + "\n")
        sys.stdout.flush()

    try:
        import asyncio
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            import tornado.httpserver
            import tornado.ioloop
            import zmq
            from meshcat.servers.zmqserver import ZMQWebSocketBridge

        asyncio.set_event_loop(asyncio.new_event_loop())
        sockets = _bind_loopback(args.port, args.tries)
        port = sockets[0].getsockname()[1]

        class LoopbackBridge(ZMQWebSocketBridge):
            """meshcat's bridge serving on sockets we bound to 127.0.0.1 (it would bind all interfaces)."""

            def make_app(self):
                app = super().make_app()
                for rule in app.wildcard_router.rules:  # meshcat's handlers, refusing non-loopback Host headers
                    rule.target = _loopback_only(rule.target)

                def listen(_port, address="", **kwargs):
                    server = tornado.httpserver.HTTPServer(app, **kwargs)
                    server.add_sockets(sockets)
                    return server

                app.listen = listen
                return app

        bridge = LoopbackBridge(zmq_url=f"tcp://{LOOPBACK}:*", host=LOOPBACK, port=port)
        bridge.zmq_url = bridge.zmq_socket.getsockopt_string(zmq.LAST_ENDPOINT)
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises ViewerError
        report({"error": f"{type(exc).__name__}: {exc}"})
        return 1

    report({"port": port, "web_url": bridge.web_url, "zmq_url": bridge.zmq_url, "pid": os.getpid()})
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # nobody reads our stdout any more: never block on a full pipe
    os.close(devnull)

    loop = tornado.ioloop.IOLoop.current()

    def watch_parent():
        if os.getppid() != args.parent_pid:
            loop.stop()

    tornado.ioloop.PeriodicCallback(watch_parent, _PARENT_POLL_SECONDS * 1000).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(_child_main(sys.argv[1:]))
