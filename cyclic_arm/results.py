"""Results of a cyclic run: errors per cycle and point, states, torques, trajectories.

Results are plain data with check methods; they are written as ``result.npz`` (arrays)
and ``summary.json`` (strict JSON), each atomically, and as one unit: both carry the same
run id and the summary holds the npz's SHA-256, so a pair from two runs is refused on load.
Everything downstream (plots, viewer, analysis, sweeps) reads Results and never reaches
into the simulator.
"""

from __future__ import annotations

import io
import math
import os
import re
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from html import escape
from pathlib import Path
from typing import Any

import numpy as np

from .budgets import format_bytes, limits
from .errors import ConfigError
from .io import (
    FileRefused,
    json_bytes,
    locked_directory,
    read_regular_file,
    remove_stale_temporaries,
    staged_file,
)

_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")

__all__ = ["MAX_EXPANSION", "MAX_JSON_DEPTH", "NPZ", "SUMMARY", "UNITS", "HybridTrajectory", "Results", "Trajectory",
           "memory_budget"]

#: The two files of a saved run, in the order they are written.
NPZ, SUMMARY = "result.npz", "summary.json"

#: Unit of each error block [SI]: the position blocks of a free arm, and the tangent and
#: force blocks of an arm on a surface (the tangent block stacks ζ, ζ̇ and ζ̈ of joint
#: coordinates, so it has no single unit beyond rad-based ones).
UNITS = {
    "position": "rad",
    "velocity": "rad/s",
    "acceleration": "rad/s²",
    "jerk": "rad/s³",
    "reference": "rad",
    "tangent": "rad, rad/s, rad/s²",
    "force": "N",
    "torque": "N m",
}


