"""A bare viser client over the websocket: a lab page without a browser, for tests that reach
the lab only from outside (``lab serve`` in a subprocess) or that send what a page sends.

It speaks viser 1.1's wire format (lab/ui/wire_protocol.py).
The client keeps what a page would show: every GUI element's props (with "value", and a
markdown's text in "_markdown", updated as they change) and how many pose updates each batched
scene node (the robot) was sent.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import viser
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from lab.ui.wire_protocol import CAMERA, decode, encode, open_page

#: `WireClient`'s default Origin: the lab's own address, what its page sends.
SAME_ORIGIN = "same origin"


class WireClient:
    """One page's worth of lab state, read from the websocket; `set` and `click` act like a
    user (a GUI update message, exactly what the browser sends)."""

    def __init__(
        self,
        url: str,
        origin: str | None = SAME_ORIGIN,
        record: bool = False,
        acknowledges: bool = True,
    ) -> None:
        """Connect to the lab at ``url`` (``http://host:port``, with ``/?token=...`` when it
        needs one) sending ``origin`` as the Origin header: by default the lab's own, as its
        page would; None sends none. ``record`` keeps every message received, with the time
        it arrived, in `messages`. ``acknowledges`` False: never answer the lab's frame
        acknowledgement requests (a page that cannot keep up; lab/ui/pacing.py)."""
        self.acknowledges = acknowledges
        self.acks = 0
        self.commands: dict[str, str] = {}  # command palette label -> uuid (shortcuts)
        self.camera: dict[str, dict[str, Any]] = {}  # "Position" / "LookAt" -> last message
        if origin == SAME_ORIGIN:
            self._ws: ClientConnection = open_page(url)
        else:
            self._ws = connect(url.replace("http://", "ws://", 1), origin=origin, max_size=None,
                               subprotocols=[f"viser-v{viser.__version__}"])  # fmt: skip
        self.gui: dict[str, dict[str, Any]] = {}  # uuid -> type, props, value
        self.moves: dict[str, int] = {}  # batched node name -> instance pose updates received
        self.messages: list[tuple[float, dict[str, Any]]] | None = [] if record else None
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
            arrived = time.monotonic()
            for message in decode(frame):
                if self.messages is not None:
                    self.messages.append((arrived, message))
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
        elif kind == "SceneNodeUpdateMessage" and "batched_positions" in m["updates"]:
            self.moves[m["name"]] = self.moves.get(m["name"], 0) + 1  # (the robot's pose)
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
        self._ws.send(encode(message))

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
