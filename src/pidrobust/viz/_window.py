"""Meshcat "windows": where a ``meshcat.Visualizer`` sends its commands.

- `RecordingWindow` keeps the scene in this process (meshcat's own ``SceneTree``, updated
  as meshcat's server updates it) and renders it as one self-contained HTML page: no server,
  no socket, no network.
- `LiveWindow` records the same way and also forwards every command to a
  `MeshcatServer`, with send / receive timeouts so nothing waits
  forever when the server is gone, and no call that needs a browser (``get_image``, ``wait``).

Both produce the static HTML from the local record, so an export is the same page whatever the
window. Animations are packed with single-precision floats (5 bytes a number instead of 9: a
keyframe's position to 1e-7 relative, far below a pixel), the other commands as meshcat packs them.
"""

from __future__ import annotations

import base64
import html
import os

from pidrobust.exceptions import ViewerError

#: How long a live window waits for the server to acknowledge one command [s].
COMMAND_TIMEOUT = 15.0

_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
  body {{ margin: 0; }}
  #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  // The scene as meshcat's own msgpack commands, applied in order (synchronously, so that an
  // animation always finds the objects it moves).
  var commands = {commands};
  for (var i = 0; i < commands.length; i++) {{
    var bytes = Uint8Array.from(atob(commands[i]), function (c) {{ return c.charCodeAt(0); }});
    viewer.handle_command_bytearray(bytes);
  }}
  window.pidrobustSceneLoaded = true;
}})();
</script>
</body>
</html>
"""


def _meshcat():
    try:
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node, walk
        from meshcat.servers.zmqserver import VIEWER_ROOT
    except ImportError as exc:
        raise ViewerError(
            f"the Meshcat view needs the meshcat package ({exc}); install it with: pip install meshcat"
        ) from None
    return umsgpack, SceneTree, find_node, walk, VIEWER_ROOT


class RecordingWindow:
    """A ``meshcat.visualizer.ViewerWindow`` stand-in that records the scene in this process.

    Attributes:
        web_url: ``None`` (nothing is served).
    """

    web_url: str | None = None

    def __init__(self):
        self._umsgpack, self._new_tree, self._find_node, self._walk, self._viewer_root = _meshcat()
        self.tree = self._new_tree()
        self.sent_bytes = 0  # packed commands so far [bytes] (what a live window forwards)

    # ------------------------------------------------------------------ meshcat's window protocol
    def _pack(self, command) -> tuple[dict, bytes]:
        """A command lowered and packed (msgpack); animations with single-precision floats."""
        data = command.lower()
        single = {"force_float_precision": "single"} if data["type"] == "set_animation" else {}
        packed = self._umsgpack.packb(data, **single)
        self.sent_bytes += len(packed)
        return data, packed

    def send(self, command) -> None:
        """Apply one meshcat command (``SetObject``, ``SetTransform``, ...) to the recorded scene."""
        data, packed = self._pack(command)
        self._record(data["type"], data["path"], packed)

    def _record(self, kind: str, path_text: str, packed: bytes) -> None:
        """Update the tree as meshcat's server does (``ZMQWebSocketBridge.handle_zmq``)."""
        path = [p for p in path_text.split("/") if p]
        if kind == "delete":
            if path:
                parent = self._find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = self._new_tree()
            return
        node = self._find_node(self.tree, path)
        if kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        else:
            raise ViewerError(f"unsupported meshcat command {kind!r}")

    def commands(self) -> list[bytes]:
        """The recorded scene as msgpack commands, in the order a viewer must apply them."""
        out: list[bytes] = []
        animations: list[bytes] = []
        for node in self._walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                animations.append(node.animation)
        return out + animations  # animations last: their targets exist by then

    def get_scene(self) -> str:
        """One self-contained HTML page (viewer JavaScript inlined) showing the recorded scene."""
        return static_page(self.commands(), self._viewer_root)

    def get_image(self):
        raise ViewerError(
            "capturing an image needs a browser connected to a server (meshcat's get_image waits "
            "forever otherwise); export the HTML (save_html) and screenshot it in a browser instead"
        )

    def wait(self):
        raise ViewerError("a recorded Meshcat scene has no server to wait on; use MeshcatView(robot, live=True)")

    def open(self):
        raise ViewerError("a recorded Meshcat scene has no URL; use save_html() or MeshcatView(robot, live=True)")

    def close(self) -> None:
        pass


class LiveWindow(RecordingWindow):
    """Records the scene and forwards each command to a running Meshcat server.

    Args:
        zmq_url: the server's command socket (``MeshcatServer.zmq_url``).
        web_url: the server's viewer page (``MeshcatServer.web_url``).
        timeout: how long one command may wait for the server's acknowledgement [s].
    """

    def __init__(self, zmq_url: str, web_url: str, timeout: float = COMMAND_TIMEOUT):
        super().__init__()
        import zmq

        self._zmq = zmq
        self.zmq_url = zmq_url
        self.web_url = web_url
        self._timeout_ms = int(timeout * 1000)
        self._socket = zmq.Context.instance().socket(zmq.REQ)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.setsockopt(zmq.SNDTIMEO, self._timeout_ms)
        self._socket.setsockopt(zmq.RCVTIMEO, self._timeout_ms)
        self._socket.connect(zmq_url)
        self._broken = False

    def send(self, command) -> None:
        data, packed = self._pack(command)
        self._request([data["type"].encode(), data["path"].encode(), packed])
        self._record(data["type"], data["path"], packed)

    def _request(self, frames: list[bytes]) -> bytes:
        if self._broken:
            raise ViewerError(f"the Meshcat server at {self.web_url} stopped answering; start a new view")
        try:
            self._socket.send_multipart(frames)
            reply = self._socket.recv()
        except self._zmq.Again:
            self._broken = True
            raise ViewerError(
                f"the Meshcat server at {self.web_url} did not answer within {self._timeout_ms / 1000:g} s "
                "(has it exited?); start a new view"
            ) from None
        if reply != b"ok":
            raise ViewerError(f"the Meshcat server refused a command: {reply.decode(errors='replace')}")
        return reply

    def open(self):
        import webbrowser

        webbrowser.open(self.web_url, new=2)
        return self

    def close(self) -> None:
        if not self._socket.closed:
            self._socket.close(linger=0)


def static_page(commands: list[bytes], viewer_root: str, title: str = "pidrobust - Meshcat") -> str:
    """An HTML page with meshcat's viewer JavaScript inlined that applies ``commands`` on load."""
    with open(os.path.join(viewer_root, "main.min.js"), encoding="utf-8") as f:
        viewer_js = f.read()
    encoded = "[" + ",".join('"' + base64.b64encode(c).decode("ascii") + '"' for c in commands) + "]"
    # "</script" inside the inlined JavaScript would end the element early.
    viewer_js = viewer_js.replace("</script", "<\\/script")
    return _PAGE.format(title=html.escape(title), viewer_js=viewer_js, commands=encoded)