@dataclass
class Trajectory:
    """Decimated trajectory: times t [s] (T,), q [rad] (T, n), v [rad/s] (T, n), tau [N m] (T, n)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray


@dataclass
class HybridTrajectory(Trajectory):
    """A constrained run's trajectory, with the terms of (7) at each sample.

    Also q̈ [rad/s²] (T, n), the normal force χ [N] (T, m), the tangential reaction
    r^t [N m] (T, n) and the disturbance d [N m] (T, n), each taken at the state (q, v)
    where the step's dynamics were solved.

    Only the fields of :class:`Trajectory` are written by :meth:`Results.save`.
    """

    a: np.ndarray | None = None
    chi: np.ndarray | None = None
    rt: np.ndarray | None = None
    d: np.ndarray | None = None


@dataclass(repr=False)
class Results:
    """Outcome of :func:`cyclic_arm.simulate`.

    Attributes:
        robot: robot name; nv: joints; r: points per cycle.
        cycles: number of completed cycles.
        blocks: names of the slow-state blocks, e.g. position, velocity, acceleration.
        errors: block name -> (cycles, r) max-abs error over joints at each interval end.
        states: (cycles, r, N) measured slow states z_{h,k}.
        targets: (r, N) targets z_k^d.
        torques: (cycles, r, n) motor torques f at the interval ends [N m].
        controls: (cycles, r, p) the w_{h,k} applied.
        diverged: the run was stopped because its errors grew or became non-finite.
        interrupted: the run was stopped by the user (SIGINT/SIGTERM).
        stop_reason: why the run stopped early, if it did.
        limit_violation: largest excess over the position [rad], velocity [rad/s] and
            effort [N m] limits seen during the run (0 when inside).
        wall_time_s: wall time of the simulation [s]; steps: simulated steps.
        meta: scenario-level facts (eps, gain, law, dt, …) for the summary.
        trajectory: decimated trajectory when recorded.
        true_position: (cycles, r) max-abs error of the *true* joint positions at the
            interval ends [rad]; differs from ``errors["position"]`` when the measurement
            is imperfect (encoder quantisation, noise, dropped samples).
        durations: the cycle's interval durations δ_k [s], (r,).
        joint_points: the cycle's joint points q_k^d [rad], (r, n); on a surface, the
            points projected onto it.
    """

    robot: str
    nv: int
    r: int
    blocks: tuple[str, ...]
    errors: dict[str, np.ndarray]
    states: np.ndarray
    targets: np.ndarray
    torques: np.ndarray
    controls: np.ndarray
    diverged: bool = False
    interrupted: bool = False
    stop_reason: str | None = None
    limit_violation: dict[str, float] = field(default_factory=dict)
    wall_time_s: float = 0.0
    steps: int = 0
    meta: dict[str, Any] = field(default_factory=dict)
    trajectory: Trajectory | None = None
    true_position: np.ndarray | None = None
    durations: np.ndarray | None = None
    joint_points: np.ndarray | None = None

    @property
    def cycles(self) -> int:
        """Completed cycles."""
        return int(self.states.shape[0])

    @property
    def period(self) -> float:
        """The cycle period T = Σ δ_k [s] (NaN when the durations are unknown)."""
        return float(np.sum(self.durations)) if self.durations is not None else float("nan")

    def unit(self, block: str) -> str:
        """The unit of an error block, e.g. ``"rad"`` for ``"position"`` (``""`` when unknown)."""
        return UNITS.get(block, "")

    def final(self) -> dict[str, float]:
        """Per block, the max error over points in the last completed cycle (NaN if none)."""
        if self.cycles == 0:
            return {b: float("nan") for b in self.blocks}
        return {b: float(self.errors[b][-1].max()) for b in self.blocks}

    def max_errors(self) -> np.ndarray:
        """(cycles, len(blocks)) max error over points, per cycle and block."""
        return np.stack([self.errors[b].max(axis=1) for b in self.blocks], axis=1)

    def _repr_html_(self) -> str:
        """A notebook's view: the outcome, a semilog plot of the errors and a table per cycle."""
        return _html(self)

    def __repr__(self) -> str:
        """A one-line summary (robot, cycles, outcome, final errors), not the arrays."""
        return _repr(self)

    def converged(self, tol: dict[str, float]) -> bool:
        """True when the run did not diverge and the final errors are below ``tol`` per block."""
        fin = self.final()
        return not self.diverged and self.cycles > 0 and all(fin[b] < t for b, t in tol.items())

    def cycles_to(self, tol: float, block: str = "position") -> int | None:
        """First cycle (1-based) after which the block error stays below ``tol``, or None."""
        e = self.errors[block].max(axis=1)
        above = np.flatnonzero(~(e < tol))
        first = 0 if above.size == 0 else int(above[-1]) + 1
        return first + 1 if first < e.size else None

    def summary(self) -> dict[str, Any]:
        """Strict-JSON summary (non-finite numbers become null)."""

        def clean(x: Any) -> Any:
            if isinstance(x, dict):
                return {k: clean(v) for k, v in x.items()}
            if isinstance(x, (list, tuple)):
                return [clean(v) for v in x]
            if isinstance(x, np.ndarray):
                return clean(x.tolist())
            if isinstance(x, (float, np.floating)):
                return float(x) if np.isfinite(x) else None
            if isinstance(x, np.integer):
                return int(x)
            if isinstance(x, np.bool_):
                return bool(x)
            return x

        lv = self.limit_violation
        return clean(
            {
                "robot": self.robot,
                "nv": self.nv,
                "r": self.r,
                "cycles": self.cycles,
                **self.meta,
                "units": {b: self.unit(b) for b in self.blocks},
                "errors": {b: self.errors[b] for b in self.blocks},
                "final": self.final(),
                **(
                    {}
                    if self.true_position is None
                    else {
                        "true_position": self.true_position,
                        "final_true_position": float(self.true_position[-1].max()) if self.cycles else None,
                    }
                ),
                "diverged": self.diverged,
                "interrupted": self.interrupted,
                "stop_reason": self.stop_reason,
                "max_limit_violation": lv.get("position", 0.0),
                "limit_violation": lv,
                "wall_time_s": self.wall_time_s,
                "steps": self.steps,
                **({} if self.joint_points is None else {"joint_points": self.joint_points}),
            }
        )

    def save(
        self,
        out_dir: str | Path,
        *,
        run_id: str | None = None,
        while_waiting: Callable[[str], AbstractContextManager] | None = None,
    ) -> Path:
        """Write ``result.npz`` and ``summary.json`` into ``out_dir`` atomically, as one unit.

        Under an exclusive lock on the directory: temporary files a killed writer left are
        removed; the npz is streamed into a temporary file and hashed, and the new summary (run
        id, the npz's SHA-256) written into another, both synced, while the previous pair is left
        alone; then the old summary is removed, the npz renamed into place and the summary renamed
        last. Killed or interrupted at any moment, the directory holds the previous pair, the new
        pair, or an npz without a summary, which :meth:`load` refuses; never two files from
        different runs. A full disk stops the save while the previous pair is still whole (renames
        take no space), and leaves no temporary file. A temporary file left by a kill is removed by
        the next save.

        Args:
            out_dir: the directory (created if needed).
            run_id: the run id both files carry (32 lowercase hexadecimal digits), so a caller can
                tell afterwards whether a pair found there is this one; default a new random id.
            while_waiting: passed to :func:`~cyclic_arm.io.locked_directory`: the context the save
                waits in while another process (a sweep) holds the directory.

        Raises:
            ConfigError: ``out_dir`` is not a path, or is an existing file (not a directory), or
                ``run_id`` is not 32 hexadecimal digits.
            OSError: the files cannot be written (a full disk); its ``filename`` names the file.
        """
        if not isinstance(out_dir, (str, Path)) or not str(out_dir):
            raise ConfigError(f"must be a directory path, got {out_dir!r}", field="out_dir")
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise ConfigError(f"{str(out)!r} is an existing file, not a directory", field="out_dir")
        if run_id is None:
            import uuid

            run_id = uuid.uuid4().hex
        elif not (isinstance(run_id, str) and _HEX["run_id"].fullmatch(run_id)):
            raise ConfigError(f"must be 32 lowercase hexadecimal digits, got {_brief(run_id)}", field="run_id")
        arrays = {
            "states": self.states,
            "targets": self.targets,
            "torques": self.torques,
            "controls": self.controls,
            "blocks": np.array(self.blocks),
        }
        for b in self.blocks:
            arrays[f"errors_{b}"] = self.errors[b]
        if self.true_position is not None:
            arrays["true_position"] = self.true_position
        for key in ("durations", "joint_points"):
            if getattr(self, key) is not None:
                arrays[key] = getattr(self, key)
        if self.trajectory is not None:
            for key in ("t", "q", "v", "tau"):
                arrays[f"traj_{key}"] = getattr(self.trajectory, key)
        arrays["run_id"] = np.array(run_id)
        summary = {**self.summary(), "run_id": run_id}
        with locked_directory(out, while_waiting=while_waiting):
            remove_stale_temporaries(out, (NPZ, SUMMARY))
            with staged_file(out / NPZ) as npz:
                np.savez_compressed(npz.file, **arrays)  # streamed: no copy of the compressed file in memory
                summary["npz_sha256"] = npz.sha256()
                with staged_file(out / SUMMARY) as summ:
                    summ.file.write(json_bytes(summary))
                    summ.sync()  # every byte of the new pair is on the disk: what follows takes no space
                    # the old summary goes first and the new one comes last: a summary present always
                    # describes the npz beside it, whatever moment the writer is killed at
                    (out / SUMMARY).unlink(missing_ok=True)
                    npz.commit()
                    summ.commit()
        return out

    @classmethod
    def load(cls, out_dir: str | Path) -> Results:
        """Read Results written by :meth:`save` (arrays only; no pickles), checking everything read.

        What it reads is bounded before it is read: both files must be regular files (a FIFO
        or a link to a device is refused, never opened for a blocking read); ``summary.json``
        may take a quarter of the memory budget and nest at most :data:`MAX_JSON_DEPTH` levels;
        the npz may take the whole budget (``CYCLIC_ARM_MAX_MEMORY`` [bytes], 2 GiB by default,
        see :mod:`cyclic_arm.sim.budget`), and the arrays read from it may expand to at most
        :data:`MAX_EXPANSION` times its size and never past the budget; each array's header is
        read, and its size checked against the member's, before the array is allocated. Every
        summary field has its type and every array its dtype and shape checked against the
        others (``r`` points, ``nv`` joints, ``cycles`` cycles).

        Raises:
            ConfigError: ``out_dir`` is not a path, the directory or one of its two files is
                missing, unreadable, not a regular file or over its bound, the npz is corrupt,
                a field or array has a wrong type or shape, or the two files come from different
                runs (run id or the npz's SHA-256 differ); ``field`` is ``"results"`` and the
                message names the path.
        """
        import hashlib
        import json

        out = _results_dir(out_dir)

        def refuse(why: str) -> ConfigError:
            return ConfigError(f"cannot load results from {str(out)!r}: {why}", field="results")

        if not out.is_dir():
            raise refuse("no such directory")
        budget = memory_budget()  # [bytes]

        def read(name: str, limit: int, share: str) -> bytes:
            try:
                return read_regular_file(out / name, limit=limit)
            except FileNotFoundError as err:
                raise refuse(f"{name} is missing (an interrupted save?)") from err
            except FileRefused as err:
                hint = f" ({share} the memory budget; set CYCLIC_ARM_MAX_MEMORY [bytes] to raise it)"
                raise refuse(f"{name} {err.reason}{hint if err.oversize else ''}") from err
            except OSError as err:
                raise refuse(f"cannot read {name}: {err}") from err

        def refuse_constant(name: str) -> None:
            raise ValueError(f"{name} is not strict JSON")

        raw = read(SUMMARY, budget // 4, "a quarter of")  # outside the try below: ConfigError is a ValueError
        try:
            summ = json.loads(raw.decode("utf-8"), parse_constant=refuse_constant)
        except UnicodeDecodeError as err:
            raise refuse(f"{SUMMARY} is not UTF-8 text: {err}") from err
        except RecursionError as err:
            raise refuse(f"{SUMMARY} nests deeper than {MAX_JSON_DEPTH} levels") from err
        except ValueError as err:  # JSONDecodeError, and integers of more than 4300 digits
            raise refuse(f"{SUMMARY} is not valid JSON: {err}") from err
        del raw
        if not isinstance(summ, dict):
            raise refuse(f"{SUMMARY} does not hold an object")
        if _depth(summ) > MAX_JSON_DEPTH:
            raise refuse(f"{SUMMARY} nests deeper than {MAX_JSON_DEPTH} levels")
        if "run_id" not in summ or "npz_sha256" not in summ:
            raise refuse(
                f"{SUMMARY} has no run id and npz hash (written by another program or an older "
                "cyclic_arm); save the run again"
            )
        fields = _SummaryFields(summ, refuse)
        data = read(NPZ, budget, "all of")
        if hashlib.sha256(data).hexdigest() != fields.npz_sha256:
            raise refuse(
                f"{NPZ} does not match {SUMMARY} (its SHA-256 differs: from another run, or truncated or corrupt)"
            )
        z = _read_npz(data, fields, min(budget, max(MAX_EXPANSION * len(data), _EXPANSION_FLOOR)), refuse)
        if z["run_id"] != fields.run_id:
            raise refuse(f"{NPZ} and {SUMMARY} come from different runs (run ids differ)")
        fields.check_against(z)
        return cls._from_files(fields, z)

    @classmethod
    def _from_files(cls, f: _SummaryFields, z: dict[str, Any]) -> Results:
        """Results from a checked pair: the summary's fields and the npz's arrays."""
        traj = None
        if "traj_t" in z:
            traj = Trajectory(z["traj_t"], z["traj_q"], z["traj_v"], z["traj_tau"])
        return cls(
            robot=f.robot,
            nv=f.nv,
            r=f.r,
            blocks=z["blocks"],
            errors={b: z[f"errors_{b}"] for b in z["blocks"]},
            states=z["states"],
            targets=z["targets"],
            torques=z["torques"],
            controls=z["controls"],
            diverged=f.diverged,
            interrupted=f.interrupted,
            stop_reason=f.stop_reason,
            limit_violation=f.limit_violation,
            wall_time_s=f.wall_time_s,
            steps=f.steps,
            meta=f.meta,
            trajectory=traj,
            true_position=z.get("true_position"),
            durations=z.get("durations"),
            joint_points=z.get("joint_points"),
        )


#: Deepest nesting of lists and objects accepted in a ``summary.json`` (a saved one nests 4 deep:
#: the summary, ``errors``, a block's list of cycles, a cycle's row of points).
MAX_JSON_DEPTH = 32
#: The arrays read from an npz may take at most this many times its size (deflate reaches about
#: 1000; the recorded floats of a run compress by 1 to 4).
MAX_EXPANSION = 100
#: Below this total [bytes] the arrays of an npz may expand by any factor (a short run's zeros).
_EXPANSION_FLOOR = 64 * 1024**2
#: Longest block name accepted, and the characters of one (a key of the npz and of the summary).
_BLOCK_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,63}")
_HEX = {"run_id": re.compile(r"[0-9a-f]{32}"), "npz_sha256": re.compile(r"[0-9a-f]{64}")}
#: Upper bounds of the counts in a summary: beyond them no run fits any memory budget.
_MAX_COUNT = {"nv": 10**5, "r": 10**7, "cycles": 10**12, "steps": 10**18}


