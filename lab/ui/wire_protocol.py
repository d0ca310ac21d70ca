"""viser 1.1's wire format, for programs that talk to the lab without a browser (`lab bench
serve`'s clients, the tests' WireClient).

A server frame is [8-byte msgpack size][8-byte compressed size][zstd-compressed msgpack][binary
buffers]: the msgpack holds {"messages": [...]}, each a message's fields plus its "type" (numpy
arrays are placeholders pointing into the buffers, which these clients do not need). A client
message is one plain msgpack dict of the same shape. A page must send its Origin (the lab's own
address, lab/ui/access.py) and viser's versioned subprotocol.
"""

from __future__ import annotations

from typing import Any
from urllib.parse import urlsplit

import msgspec
import viser
import zstandard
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


def encode(message: dict[str, Any]) -> bytes:
    """One client message (its fields and its "type") as sent on the websocket."""
    return msgspec.msgpack.encode(message)


def origin_of(url: str) -> str:
    """The Origin a page loaded from ``url`` sends."""
    parts = urlsplit(url)
    return f"{parts.scheme}://{parts.netloc}"


def open_page(url: str, origin: str | None = None) -> ClientConnection:
    """A websocket to the lab at ``url`` (``http://host:port``, ``/?token=...`` when needed),
    as a page would open it: the lab's own Origin unless ``origin`` says otherwise."""
    return connect(
        url.replace("http://", "ws://", 1),
        subprotocols=[f"viser-v{viser.__version__}"],
        max_size=None,
        origin=origin if origin is not None else origin_of(url),
    )
