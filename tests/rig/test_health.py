"""``rig health``'s checks that need no Zenoh (tests/telemetry/test_security.py has the
Zenoh ones): a port that accepts, a URL that answers, each against a real local server."""

from __future__ import annotations

import http.server
import threading

import pytest

from rig.cli import main


@pytest.mark.realtime
def test_health_passes_on_a_page_that_answers_and_fails_on_an_error_or_nothing(capsys):
    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_response(200 if self.path == "/" else 503)
            self.end_headers()

        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{server.server_address[1]}"
    try:
        assert main(["health", "--http", f"{url}/", "--tcp", f"127.0.0.1:{server.server_address[1]}"]) == 0
        assert main(["health", "--http", f"{url}/busy", "--timeout", "1"]) == 1
        assert capsys.readouterr().err == f"rig health: {url}/busy answered 503\n"
    finally:
        server.shutdown()
        server.server_close()
    assert main(["health", "--http", f"{url}/", "--timeout", "1"]) == 1  # nobody serves there now
    err = capsys.readouterr().err
    assert err.startswith(f"rig health: {url}/ did not answer (") and err.count("\n") == 1
