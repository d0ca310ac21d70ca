"""Who may drive the lab: same-origin WebSockets only, and a token off loopback.

viser accepts a WebSocket from any page, so without this a page on another site, open in the
same browser, could connect to ``127.0.0.1:8080`` and press every button. `lab_server` builds
the ``viser.ViserServer`` with a check on every HTTP request and WebSocket handshake
(`Guard.check`), run before viser's own handling:

* **Origin.** A WebSocket is accepted only when its ``Origin`` is the lab itself: the same
  host and port as the request's ``Host`` header (what the page that viser served sends) and,
  when the lab listens on loopback, a loopback name (``localhost``, ``127.0.0.1``, ``[::1]``),
  so that a DNS-rebound name cannot pass either. A handshake **without** ``Origin`` is refused
  too: every browser sends one on a WebSocket (viser's own client included), so only a program
  omits it, and a program can send the right one (tests/ui/wire.py does).
* **Token.** Listening beyond loopback (``--host 0.0.0.0``) needs a token, as Jupyter does:
  ``--token`` sets it, else a random one is made; `serve` prints the URL with ``?token=``.
  Every request must carry it, in the query (``?token=``) or in the cookie that the first
  page load with a valid token sets (``HttpOnly; SameSite=Strict``, named after the port), so
  the WebSocket that page opens is let in. A token given on loopback is required there too.

viser 1.1 has no hook for this: its ``websockets.asyncio.server.serve(...)`` call takes viser's
own ``process_request``. `lab_server` therefore wraps that one function only while the
``ViserServer`` is being built (the server is bound before the constructor returns), under a
lock, composing `Guard.check` in front of viser's handler; nothing else changes, and the
original function is back when `lab_server` returns.
"""

from __future__ import annotations

import contextlib
import hmac
import http
import ipaddress
import logging
import secrets
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from http.cookies import SimpleCookie
from typing import Any
from urllib.parse import parse_qs, urlsplit

import viser

log = logging.getLogger(__name__)

_PATCH_LOCK = threading.Lock()
COOKIE = "mapless_lab_token"  # + "_<port>"
_DEFAULT_PORTS = {"http": 80, "https": 443, "ws": 80, "wss": 443}


def is_loopback(host: str) -> bool:
    """Whether ``host`` (a name or an address) is this machine only."""
    name = host.strip("[]").lower()
    if name == "localhost" or name.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def _host_port(netloc: str, scheme: str) -> tuple[str, int | None]:
    """(lower-case host name, port) of a ``host[:port]``; the scheme's default port if none."""
    parts = urlsplit(f"//{netloc}")
    try:
        port = parts.port
    except ValueError:
        return "", None
    return (parts.hostname or ""), port if port is not None else _DEFAULT_PORTS.get(scheme)


@dataclass(frozen=True)
class Guard:
    """The checks `lab_server` runs on every request: see the module docstring."""

    loopback: bool  # the lab listens on loopback only
    token: str | None = None  # None: no token needed (loopback without --token)

    def origin_error(self, origin: str | None, host: str | None) -> str | None:
        """Why a WebSocket with these ``Origin`` and ``Host`` headers is refused (None: it
        is the lab's own page)."""
        if origin is None:
            return "no Origin header (browsers always send one; send the lab's own URL)"
        parts = urlsplit(origin)
        if parts.scheme not in ("http", "https") or not parts.netloc:
            return f"Origin {origin!r} is not a web page's address"
        if host is None:
            return "no Host header"
        own = _host_port(host, parts.scheme)
        if _host_port(parts.netloc, parts.scheme) != own or not own[0]:
            return f"Origin {origin!r} is not this lab ({host})"
        if self.loopback and not is_loopback(own[0]):
            return f"Host {host!r} is not a loopback name, and the lab listens on loopback"
        return None

    def token_of(self, request: Any, cookie_name: str) -> str | None:
        """The token a request carries, in its query or in the lab's cookie."""
        query = parse_qs(urlsplit(request.path).query).get("token")
        if query:
            return query[0]
        cookie = SimpleCookie()
        with contextlib.suppress(Exception):
            cookie.load(request.headers.get("Cookie", ""))
        morsel = cookie.get(cookie_name)
        return morsel.value if morsel is not None else None

    def check(self, connection: Any, request: Any, cookie_name: str) -> Any:
        """A 403 response for a request that may not reach viser, else None (let it in)."""
        if self.token is not None:
            given = self.token_of(request, cookie_name)
            if given is None or not hmac.compare_digest(given.encode(), self.token.encode()):
                return connection.respond(
                    http.HTTPStatus.FORBIDDEN,
                    "Mapless Lab needs its token: open the URL that `lab serve` printed "
                    "(it ends in ?token=...).\n",
                )
        if request.headers.get("Upgrade", "").lower() == "websocket":
            why = self.origin_error(request.headers.get("Origin"), request.headers.get("Host"))
            if why is not None:
                log.warning("refused a WebSocket: %s", why)
                return connection.respond(http.HTTPStatus.FORBIDDEN, f"refused: {why}\n")
        return None

    def wrap(self, viser_handler: Callable[..., Any] | None) -> Callable[..., Any]:
        """``process_request`` for websockets: this guard, then viser's own handler (whose
        page response gets the token cookie when the request brought the token in its query).
        The cookie is named after the port the page uses (its Host header): browsers share
        cookies across the ports of one host, and two labs there must not overwrite each other's."""

        def process_request(connection: Any, request: Any) -> Any:
            _, port = _host_port(request.headers.get("Host", ""), "http")
            cookie_name = f"{COOKIE}_{port}"
            refused = self.check(connection, request, cookie_name)
            if refused is not None:
                return refused
            response = viser_handler(connection, request) if viser_handler else None
            if response is not None and self.token is not None and "token=" in request.path:
                response.headers["Set-Cookie"] = (
                    f"{cookie_name}={self.token}; Path=/; HttpOnly; SameSite=Strict"
                )
            return response

        return process_request


def make_guard(host: str, token: str | None) -> Guard:
    """The guard for a lab listening on ``host``: a token is required off loopback (a random
    one when ``token`` is None) and wherever one is given."""
    loopback = is_loopback(host)
    if token is not None and not token:
        raise ValueError("token: must not be empty")
    if token is None and not loopback:
        token = secrets.token_urlsafe(24)
    return Guard(loopback=loopback, token=token)


@contextlib.contextmanager
def _guarded_serve(guard: Guard) -> Iterator[None]:
    """While the block runs, websockets' ``serve`` puts ``guard`` in front of the
    ``process_request`` it is given (see the module docstring for why)."""
    import websockets.asyncio.server as ws_server

    original = ws_server.serve

    def serve(*args: Any, process_request: Any = None, **kwargs: Any) -> Any:
        return original(*args, process_request=guard.wrap(process_request), **kwargs)

    with _PATCH_LOCK:
        ws_server.serve = serve  # type: ignore[misc, assignment]
        try:
            yield
        finally:
            ws_server.serve = original  # type: ignore[misc]


def lab_server(host: str, port: int, guard: Guard, **kwargs: Any) -> viser.ViserServer:
    """A ``viser.ViserServer`` on ``host:port`` that lets in only what ``guard`` allows."""
    with _guarded_serve(guard):
        return viser.ViserServer(host=host, port=port, **kwargs)
