"""meshcat, imported lazily, and its server in a child process bound to 127.0.0.1 only.

The server answers only requests addressed to it as ``127.0.0.1:PORT`` or
``localhost:PORT`` (the ``Host`` header, and the ``Origin`` header when
present, on the port it serves): a page of another site whose name is made
to resolve to 127.0.0.1 (DNS rebinding) sends its own name and gets 403, not
the scene (:func:`is_local_request`).

The child lives as long as the process that started it: it reads its
standard input, a pipe whose only writer is that process, and exits when the
pipe closes, which the system does however the parent ends (``close()``,
exit, a crash, ``SIGKILL``). A pipe rather than Linux's ``PR_SET_PDEATHSIG``:
it works on every system, and does not kill the server when the thread that
started it ends while the process goes on (a notebook's worker thread).
"""

from __future__ import annotations

import atexit
import os
import subprocess
import sys
import threading
import warnings

from ..errors import PincalError

#: The only interface the meshcat server listens on.
LOCALHOST = "127.0.0.1"

_INSTALL_HINT = "the meshcat viewer needs meshcat: pip install 'meshcat==0.3.2' (or pip install pincal)"


def import_meshcat():
    """The meshcat package, or ``ImportError`` with the install command."""
    try:
        with warnings.catch_warnings():
            # meshcat 0.3.2 imports zmq.eventloop.ioloop, deprecated in pyzmq.
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat
            import meshcat.geometry  # noqa: F401
            from pinocchio.visualize import MeshcatVisualizer  # noqa: F401
    except ImportError as exc:
        raise ImportError(f"{_INSTALL_HINT} ({exc})") from exc
    return meshcat


def is_local_request(host: str | None, origin: str | None, port: int | None) -> bool:
    """Whether a request's ``Host`` (and ``Origin``, if not ``None``) name this machine's
    loopback server on ``port``: ``127.0.0.1:PORT`` or ``localhost:PORT`` (``http://`` for the origin)."""
    if port is None or host is None:
        return False
    allowed = {f"{LOCALHOST}:{port}", f"localhost:{port}"}
    if host.strip().lower() not in allowed:
        return False
    return origin is None or origin.strip().lower() in {f"http://{a}" for a in allowed}


def _exit_with_parent() -> None:
    """Child process: exit as soon as standard input (the parent's pipe) closes."""
    def watch() -> None:
        try:
            while sys.stdin.buffer.read(1 << 16):
                pass
        finally:
            os._exit(0)

    threading.Thread(target=watch, name="pincal-parent-watch", daemon=True).start()


def serve_localhost() -> None:
    """Child process: a meshcat server whose sockets listen on 127.0.0.1 only, answering local
    requests only (:func:`is_local_request`: else 403), until its parent's pipe closes."""
    _exit_with_parent()
    warnings.simplefilter("ignore", DeprecationWarning)
    import tornado.web
    from meshcat.servers import zmqserver as zs

    class LocalApplication(tornado.web.Application):
        port: int | None = None

        def listen(self, port, address=None, **kwargs):
            server = super().listen(port, address=LOCALHOST, **kwargs)
            self.port = port
            return server

    class LocalOnly:
        """Refuse (403) a request not addressed to this server as 127.0.0.1 / localhost."""

        def prepare(self):
            headers = self.request.headers
            if not is_local_request(headers.get("Host"), headers.get("Origin"), self.application.port):
                raise tornado.web.HTTPError(403)
            return super().prepare()

    class LocalStatic(LocalOnly, zs.StaticFileHandlerNoCache):
        pass

    class LocalSocket(LocalOnly, zs.WebSocketHandler):
        def check_origin(self, origin):
            return is_local_request(self.request.headers.get("Host"), origin, self.application.port)

    class LocalBridge(zs.ZMQWebSocketBridge):
        def make_app(self):
            return LocalApplication([
                (r"/static/(.*)", LocalStatic, {"path": zs.VIEWER_ROOT, "default_filename": zs.VIEWER_HTML}),
                (r"/", LocalSocket, {"bridge": self}),
            ])

    bridge = LocalBridge(host=LOCALHOST)
    sys.stdout.write(f"zmq_url={bridge.zmq_url}\nweb_url={bridge.web_url}\n")
    sys.stdout.flush()
    bridge.run()


class LocalServer:
    """The meshcat server child process (127.0.0.1 only, local requests only, living as long as
    this process) and a window connected to it."""

    def __init__(self):
        meshcat = import_meshcat()
        code = "from pincal.viewer._server import serve_localhost; serve_localhost()"
        # stdin: the pipe the child watches (it exits when this process's end closes).
        self.process = subprocess.Popen(
            [sys.executable, "-u", "-c", code],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, start_new_session=True,
        )
        atexit.register(self.close)
        urls = {}
        while len(urls) < 2:
            line = self.process.stdout.readline().decode("utf-8").strip()
            if not line and self.process.poll() is not None:
                raise PincalError(f"the meshcat server exited with status {self.process.returncode}")
            key, _, value = line.partition("=")
            if key in ("zmq_url", "web_url"):
                urls[key] = value
        # A ViewerWindow on the known URLs, without its __init__, which prints the
        # URL and asks the server for it over a socket it then leaves open.
        window = meshcat.visualizer.ViewerWindow.__new__(meshcat.visualizer.ViewerWindow)
        window.server_proc, window.zmq_url, window.web_url = None, urls["zmq_url"], urls["web_url"]
        window.connect_zmq()
        self.window = window
        self.web_url = urls["web_url"]

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        for stream in (self.process.stdin, self.process.stdout):
            if stream is not None:
                stream.close()
        if getattr(self, "window", None) is not None:
            self.window.zmq_socket.close(linger=0)