def memory_budget() -> int:
    """The memory budget [bytes] that bounds what :meth:`Results.load` reads: that of a run.

    One budget (:func:`cyclic_arm.budgets.limits`), so a run that was allowed to record its
    arrays can be loaded back.

    Raises:
        ConfigError: ``CYCLIC_ARM_MAX_MEMORY`` is not a positive number (the field names it).
    """
    return limits()[0]


def _results_dir(out_dir: Any) -> Path:
    """The directory of :meth:`Results.load`, or ConfigError when ``out_dir`` is no path."""
    raw = os.fspath(out_dir) if isinstance(out_dir, os.PathLike) else out_dir
    if not isinstance(raw, str) or not raw or "\0" in raw:
        raise ConfigError(f"must be a directory path (str or os.PathLike), got {_brief(out_dir)}", field="results")
    return Path(raw)


def _brief(value: Any) -> str:
    """A value for a message: its type and at most about 60 characters of its repr."""
    text = repr(value)
    return f"{type(value).__name__} {text[:57] + '...' if len(text) > 60 else text}"


def _depth(obj: Any) -> int:
    """Nesting depth of lists and dicts in parsed JSON, walked without recursion."""
    deepest, stack = 0, [(obj, 1)]
    while stack:
        item, level = stack.pop()
        if isinstance(item, (dict, list)):
            deepest = max(deepest, level)
            if deepest > MAX_JSON_DEPTH:
                return deepest
            stack.extend((v, level + 1) for v in (item.values() if isinstance(item, dict) else item))
    return deepest


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_real(v: Any) -> bool:
    """A finite JSON number (not a bool) that a float holds."""
    return (isinstance(v, float) and math.isfinite(v)) or (_is_int(v) and abs(v) <= 1e300)


