"""The meshcat server: it listens on localhost only, answers local names only, dies with its parent, and a
missing meshcat names the install command."""

from __future__ import annotations

import sys
import urllib.request
from pathlib import Path

import pytest

from helpers.viewer import Q, decode_page
from pincal import viewer
from pincal.viewer._server import import_meshcat


def test_missing_meshcat_gives_the_install_command(monkeypatch):
    monkeypatch.setitem(sys.modules, "meshcat", None)
    with pytest.raises(ImportError, match="pip install"):
        import_meshcat()


def _listening(port: int) -> set[str]:
    """Local addresses listening on ``port`` (Linux /proc/net/tcp*)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            address, hexport = local.rsplit(":", 1)
            if state == "0A" and int(hexport, 16) == port:
                found.add(address)
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc/net/tcp to see the sockets")
def test_server_listens_on_localhost_only(kr5_case):
    nominal, cal, path = kr5_case
    view = viewer.show_side_by_side(nominal, path, calibration=cal, offset=0.5)
    try:
        assert view.url.startswith(f"http://{viewer.LOCALHOST}:")
        web_port = int(view.url.split(":")[2].split("/")[0])
        zmq_port = int(view.server.window.zmq_url.rsplit(":", 1)[1])
        for port in (web_port, zmq_port):
            assert _listening(port) == {"0100007F"}  # 127.0.0.1, nothing else
        with urllib.request.urlopen(view.url, timeout=10) as response:
            assert b"MeshCat" in response.read()
        view.display(Q)  # forwarded to the server, recorded for the static page
        assert len(decode_page(view.static_html())) > 50
    finally:
        view.close()
    assert view.server.process.poll() is not None


def _status(port: int, path: str, host: str, origin: str | None = None, websocket: bool = False) -> int:
    """HTTP status of a GET to 127.0.0.1:``port`` with these Host and Origin headers (a browser's, forged)."""
    import http.client

    headers = {"Host": host, **({"Origin": origin} if origin else {})}
    if websocket:
        headers.update({"Upgrade": "websocket", "Connection": "Upgrade", "Sec-WebSocket-Version": "13",
                        "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ=="})
    connection = http.client.HTTPConnection(viewer.LOCALHOST, port, timeout=10)
    try:
        connection.request("GET", path, headers=headers)
        return connection.getresponse().status
    finally:
        connection.close()


def test_server_answers_local_names_only(kr5_case):
    """DNS rebinding: a page of evil.example, its name resolved to 127.0.0.1, sends Host (and Origin)
    evil.example:PORT: 403 for the page and the websocket (the whole scene); 127.0.0.1 and localhost work."""
    nominal, cal, path = kr5_case
    view = viewer.show_side_by_side(nominal, path)
    try:
        port = int(view.url.split(":")[2].split("/")[0])
        for host in (f"127.0.0.1:{port}", f"localhost:{port}"):
            assert _status(port, "/static/", host) == 200
            assert _status(port, "/", host, f"http://{host}", websocket=True) == 101
        evil = f"evil.example:{port}"
        assert _status(port, "/static/", evil) == 403
        assert _status(port, "/static/", evil, f"http://{evil}") == 403
        assert _status(port, "/", evil, f"http://{evil}", websocket=True) == 403
        assert _status(port, "/", f"127.0.0.1:{port}", "http://evil.example", websocket=True) == 403
        assert _status(port, "/static/", f"127.0.0.1:{port + 1}") == 403  # another port: another server's name
    finally:
        view.close()


def _children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (Linux /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.slow  # a `pincal view` started in a fresh interpreter: about 6 s
@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc to see processes and sockets")
def test_the_server_dies_with_pincal_view_even_killed():
    """``pincal view`` killed by SIGKILL (no handler, no atexit) takes its meshcat server with it."""
    import os
    import signal
    import subprocess
    import time

    from helpers import ROOT

    urdf = str(ROOT / "urdf" / "kr5_arc.urdf")
    command = subprocess.Popen([sys.executable, "-m", "pincal.cli", "view", urdf, urdf],
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    servers: list[int] = []
    try:
        line = command.stdout.readline()
        assert line.startswith("meshcat: http://127.0.0.1:"), line
        port = int(line.split(":")[3].split("/")[0])
        servers = _children(command.pid)
        assert len(servers) == 1 and _listening(port) == {"0100007F"}
        os.kill(command.pid, signal.SIGKILL)
        command.wait(timeout=10)
        deadline = time.monotonic() + 10
        while (_alive(servers[0]) or _listening(port)) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(servers[0]) and not _listening(port)
    finally:
        for pid in [command.pid, *servers]:  # the processes this test started, by pid, if still there
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
        command.stdout.close()
