"""The MuJoCo kernels: loops of ``mj_step`` compiled against the C API the ``mujoco`` wheel ships.

The wheel holds ``include/mujoco/mujoco.h`` and ``libmujoco.so.<version>`` in its package folder;
``mujoco_steps.cpp`` is compiled against exactly those (so its ``mjModel`` and ``mjData`` are the
ones the Python bindings hold) by :func:`~.builder.build`, cached like every kernel, and linked
with that library's path as its rpath, so that the process maps the one library the bindings
loaded. It includes no Pinocchio header.

    mujoco_kernel()       the loaded module, built on first use (NativeBuildError when it cannot be)
    auto_mujoco_kernel()  the same, or None when native kernels are disabled or the build fails (warns once)

The kernel's ``interval`` runs one interval of a free arm; ``steps`` is a bare loop of ``mj_step``,
the floor a MuJoCo plant is measured against (``benchmarks/mujoco_floor.py``).

The constrained kernel, ``mujoco_hybrid.cpp`` (``HybridTicks``), runs the usual ticks of a
constrained arm under the compliant law (10): MuJoCo's step and contact force, and B(q) and the
surface's Jacobian from Pinocchio, so it is compiled with Pinocchio's toolchain plus MuJoCo's
headers and library (:func:`hybrid_toolchain`; tens of seconds, in the background on first use).
The law's two BLAS products go to numpy's own OpenBLAS, whose routines :func:`numpy_blas` finds,
so that the torque has numpy's bits.

    mujoco_hybrid_kernel()       the loaded module, built on first use
    auto_mujoco_hybrid_kernel()  the same, or None when disabled, unbuildable (warns once) or still building
    numpy_blas()                 the addresses of numpy's cblas_dgemv and dgesv, or why they cannot be had
"""

from __future__ import annotations

import atexit
import ctypes
import logging
import os
import shlex
import shutil
import sys
import sysconfig
import threading
import warnings
from pathlib import Path
from types import ModuleType

from ..errors import NativeBuildError
from .builder import Toolchain, build, load_module

__all__ = [
    "HYBRID_SOURCE",
    "SOURCE",
    "auto_mujoco_hybrid_kernel",
    "auto_mujoco_kernel",
    "hybrid_toolchain",
    "mujoco_hybrid_kernel",
    "mujoco_kernel",
    "mujoco_toolchain",
    "numpy_blas",
]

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


def _warn_once(flag: list[bool], err: NativeBuildError) -> None:
    """Warn (``RuntimeWarning``, with the reason) that a kernel cannot be built, once per process and kernel."""
    if not flag:
        flag.append(True)
        # stacklevel 4: the caller of the auto_* function that called this
        warnings.warn(
            f"{err}\nusing the Python tick loop (set CYCLIC_ARM_NATIVE=0 to skip the native build)",
            RuntimeWarning,
            stacklevel=4,
        )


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
        return _warn_once(_warned, err)


# ---------------------------------------------------------------------------------------------
# The constrained kernel: MuJoCo's step and contact with Pinocchio's kinematics, in one module.

#: The constrained kernel's source (``HybridTicks``), next to this file: MuJoCo and Pinocchio both.
HYBRID_SOURCE = Path(__file__).with_name("mujoco_hybrid.cpp")

_hybrid: list[ModuleType | NativeBuildError] = []
_hybrid_lock = threading.Lock()
_hybrid_thread: list[threading.Thread] = []
_hybrid_stop = threading.Event()
_blas: list[tuple[int, int] | str] = []
_hybrid_warned: list[bool] = []


def hybrid_toolchain() -> Toolchain:
    """How the constrained kernel is compiled: Pinocchio's toolchain, with MuJoCo's headers and library added.

    The wheel's ``libmujoco`` goes on the link line with its folder as a second rpath (the
    Toolchain has one library folder, Pinocchio's); no fused multiply-add, as for the free kernel.

    Raises:
        NativeBuildError: either toolchain cannot be had here.
    """
    from .builder import toolchain

    pin_tools, mj_tools = toolchain(), mujoco_toolchain()
    mj_dir = mj_tools.library_dir
    return Toolchain(
        compiler=(*pin_tools.compiler, "-ffp-contract=off", f"-L{mj_dir}", f"-Wl,-rpath,{mj_dir}"),
        include_dirs=(*pin_tools.include_dirs, mj_dir / "include"),
        library_dir=pin_tools.library_dir,
        libraries=(*pin_tools.libraries, *mj_tools.libraries),
        defines=pin_tools.defines,
        pinocchio_version=f"{pin_tools.pinocchio_version}; {mj_tools.pinocchio_version}",
        fingerprint="\0".join([pin_tools.fingerprint, mj_tools.fingerprint]),
    )