def _is_real_or_null(v: Any) -> bool:
    return v is None or _is_real(v)


def _is_table(v: Any, rows: int, cols: int | None = None) -> bool:
    """A JSON list of ``rows`` lists of ``cols`` (any, when None, but all equal) numbers or nulls."""
    if not isinstance(v, list) or len(v) != rows or not all(isinstance(row, list) for row in v):
        return False
    widths = {len(row) for row in v}
    if len(widths) > 1 or (cols is not None and widths - {cols}):
        return False
    return all(_is_real_or_null(x) for row in v for x in row)


class _SummaryFields:
    """The fields of a ``summary.json``, each type-checked; the rest is ``meta``.

    Args:
        summ: the parsed summary.
        refuse: makes the ConfigError of :meth:`Results.load` from a reason.
    """

    #: The keys :meth:`Results.summary` writes from the Results' own fields (not meta).
    KNOWN = frozenset({
        "robot", "nv", "r", "cycles", "errors", "final", "diverged", "interrupted", "stop_reason",
        "max_limit_violation", "limit_violation", "wall_time_s", "steps", "true_position",
        "final_true_position", "units", "joint_points", "run_id", "npz_sha256",
    })
    OPTIONAL = frozenset({"true_position", "final_true_position", "joint_points"})

    def __init__(self, summ: dict[str, Any], refuse: Any) -> None:
        self.summ, self.refuse = summ, refuse
        missing = sorted(self.KNOWN - self.OPTIONAL - set(summ))
        if missing:
            raise refuse(f"{SUMMARY} lacks {', '.join(map(repr, missing))}")
        self.robot: str = self.field("robot", lambda v: isinstance(v, str), "a string")
        for key, bound in _MAX_COUNT.items():
            low = 1 if key in ("nv", "r") else 0
            setattr(self, key, self.field(key, lambda v, lo=low, hi=bound: _is_int(v) and lo <= v <= hi,
                                          f"an integer in {low}..{bound:.0e}"))
        self.nv: int
        self.r: int
        self.cycles: int
        self.steps: int
        self.diverged: bool = self.field("diverged", lambda v: isinstance(v, bool), "true or false")
        self.interrupted: bool = self.field("interrupted", lambda v: isinstance(v, bool), "true or false")
        self.stop_reason: str | None = self.field("stop_reason", lambda v: v is None or isinstance(v, str),
                                                  "a string or null")
        wall = self.field("wall_time_s", lambda v: v is None or (_is_real(v) and v >= 0),
                          "a non-negative number [s] or null")
        self.wall_time_s = float("nan") if wall is None else float(wall)
        lv = self.field("limit_violation",
                        lambda v: isinstance(v, dict) and all(_is_real_or_null(x) for x in v.values()),
                        "an object of numbers or nulls")
        self.limit_violation = {k: float("nan") if x is None else float(x) for k, x in lv.items()}
        self.field("max_limit_violation", _is_real_or_null, "a number or null")
        self.field("units", lambda v: isinstance(v, dict) and all(isinstance(x, str) for x in v.values()),
                   "an object of strings")
        self.field("final", lambda v: isinstance(v, dict) and all(_is_real_or_null(x) for x in v.values()),
                   "an object of numbers or nulls")
        self.field("errors", lambda v: isinstance(v, dict) and all(_is_table(x, self.cycles, self.r)
                                                                   for x in v.values()),
                   f"an object of {self.cycles} x {self.r} tables of numbers")
        if "true_position" in summ:
            self.field("true_position", lambda v: _is_table(v, self.cycles, self.r),
                       f"a {self.cycles} x {self.r} table of numbers")
        if "final_true_position" in summ:
            self.field("final_true_position", _is_real_or_null, "a number or null")
        if "joint_points" in summ:
            self.field("joint_points", lambda v: _is_table(v, self.r), f"a table of {self.r} rows of numbers")
        self.run_id: str = self.field("run_id", lambda v: isinstance(v, str) and _HEX["run_id"].fullmatch(v),
                                      "32 hexadecimal digits")
        self.npz_sha256: str = self.field(
            "npz_sha256", lambda v: isinstance(v, str) and _HEX["npz_sha256"].fullmatch(v), "64 hexadecimal digits")
        self.meta = {k: v for k, v in summ.items() if k not in self.KNOWN}

    def field(self, key: str, test: Any, what: str) -> Any:
        """``summ[key]`` when ``test`` accepts it, else the refusal naming the key and what it must be."""
        value = self.summ[key]
        if not test(value):
            raise self.refuse(f"{SUMMARY}: {key!r} must be {what}, got {_brief(value)}")
        return value

    def check_against(self, z: dict[str, Any]) -> None:
        """The summary and the arrays agree: the same blocks, cycles and joint points."""
        blocks = set(z["blocks"])
        for key in ("errors", "final", "units"):
            if set(self.summ[key]) != blocks:
                raise self.refuse(f"{SUMMARY}: {key!r} must have one entry per block of {NPZ} "
                                  f"({', '.join(z['blocks'])}), got {_brief(sorted(self.summ[key]))}")
        for key in ("true_position", "joint_points"):
            if (key in self.summ) != (key in z):
                raise self.refuse(f"{key!r} is in one of {NPZ} and {SUMMARY} only")
        if "joint_points" in z and len(self.summ["joint_points"]) and \
                len(self.summ["joint_points"][0]) != z["joint_points"].shape[1]:
            raise self.refuse(f"{SUMMARY}: 'joint_points' has rows of another length than in {NPZ}")


