"""A meshcat window that records the scene tree and renders it as one self-contained page."""

from __future__ import annotations

import base64
from pathlib import Path

from ..errors import PincalError

_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#pincal-legend {{ position: fixed; left: 8px; bottom: 8px; font: 13px sans-serif;
  background: rgba(255, 255, 255, 0.8); padding: 4px 8px; border-radius: 4px; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
{legend}
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
function pincalCommand(b64) {{
  var raw = atob(b64), bytes = new Uint8Array(raw.length);
  for (var i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
  viewer.handle_command_bytearray(bytes);
}}
{commands}
</script>
</body>
</html>
"""


class SceneRecorder:
    """A meshcat window that keeps the scene tree, optionally forwarding to a live one.

    It renders the scene as a self-contained page whose commands run
    synchronously, in order (meshcat's own static page ``fetch``es each one).
    """

    def __init__(self, forward=None, title: str = "pincal view", legend: str = ""):
        from meshcat.servers.tree import SceneTree

        self.forward = forward
        self.title = title
        self.legend = legend
        self._tree = SceneTree()

    @property
    def web_url(self) -> str | None:
        return None if self.forward is None else self.forward.web_url

    def send(self, command) -> None:
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        lowered = command.lower()
        packed = umsgpack.packb(lowered)
        path = [p for p in lowered["path"].split("/") if p]
        kind = lowered["type"]
        if kind == "delete":
            if path:
                find_node(self._tree, path[:-1]).pop(path[-1], None)
            else:
                self._tree = SceneTree()
        else:
            node = find_node(self._tree, path)
            if kind == "set_object":
                node.object, node.properties = packed, []
            elif kind == "set_transform":
                node.transform = packed
            elif kind == "set_property":
                node.properties.append(packed)
            elif kind == "set_animation":
                node.animation = packed
        if self.forward is not None:
            self.forward.send(command)

    def get_scene(self) -> str:
        """The static page of the scene as recorded."""
        from meshcat.servers.tree import walk
        from meshcat.servers.zmqserver import VIEWER_ROOT

        blobs = []
        for node in walk(self._tree):
            blobs += [node.object] if node.object is not None else []
            blobs += node.properties
            blobs += [node.transform] if node.transform is not None else []
            blobs += [node.animation] if node.animation is not None else []
        commands = "\n".join(f'pincalCommand("{base64.b64encode(b).decode("ascii")}");' for b in blobs)
        viewer_js = (Path(VIEWER_ROOT) / "main.min.js").read_text(encoding="utf-8")
        legend = f'<div id="pincal-legend">{self.legend}</div>' if self.legend else ""
        return _PAGE.format(title=self.title, legend=legend, viewer_js=viewer_js, commands=commands)

    def open(self):
        if self.forward is None:
            raise PincalError("no meshcat server runs for this view (it was made for a static page)")
        return self.forward.open()

    def wait(self):
        return None if self.forward is None else self.forward.wait()

    def get_image(self):
        if self.forward is None:
            raise PincalError("no meshcat server runs for this view (it was made for a static page)")
        return self.forward.get_image()