def _load_hybrid(cancel: threading.Event | None = None, progress: bool = True) -> None:
    try:
        found: ModuleType | NativeBuildError = load_module(
            build(HYBRID_SOURCE, tools=hybrid_toolchain(), cancel=cancel, progress=progress), "_mujoco_hybrid"
        )
    except NativeBuildError as err:
        if cancel is not None and cancel.is_set():
            return  # stopped at exit: not a failure to remember
        found = err
    with _hybrid_lock:
        if not _hybrid:
            _hybrid.append(found)


def mujoco_hybrid_kernel() -> ModuleType:
    """The compiled constrained kernel, built on first use (it compiles Pinocchio's headers: tens of seconds).

    Raises:
        NativeBuildError: it cannot be built or loaded here (the same error on every later call).
    """
    if _hybrid_thread:
        _hybrid_thread[0].join()
    if not _hybrid:
        _load_hybrid()
    found = _hybrid[0]
    if isinstance(found, NativeBuildError):
        raise found
    return found


def auto_mujoco_hybrid_kernel() -> ModuleType | None:
    """:func:`mujoco_hybrid_kernel`, or None when disabled, unbuildable (warns once) or still building.

    With no built module in the cache, the main process builds it in a background thread (one
    line on the log says so) and the caller runs its tick loop meanwhile, as for the Pinocchio
    kernels; ``CYCLIC_ARM_NATIVE=wait`` and worker processes build in the foreground.
    """
    from . import _wait_wanted, enabled
    from .builder import cached

    if not enabled():
        return None
    if not _hybrid and not _wait_wanted():
        if _hybrid_thread:
            if _hybrid_thread[0].is_alive():
                return None
        else:
            try:
                built = cached(HYBRID_SOURCE, tools=hybrid_toolchain()) is not None
            except NativeBuildError:
                built = True  # no toolchain: mujoco_hybrid_kernel raises it, and this warns once below
            if not built:
                logging.getLogger(__name__).warning(
                    "compiling the constrained MuJoCo kernel %s in the background; this run uses the "
                    "Python tick loop, later runs the compiled one",
                    HYBRID_SOURCE.name,
                )
                thread = threading.Thread(
                    target=_load_hybrid,
                    kwargs={"cancel": _hybrid_stop, "progress": False},
                    name="native-build-mujoco-hybrid",
                    daemon=True,
                )
                _hybrid_thread.append(thread)
                thread.start()
                return None
    try:
        return mujoco_hybrid_kernel()
    except NativeBuildError as err:
        return _warn_once(_hybrid_warned, err)


@atexit.register
def _stop_hybrid_build() -> None:
    """At exit, stop a background build (its compilers are killed, its temporary files removed)."""
    _hybrid_stop.set()
    for thread in _hybrid_thread:
        thread.join(timeout=30.0)


def numpy_blas() -> tuple[int, int] | str:
    """The addresses of ``cblas_dgemv`` and ``dgesv`` in numpy's own OpenBLAS, or why they cannot be had.

    The constrained kernel calls the two routines numpy's ``matmul`` and ``linalg.solve`` call for
    the law's products, so that its torque has numpy's bits. Only numpy's ``scipy-openblas`` (the
    wheels', 64-bit integers) is known; the library is the one this process mapped for numpy.
    """
    if _blas:
        return _blas[0]
    _blas.append(_find_blas())
    return _blas[0]


def _find_blas() -> tuple[int, int] | str:
    import numpy as np

    try:
        config = np.show_config(mode="dicts")
        blas = config["Build Dependencies"]["blas"]
    except Exception as exc:  # a numpy without the dict form: an unknown BLAS
        return f"numpy's BLAS is unknown ({type(exc).__name__})"
    if blas.get("name") != "scipy-openblas" or "USE64BITINT" not in str(blas.get("openblas configuration", "")):
        return f"numpy's BLAS is {blas.get('name')!r}, not the 64-bit scipy-openblas of numpy's wheels"
    try:
        with open("/proc/self/maps") as fh:
            paths = {line.split()[-1] for line in fh if "openblas" in line and line.split()[-1].startswith("/")}
    except OSError as exc:
        return f"cannot read this process's mapped libraries: {exc}"
    for path in sorted(paths):
        try:
            lib = ctypes.CDLL(path)
            gemv, gesv = lib.scipy_cblas_dgemv64_, lib.scipy_dgesv_64_
        except (OSError, AttributeError):
            continue
        return ctypes.cast(gemv, ctypes.c_void_p).value, ctypes.cast(gesv, ctypes.c_void_p).value
    return "numpy's OpenBLAS (scipy_cblas_dgemv64_, scipy_dgesv_64_) is not mapped in this process"