def _npz_shapes(f: _SummaryFields, blocks: tuple[str, ...]) -> dict[str, tuple]:
    """The shape of each array :meth:`Results.save` writes, from the summary's counts.

    None stands for a size the counts do not fix (checked for agreement in :func:`_read_npz`);
    the letters are the sizes shared by several arrays: ``N`` state columns, ``T`` samples,
    ``k`` columns of q (nq, which differs from nv on continuous joints).
    """
    c, r, n = f.cycles, f.r, f.nv
    shapes = {"states": (c, r, "N"), "targets": (r, "N"), "torques": (c, r, n), "controls": (c, r, None),
              "true_position": (c, r), "durations": (r,), "joint_points": (r, "k"),
              "traj_t": ("T",), "traj_q": ("T", "k"), "traj_v": ("T", n), "traj_tau": ("T", n)}
    shapes.update({f"errors_{b}": (c, r) for b in blocks})
    return shapes


def _read_npz(data: bytes, f: _SummaryFields, cap: int, refuse: Any) -> dict[str, Any]:
    """The arrays of an npz, each header checked before its array is allocated.

    Only the members :meth:`Results.save` writes are read; each must be a version 1 or 2
    ``.npy`` of a plain numeric dtype (unicode for ``blocks`` and ``run_id``), whose header's
    size matches the member's, and of the shape :func:`_npz_shapes` gives. Their sizes
    together must stay within ``cap`` [bytes] before any of them is decompressed.
    """
    import struct
    import zipfile
    import zlib

    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            infos = {i.filename: i for i in zf.infolist()}
            for key in ("blocks", "run_id", "states", "targets", "torques", "controls"):
                if f"{key}.npy" not in infos:
                    raise refuse(f"{NPZ} has no {key!r} array")
            names = {"blocks", "run_id"}
            out: dict[str, Any] = {}
            header = {k: _npy_header(zf, infos[f"{k}.npy"], refuse) for k in names}
            for k in names:
                shape, dtype = header[k][0], header[k][1]
                want = (None,) if k == "blocks" else ()
                if dtype.kind != "U" or len(shape) != len(want) or dtype.itemsize > 4 * 64:
                    raise refuse(f"{NPZ}: {k!r} must be {'a list of names' if want else 'one string'}, "
                                 f"got dtype {dtype.str} and shape {shape}")
            total = sum(h[3] for h in header.values())
            if total > 64 * 1024:  # 64 block names of 64 characters, and a run id
                raise refuse(f"{NPZ}: 'blocks' and 'run_id' take {format_bytes(total)}, more than any run writes")
            raw_blocks = _npy_array(zf, infos["blocks.npy"], header["blocks"], refuse)
            blocks = tuple(str(b) for b in raw_blocks)
            if not 1 <= len(blocks) <= 64 or len(set(blocks)) != len(blocks) or \
                    not all(_BLOCK_NAME.fullmatch(b) for b in blocks):
                raise refuse(f"{NPZ}: 'blocks' must be 1 to 64 distinct names of letters, digits and _ "
                             f"(a letter first, at most 64), got {_brief(list(blocks)[:8])}")
            out["blocks"] = blocks
            out["run_id"] = str(_npy_array(zf, infos["run_id.npy"], header["run_id"], refuse))
            shapes = _npz_shapes(f, blocks)
            wanted = [k for k in shapes if f"{k}.npy" in infos]
            for k in (f"errors_{b}" for b in blocks):
                if k not in wanted:
                    raise refuse(f"{NPZ} has no {k!r} array for its block")
            traj = [k for k in wanted if k.startswith("traj_")]
            if traj and len(traj) != 4:
                raise refuse(f"{NPZ} holds {', '.join(traj)} but not the whole trajectory (t, q, v, tau)")
            for k in wanted:
                header[k] = _npy_header(zf, infos[f"{k}.npy"], refuse)
            total = sum(h[3] for h in header.values())
            if total > cap:
                raise refuse(f"{NPZ} expands to {format_bytes(total)} ({total / max(len(data), 1):.0f} times its "
                             f"size), over the limit of {format_bytes(cap)} ({MAX_EXPANSION} times its size, at "
                             "most the memory budget; set CYCLIC_ARM_MAX_MEMORY [bytes] to raise it)")
            sizes: dict[str, int] = {}
            for k in wanted:
                shape, dtype = header[k][0], header[k][1]
                if dtype.kind not in "fiu":
                    raise refuse(f"{NPZ}: {k!r} must hold real numbers, got dtype {dtype.str}")
                want = shapes[k]
                ok = len(shape) == len(want)
                for got, w in zip(shape, want, strict=False):
                    if isinstance(w, str):
                        ok = ok and sizes.setdefault(w, got) == got
                    elif w is not None:
                        ok = ok and got == w
                if not ok:
                    expect = "(" + ", ".join("any" if w is None else str(sizes.get(w, w)) for w in want) + ")"
                    raise refuse(f"{NPZ}: {k!r} has shape {shape}, expected {expect} from {SUMMARY} "
                                 f"(r = {f.r}, nv = {f.nv}, cycles = {f.cycles})")
            for k in wanted:
                out[k] = _npy_array(zf, infos[f"{k}.npy"], header[k], refuse)
            return out
    except ConfigError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, struct.error, NotImplementedError, RuntimeError,
            EOFError, ValueError, KeyError, OSError) as err:
        raise refuse(f"the pair is incomplete or corrupt: {type(err).__name__}: {err}") from err


