"""Who may drive the lab (lab/ui/access.py): a WebSocket from another site's page, or with no
Origin, is refused at the handshake; off loopback every request needs the token."""

from __future__ import annotations

import time
import urllib.error
import urllib.request
from collections.abc import Iterator

import pytest
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from lab.ui.access import Guard, is_loopback, lab_server, make_guard
from tests.ui.helpers import wait_for
from tests.ui.test_serve import free_port, serve  # noqa: F401  (the fixture)
from tests.ui.wire import WireClient

SUBPROTOCOL = [f"viser-v{viser.__version__}"]


@pytest.fixture
def guarded() -> Iterator[tuple[viser.ViserServer, str]]:
    """A guarded server on loopback (no token) with one GUI element, and its URL."""
    server = lab_server("127.0.0.1", 0, make_guard("127.0.0.1", None), verbose=False)
    server.gui.add_markdown("guarded lab")
    try:
        yield server, f"http://127.0.0.1:{server.get_port()}"
    finally:
        server.stop()


def _refused(url: str, origin: str | None) -> int:
    with pytest.raises(InvalidStatus) as err:
        WireClient(url, origin=origin)
    return err.value.response.status_code


def test_a_cross_origin_websocket_is_refused(guarded) -> None:
    server, url = guarded
    port = server.get_port()
    for evil in ("http://evil.example", f"http://evil.example:{port}", "null",
                 f"http://127.0.0.1:{port + 1}", f"file://127.0.0.1:{port}"):  # fmt: skip
        assert _refused(url, evil) == 403, evil
    assert server.get_clients() == {}


def test_a_websocket_without_origin_is_refused(guarded) -> None:
    server, url = guarded
    assert _refused(url, None) == 403
    assert server.get_clients() == {}


def test_the_labs_own_page_connects(guarded) -> None:
    server, url = guarded
    port = server.get_port()
    for own in (url, f"http://localhost:{port}"):  # the page's address is its Origin
        with WireClient(own) as page:
            page.wait_for(lambda: page.shows("guarded lab"), 10, "the panel")
            wait_for(lambda: len(server.get_clients()) == 1, 10, "the page registered")
        wait_for(lambda: not server.get_clients(), 10, "the page gone")
    with urllib.request.urlopen(url) as page:  # the page itself is served as before
        assert page.status == 200 and b"<html" in page.read(2000).lower()


def test_origin_rules() -> None:
    local = Guard(loopback=True)
    assert local.origin_error("http://127.0.0.1:8080", "127.0.0.1:8080") is None
    assert local.origin_error("http://[::1]:8080", "[::1]:8080") is None
    assert "loopback" in local.origin_error("http://rebound.example:8080", "rebound.example:8080")
    assert "not this lab" in local.origin_error("http://127.0.0.1:8080", "127.0.0.1:9090")
    wide = Guard(loopback=False, token="t")
    assert wide.origin_error("http://lab.example:8080", "lab.example:8080") is None
    assert "not this lab" in wide.origin_error("http://evil.example", "lab.example:8080")
    assert is_loopback("localhost") and is_loopback("127.0.0.2") and not is_loopback("0.0.0.0")
    assert make_guard("127.0.0.1", None).token is None
    assert len(make_guard("0.0.0.0", None).token) >= 24
    assert make_guard("0.0.0.0", None).token != make_guard("0.0.0.0", None).token
    with pytest.raises(ValueError, match="token: must not be empty"):
        make_guard("0.0.0.0", "")


def test_a_token_is_needed_on_every_request_and_the_page_sets_its_cookie() -> None:
    server = lab_server("127.0.0.1", 0, make_guard("127.0.0.1", "s3cret"), verbose=False)
    try:
        base = f"http://127.0.0.1:{server.get_port()}"
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(base)
        assert err.value.code == 403 and b"token" in err.value.read()
        assert _refused(base, base) == 403
        assert _refused(f"{base}/?token=wrong", base) == 403
        with urllib.request.urlopen(f"{base}/?token=s3cret") as page:
            cookie = page.headers["Set-Cookie"]
        port = server.get_port()
        assert cookie.startswith(f"mapless_lab_token_{port}=s3cret;") and "HttpOnly" in cookie
        with WireClient(f"{base}/?token=s3cret"):  # the token in the query
            pass
        ws = connect(base.replace("http", "ws"), origin=base, subprotocols=SUBPROTOCOL,
                     additional_headers={"Cookie": cookie.split(";")[0]})  # fmt: skip
        ws.close()  # the cookie the page set lets its WebSocket in
    finally:
        server.stop()


def test_serve_off_loopback_prints_a_token_url_and_warns(serve, tmp_path) -> None:  # noqa: F811
    port = free_port()
    proc, out = serve("--host", "0.0.0.0", "--port", str(port), "--world", "empty",
                      "--runs", str(tmp_path / "runs"))  # fmt: skip
    prefix = "Mapless Lab: open "
    wait_for(lambda: prefix in out.read_text() or proc.poll() is not None, 60, "the URL")
    (line,) = [x for x in out.read_text().splitlines() if x.startswith(prefix)]
    url = line.removeprefix(prefix).split()[0]
    assert url.startswith(f"http://0.0.0.0:{port}/?token=")
    token = url.partition("?token=")[2]
    assert len(token) >= 24
    err = (tmp_path / "err0.txt").read_text()
    assert "WARNING" in err and "beyond this machine" in err
    local = f"http://127.0.0.1:{port}"
    assert _refused(local, local) == 403  # no token
    with WireClient(f"{local}/?token={token}") as page:
        page.wait_for(lambda: page.shows("Driving"), 30, "the panel")


def test_serve_with_a_port_out_of_range_is_one_line(serve, tmp_path) -> None:  # noqa: F811
    start = time.monotonic()
    proc, _ = serve("--port", "99999")
    assert proc.wait(timeout=60) == 2
    assert time.monotonic() - start < 30  # no hang
    lines = (tmp_path / "err0.txt").read_text().strip().splitlines()
    assert lines == ["lab serve: error: port: must be an integer in 0..65535 (0: any free port), "
                     "got 99999"]  # fmt: skip
