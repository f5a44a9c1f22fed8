"""The viewer listens safely: Host and Origin checked on every request, a token off loopback."""

from __future__ import annotations

import http.client
import http.server
import threading

import pytest

from throwlab.cli import main
from throwlab.view.cfg import ViewCfg
from throwlab.view.guard import COOKIE, RequestGuard, is_loopback


@pytest.fixture
def inner():
    """A plain HTTP server on loopback standing in for viser: answers 200 'hello'."""

    class Hello(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 (http.server's name)
            self.send_response(200)
            self.send_header("Content-Length", "5")
            self.end_headers()
            self.wfile.write(b"hello")

        def log_message(self, *args):
            pass

    server = http.server.HTTPServer(("127.0.0.1", 0), Hello)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server.server_address[1]
    server.shutdown()


def _get(port: int, path: str = "/", **headers) -> tuple[int, dict, bytes]:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    conn.putrequest("GET", path, skip_host=True)
    for name, value in headers.items():
        conn.putheader(name.replace("_", "-"), value)
    conn.endheaders()
    resp = conn.getresponse()
    out = resp.status, dict(resp.getheaders()), resp.read()
    conn.close()
    return out


def test_host_and_origin_are_checked_on_every_request(inner):
    guard = RequestGuard("127.0.0.1", 0, inner)
    try:
        p = guard.port
        assert _get(p, Host=f"localhost:{p}")[0] == 200
        assert _get(p, Host=f"127.0.0.1:{p}", Origin=f"http://127.0.0.1:{p}")[2] == b"hello"
        refused = [
            {"Host": f"evil.example:{p}"},  # DNS rebinding: the attacker's name
            {"Host": f"localhost:{p + 1}"},
            {"Host": f"localhost:{p}", "Origin": "http://evil.example"},  # another site's page
            {"Host": f"localhost:{p}", "Origin": f"https://localhost:{p}"},
            {"Host": f"localhost:{p}", "Origin": "null"},
            {},
        ]
        for headers in refused:
            status, _, body = _get(p, **headers)
            assert status == 403 and b"refused" in body, headers
        # A websocket handshake from another site is refused the same way.
        upgrade = {"Upgrade": "websocket", "Connection": "Upgrade", "Sec-WebSocket-Version": "13"}
        status, _, _ = _get(p, Host=f"localhost:{p}", Origin="http://evil.example", **upgrade)
        assert status == 403
        assert guard.refused == len(refused) + 1
    finally:
        guard.close()


def test_off_loopback_every_request_needs_the_token(inner):
    guard = RequestGuard("127.0.0.1", 0, inner, token="s3cret")
    try:
        p = guard.port
        host = f"localhost:{p}"
        assert _get(p, Host=host)[0] == 403
        assert _get(p, "/?token=wrong", Host=host)[0] == 403
        status, headers, _ = _get(p, "/?token=s3cret", Host=host)
        assert status == 200 and headers["Set-Cookie"].startswith(f"{COOKIE}=s3cret; HttpOnly; SameSite=Strict")
        assert _get(p, "/app.js", Host=host, Cookie=f"other=1; {COOKIE}=s3cret")[0] == 200
        assert _get(p, "/app.js", Host=host, Cookie=f"{COOKIE}=nope")[0] == 403
    finally:
        guard.close()


def test_a_network_host_needs_expose_and_a_bad_host_is_one_line(capsys):
    assert is_loopback("127.0.0.1") and is_loopback("::1") and not is_loopback("0.0.0.0")
    with pytest.raises(ValueError, match="--host 0.0.0.0 serves the viewer beyond this machine: pass --expose"):
        ViewCfg(host="0.0.0.0")
    ViewCfg(host="0.0.0.0", expose=True)
    with pytest.raises(SystemExit) as stop:  # tyro reports a config's own error and exits 2
        main(["view", "--host", "0.0.0.0"])
    assert stop.value.code == 2 and "--expose" in capsys.readouterr().err
    with pytest.raises(OSError, match="could not listen on no-such-host.invalid"):
        RequestGuard("no-such-host.invalid", 0, 1)


def test_the_viewers_own_websocket_refuses_another_sites_page():
    """The real viewer (viser behind the guard): a websocket from another site's page is refused
    with 403, one from the viewer's own page is served (viser sends it the scene)."""
    pytest.importorskip("viser")
    import viser
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    from throwlab.view.app import ThrowViewer

    viewer = ThrowViewer(ViewCfg(policy="humanoid-distance-4m", port=0))
    try:
        port = viewer.guard.port
        url, proto = f"ws://127.0.0.1:{port}/", [f"viser-v{viser.__version__}"]
        with pytest.raises(InvalidStatus, match="403"):
            connect(url, origin="http://evil.example", subprotocols=proto, open_timeout=10)
        with connect(url, origin=f"http://127.0.0.1:{port}", subprotocols=proto, open_timeout=10) as ws:
            assert len(ws.recv(timeout=20)) > 0
        assert viewer.guard.refused == 1
    finally:
        viewer.close()