def _npy_header(zf: Any, info: Any, refuse: Any) -> tuple[tuple[int, ...], np.dtype, bool, int]:
    """Shape, dtype, Fortran order and data size [bytes] of one ``.npy`` member, from its header alone.

    The header must describe exactly the bytes the member holds, so a header that claims
    more (10¹² elements in a small file) is refused before anything is allocated.
    """
    from numpy.lib import format as npy

    with zf.open(info) as fh:
        version = npy.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = npy.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, fortran, dtype = npy.read_array_header_2_0(fh)
        else:
            raise refuse(f"{NPZ}: {info.filename} is an .npy of version {version}, not 1.0 or 2.0")
        offset = fh.tell()
    if dtype.hasobject or dtype.names is not None or dtype.shape != () or dtype.itemsize == 0:
        raise refuse(f"{NPZ}: {info.filename} holds dtype {dtype!r}, not plain numbers or text")
    count = 1
    for d in shape:
        count *= int(d)
    size = count * dtype.itemsize
    if offset + size != info.file_size:
        raise refuse(f"{NPZ}: {info.filename}'s header claims {shape} of {dtype.str} ({size} bytes), but the member "
                     f"holds {info.file_size - offset} bytes of data")
    return tuple(int(d) for d in shape), dtype, bool(fortran), size


