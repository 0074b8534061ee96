"""Results of a cyclic run: errors per cycle and point, states, torques, trajectories.

Results are plain data with check methods; they are written as ``result.npz`` (arrays)
and ``summary.json`` (strict JSON), each atomically, and as one unit: both carry the same
run id and the summary holds the npz's SHA-256, so a pair from two runs is refused on load.
Everything downstream (plots, viewer, analysis, sweeps) reads Results and never reaches
into the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from html import escape
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError
from .io import atomic_write_json, locked_directory, remove_stale_temporaries, staged_file

_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")

__all__ = ["NPZ", "SUMMARY", "UNITS", "HybridTrajectory", "Results", "Trajectory"]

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


@dataclass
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

    def save(self, out_dir: str | Path) -> Path:
        """Write ``result.npz`` and ``summary.json`` into ``out_dir`` atomically, as one unit.

        Under an exclusive lock on the directory: temporary files a killed writer left are
        removed; the npz is streamed into a temporary file and hashed; the old summary is
        removed, the npz renamed into place, and the new summary (run id, the npz's SHA-256)
        written last. Killed or interrupted at any moment, the directory holds the previous
        pair, the new pair, or an npz without a summary, which :meth:`load` refuses; never two
        files from different runs. A temporary file left by a kill is removed by the next save.

        Raises:
            ConfigError: ``out_dir`` is not a path, or is an existing file (not a directory).
        """
        if not isinstance(out_dir, (str, Path)) or not str(out_dir):
            raise ConfigError(f"must be a directory path, got {out_dir!r}", field="out_dir")
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise ConfigError(f"{str(out)!r} is an existing file, not a directory", field="out_dir")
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
        import uuid

        run_id = uuid.uuid4().hex
        arrays["run_id"] = np.array(run_id)
        summary = {**self.summary(), "run_id": run_id}
        with locked_directory(out):
            remove_stale_temporaries(out, (NPZ, SUMMARY))
            with staged_file(out / NPZ) as npz:
                np.savez_compressed(npz.file, **arrays)  # streamed: no copy of the compressed file in memory
                summary["npz_sha256"] = npz.sha256()
                # the old summary goes first and the new one comes last: a summary present always
                # describes the npz beside it, whatever moment the writer is killed at
                (out / SUMMARY).unlink(missing_ok=True)
                npz.commit()
            atomic_write_json(out / SUMMARY, summary)
        return out

    @classmethod
    def load(cls, out_dir: str | Path) -> Results:
        """Read Results written by :meth:`save` (arrays only; no pickles).

        Raises:
            ConfigError: the directory or one of its two files is missing or unreadable, the
                npz is corrupt, or the two files come from different runs (run id or the npz's
                SHA-256 differ); the message names the path.
        """
        import hashlib
        import io
        import json
        import zipfile

        out = Path(out_dir)

        def refuse(why: str) -> ConfigError:
            return ConfigError(f"cannot load results from {str(out)!r}: {why}", field="results")

        if not out.is_dir():
            raise refuse("no such directory")
        try:
            summ = json.loads((out / SUMMARY).read_text())
            data = (out / NPZ).read_bytes()
        except FileNotFoundError as err:
            raise refuse(f"{Path(err.filename).name} is missing (an interrupted save?)") from err
        except (OSError, UnicodeDecodeError) as err:
            raise refuse(f"cannot read it: {err}") from err
        except json.JSONDecodeError as err:
            raise refuse(f"{SUMMARY} is not valid JSON: {err}") from err
        if not isinstance(summ, dict):
            raise refuse(f"{SUMMARY} does not hold an object")
        if "run_id" not in summ or "npz_sha256" not in summ:
            raise refuse(
                f"{SUMMARY} has no run id and npz hash (written by another program or an older "
                "cyclic_arm); save the run again"
            )
        if hashlib.sha256(data).hexdigest() != summ["npz_sha256"]:
            raise refuse(
                f"{NPZ} does not match {SUMMARY} (its SHA-256 differs: from another run, or truncated or corrupt)"
            )
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                if "run_id" not in z or str(z["run_id"]) != summ["run_id"]:
                    raise refuse(f"{NPZ} and {SUMMARY} come from different runs (run ids differ)")
                return cls._from_files(summ, z)
        except ConfigError:
            raise
        except (zipfile.BadZipFile, KeyError, ValueError, TypeError, OSError, EOFError) as err:
            raise refuse(f"the pair is incomplete or corrupt: {type(err).__name__}: {err}") from err

    @classmethod
    def _from_files(cls, summ: dict[str, Any], z: Any) -> Results:
        """Results from a checked pair: the summary's dict and the open npz."""
        blocks = tuple(str(b) for b in z["blocks"])
        traj = None
        if "traj_t" in z:
            traj = Trajectory(z["traj_t"], z["traj_q"], z["traj_v"], z["traj_tau"])
        known = {
            "robot",
            "nv",
            "r",
            "cycles",
            "errors",
            "final",
            "diverged",
            "interrupted",
            "stop_reason",
            "max_limit_violation",
            "limit_violation",
            "wall_time_s",
            "steps",
            "true_position",
            "final_true_position",
            "units",
            "joint_points",
            "run_id",
            "npz_sha256",
        }
        return cls(
            robot=summ["robot"],
            nv=summ["nv"],
            r=summ["r"],
            blocks=blocks,
            errors={b: z[f"errors_{b}"] for b in blocks},
            states=z["states"],
            targets=z["targets"],
            torques=z["torques"],
            controls=z["controls"],
            diverged=summ["diverged"],
            interrupted=summ["interrupted"],
            stop_reason=summ["stop_reason"],
            limit_violation=summ["limit_violation"],
            wall_time_s=summ["wall_time_s"],
            steps=summ["steps"],
            meta={k: v for k, v in summ.items() if k not in known},
            trajectory=traj,
            true_position=z["true_position"] if "true_position" in z else None,
            durations=z["durations"] if "durations" in z else None,
            joint_points=z["joint_points"] if "joint_points" in z else None,
        )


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


def _html(res: Results) -> str:
    """The HTML of :meth:`Results._repr_html_`: every value escaped."""
    status = "interrupted" if res.interrupted else "diverged" if res.diverged else "finished"
    head = "".join(f"<th>{escape(b)} [{escape(res.unit(b))}]</th>" for b in res.blocks)
    rows = "".join(
        f"<tr><td>{h + 1}</td>" + "".join(f"<td>{x:.3e}</td>" for x in row) + "</tr>"
        for h, row in enumerate(res.max_errors())
    )
    reason = f" ({escape(str(res.stop_reason))})" if res.stop_reason else ""
    return (
        f"<div><p><b>{escape(res.robot)}</b>: {res.cycles} cycles of {res.r} points, {status}{reason}; "
        f"step {escape(str(res.meta.get('step', '?')))}, {res.steps} steps in {res.wall_time_s:.2f} s</p>"
        f"{_svg(res)}<table><thead><tr><th>cycle</th>{head}</tr></thead><tbody>{rows}</tbody></table></div>"
    )
