"""Live mode: the meshcat server listens on loopback only, serves the viewer and the scene."""

import asyncio
import re
import subprocess
import sys
import urllib.request

import psutil
import pytest
import umsgpack

from cyclic_arm.viz.clips import cycle_clips
from cyclic_arm.viz.live import play_clips
from cyclic_arm.viz.scene import CycleScene
from cyclic_arm.viz.server import LiveServer


def _listening(pid):
    return [c.laddr for c in psutil.Process(pid).net_connections(kind="inet") if c.status == psutil.CONN_LISTEN]


async def _scene_messages(url, wait=1.0):
    from tornado.websocket import websocket_connect

    ws = await websocket_connect(url)
    msgs = []
    try:
        while True:
            try:
                m = await asyncio.wait_for(ws.read_message(), wait)
            except TimeoutError:
                break
            if m is None:
                break
            msgs.append(umsgpack.unpackb(m))
    finally:
        ws.close()
    return msgs


def test_live_server_listens_on_loopback_only_and_serves_the_scene(two_link_robot, short_run, two_link_scenario):
    with LiveServer() as server:
        pid = server.pid
        socks = _listening(pid)
        assert len(socks) == 2  # the web server and the ZeroMQ socket
        assert all(addr.ip == "127.0.0.1" for addr in socks), socks
        port = int(re.search(r":(\d+)/static/$", server.web_url).group(1))
        assert port in {addr.port for addr in socks}
        assert server.zmq_url.startswith("tcp://127.0.0.1:")
        # the page and the viewer bundle it loads
        page = urllib.request.urlopen(server.web_url, timeout=10).read().decode()
        assert "meshcat-pane" in page and "main.min.js" in page
        js = urllib.request.urlopen(server.web_url + "main.min.js", timeout=10).read()
        assert len(js) > 500_000
        # draw the run and check a browser's WebSocket receives it
        vis = server.visualizer()
        clips = cycle_clips(short_run, (1,), fps=10.0)
        scene = CycleScene(vis, two_link_robot, clips, short_run.targets[:, :2])
        assert play_clips(scene, speed=1e6) == clips[0].q.shape[0]
        assert server.clients() == 0
        msgs = asyncio.run(_scene_messages(f"ws://127.0.0.1:{port}/"))
        objects = {m["path"] for m in msgs if m["type"] == "set_object"}
        assert "/meshcat/cyclic_arm/arm/visuals/link2_0" in objects
        assert "/meshcat/cyclic_arm/traces/cycle1" in objects
    assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE


def test_cli_viz_no_wait_plays_and_stops_its_server():
    proc = subprocess.run([sys.executable, "-m", "cyclic_arm.cli", "demo", "--cycles", "2", "--viz", "--no-wait",
                           "--speed", "50"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    m = re.search(r"meshcat viewer: (http://127\.0\.0\.1:\d+/static/) \(server pid (\d+), listening on 127\.0\.0\.1",
                  proc.stdout)
    assert m, proc.stdout
    assert "playing cycle(s) 1, 2 at speed 50" in proc.stdout
    assert not psutil.pid_exists(int(m.group(2)))  # the server it started is gone


def test_cli_viz_server_uses_a_running_server_and_leaves_it_running():
    with LiveServer() as server:
        proc = subprocess.run([sys.executable, "-m", "cyclic_arm.cli", "demo", "--cycles", "2", "--viz", "--no-wait",
                               "--speed", "50", "--viz-server", server.zmq_url],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        assert f"(server at {server.zmq_url})" in proc.stdout
        assert psutil.Process(server.pid).is_running()  # not ours to stop
        msgs = asyncio.run(_scene_messages(server.web_url.replace("http://", "ws://").replace("/static/", "/")))
        assert any(m["path"] == "/meshcat/cyclic_arm/arm/visuals/link2_0" for m in msgs)


@pytest.mark.hostile_cli
def test_viz_server_must_be_loopback():
    from cyclic_arm.cli.app import main

    assert main(["demo", "--viz", "--viz-server", "tcp://10.0.0.1:6000"]) == 2
    assert main(["demo", "--viz-server", "tcp://127.0.0.1:6000"]) == 2  # without --viz


def test_cli_viz_waiting_for_a_browser_stops_its_server_on_sigterm():
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-m", "cyclic_arm.cli", "demo", "--cycles", "1", "--viz"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        pid = None
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            m = re.search(r"server pid (\d+)", line)
            if m:
                pid = int(m.group(1))
            if "open the URL in a browser" in line or not line:
                break
        assert pid is not None and psutil.pid_exists(pid)
        assert all(a.ip == "127.0.0.1" for a in _listening(pid))
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 143
        assert not psutil.pid_exists(pid)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()