def _npy_array(zf: Any, info: Any, header: tuple, refuse: Any) -> np.ndarray:
    """The array of one ``.npy`` member whose header :func:`_npy_header` checked; reads exactly its bytes."""
    shape, dtype, fortran, size = header
    buf = bytearray(size)
    view = memoryview(buf)
    with zf.open(info) as fh:
        fh.seek(info.file_size - size)
        got = 0
        while got < size:
            n = fh.readinto(view[got:])
            if not n:
                raise refuse(f"{NPZ}: {info.filename} ends after {got} of its {size} bytes of data")
            got += n
    arr = np.frombuffer(buf, dtype=dtype).reshape(shape, order="F" if fortran else "C")
    return arr[()] if shape == () else arr


def _svg(res: Results, width: int = 520, height: int = 200) -> str:
    """A semilog SVG of each block's max error per cycle (plain SVG: no plotting library)."""
    if res.cycles == 0:
        return ""
    err = res.max_errors()
    pos = err[np.isfinite(err) & (err > 0)]
    lo, hi = (np.log10(pos.min()), np.log10(pos.max())) if pos.size else (0.0, 1.0)
    hi = hi if hi > lo else lo + 1.0
    pad, right = 40, 120  # [px]; the legend sits in the right margin

    def xy(h: int, e: float) -> str:
        x = pad + (width - pad - right) * (h / max(res.cycles - 1, 1))
        y = height - pad + (height - 2 * pad) * (lo - np.log10(max(e, 10.0**lo))) / (hi - lo)
        return f"{x:.1f},{y:.1f}"

    lines = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" style="font: 11px sans-serif">',
        f'<rect x="{pad}" y="{pad}" width="{width - pad - right}" height="{height - 2 * pad}" fill="none" '
        'stroke="#999"/>',
        f'<text x="{pad}" y="{pad - 6}">max error per cycle (log scale, 1e{lo:.0f} to 1e{hi:.0f})</text>',
        f'<text x="{width - right}" y="{height - pad + 14}" text-anchor="end">cycle {res.cycles}</text>',
        f'<text x="{pad}" y="{height - pad + 14}">1</text>',
    ]
    for i, block in enumerate(res.blocks):
        colour = _COLOURS[i % len(_COLOURS)]
        points = " ".join(xy(h, e) for h, e in enumerate(err[:, i]) if np.isfinite(e))
        lines.append(f'<polyline fill="none" stroke="{colour}" stroke-width="1.5" points="{points}"/>')
        lines.append(f'<text x="{width - right + 6}" y="{pad + 14 * (i + 1)}" fill="{colour}">{escape(block)}</text>')
    lines.append("</svg>")
    return "".join(lines)


