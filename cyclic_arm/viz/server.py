"""A meshcat server that listens on 127.0.0.1 only, run as a child process we own.

meshcat's own server (``meshcat-server``, or ``meshcat.Visualizer()`` without a URL)
calls ``app.listen(port)`` with no address, so its web server listens on every
interface. This module runs the same bridge (meshcat's ``ZMQWebSocketBridge``: ZeroMQ
in, WebSocket and static viewer files out) with its web server bound to loopback, and
its ZeroMQ socket too. :class:`LiveServer` starts it as a child process, reads the two
URLs it prints, and stops exactly that process (by PID) on exit.

Listening on loopback is not enough against DNS rebinding: a page from ``evil.example``
whose name is made to resolve to 127.0.0.1 reaches the server from the user's browser,
with ``Host: evil.example``, and the browser treats the answers as the page's own. So every
request, HTTP or WebSocket, whose Host is not a loopback name (:func:`loopback_host`) is
refused with 403 before any handler sees it.

Run by hand: ``python -m cyclic_arm.viz.server`` (Ctrl-C stops it).
"""

from __future__ import annotations

import os
import re
import selectors
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..errors import ConfigError, VizError

__all__ = ["LOOPBACK", "LiveServer", "loopback_host", "loopback_zmq_url", "main"]

LOOPBACK = "127.0.0.1"

#: A Host header naming this machine's loopback, with or without a port.
_LOOPBACK_HOST = re.compile(r"(?:127\.0\.0\.1|localhost|\[::1\])(?::(\d{1,5}))?", re.IGNORECASE)


def loopback_host(host: str | None) -> bool:
    """Whether a request's Host header is ``127.0.0.1``, ``localhost`` or ``[::1]``, with any port.

    Anything else is refused, a missing Host included: a browser always sends one, and a
    DNS-rebinding page's is its own name.

    Args:
        host: the Host header's value, or None when the request has none.
    """
    if not isinstance(host, str):
        return False
    m = _LOOPBACK_HOST.fullmatch(host)
    return m is not None and (m.group(1) is None or 0 < int(m.group(1)) < 65536)


def loopback_zmq_url(url: str) -> str:
    """Normalise ``tcp://127.0.0.1:PORT`` or ``tcp://localhost:PORT``; refuse anything else.

    Raises:
        ConfigError: not a loopback TCP URL with a port.
    """
    m = re.fullmatch(r"tcp://(127\.0\.0\.1|localhost):(\d{1,5})", str(url).strip())
    if m is None or not 0 < int(m.group(2)) < 65536:
        raise ConfigError(f"must be tcp://127.0.0.1:PORT (a loopback meshcat server), got {url!r}",
                          field="--viz-server")
    return f"tcp://{LOOPBACK}:{int(m.group(2))}"


def _bridge_class():
    """Return meshcat's bridge class, with a web server that binds to loopback only (imported lazily)."""
    import tornado.web
    from meshcat.servers import zmqserver as zs

    class ForeignHost(tornado.web.RequestHandler):
        """Answers 403 to every method: the request's Host is not a loopback name."""

        def prepare(self):
            self.set_status(403)
            self.set_header("Content-Type", "text/plain; charset=utf-8")
            self.finish("403 Forbidden: this meshcat server answers only requests whose Host is 127.0.0.1, "
                        "localhost or [::1]\n")

    class LoopbackApplication(tornado.web.Application):
        """A tornado application on loopback that serves only requests addressed to loopback.

        Its ``listen`` ignores the address and uses 127.0.0.1; its ``find_handler`` routes a
        request whose Host is foreign (:func:`loopback_host`) to a 403, so neither the
        viewer's files nor the scene's WebSocket answer a rebound name.
        """

        def listen(self, port, address=None, **kwargs):  # the address is forced
            server = super().listen(port, address=LOOPBACK, **kwargs)
            self.http_server = server  # its socket tells the port when the system chose it (--port 0)
            return server

        def find_handler(self, request, **kwargs):
            hosts = request.headers.get_list("Host")
            if len(hosts) != 1 or not loopback_host(hosts[0]):
                return self.get_handler_delegate(request, ForeignHost)
            return super().find_handler(request, **kwargs)

    class LoopbackBridge(zs.ZMQWebSocketBridge):
        """The bridge, its web server on 127.0.0.1, plus a ``clients`` query."""

        def make_app(self):
            return LoopbackApplication([
                (r"/static/(.*)", zs.StaticFileHandlerNoCache, {"path": zs.VIEWER_ROOT,
                                                               "default_filename": zs.VIEWER_HTML}),
                (r"/", zs.WebSocketHandler, {"bridge": self}),
            ])

        def handle_zmq(self, frames):
            if frames[0] == b"clients":  # how many browsers are connected
                self.zmq_socket.send(str(len(self.websocket_pool)).encode())
                return
            super().handle_zmq(frames)

    return LoopbackBridge


def check_port(port) -> int | None:
    """A TCP port: None (first free from 7000), 0 (the system chooses) or 1..65535."""
    if port is None:
        return None
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ConfigError(f"must be an integer in 0..65535 (0: the system chooses), got {port!r}", field="--port")
    return port


def _real_web_url(bridge) -> str:
    """The bridge's web URL with the port its socket is bound to (``--port 0`` reports 0 otherwise)."""
    server = getattr(bridge.app, "http_server", None)
    sockets = getattr(server, "_sockets", {}) if server is not None else {}
    for sock in sockets.values():
        port = sock.getsockname()[1]
        return re.sub(r":\d+(/|$)", f":{port}\\1", bridge.web_url, count=1)
    return bridge.web_url


