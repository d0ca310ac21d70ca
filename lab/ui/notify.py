"""User-facing messages: notifications in the browser, and handlers that report their errors.

Every GUI handler that acts on user input runs through `guarded`: a ``ValueError`` (which
``WorldError`` and ``ConfigError`` are — their messages name the field and the allowed range)
or a missing file becomes a red notification in the tab that caused it; nothing else changes,
because every edit validates before it applies. Other exceptions are logged with their
traceback and reported the same way, so a bug in one button never breaks the page.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable
from typing import Any

import viser

log = logging.getLogger(__name__)

USER_ERRORS = (ValueError, FileNotFoundError, IsADirectoryError, PermissionError, KeyError)


def notify(
    server: viser.ViserServer,
    title: str,
    body: str,
    *,
    client: viser.ClientHandle | None = None,
    error: bool = False,
    seconds: float = 6.0,
) -> None:
    """Show a notification in ``client``'s tab, or in every open tab when ``client`` is None."""
    clients = [client] if client is not None else list(server.get_clients().values())
    for c in clients:
        c.add_notification(title, body, auto_close_seconds=seconds, color="red" if error else None)


def user_message(err: BaseException) -> str:
    """The text a user reads for ``err``: its message as written. (A KeyError's ``str`` is
    the repr of its argument, quotes included; other messages may end in a quote of their own,
    like ``use "cpu"``, which stays.)"""
    if isinstance(err, KeyError) and len(err.args) == 1:
        return str(err.args[0])
    return str(err)


def guarded(
    server: viser.ViserServer, what: str
) -> Callable[[Callable[[Any], None]], Callable[[Any], None]]:
    """Decorate a GUI handler ``fn(event)`` so its errors become a notification titled
    ``what`` in the tab that sent the event."""

    def wrap(fn: Callable[[Any], None]) -> Callable[[Any], None]:
        @functools.wraps(fn)
        def handler(event: Any) -> None:
            client = getattr(event, "client", None)
            try:
                fn(event)
            except USER_ERRORS as err:
                log.info("%s: %s", what, err)
                notify(server, what, user_message(err), client=client, error=True)
            except Exception as err:
                log.exception("%s failed", what)
                notify(server, what, f"{type(err).__name__}: {err}", client=client, error=True)

        return handler

    return wrap