def _fixed(x: Any, spec: str) -> str:
    """``x`` formatted with ``spec`` when it is a real number, else its text; HTML-escaped either way."""
    if isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_)):
        return escape(format(x, spec))
    return escape(str(x))


def _html(res: Results) -> str:
    """The HTML of :meth:`Results._repr_html_`: every value escaped, whatever its type."""
    status = "interrupted" if res.interrupted else "diverged" if res.diverged else "finished"
    head = "".join(f"<th>{escape(str(b))} [{escape(res.unit(b))}]</th>" for b in res.blocks)
    rows = "".join(
        f"<tr><td>{h + 1}</td>" + "".join(f"<td>{_fixed(x, '.3e')}</td>" for x in row) + "</tr>"
        for h, row in enumerate(res.max_errors())
    )
    reason = f" ({escape(str(res.stop_reason))})" if res.stop_reason else ""
    return (
        f"<div><p><b>{escape(str(res.robot))}</b>: {_fixed(res.cycles, 'd')} cycles of {_fixed(res.r, 'd')} points, "
        f"{status}{reason}; step {escape(str(res.meta.get('step', '?')))}, {_fixed(res.steps, 'd')} steps in "
        f"{_fixed(res.wall_time_s, '.2f')} s</p>"
        f"{_svg(res)}<table><thead><tr><th>cycle</th>{head}</tr></thead><tbody>{rows}</tbody></table></div>"
    )


def _repr(res: Results) -> str:
    """The short text of ``repr(Results)``: what ran and how it ended, never the arrays."""

    def short(text: str, most: int = 80) -> str:
        return text if len(text) <= most else text[: most - 3] + "..."

    status = "interrupted" if res.interrupted else "diverged" if res.diverged else "finished"
    try:
        final = ", ".join(f"{b} {v:.3g}" + (f" {res.unit(b)}" if res.unit(b) else "")
                          for b, v in res.final().items())
    except (KeyError, IndexError, TypeError, ValueError, AttributeError):  # a hand-made Results with odd arrays
        final = "?"
    traj = "" if res.trajectory is None else f", trajectory of {np.shape(res.trajectory.t)[0]} samples"
    reason = "" if res.stop_reason is None else f" ({short(str(res.stop_reason))})"
    return (f"<Results {short(repr(res.robot))}: {res.cycles} cycles of {short(repr(res.r), 20)} points, {status}"
            f"{reason}; final {short(final, 300)}; {short(repr(res.steps), 20)} steps in "
            f"{_fixed(res.wall_time_s, '.2f')} s{traj}>")
