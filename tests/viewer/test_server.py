"""The meshcat server: it listens on localhost only, and a missing meshcat names the install command."""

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
