"""Sweep files: a scenario plus a ``[sweep]`` table of lists.

    [sweep]
    eps = [1e-3, 3e-3]                 # high-gain ε [s/(kg m²)], or "auto"
    gain = [0.5, 1.0]                  # E_k = gain·I
    basis = ["poly3", "min-energy"]    # any name make_basis accepts
    amplitude = [0.0, 0.5]             # disturbance amplitude [N m]: a number (every joint) or a list per joint

Every key is optional; a missing key keeps the scenario's value. The combinations are
the Cartesian product in the order eps, gain, basis, amplitude (the last varies fastest).
An ε of ``"auto"`` (in the list, or the scenario's when the list is missing) is resolved
for each combination as a run resolves it, since the gain and the basis change the
predicted largest ε it is a fraction of (:func:`cyclic_arm.sweep.run.validate`).
They are generated lazily (:meth:`SweepSpec.iter_points`), so a sweep of 10⁶ combinations
costs no memory for the ones not yet run; more than :data:`MAX_POINTS` are refused.
"""

from __future__ import annotations

import itertools
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..checks import number
from ..errors import ConfigError
from ..scenario import Scenario, parse_scenario, read_text_file
from ..scenario.fields import check_document

__all__ = ["MAX_POINTS", "SWEEP_KEYS", "SweepPoint", "SweepSpec", "load_sweep", "parse_sweep"]

#: Keys of the ``[sweep]`` table.
SWEEP_KEYS = ("eps", "gain", "basis", "amplitude")

#: Most combinations of one sweep. The runs stream (bounded in flight, rows appended), but
#: publishing ``sweep.csv`` in index order keeps 24 bytes per row (240 MB here), and 10⁷
#: runs of even 10 ms take 14 hours on 2 cores: a larger product is a typo or needs splitting.
MAX_POINTS = 10**7

Amplitude = float | tuple[float, ...] | None


@dataclass(frozen=True)
class SweepPoint:
    """One combination of a sweep.

    Attributes:
        index: its index in the product.
        eps: ε [s/(kg m²)], or ``"auto"`` until the sweep resolves it.
        gain: E_k = gain·I. basis: the basis name.
        amplitude: the disturbance amplitude [N m] (None: the scenario's).
        eps_auto_limit: for an ε resolved from ``"auto"``, the predicted largest ε
            [s/(kg m²)] it is a fraction of; None when ε was given as a number.
    """

    index: int
    eps: float | str
    gain: float
    basis: str
    amplitude: Amplitude
    eps_auto_limit: float | None = None

    def scenario(self, base: Scenario) -> Scenario:
        """``base`` with this point's values substituted."""
        ctl = replace(base.controller, eps=self.eps, gain=self.gain, basis=self.basis)
        dist = base.disturbance
        if self.amplitude is not None:
            dist = {**(dist or {}), "amplitude": self.amplitude}
        return replace(base, controller=ctl, disturbance=dist)


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: the base scenario and the value lists."""

    scenario: Scenario
    eps: tuple[float | str, ...]
    gain: tuple[float, ...]
    basis: tuple[str, ...]
    amplitude: tuple[Amplitude, ...]

    @property
    def size(self) -> int:
        """The number of combinations (the product of the list lengths)."""
        return len(self.eps) * len(self.gain) * len(self.basis) * len(self.amplitude)

    def iter_points(self) -> Iterator[SweepPoint]:
        """The combinations one at a time, in product order (nothing is materialised)."""
        prod = itertools.product(self.eps, self.gain, self.basis, self.amplitude)
        return (SweepPoint(i, *vals) for i, vals in enumerate(prod))

    def points(self) -> list[SweepPoint]:
        """All combinations as a list, in product order (use :meth:`iter_points` for a large sweep)."""
        return list(self.iter_points())


def _numbers(val: Any, fld: str, *, positive: bool) -> tuple[float, ...]:
    if not isinstance(val, list) or not val:
        raise ConfigError("must be a non-empty list", field=fld)
    return tuple(number(x, f"{fld}[{i}]", positive=positive) for i, x in enumerate(val))


def _eps_values(val: Any) -> tuple[float | str, ...]:
    """The ``eps`` list: numbers > 0 [s/(kg m²)] or ``"auto"``, as the scenario's ``eps``."""
    if not isinstance(val, list) or not val:
        raise ConfigError("must be a non-empty list", field="sweep.eps")
    out: list[float | str] = []
    for i, x in enumerate(val):
        if isinstance(x, str):
            if x != "auto":
                raise ConfigError(f'must be a number > 0 or "auto", got {x!r}', field=f"sweep.eps[{i}]")
            out.append(x)
        else:
            out.append(number(x, f"sweep.eps[{i}]", positive=True))
    return tuple(out)


def _amplitudes(val: Any) -> tuple[Amplitude, ...]:
    if not isinstance(val, list) or not val:
        raise ConfigError("must be a non-empty list", field="sweep.amplitude")
    out: list[Amplitude] = []
    for i, x in enumerate(val):
        if isinstance(x, list):
            out.append(_numbers(x, f"sweep.amplitude[{i}]", positive=False))
        else:
            out.append(_numbers([x], f"sweep.amplitude[{i}]", positive=False)[0])
    return tuple(out)


def parse_sweep(text: str, *, name: str = "sweep", base_dir: str | Path = ".", source: str | None = None) -> SweepSpec:
    """Parse and validate a sweep file's text (scenario tables plus ``[sweep]``).

    Raises:
        ConfigError: on a bad scenario, a missing/unknown ``[sweep]`` key, bad values, or more
            than :data:`MAX_POINTS` combinations.
    """
    check_document(text, "sweep", source=source)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"malformed TOML: {exc}", field="sweep") from exc
    sw = doc.get("sweep")
    if not isinstance(sw, dict):
        raise ConfigError("missing [sweep] table of lists (eps, gain, basis, amplitude)", field="sweep")
    unknown = sorted(set(sw) - set(SWEEP_KEYS))
    if unknown:
        msg = f"unknown key {unknown[0]!r}; valid keys: {', '.join(SWEEP_KEYS)}"
        raise ConfigError(msg, field=f"sweep.{unknown[0]}")
    sc = parse_scenario(text, name=name, base_dir=base_dir, ignore_tables=("sweep",))
    eps = _eps_values(sw["eps"]) if "eps" in sw else (sc.controller.eps,)
    gain = _numbers(sw["gain"], "sweep.gain", positive=False) if "gain" in sw else (sc.controller.gain,)
    if "basis" in sw:
        names = sw["basis"]
        if not isinstance(names, list) or not names or not all(isinstance(b, str) and b for b in names):
            raise ConfigError("must be a non-empty list of basis names", field="sweep.basis")
        basis = tuple(sw["basis"])
    else:
        basis = (sc.controller.basis,)
    amp: tuple[Amplitude, ...] = _amplitudes(sw["amplitude"]) if "amplitude" in sw else (None,)
    spec = SweepSpec(sc, eps, gain, basis, amp)
    if spec.size > MAX_POINTS:
        sizes = " x ".join(str(len(v)) for v in (eps, gain, basis, amp))
        raise ConfigError(
            f"{spec.size} combinations ({sizes} values of eps, gain, basis, amplitude), over the "
            f"limit of {MAX_POINTS:.0e}: split the sweep into several files",
            field="sweep",
        )
    return spec


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file."""
    p = Path(path)
    return parse_sweep(read_text_file(p, "sweep"), name=p.stem, base_dir=p.parent, source=str(p))
