"""Which cycles to show, and their frames: pure slicing of a recorded trajectory.

A *clip* is one cycle of :class:`~cyclic_arm.results.Trajectory`, resampled at a fixed
frame rate for the viewer. Nothing here touches meshcat or Pinocchio.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..checks import is_number, positive_number
from ..errors import ConfigError
from ..results import Results

__all__ = ["MAX_FPS", "MAX_FRAMES", "CycleClip", "cycle_clips", "default_cycles", "parse_show_cycles"]

#: Highest frame rate of a clip [1/s]: beyond it no screen shows the frames, the page only grows.
MAX_FPS = 1000.0
#: Most frames of all the clips together: each frame is a set of scene commands in the page.
MAX_FRAMES = 10_000


@dataclass(frozen=True)
class CycleClip:
    """One cycle of a run, sampled for display.

    Attributes:
        cycle: 1-based cycle number h.
        t: (F,) time since the start of the cycle [s], frame by frame.
        q: (F, n) joint positions at those times [rad].
        samples: (S, n) every recorded joint position of the cycle [rad] (for traces).
        force: (F,) or (F, m) normal force at the frames [N], when a force series was given.
    """

    cycle: int
    t: np.ndarray
    q: np.ndarray
    samples: np.ndarray
    force: np.ndarray | None = None


def parse_show_cycles(text: str) -> tuple[int, ...]:
    """Parse ``"1,10,40"`` into sorted unique positive cycle numbers.

    Raises:
        ConfigError: empty list, or an entry that is not a positive integer.
    """
    parts = [p.strip() for p in str(text).split(",") if p.strip()]
    if not parts:
        raise ConfigError("give a comma-separated list of cycle numbers, e.g. 1,10,40", field="--show-cycles")
    out = []
    for p in parts:
        try:
            h = int(p)
        except ValueError:
            raise ConfigError(f"{p!r} is not an integer cycle number", field="--show-cycles") from None
        if h < 1:
            raise ConfigError(f"cycle numbers start at 1, got {h}", field="--show-cycles")
        out.append(h)
    return tuple(sorted(set(out)))


def default_cycles(completed: int) -> tuple[int, ...]:
    """The first and the last completed cycle (one entry if they coincide)."""
    if completed < 1:
        raise ConfigError("the run completed no cycle: nothing to show", field="results")
    return tuple(sorted({1, completed}))


def cycle_clips(
    res: Results,
    cycles: Sequence[int] | None = None,
    *,
    fps: float = 30.0,
    force: np.ndarray | None = None,
) -> list[CycleClip]:
    """Cut the recorded trajectory of ``res`` into one clip per shown cycle.

    Args:
        res: a run recorded with ``record=True`` (its ``durations`` give the period T).
        cycles: 1-based cycles to show; default the first and the last completed.
        fps: frames per second of the clips [1/s]; frames are linear interpolations of
            the recorded samples, which also decimates a finely recorded run.
        force: optional (T,) or (T, m) normal force [N] aligned with ``res.trajectory.t``.

    Raises:
        ConfigError: no trajectory, bad ``fps``, a cycle that was not completed, or a
            force series of the wrong length.
    """
    tr = res.trajectory
    if tr is None or tr.t.size == 0:
        raise ConfigError("the run has no recorded trajectory; simulate with record=True", field="results.trajectory")
    positive_number(fps, "fps", unit="frames/s")
    if fps > MAX_FPS:
        raise ConfigError(f"must be at most {MAX_FPS:g} frames/s (a page of more frames only grows), got {fps!r}",
                          field="fps")
    if res.durations is None:
        raise ConfigError("the results carry no interval durations", field="results.durations")
    durations = np.asarray(res.durations, float)
    if durations.ndim != 1 or durations.size != res.r or np.any(durations <= 0):
        raise ConfigError(f"need {res.r} positive durations [s], got {durations.tolist()}", field="durations")
    if force is not None:
        force = np.asarray(force, float)
        if force.ndim not in (1, 2) or force.shape[0] != tr.t.shape[0]:
            raise ConfigError(f"force must have shape {tr.t.shape} (or (T, m)) like trajectory.t, got {force.shape}",
                              field="force")
    if cycles is not None and (isinstance(cycles, (str, bytes)) or not isinstance(cycles, Sequence)):
        raise ConfigError(f"must be a sequence of cycle numbers, got {type(cycles).__name__} {cycles!r}",
                          field="cycles")
    cycles = default_cycles(res.cycles) if cycles is None else tuple(cycles)
    if not cycles:
        raise ConfigError("must name at least one cycle", field="cycles")
    for h in cycles:
        if not is_number(h) or int(h) != h:
            raise ConfigError(f"cycle numbers are integers, got {type(h).__name__} {h!r}", field="cycles")
        if not 1 <= h <= res.cycles:
            raise ConfigError(f"cycle {h} is not among the {res.cycles} completed cycles", field="--show-cycles")
    cycles = tuple(int(h) for h in cycles)
    period = float(durations.sum())
    frames = len(cycles) * (int(np.floor(min(period * fps, 1e18))) + 1)  # before any frame is allocated
    if frames > MAX_FRAMES:
        raise ConfigError(f"{len(cycles)} cycle(s) of {period:g} s at {fps:g} frames/s make {frames} frames, over the "
                          f"limit of {MAX_FRAMES}; lower fps or show fewer cycles", field="fps")
    clips = []
    for h in cycles:
        t0 = (h - 1) * period
        sel = (tr.t > t0 - 1e-9) & (tr.t <= t0 + period + 1e-9)
        if np.count_nonzero(sel) < 2:
            raise ConfigError(f"cycle {h} has fewer than 2 recorded samples", field="results.trajectory")
        ts, qs = tr.t[sel] - t0, tr.q[sel]
        nf = max(2, int(np.floor(period * fps)) + 1)
        tf = np.linspace(0.0, period, nf)
        qf = np.column_stack([np.interp(tf, ts, qs[:, j]) for j in range(qs.shape[1])])
        ff = None
        if force is not None:
            fs = force[sel]
            ff = (np.interp(tf, ts, fs) if fs.ndim == 1
                  else np.column_stack([np.interp(tf, ts, fs[:, j]) for j in range(fs.shape[1])]))
        clips.append(CycleClip(cycle=h, t=tf, q=qf, samples=qs.copy(), force=ff))
    return clips
