"""Offline export: one self-contained HTML file holding a meshcat animation of chosen cycles.

The file embeds meshcat's viewer and every scene command; it opens from ``file://``
with no server. By default it shows the first and the last cycle, one after the other,
so a viewer sees what the controller learned.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from html import escape
from pathlib import Path

import meshcat
import meshcat.animation as manim
import numpy as np

from ..checks import count
from ..errors import ConfigError
from ..io import atomic_write_bytes
from ..results import Results
from ..robot import Robot
from .clips import CycleClip, cycle_clips
from .overlay import ConstraintOverlay
from .recorder import SceneRecorder
from .scene import ROOT, CycleScene, marker_points

__all__ = ["MAX_HEIGHT", "MAX_REPETITIONS", "AnimatedScene", "InlineScene", "animated_scene", "check_scene_arguments",
           "export_html", "show"]


@dataclass
class AnimatedScene:
    """A recorded scene with its animation; ``vis`` can still draw into it.

    Attributes:
        recorder: the in-process window holding every command.
        vis: the meshcat visualizer bound to ``recorder``.
        scene: the drawn :class:`CycleScene`.
        frames: number of animation frames.
        fps: animation frame rate [1/s].
    """

    recorder: SceneRecorder
    vis: meshcat.Visualizer
    scene: CycleScene
    frames: int
    fps: float

    def html(self) -> str:
        """The self-contained HTML page."""
        return self.recorder.get_scene(title=f"cyclic_arm: {self.scene.robot.name}")


def _markers(res: Results) -> np.ndarray:
    """The joint points the markers are drawn at (the projected ones on a surface) [rad]."""
    return marker_points(res)


def animated_scene(
    robot: Robot,
    res: Results,
    *,
    cycles: Sequence[int] | None = None,
    fps: float = 30.0,
    overlay: ConstraintOverlay | None = None,
    ghosts: bool = False,
    ee_frame: str | None = None,
    trace_frames: Sequence[str] | None = None,
    repetitions: int = 100,
) -> AnimatedScene:
    """Draw the scene of ``res`` into a recorder and animate the chosen cycles in turn.

    Args:
        robot: the arm that was simulated.
        res: its results, recorded with a trajectory.
        cycles: 1-based cycles to show; default the first and the last.
        fps: frames per second of the animation [1/s] (the trajectory is resampled,
            which bounds the file size).
        overlay: optional constraint surface and normal force.
        ghosts: draw a translucent arm at each joint point.
        ee_frame: end-effector frame of the markers (drawn at ``res.joint_points``, see
            :func:`~cyclic_arm.viz.scene.marker_points`) and the force arrow; default the last frame.
        trace_frames: frames whose paths are traced; default
            :func:`~cyclic_arm.viz.scene.default_trace_frames`.
        repetitions: how many times the animation loops when the page plays it.
    """
    check_scene_arguments(robot, res, repetitions=repetitions, ghosts=ghosts)
    force = None if overlay is None else overlay.force
    clips: list[CycleClip] = cycle_clips(res, cycles, fps=fps, force=force)
    recorder = SceneRecorder()
    vis = meshcat.Visualizer(window=recorder)
    scene = CycleScene(vis, robot, clips, _markers(res), ee_frame=ee_frame, trace_frames=trace_frames,
                       overlay=overlay, ghosts=ghosts)
    scene.show(clips[0].q[0], force=None if clips[0].force is None else clips[0].force[0])
    anim = manim.Animation(default_framerate=fps)
    i = 0
    for ci, clip in enumerate(clips):
        # the traces of the cycles played so far are shown: the first cycle's alone, then
        # the later ones next to it
        start = anim.at_frame(vis, i)
        for cj, other in enumerate(clips):
            start[f"{ROOT}/traces/cycle{other.cycle}"].set_property("visible", "boolean", cj <= ci)
        for j, q in enumerate(clip.q):
            frame = anim.at_frame(vis, i)
            scene.show(q, force=None if clip.force is None else clip.force[j], frame=frame)
            i += 1
    vis.set_animation(anim, play=True, repetitions=int(repetitions))
    return AnimatedScene(recorder, vis, scene, i, fps)


#: Most loops of a page's animation, and the tallest inline frame [px]: beyond them a value is a typo.
MAX_REPETITIONS, MAX_HEIGHT = 10**6, 10**5


def check_scene_arguments(robot: Robot, res: Results, *, repetitions: int = 1, ghosts: bool = False) -> None:
    """Refuse, before anything is drawn, an arm of other joints than the results' and a meaningless option.

    Raises:
        ConfigError: ``robot`` is not a Robot or has another number of joints than ``res``,
            ``res`` is not Results, ``repetitions`` is not an integer in
            1..:data:`MAX_REPETITIONS`, or ``ghosts`` is not a bool.
    """
    if not isinstance(robot, Robot):
        raise ConfigError(f"must be a Robot (cyclic_arm.load_robot), got {type(robot).__name__}", field="robot")
    if not isinstance(res, Results):
        raise ConfigError(f"must be Results (cyclic_arm.simulate, Results.load), got {type(res).__name__}",
                          field="results")
    if robot.nv != res.nv:  # a variant of the same arm (another name, no meshes) is drawn as well
        raise ConfigError(f"the results are of {res.robot!r} ({res.nv} joints), not of {robot.name!r} ({robot.nv} "
                          "joints): give the robot that was simulated", field="robot")
    count(repetitions, "repetitions", note="loops of the animation")
    if repetitions > MAX_REPETITIONS:
        raise ConfigError(f"must be at most {MAX_REPETITIONS}, got {repetitions!r}", field="repetitions")
    if not isinstance(ghosts, (bool, np.bool_)):
        raise ConfigError(f"must be True or False, got {type(ghosts).__name__} {ghosts!r}", field="ghosts")


def export_html(
    robot: Robot,
    res: Results,
    path: str | Path,
    **options,
) -> Path:
    """Write the animation of :func:`animated_scene` (same keyword options) to ``path``.

    Returns:
        The path written (atomically).
    """
    scene = animated_scene(robot, res, **options)
    return atomic_write_bytes(path, scene.html().encode("utf-8"))


class InlineScene:
    """The animated scene of a run, shown inline in a notebook (an iframe around the standalone HTML).

    Jupyter displays it when it is the value of a cell; ``html`` is the iframe's markup.
    """

    def __init__(self, page: str, height: int = 480) -> None:
        count(height, "height", unit="px")
        if height > MAX_HEIGHT:
            raise ConfigError(f"must be at most {MAX_HEIGHT} [px], got {height!r}", field="height")
        self.page = page
        self.height = int(height)

    @property
    def html(self) -> str:
        """An iframe whose ``srcdoc`` is the whole page (no server and no file needed)."""
        return (f'<iframe srcdoc="{escape(self.page, quote=True)}" width="100%" height="{self.height}" '
                'style="border: 0" sandbox="allow-scripts"></iframe>')

    def _repr_html_(self) -> str:
        return self.html


def show(robot: Robot, res: Results, *, height: int = 480, **options) -> InlineScene:
    """The scene of ``res`` for a notebook: the same self-contained HTML as ``--html``, in an iframe.

    Args:
        robot: the arm that was simulated.
        res: its results, recorded with a trajectory.
        height: height of the iframe [px].
        options: as for :func:`animated_scene` (``cycles``, ``fps``, ``overlay``, ...).
    """
    count(height, "height", unit="px")  # before the scene is drawn
    return InlineScene(animated_scene(robot, res, **options).html(), height=height)
