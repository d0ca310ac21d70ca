"""Frame pacing: send the next playback frame only when every open tab has drawn the last one.

A page applies viser's scene messages inside its render loop, one batch per painted frame. With
software WebGL (no GPU) or a busy machine a frame can take far longer than the playback's
1/30 s, and frames sent faster than the page paints pile up in its queue: every click then
waits behind seconds of stale robot poses. So the player's frames are paced by what the pages
acknowledge: after each frame is sent, every tab is asked for a tiny read of its localStorage
(viser's public ``client.local_storage.get_item``), which the page answers when its render loop
drains the queue, i.e. once it has applied that frame. Until every tab has answered (or
`ACK_TIMEOUT_S` passed, so one stuck tab cannot freeze the others), the app skips drawing
frames that carry nothing but motion; the next frame it draws shows the newest state.

`FramePacer.rate` is the rate the slowest tab really draws frames at (acknowledged frames per
second over the last two seconds): the rate the Playback panel shows, unlike the rate the
server computes frames at, which says nothing of what a user sees.
"""

from __future__ import annotations

import logging
import threading
import time

import viser

log = logging.getLogger(__name__)

ACK_TIMEOUT_S = 1.0
IDLE_SHARE = 0.5  # of a slow tab's time left free of frames: for clicks and panel updates
RATE_WINDOW_S = 2.0
_KEY = "lab-frame-ack"  # read, never written: the answer (None) is all that matters


class _Tab:
    """One tab's acknowledgements: a thread that asks after each frame sent to it."""

    def __init__(self, server: viser.ViserServer, client: viser.ClientHandle) -> None:
        self.client = client
        self._server = server
        self.acked = True  # nothing sent yet, nothing to wait for
        self.asked_at = 0.0
        self.round_trip = 0.0  # seconds from sending its last frame to its acknowledgement
        self.acks: list[float] = []  # when its last frames were acknowledged
        self.closed = False
        self._ask = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="lab-pacer", daemon=True)
        self._thread.start()

    def sent(self) -> None:
        self.acked = False
        self.asked_at = time.monotonic()
        self._ask.set()

    def close(self) -> None:
        self.closed = True
        self._ask.set()

    def _loop(self) -> None:
        while True:
            self._ask.wait()
            self._ask.clear()
            if self.closed or self.client.client_id not in self._server.get_clients():
                self.closed = True  # gone (its disconnect is on its way)
                return
            try:
                self.client.local_storage.get_item(_KEY, timeout=30.0)
            except (RuntimeError, TimeoutError):  # a closed tab, or one that never answers
                log.debug("tab %s gave no acknowledgement", self.client.client_id)
                if self.closed:
                    return
                self.acked = True  # not drawn, but asked again with the next frame
                continue
            now = time.monotonic()
            self.round_trip = now - self.asked_at
            self.acks.append(now)
            del self.acks[: -int(RATE_WINDOW_S * 100)]
            self.acked = True


class FramePacer:
    """Whether the next playback frame may be sent, from the open tabs' acknowledgements."""

    def __init__(self, server: viser.ViserServer) -> None:
        self._lock = threading.Lock()
        self._tabs: dict[int, _Tab] = {}
        self._sent_at = 0.0
        self._server = server
        server.on_client_connect(self._connect)
        server.on_client_disconnect(self._disconnect)

    def _connect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._tabs[client.client_id] = _Tab(self._server, client)

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            tab = self._tabs.pop(client.client_id, None)
        if tab is not None:
            tab.close()

    def ready(self) -> bool:
        """True when every open tab has drawn the last frame sent (or it was sent more than
        `ACK_TIMEOUT_S` ago)."""
        with self._lock:
            tabs = [t for t in self._tabs.values() if not t.closed]
        now = time.monotonic()
        if now - self._sent_at > ACK_TIMEOUT_S:
            return True
        if not all(t.acked for t in tabs):
            return False
        # after the slowest tab drew a frame, leave it idle for IDLE_SHARE of its frame time
        # (for input and panel updates) before the next one: it stays responsive
        slowest = max((t.round_trip for t in tabs), default=0.0)
        return now - self._sent_at >= slowest / (1 - IDLE_SHARE)

    def sent(self) -> None:
        """A frame was just sent to every tab: ask each for its acknowledgement."""
        self._sent_at = time.monotonic()
        with self._lock:
            tabs = list(self._tabs.values())
        for tab in tabs:
            tab.sent()

    @property
    def rate(self) -> float:
        """Frames per second the slowest open tab acknowledged over the last two seconds
        (0 with no tab, or when none was drawn lately)."""
        now = time.monotonic()
        with self._lock:
            tabs = [t for t in self._tabs.values() if not t.closed]
        if not tabs:
            return 0.0
        counts = [sum(1 for a in list(t.acks) if now - a <= RATE_WINDOW_S) for t in tabs]
        return min(counts) / RATE_WINDOW_S

    def close(self) -> None:
        """Stop asking (the lab closes)."""
        with self._lock:
            tabs, self._tabs = list(self._tabs.values()), {}
        for tab in tabs:
            tab.close()
