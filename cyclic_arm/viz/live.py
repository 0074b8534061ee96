"""Live mode: play the chosen cycles in a browser, in real time scaled by ``speed``.

:func:`play_live` starts (or uses) a loopback :class:`~cyclic_arm.viz.server.LiveServer`,
draws the scene, streams the arm's configurations frame by frame, then installs the
same frames as a meshcat animation (paused) so the viewer's Animations panel can replay
them. The server it started is stopped on return, also on Ctrl-C.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import meshcat.animation as manim

from ..checks import positive_number
from ..results import Results
from ..robot import Robot
from .clips import cycle_clips
from .overlay import ConstraintOverlay
from .scene import CycleScene, marker_points
from .server import LiveServer

__all__ = ["play_clips", "play_live"]


def _say(line: str) -> None:
    print(line, flush=True)


def play_clips(
    scene: CycleScene,
    *,
    speed: float = 1.0,
    sleep: Callable[[float], None] = time.sleep,
    clock: Callable[[], float] = time.monotonic,
) -> int:
    """Stream every frame of the scene's clips, paced to real time divided by ``speed``.

    Returns:
        The number of frames sent.
    """
    sent = 0
    for clip in scene.clips:
        t_start = clock()
        for j, q in enumerate(clip.q):
            wait = t_start + clip.t[j] / speed - clock()
            if wait > 0:
                sleep(wait)
            scene.show(q, force=None if clip.force is None else clip.force[j])
            sent += 1
    return sent


def play_live(
    robot: Robot,
    res: Results,
    *,
    cycles: Sequence[int] | None = None,
    speed: float = 1.0,
    wait: bool = True,
    fps: float = 30.0,
    overlay: ConstraintOverlay | None = None,
    ee_frame: str | None = None,
    trace_frames: Sequence[str] | None = None,
    server: LiveServer | None = None,
    browser_timeout: float | None = None,
    out: Callable[[str], None] = _say,
) -> int:
    """Show a run live in the browser.

    Args:
        robot: the arm that was simulated.
        res: its results, recorded with a trajectory.
        cycles: 1-based cycles to play; default the first and the last.
        speed: playback speed (2 plays twice as fast as real time) [1].
        wait: before playing, wait for a browser to connect; after, wait for Ctrl-C.
            With ``wait=False`` it plays at once and returns when done.
        fps: frame rate of the stream [1/s].
        overlay: optional constraint surface and normal force.
        ee_frame: end-effector frame of the markers (drawn at ``res.joint_points``, the
            projected points on a surface) and the force arrow; default the last frame.
        trace_frames: frames whose paths are traced; default
            :func:`~cyclic_arm.viz.scene.default_trace_frames`.
        server: a running server to use; default start one (and stop it on return).
        browser_timeout: give up waiting for a browser after this long [s] (None: forever).
        out: where to print the URL and status lines.

    Returns:
        The number of frames streamed.
    """
    positive_number(speed, "--speed")
    force = None if overlay is None else overlay.force
    clips = cycle_clips(res, cycles, fps=fps, force=force)
    own = server is None
    server = LiveServer().start() if own else server
    try:
        if own:
            out(f"meshcat viewer: {server.web_url} (server pid {server.pid}, listening on 127.0.0.1 only)")
        else:
            out(f"meshcat viewer: {server.web_url} (server at {server.zmq_url})")
        vis = server.visualizer()
        vis.delete()
        scene = CycleScene(vis, robot, clips, marker_points(res), ee_frame=ee_frame, trace_frames=trace_frames,
                           overlay=overlay)
        scene.show(clips[0].q[0], force=None if clips[0].force is None else clips[0].force[0])
        if wait:
            out("open the URL in a browser to start playback (Ctrl-C to stop)")
            t0 = time.monotonic()
            while server.clients() == 0:
                if browser_timeout is not None and time.monotonic() - t0 > browser_timeout:
                    out("no browser connected; stopping")
                    return 0
                time.sleep(0.2)
            time.sleep(1.0)  # let the page build the scene
        shown = ", ".join(str(c.cycle) for c in clips)
        out(f"playing cycle(s) {shown} at speed {speed:g}")
        sent = play_clips(scene, speed=speed)
        anim = manim.Animation(default_framerate=fps)
        i = 0
        for clip in clips:
            for j, q in enumerate(clip.q):
                scene.show(q, force=None if clip.force is None else clip.force[j], frame=anim.at_frame(vis, i))
                i += 1
        vis.set_animation(anim, play=False)
        if wait:
            out("done; the Animations panel replays it. Ctrl-C to stop the viewer")
            while True:
                time.sleep(0.5)
        return sent
    except KeyboardInterrupt:
        return 0
    finally:
        if own:
            server.stop()
