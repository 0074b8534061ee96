"""The live viewer answers only requests addressed to loopback: a foreign Host gets 403, for HTTP and WebSocket.

DNS rebinding makes a page's own name resolve to 127.0.0.1, so the browser reaches our
server with ``Host: evil.example``. A real server is started on loopback (the child
process :class:`~cyclic_arm.viz.server.LiveServer` owns), a box is drawn into it, and raw
requests with foreign Host headers must get 403 and none of the scene; loopback names
still get the page (200) and the scene (101, then the box). The server is stopped by its PID.
"""

from __future__ import annotations

import base64
import http.client
import os
import re
import signal
import socket
import time

import meshcat.geometry as mg
import psutil
import pytest

from cyclic_arm.viz import server as live_server
from cyclic_arm.viz.server import LiveServer

FOREIGN = [
    "evil.example:7000", "evil.example", "EVIL.example:{port}", "127.0.0.1.evil.example",
    "localhost.evil.example:{port}", "127.0.0.2:{port}", "0.0.0.0:{port}", "192.168.1.5:{port}", "[::2]:{port}",
    "[::ffff:127.0.0.1]:{port}", "localhost:99999", "localhost:0", "127.0.0.1:", "localhost.", "",
]
#: Hosts tornado itself refuses as malformed (400), before any handler: refused all the same.
MALFORMED = ["127.0.0.1:{port} evil", "evil.example\tlocalhost"]
LOOPBACK = ["127.0.0.1", "127.0.0.1:{port}", "localhost", "localhost:{port}", "LocalHost:{port}", "[::1]",
            "[::1]:{port}", "127.0.0.1:1"]


@pytest.fixture(scope="module")
def server():
    """A live server with one box in its scene; stopped by its PID afterwards."""
    srv = LiveServer().start()
    pid = srv.pid
    try:
        srv.visualizer()["box"].set_object(mg.Box([0.1, 0.2, 0.3]))
        srv.port = int(re.search(r":(\d+)/static/$", srv.web_url).group(1))
        yield srv
    finally:
        os.kill(pid, signal.SIGTERM)
        try:
            psutil.Process(pid).wait(timeout=10)
        except psutil.NoSuchProcess:
            pass
        srv.stop()  # reaps the child and removes its log
        assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE


def _http(port: int, path: str, hosts: list[str] | None) -> tuple[int, bytes]:
    """Status and body of a GET with the given Host headers (None: no Host header at all)."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        conn.putrequest("GET", path, skip_host=True, skip_accept_encoding=True)
        for host in hosts or []:
            conn.putheader("Host", host)
        conn.endheaders()
        resp = conn.getresponse()
        return resp.status, resp.read()
    finally:
        conn.close()


def _websocket(port: int, host: str, wait: float = 1.5) -> tuple[str, bytes]:
    """The status line of a WebSocket upgrade with ``Host: host``, and the bytes that follow within ``wait`` [s]."""
    key = base64.b64encode(os.urandom(16)).decode()
    request = (f"GET / HTTP/1.1\r\nHost: {host}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n")
    with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
        sock.sendall(request.encode("latin-1"))
        data = b""
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            sock.settimeout(max(deadline - time.monotonic(), 0.01))
            try:
                chunk = sock.recv(65536)
            except TimeoutError:
                break
            if not chunk:
                break
            data += chunk
    head, _, rest = data.partition(b"\r\n\r\n")
    return head.split(b"\r\n")[0].decode("latin-1"), rest


@pytest.mark.parametrize("host", FOREIGN)
@pytest.mark.hostile_api
def test_http_with_a_foreign_host_is_refused_with_403(server, host):
    for path in ("/static/", "/static/main.min.js", "/"):
        status, body = _http(server.port, path, [host.format(port=server.port)])
        assert status == 403, (path, status)
        assert body.startswith(b"403 Forbidden: this meshcat server answers only") and b"meshcat-pane" not in body


@pytest.mark.parametrize("host", FOREIGN)
@pytest.mark.hostile_api
def test_a_websocket_upgrade_with_a_foreign_host_is_refused_with_403_and_no_scene(server, host):
    status, rest = _websocket(server.port, host.format(port=server.port))
    assert status == "HTTP/1.1 403 Forbidden"
    assert rest.startswith(b"403 Forbidden: this meshcat server answers only") and b"box" not in rest


@pytest.mark.parametrize("host", [None, *MALFORMED])
@pytest.mark.hostile_api
def test_a_missing_or_malformed_host_is_refused_by_tornado_with_400(server, host):
    hosts = None if host is None else [host.format(port=server.port)]
    status, body = _http(server.port, "/static/", hosts)
    assert status == 400 and b"meshcat-pane" not in body
    if host is not None:
        status, rest = _websocket(server.port, hosts[0])
        assert status == "HTTP/1.1 400 Bad Request" and b"box" not in rest


@pytest.mark.hostile_api
def test_a_second_host_header_is_refused_by_tornado_with_400(server):
    port = server.port
    own = f"127.0.0.1:{port}"
    for hosts in ([own, "evil.example"], ["evil.example", own], [own, own]):
        status, body = _http(port, "/static/", hosts)
        assert status == 400 and b"meshcat-pane" not in body, hosts


@pytest.mark.parametrize("host", LOOPBACK)
def test_loopback_names_get_the_page_and_the_scene(server, host):
    host = host.format(port=server.port)
    status, body = _http(server.port, "/static/", [host])
    assert status == 200 and b"meshcat-pane" in body
    status, rest = _websocket(server.port, host)
    assert status == "HTTP/1.1 101 Switching Protocols"
    assert b"set_object" in rest and b"/meshcat/box" in rest  # the scene, sent when the socket opens


@pytest.mark.parametrize(("host", "ok"), [(h, False) for h in FOREIGN + MALFORMED]
                         + [(h, True) for h in LOOPBACK]
                         + [(None, False), (7000, False), ("127.0.0.1:65535", True), ("127.0.0.1:65536", False)])
def test_loopback_host_accepts_exactly_the_loopback_names(host, ok):
    assert live_server.loopback_host(host.format(port=7000) if isinstance(host, str) else host) is ok
