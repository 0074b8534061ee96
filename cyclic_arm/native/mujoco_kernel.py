"""The MuJoCo kernel: loops of ``mj_step`` compiled against the C API the ``mujoco`` wheel ships.

The wheel holds ``include/mujoco/mujoco.h`` and ``libmujoco.so.<version>`` in its package folder;
``mujoco_steps.cpp`` is compiled against exactly those (so its ``mjModel`` and ``mjData`` are the
ones the Python bindings hold) by :func:`~.builder.build`, cached like every kernel, and linked
with that library's path as its rpath, so that the process maps the one library the bindings
loaded. It includes no Pinocchio header.

    mujoco_kernel()       the loaded module, built on first use (NativeBuildError when it cannot be)
    auto_mujoco_kernel()  the same, or None when native kernels are disabled or the build fails (warns once)

The kernel's ``interval`` runs one interval of a free arm; ``steps`` is a bare loop of ``mj_step``,
the floor a MuJoCo plant is measured against (``benchmarks/mujoco_floor.py``).
"""

from __future__ import annotations

import logging
import os
import shlex
import shutil
import sys
import sysconfig
import warnings
from pathlib import Path
from types import ModuleType

from ..errors import NativeBuildError
from .builder import Toolchain, build, load_module

__all__ = ["SOURCE", "auto_mujoco_kernel", "mujoco_kernel", "mujoco_toolchain"]

#: The kernel's C++ source, next to this file.
SOURCE = Path(__file__).with_name("mujoco_steps.cpp")

_loaded: list[ModuleType | NativeBuildError] = []
_warned: list[bool] = []


class _OwnLine(logging.Filter):
    """The builder's line for this kernel, said right: it compiles against MuJoCo, in seconds.

    The builder logs "compiling the native kernel … against Pinocchio … (once; under a minute)"
    when, and only when, it compiles; for this kernel the line is rewritten.
    """

    def filter(self, record: logging.LogRecord) -> bool:
        if SOURCE.name in record.getMessage():
            folder = record.args[-1] if isinstance(record.args, tuple) and record.args else ""
            record.msg, record.args = (
                "compiling the MuJoCo kernel %s (once; a few seconds) into %s",
                (SOURCE.name, folder),
            )
        return True


logging.getLogger(build.__module__).addFilter(_OwnLine())


def _identity(path: Path) -> str:
    """``realpath:size:mtime_ns`` of a file: changes when an upgrade replaces it."""
    real = path.resolve()
    st = real.stat()
    return f"{real}:{st.st_size}:{st.st_mtime_ns}"


def mujoco_toolchain() -> Toolchain:
    """How the MuJoCo kernel is compiled: ``$CXX`` against the wheel's headers, linked to its library.

    Raises:
        NativeBuildError: MuJoCo, a compiler, Python's headers or the wheel's headers or library missing.
    """
    try:
        import mujoco
    except ImportError as exc:
        raise NativeBuildError(
            "the MuJoCo kernel needs mujoco: pip install 'cyclic_arm[mujoco]'", field="native"
        ) from exc
    root = Path(mujoco.__file__).resolve().parent
    header = root / "include" / "mujoco" / "mujoco.h"
    libs = sorted(root.glob("libmujoco.so*"))
    if not header.is_file() or not libs:
        raise NativeBuildError(
            f"the mujoco wheel at {root} ships no include/mujoco/mujoco.h or libmujoco.so", field="native"
        )
    compiler = tuple(shlex.split(os.environ.get("CXX", "c++")))
    if not compiler or shutil.which(compiler[0]) is None:
        raise NativeBuildError(
            f"no C++ compiler {compiler[0] if compiler else ''!r} on PATH (set CXX, or install g++)", field="native"
        )
    python_include = Path(sysconfig.get_paths()["include"])
    if not (python_include / "Python.h").is_file():
        raise NativeBuildError(
            f"Python's headers are not in {python_include} (install the python3-dev package)", field="native"
        )
    lib = libs[-1]
    return Toolchain(
        # no fused multiply-add: the kernel must round as numpy does, operation by operation
        compiler=(*compiler, "-ffp-contract=off"),
        include_dirs=(root / "include", python_include),
        library_dir=root,
        libraries=(f":{lib.name}",),
        defines=(),
        pinocchio_version=f"mujoco {mujoco.__version__}",
        fingerprint="\0".join([sys.version, _identity(header), _identity(lib), " ".join(compiler)]),
    )


def mujoco_kernel() -> ModuleType:
    """The compiled MuJoCo kernel, built on first use (a few seconds) and cached.

    Raises:
        NativeBuildError: it cannot be built or loaded here (the same error on every later call).
    """
    if not _loaded:
        try:
            tools = mujoco_toolchain()
            _loaded.append(load_module(build(SOURCE, tools=tools), "_mujoco_steps"))
        except NativeBuildError as err:
            _loaded.append(err)
    found = _loaded[0]
    if isinstance(found, NativeBuildError):
        raise found
    return found


def auto_mujoco_kernel() -> ModuleType | None:
    """:func:`mujoco_kernel`, or None when native kernels are disabled (``$CYCLIC_ARM_NATIVE=0``) or it cannot be built.

    A failed build warns (``RuntimeWarning``, with the reason) once per process; the caller
    then runs its Python loop.
    """
    from . import enabled

    if not enabled():
        return None
    try:
        return mujoco_kernel()
    except NativeBuildError as err:
        if not _warned:
            _warned.append(True)
            warnings.warn(
                f"{err}\nusing the Python tick loop (set CYCLIC_ARM_NATIVE=0 to skip the native build)",
                RuntimeWarning,
                stacklevel=3,
            )
        return None
