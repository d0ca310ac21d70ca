"""A bare viser client over the websocket: a lab page without a browser, for tests that reach
the lab only from outside (``lab serve`` in a subprocess) or that send what a page sends.

It speaks viser 1.1's wire format. A server frame is [8-byte msgpack size][8-byte compressed
size][zstd-compressed msgpack][binary buffers]: the msgpack holds {"messages": [...]}, each a
message's fields plus its "type" (numpy arrays are placeholders pointing into the buffers,
which this client does not need). A client message is one plain msgpack dict of the same shape.
The client keeps what a page would show: every GUI element's props (with "value", and a
markdown's text in "_markdown", updated as they change) and the latest position of every scene
node.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import msgspec
import viser
import zstandard
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

#: A browser's first message: where its camera is (viser counts the page connected from it).
CAMERA = {
    "type": "ViewerCameraMessage",
    "wxyz": (1.0, 0.0, 0.0, 0.0),
    "position": (0.5, -2.9, 3.9),
    "fov": 1.0,
    "near": 0.01,
    "far": 100.0,
    "image_height": 600,
    "image_width": 960,
    "look_at": (0.5, -0.15, 0.0),
    "up_direction": (0.0, 0.0, 1.0),
}


def decode(frame: bytes) -> list[dict[str, Any]]:
    """The messages of one server frame."""
    size = int.from_bytes(frame[0:8], "little")
    compressed = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + compressed], size)
    return msgspec.msgpack.decode(inner)["messages"]


class WireClient:
    """One page's worth of lab state, read from the websocket; `set` and `click` act like a
    user (a GUI update message, exactly what the browser sends)."""

    def __init__(self, url: str, acknowledges: bool = True) -> None:
        """``acknowledges`` False: never answer the lab's frame acknowledgement requests (a
        page that cannot keep up; lab/ui/pacing.py)."""
        self.acknowledges = acknowledges
        self.acks = 0
        self.commands: dict[str, str] = {}  # command palette label -> uuid (shortcuts)
        self.camera: dict[str, dict[str, Any]] = {}  # "Position" / "LookAt" -> last message
        ws_url = url.replace("http://", "ws://", 1)
        self._ws: ClientConnection = connect(
            ws_url, subprotocols=[f"viser-v{viser.__version__}"], max_size=None
        )
        self.gui: dict[str, dict[str, Any]] = {}  # uuid -> type, props, value
        self.positions: dict[str, tuple[float, ...]] = {}  # scene node name -> latest position
        self.send(CAMERA)  # viser registers a page (and runs its handlers) from its first camera

    def __enter__(self) -> WireClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._ws.close()

    # --- reading -----------------------------------------------------------------------

    def pump(self, seconds: float) -> None:
        """Apply whatever the server sends during ``seconds``."""
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            try:
                frame = self._ws.recv(timeout=left)
            except TimeoutError:
                return
            except ConnectionClosed:
                return
            for message in decode(frame):
                self._apply(message)

    def wait_for(self, predicate: Callable[[], object], timeout: float, what: str) -> None:
        """Pump until ``predicate`` holds; fail naming ``what`` after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")
            self.pump(0.1)

    def _apply(self, m: dict[str, Any]) -> None:
        kind = m["type"]
        if kind == "GuiUpdateMessage" and m["uuid"] in self.gui:
            element = self.gui[m["uuid"]]
            for key, value in m["updates"].items():
                element[key] = value
        elif kind.startswith("Gui") and "uuid" in m and isinstance(m.get("props"), dict):
            self.gui[m["uuid"]] = {"type": kind, **m["props"], "value": m.get("value")}
        elif kind == "GuiRemoveMessage":
            self.gui.pop(m["uuid"], None)
        elif kind == "SetPositionMessage":
            self.positions[m["name"]] = tuple(m["position"])
        elif kind == "RegisterCommandMessage":
            self.commands[m["props"]["label"]] = m["uuid"]
        elif kind in ("SetCameraPositionMessage", "SetCameraLookAtMessage"):
            self.camera[kind.removeprefix("SetCamera").removesuffix("Message")] = m
        elif kind == "LocalStorageGetItemRequestMessage" and self.acknowledges:
            self.acks += 1  # a page answers once its render loop has applied the frame
            self.send(
                {
                    "type": "LocalStorageGetItemResponseMessage",
                    "value": None,
                    "error": None,
                    "request_uuid": m["request_uuid"],
                }
            )

    def element(self, label: str) -> dict[str, Any]:
        """The GUI element labelled ``label`` (the first, in the order they were sent)."""
        for uuid, element in self.gui.items():
            if element.get("label") == label:
                return {"uuid": uuid, **element}
        raise KeyError(f"no GUI element labelled {label!r}")

    def texts(self) -> list[str]:
        """The text of every markdown element (as sent: markdown, images resolved)."""
        markdown = (e for e in self.gui.values() if e["type"] == "GuiMarkdownMessage")
        return [e.get("_markdown") or "" for e in markdown]

    def shows(self, text: str) -> bool:
        """Whether some markdown element contains ``text``."""
        return any(text in t for t in self.texts())

    # --- acting ------------------------------------------------------------------------

    def send(self, message: dict[str, Any]) -> None:
        """Send one client message (its fields and its "type")."""
        self._ws.send(msgspec.msgpack.encode(message))

    def set(self, label: str, value: Any) -> None:
        """Give the input labelled ``label`` a new value, as a user would."""
        uuid = self.element(label)["uuid"]
        self.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}})

    def click(self, label: str) -> None:
        """Press the button labelled ``label``."""
        self.set(label, True)

    def press(self, label: str) -> None:
        """Trigger the command labelled ``label``, as its keyboard shortcut does."""
        self.send({"type": "CommandTriggerMessage", "uuid": self.commands[label]})

    def click_floor(self, x: float, y: float) -> None:
        """Click the floor at (x, y): a ray straight down from above it."""
        self.send(
            {
                "type": "ScenePointerMessage",
                "event_type": "click",
                "ray_origin": (x, y, 5.0),
                "ray_direction": (0.0, 0.0, -1.0),
                "screen_pos": ((0.5, 0.5),),
                "modifier": None,
            }
        )
