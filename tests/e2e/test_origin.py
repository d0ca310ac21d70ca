"""In a real browser (Chromium): viser's own page connects to a guarded lab (so it needs no
Origin exception), and a page from another site that opens a WebSocket to the lab is refused
(lab/ui/access.py)."""

from __future__ import annotations

import http.server
import threading
from collections.abc import Iterator

import pytest
import viser
from playwright.sync_api import Browser

from lab.ui.access import lab_server, make_guard
from tests.e2e.browser import CHROMIUM, open_lab, wait_until

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium"),
]

ATTACK = """
<script>
const ws = new WebSocket("ws://127.0.0.1:%d", ["viser-v%s"]);
ws.onopen = () => { document.title = "opened"; };
ws.onerror = () => { document.title = "refused"; };
</script>
"""


@pytest.fixture
def guarded() -> Iterator[viser.ViserServer]:
    server = lab_server("127.0.0.1", 0, make_guard("127.0.0.1", None), verbose=False)
    server.gui.add_markdown("guarded")
    yield server
    server.stop()


@pytest.fixture
def evil_site(guarded: viser.ViserServer) -> Iterator[str]:
    """Another site on this machine whose page tries to drive the lab."""
    page = (ATTACK % (guarded.get_port(), viser.__version__)).encode()

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.end_headers()
            self.wfile.write(page)

        def log_message(self, *_: object) -> None:
            pass

    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    yield f"http://localhost:{httpd.server_address[1]}/"
    httpd.shutdown()


def test_the_labs_own_page_connects(browser: Browser, guarded: viser.ViserServer) -> None:
    page, client = open_lab(browser, guarded)
    assert client.client_id in guarded.get_clients()
    page.context.close()


def test_another_sites_page_is_refused(browser: Browser, guarded, evil_site: str) -> None:
    page = browser.new_context().new_page()
    page.goto(evil_site)
    wait_until(lambda: page.title() in ("opened", "refused"), 30, "the attack's WebSocket")
    assert page.title() == "refused"
    assert guarded.get_clients() == {}
    page.context.close()


def test_a_token_url_lets_the_page_in_and_a_bare_url_does_not(browser: Browser) -> None:
    server = lab_server("127.0.0.1", 0, make_guard("127.0.0.1", "s3cret-token"), verbose=False)
    try:
        base = f"http://127.0.0.1:{server.get_port()}"
        bare = browser.new_context().new_page()
        response = bare.goto(base)
        assert response is not None and response.status == 403
        assert "needs its token" in bare.content()
        bare.context.close()
        page = browser.new_context().new_page()
        page.goto(f"{base}/?token=s3cret-token", wait_until="commit")
        # the page's WebSocket has no query: the cookie the page load set lets it in
        wait_until(lambda: server.get_clients(), 120, "the tab to register")
        page.context.close()
    finally:
        server.stop()
