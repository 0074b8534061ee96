"""The keys a scenario file may hold, and the checks of its values (each error names ``table.key``).

``number`` and ``string`` are :mod:`cyclic_arm.checks`'s, re-exported here.
"""

from __future__ import annotations

import re
from typing import Any

from ..checks import number, string
from ..errors import ConfigError

__all__ = ["GEOMETRY", "MAX_DEPTH", "MAX_FILE_BYTES", "MODEL_KEYS", "TABLES", "check_document", "number", "per_joint",
           "string", "strings", "table", "vector"]

#: Largest scenario or sweep file [bytes]: a real one is a few KiB; a larger one would cost the
#: parser time and memory (about 15 bytes of Python objects per byte of TOML) before any check.
MAX_FILE_BYTES = 1024**2
#: Deepest nesting of arrays and inline tables: a scenario needs 3 (a list of 3×3 orientations);
#: the TOML parser recurses once per level and a deep file overflows the Python stack.
MAX_DEPTH = 4

#: Valid keys of each top-level table.
TABLES = {
    "robot": {"name", "urdf", "package_dirs", "locked_joints", "gravity"},
    "cycle": {"points", "durations", "forces", "frame", "positions", "orientations", "seed"},
    "controller": {"eps", "gain", "basis", "law", "options", "tangential_feedforward"},
    "disturbance": {"amplitude", "offset", "phase", "period"},
    "simulation": {"cycles", "dt", "q0", "initial_offset", "initial_force", "start_in_equilibrium", "record",
                   "record_every", "divergence_bound", "divergence_growth", "step", "max_memory", "max_steps"},
    "sensors": {"resolution", "noise_std", "dropout", "seed", "window", "degree"},
    "plant": {"engine", "solref", "solimp", "friction", "contact_radius", "cone", "impratio", "solreffriction",
              "force_law", "force_gain", "payload", "approximation", "contact_stiffness", "contact_dissipation",
              "stiction_tolerance"},
    "constraint": {"kind", "frame", "normal", "center", "radius", "direction", "offset", "friction", "coulomb", "model",
                   "independent"},
    "viz": {"frames"},
}

#: Valid keys of ``[constraint.model]``, the controller's approximate surface.
MODEL_KEYS = {"kind", "normal", "center", "radius", "direction", "offset"}

#: Surface kind -> (required geometry keys, optional ones).
GEOMETRY = {"plane": ({"normal"}, {"offset"}), "sphere": ({"center", "radius"}, set()),
            "line": ({"center", "direction"}, set())}


_TOKENS = re.compile(
    r'#[^\n]*'  # a comment
    r'|"""[\s\S]*?"""' "|'''[\\s\\S]*?'''"  # multi-line strings
    r'|"(?:\\.|[^"\\\n])*"' r"|'[^'\n]*'"  # one-line strings
    r'|[\[\]{}]'
)


def check_document(text: str, fld: str, source: str | None = None) -> None:
    """Refuse TOML text longer than :data:`MAX_FILE_BYTES` or nested deeper than :data:`MAX_DEPTH`.

    Runs before the parser: the scan skips strings and comments and counts open ``[`` and
    ``{`` (a ``[[table]]`` header counts 2). ``source`` (a file name) heads the message.
    """
    head = f"{source}: " if source else ""
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_FILE_BYTES:
        raise ConfigError(f"{head}{size} bytes, over the limit of {MAX_FILE_BYTES} bytes", field=fld)
    depth = 0
    for tok in _TOKENS.finditer(text):
        c = tok.group()
        if c in ("[", "{"):
            depth += 1
            if depth > MAX_DEPTH:
                line = text.count("\n", 0, tok.start()) + 1
                raise ConfigError(f"{head}arrays or tables nested deeper than the limit of {MAX_DEPTH} levels "
                                  f"(line {line})", field=fld)
        elif c in ("]", "}"):
            depth = max(0, depth - 1)


def vector(val: Any, fld: str) -> tuple[float, ...]:
    """A list of finite numbers."""
    if not isinstance(val, list):
        raise ConfigError(f"must be a list of numbers, got {type(val).__name__}", field=fld)
    return tuple(number(x, f"{fld}[{i}]") for i, x in enumerate(val))


def per_joint(val: Any, fld: str) -> float | tuple[float, ...]:
    """One finite number for every joint, or a list of them, one per joint (as the API's ``PeriodicTorque.build``)."""
    if isinstance(val, list):
        return vector(val, fld)
    if isinstance(val, (int, float)) and not isinstance(val, bool):
        return number(val, fld)
    raise ConfigError(f"must be a number or a list of numbers, got {type(val).__name__}", field=fld)


def strings(val: Any, fld: str) -> tuple[str, ...]:
    """A list of non-empty strings."""
    if not isinstance(val, list):
        raise ConfigError(f"must be a list of strings, got {type(val).__name__}", field=fld)
    return tuple(string(x, f"{fld}[{i}]") for i, x in enumerate(val))


def table(doc: dict[str, Any], name: str, required: bool) -> dict[str, Any]:
    """Top-level table ``name`` ({} when absent and not required); unknown keys are refused."""
    tab = doc.get(name)
    if tab is None:
        if required:
            raise ConfigError("missing table", field=name)
        return {}
    if not isinstance(tab, dict):
        raise ConfigError(f"must be a table, got {type(tab).__name__}", field=name)
    unknown = sorted(set(tab) - TABLES[name])
    if unknown:
        raise ConfigError(
            f"unknown key {unknown[0]!r}; valid keys: {', '.join(sorted(TABLES[name]))}", field=f"{name}.{unknown[0]}"
        )
    return tab
