"""An upload the lab refuses shows only its red error, not viser's green "File uploaded
successfully." beside it.

viser 1.1's upload button shows that toast in the browser as soon as the bytes have arrived,
before the server has looked at them; its id is ``"upload-" + <transfer uuid>``, a uuid the
browser makes and sends in its ``FileTransferStartUpload`` message, which the button's public
API does not pass on. `UploadToasts` listens for that message (viser's message-handler
registry), remembers each tab's latest transfer on one button, and `hide` removes that toast in
that tab. Hiding (not replacing) is order-proof: the browser may still apply its last progress
update after the removal arrives, and updating a notification that is gone does nothing. The
viser internals it needs are looked up once; without them it does nothing (the toast stays).
"""

from __future__ import annotations

import logging
from typing import Any

import viser

log = logging.getLogger(__name__)


class UploadToasts:
    """The browser's own upload toast of ``button``, per tab, so that a refused upload can
    take it away (see the module docstring)."""

    def __init__(self, server: viser.ViserServer, button: viser.GuiUploadButtonHandle) -> None:
        self._latest: dict[int, str] = {}  # client id -> transfer uuid of its latest upload
        try:
            from viser import _messages

            self._remove = _messages.RemoveNotificationMessage
            self._button = button._impl.uuid
            server._websock_server.register_handler(_messages.FileTransferStartUpload, self._start)
        except (ImportError, AttributeError) as err:  # another viser: keep its toast
            log.debug("upload toasts unavailable: %s", err)
            self._button = None

    def _start(self, client_id: int, message: Any) -> None:
        if message.source_component_uuid == self._button:
            self._latest[client_id] = message.transfer_uuid

    def hide(self, client: viser.ClientHandle | None) -> None:
        """Remove the upload toast of ``client``'s latest upload on the button."""
        transfer = self._latest.pop(client.client_id, None) if client is not None else None
        if transfer is None or self._button is None:
            return
        client._websock_connection.queue_message(self._remove(f"upload-{transfer}"))
