"""meshcat, imported lazily, and its server in a child process bound to 127.0.0.1 only."""

from __future__ import annotations

import atexit
import subprocess
import sys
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


def serve_localhost() -> None:
    """Child process: a meshcat server whose sockets listen on 127.0.0.1 only."""
    warnings.simplefilter("ignore", DeprecationWarning)
    import tornado.web
    from meshcat.servers import zmqserver as zs

    class LocalApplication(tornado.web.Application):
        def listen(self, port, address=None, **kwargs):
            return super().listen(port, address=LOCALHOST, **kwargs)

    class LocalBridge(zs.ZMQWebSocketBridge):
        def make_app(self):
            return LocalApplication([
                (r"/static/(.*)", zs.StaticFileHandlerNoCache,
                 {"path": zs.VIEWER_ROOT, "default_filename": zs.VIEWER_HTML}),
                (r"/", zs.WebSocketHandler, {"bridge": self}),
            ])

    bridge = LocalBridge(host=LOCALHOST)
    sys.stdout.write(f"zmq_url={bridge.zmq_url}\nweb_url={bridge.web_url}\n")
    sys.stdout.flush()
    bridge.run()


class LocalServer:
    """The meshcat server child process (127.0.0.1 only) and a window connected to it."""

    def __init__(self):
        meshcat = import_meshcat()
        code = "from pincal.viewer._server import serve_localhost; serve_localhost()"
        self.process = subprocess.Popen(
            [sys.executable, "-u", "-c", code],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, start_new_session=True,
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
        if self.process.stdout is not None:
            self.process.stdout.close()
        if getattr(self, "window", None) is not None:
            self.window.zmq_socket.close(linger=0)
