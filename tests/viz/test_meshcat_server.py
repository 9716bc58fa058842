"""The loopback Meshcat launcher: where it listens, how it dies, which port it takes."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time

import pytest

from pidrobust.viz._server import MeshcatServer

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc; Linux only")


def _alive(pid: int) -> bool:
    """True if process pid exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            state = f.read().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


def _wait_gone(pid: int, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if not _alive(pid):
            return True
        time.sleep(0.05)
    return not _alive(pid)


def _hex_address(text: str) -> str:
    """/proc/net/tcp[6] "ADDR:PORT" (hex, host byte order per 32-bit word) -> "ip:port"."""
    addr, port = text.split(":")
    raw = b"".join(bytes.fromhex(addr[i : i + 8])[::-1] for i in range(0, len(addr), 8))
    family = socket.AF_INET if len(raw) == 4 else socket.AF_INET6
    return f"{socket.inet_ntop(family, raw)}:{int(port, 16)}"


def _listening(pid: int) -> list[str]:
    """Local addresses ("ip:port") of the TCP sockets process pid listens on, from /proc."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for line in f.readlines()[1:]:
                fields = line.split()
                if fields[3] == "0A" and fields[9] in inodes:  # 0A: LISTEN
                    out.append(_hex_address(fields[1]))
    return out


@pytest.fixture
def server():
    s = MeshcatServer(port=0)
    yield s
    s.close()


def test_listens_on_loopback_only(server):
    """Every listening socket of the server (HTTP, websocket, zmq) is on 127.0.0.1."""
    addresses = _listening(server.pid)
    assert f"127.0.0.1:{server.port}" in addresses
    assert len(addresses) == 2  # HTTP + websocket share one port; zmq has the other
    assert all(a.startswith("127.0.0.1:") for a in addresses), addresses


@pytest.mark.skipif(shutil.which("ss") is None, reason="ss (iproute2) not installed")
def test_ss_agrees_loopback_only(server):
    """`ss -ltnp` lists the server's sockets, all on 127.0.0.1."""
    out = subprocess.run(["ss", "-Hltnp"], capture_output=True, text=True, check=True).stdout
    mine = [line.split()[3] for line in out.splitlines() if f"pid={server.pid}," in line]
    assert len(mine) == 2 and all(a.startswith("127.0.0.1:") for a in mine), out


def test_default_port_taken_picks_next():
    """When the requested port is taken on 127.0.0.1 the server takes a later one and says which."""
    blocker = socket.socket()
    blocker.bind(("127.0.0.1", 0))
    blocker.listen()
    taken = blocker.getsockname()[1]
    try:
        with MeshcatServer(port=taken, tries=20) as s:
            assert taken < s.port < taken + 20
            assert s.web_url == f"http://127.0.0.1:{s.port}/static/"
    finally:
        blocker.close()


def test_close_stops_the_process(server):
    """close() ends the server process and is safe to call twice."""
    pid = server.pid
    server.close()
    server.close()
    assert not server.alive and _wait_gone(pid, 2.0)


def test_dies_when_parent_is_killed():
    """SIGKILL of the process that started the server ends the server within seconds."""
    code = "import time; from pidrobust.viz._server import MeshcatServer; s = MeshcatServer(port=0); print(s.pid, flush=True); time.sleep(60)"
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        pid = int(parent.stdout.readline())
        assert _alive(pid)
        parent.send_signal(signal.SIGKILL)
        parent.wait(5)
        assert _wait_gone(pid, 5.0)
    finally:
        parent.kill()
        parent.wait()


def test_dies_when_parent_exits_without_closing():
    """A script that starts a server and simply ends leaves no server behind (atexit)."""
    code = "from pidrobust.viz._server import MeshcatServer; s = MeshcatServer(port=0); print(s.pid, flush=True)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30, check=True)
    assert _wait_gone(int(out.stdout), 5.0)


def test_cli_view_serves_until_interrupted(tmp_path):
    """`pidrobust view` prints a 127.0.0.1 URL, and Ctrl-C (SIGINT) stops it and its server cleanly."""
    cli = subprocess.Popen(
        [sys.executable, "-m", "pidrobust.cli.main", "view", "--robot", "paper", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = cli.stdout.readline()
        assert "http://127.0.0.1:" in line, line + cli.stderr.read()
        children = [int(p) for p in os.listdir("/proc") if p.isdigit() and _parent(int(p)) == cli.pid]
        assert len(children) == 1, children
        cli.send_signal(signal.SIGINT)
        assert cli.wait(30) == 0, cli.stderr.read()
        assert "stopped" in cli.stdout.read()
        assert _wait_gone(children[0], 10.0)
    finally:
        cli.kill()
        cli.wait()


def _parent(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[1])
    except (FileNotFoundError, ValueError, IndexError):
        return None


def test_bad_port_is_refused():
    """A port outside [0, 65535] raises ParameterError before anything starts."""
    from pidrobust.exceptions import ParameterError

    with pytest.raises(ParameterError, match="port"):
        MeshcatServer(port=70000)


@pytest.mark.parametrize(
    "host, code",
    [("127.0.0.1", 200), ("localhost", 200), ("evil.example.com", 403), ("127.0.0.1.nip.io", 403), ("", 403)],
)
def test_only_loopback_host_headers_are_answered(server, host, code):
    """The viewer page and the websocket answer 403 unless the Host header is loopback (DNS rebinding)."""
    import http.client

    for path in ("/static/", "/"):
        conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
        conn.putrequest("GET", path, skip_host=True)
        if host:
            conn.putheader("Host", f"{host}:{server.port}")
        conn.endheaders()
        status = conn.getresponse().status
        conn.close()
        if not host:  # no Host header at all: refused (tornado's 400 or our 403)
            assert status in (400, 403), (path, status)
        elif path == "/static/" or code == 403:
            assert status == code, (path, host, status)
        else:  # the websocket endpoint: a plain GET is refused by tornado (400), never by our check
            assert status != 403


def test_loopback_host_names():
    """Loopback names with or without a port are accepted; any other name is not."""
    from pidrobust.viz._server import loopback_host

    assert all(loopback_host(h) for h in ("127.0.0.1:7000", "localhost", "[::1]:7000", "LOCALHOST:80", "a.localhost"))
    assert not any(loopback_host(h) for h in ("attacker.com", "127.0.0.1.evil.com:7000", "", None, "10.0.0.1"))