def main(argv: list[str] | None = None) -> int:
    """Run the loopback bridge until SIGINT/SIGTERM; prints ``zmq_url=`` and ``web_url=``."""
    import argparse

    p = argparse.ArgumentParser(description="meshcat server bound to 127.0.0.1 (cyclic_arm)")
    p.add_argument("--port", type=int, default=None,
                   help="web port 1..65535, or 0 for one the system chooses (default: first free from 7000)")
    args = p.parse_args(argv)
    try:
        port = check_port(args.port)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        return 2
    bridge = _bridge_class()(host=LOOPBACK, port=port)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={_real_web_url(bridge)}", flush=True)

    def stop(signum, frame):
        bridge.ioloop.asyncio_loop.call_soon_threadsafe(bridge.ioloop.stop)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    bridge.run()
    return 0


class LiveServer:
    """The loopback meshcat server as a child process; a context manager.

    Attributes:
        pid: process id of the server (None until started).
        zmq_url: where visualizers send commands (``tcp://127.0.0.1:…``).
        web_url: the page to open in a browser (``http://127.0.0.1:…/static/``).
    """

    def __init__(self, *, port: int | None = None, timeout: float = 20.0) -> None:
        self.port = check_port(port)
        self.timeout = timeout
        self.proc: subprocess.Popen | None = None
        self.zmq_url: str | None = None
        self.web_url: str | None = None
        self._log: Path | None = None

    @property
    def pid(self) -> int | None:
        """PID of the server process, if started."""
        return None if self.proc is None else self.proc.pid

    @classmethod
    def connect(cls, zmq_url: str, *, timeout: float = 5.0) -> LiveServer:
        """Use a server that is already running (e.g. ``python -m cyclic_arm.viz.server``).

        The returned object owns no process: :meth:`stop` leaves that server running.

        Raises:
            ConfigError: the URL is not ``tcp://127.0.0.1:PORT`` (or ``localhost``).
            VizError: nothing answers at that URL within ``timeout`` [s].
        """
        import zmq

        srv = cls(timeout=timeout)
        srv.zmq_url = loopback_zmq_url(zmq_url)
        sock = zmq.Context.instance().socket(zmq.REQ)
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.RCVTIMEO, int(1000 * timeout))
        try:
            sock.connect(srv.zmq_url)
            sock.send(b"url")
            srv.web_url = sock.recv().decode()
        except zmq.error.Again as exc:
            raise VizError(f"no meshcat server answers at {srv.zmq_url} within {timeout:g} s", field="--viz-server") \
                from exc
        finally:
            sock.close()
        return srv

    def start(self) -> LiveServer:
        """Start the server and wait until it has printed its URLs.

        Raises:
            VizError: the process exited or printed nothing within ``timeout`` [s].
        """
        root = str(Path(__file__).resolve().parents[2])  # the directory holding cyclic_arm/
        env = dict(os.environ)
        env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "") if env.get("PYTHONPATH") else root
        cmd = [sys.executable, "-u", "-m", "cyclic_arm.viz.server"]
        if self.port is not None:
            cmd += ["--port", str(int(self.port))]
        fd, log = tempfile.mkstemp(prefix="cyclic_arm_meshcat_", suffix=".log")
        self._log = Path(log)
        with os.fdopen(fd, "wb") as err:
            # bufsize=0: readline must not read ahead of what select() reported
            self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, stdin=subprocess.DEVNULL,
                                         env=env, start_new_session=True, bufsize=0)
        try:
            self.zmq_url = self._read_value("zmq_url=")
            self.web_url = self._read_value("web_url=")
        except BaseException:
            self.stop()
            raise
        return self

    def _read_value(self, key: str) -> str:
        assert self.proc is not None and self.proc.stdout is not None
        deadline = time.monotonic() + self.timeout
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        try:
            while True:
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    break
                if sel.select(timeout=min(left, 0.5)):
                    line = self.proc.stdout.readline().decode("utf-8", "replace").strip()
                    if line.startswith(key):
                        return line[len(key):]
                    if not line and self.proc.poll() is not None:
                        break
        finally:
            sel.close()
        tail = self._log.read_text(errors="replace")[-500:] if self._log and self._log.exists() else ""
        raise VizError(f"the meshcat server did not report {key[:-1]} within {self.timeout:g} s; "
                       f"its stderr ends with: {tail.strip()!r}", field="viz")

    def visualizer(self):
        """A ``meshcat.Visualizer`` connected to this server."""
        import contextlib
        import io

        import meshcat

        if self.zmq_url is None:
            raise VizError("the server is not started", field="viz")
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
            return meshcat.Visualizer(zmq_url=self.zmq_url)

    def clients(self) -> int:
        """Number of browsers connected to the server."""
        import zmq

        ctx = zmq.Context.instance()
        sock = ctx.socket(zmq.REQ)
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.RCVTIMEO, 2000)
        try:
            sock.connect(self.zmq_url)
            sock.send(b"clients")
            return int(sock.recv().decode())
        except zmq.error.Again as exc:
            raise VizError("the meshcat server does not answer", field="viz") from exc
        finally:
            sock.close()

    def stop(self) -> None:
        """Stop the server process (SIGTERM, then SIGKILL after 5 s) and remove its log."""
        proc, self.proc = self.proc, None
        if proc is not None:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=5.0)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(timeout=5.0)
            if proc.stdout is not None:
                proc.stdout.close()
        if self._log is not None:
            self._log.unlink(missing_ok=True)
            self._log = None

    def __enter__(self) -> LiveServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


if __name__ == "__main__":
    sys.exit(main())
