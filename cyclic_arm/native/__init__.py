"""Compiled kernels: C++ loops on Pinocchio, built on first use and cached (see :mod:`.builder`).

    kernel(name)      the loaded module of ``name.cpp`` in this package, built if needed
    auto_kernel(name) the same for ``step="auto"``: None when disabled, unbuildable (warns once)
                      or still building in the background
    enabled()         False when ``$CYCLIC_ARM_NATIVE`` is 0, off, false or no
    KERNELS           the kernels this package ships

Each kernel replaces a Python loop that stays in the package as its reference: the tests hold
the two equal. A failed build is remembered for the process, so it is attempted once.

A first use should not wait for the compiler: when ``auto_kernel`` finds no built module, the
main process builds it in a background thread, says so in one line, and its caller runs the
Python loop meanwhile; a later call (or the next process) gets the compiled one. The builder's
file lock keeps concurrent builds safe. At exit a background build is stopped (its compilers
killed, its temporary files removed); the compilers also die with the process on Linux. Set
``CYCLIC_ARM_NATIVE=wait`` to build in the foreground instead (benchmarks, CI); worker processes
(a sweep's) always do.
"""

from __future__ import annotations

import atexit
import logging
import multiprocessing
import os
import threading
import warnings
from pathlib import Path
from types import ModuleType

from ..errors import NativeBuildError
from .builder import ESTIMATE, build, cache_root, cached, load_module, toolchain

__all__ = [
    "KERNELS",
    "NativeBuildError",
    "auto_kernel",
    "build",
    "building",
    "cache_root",
    "enabled",
    "kernel",
    "toolchain",
]

#: The kernels of this package (``<name>.cpp`` next to this file).
KERNELS = ("steps",)

_log = logging.getLogger(__name__)
_loaded: dict[str, ModuleType | NativeBuildError] = {}
_warned: set[str] = set()
_background: dict[str, threading.Thread] = {}
_stop = threading.Event()
_lock = threading.Lock()


def enabled() -> bool:
    """Whether ``step="auto"`` may use compiled kernels (``$CYCLIC_ARM_NATIVE`` unset or not 0/off/false/no)."""
    return os.environ.get("CYCLIC_ARM_NATIVE", "1").strip().lower() not in {"0", "off", "false", "no"}


def _source(name: str) -> Path:
    return Path(__file__).with_name(f"{name}.cpp")


def _load(name: str, *, cancel: threading.Event | None = None, progress: bool = True) -> None:
    """Build (if needed) and load kernel ``name`` into ``_loaded``: the module, or the build's error."""
    try:
        found: ModuleType | NativeBuildError = load_module(
            build(_source(name), cancel=cancel, progress=progress), f"_{name}"
        )
    except NativeBuildError as err:
        if cancel is not None and cancel.is_set():
            return  # stopped at exit: not a failure to remember
        found = err
    with _lock:
        _loaded.setdefault(name, found)


def kernel(name: str) -> ModuleType:
    """The kernel module ``name``, compiled on first use (waiting for a background build of it).

    Raises:
        NativeBuildError: the kernel cannot be built or loaded here (the same error on every
            call of the process after the first failure).
    """
    if name not in KERNELS:
        raise NativeBuildError(f"unknown kernel {name!r}; valid: {', '.join(KERNELS)}", field="native")
    running = _background.get(name)
    if running is not None:
        running.join()
    if name not in _loaded:
        _load(name)
    found = _loaded[name]
    if isinstance(found, NativeBuildError):
        raise found
    return found


def _wait_wanted() -> bool:
    """Whether ``auto_kernel`` builds in the foreground: ``$CYCLIC_ARM_NATIVE=wait``, or a worker process."""
    wait = os.environ.get("CYCLIC_ARM_NATIVE", "").strip().lower() == "wait"
    return wait or multiprocessing.parent_process() is not None


def building(name: str) -> bool:
    """Whether kernel ``name`` is being built in this process's background."""
    thread = _background.get(name)
    return thread is not None and thread.is_alive()


def auto_kernel(name: str) -> ModuleType | None:
    """:func:`kernel` for ``step="auto"``: None when disabled, unbuildable, or still building in the background.

    With no built module in the cache, the main process starts the build in a background thread
    (one line on the log says so) and returns None: the caller runs its Python loop, and a later
    call returns the module once it is built. ``CYCLIC_ARM_NATIVE=wait`` and worker processes
    build in the foreground. A failed build warns (``RuntimeWarning``, with the reason) once per
    kernel and process; the caller then runs its Python loop.
    """
    if not enabled():
        return None
    if name not in _loaded and name in KERNELS and not _wait_wanted():
        if building(name):
            return None
        if name not in _background and _start_background(name):
            return None
    try:
        return kernel(name)
    except NativeBuildError as err:
        if name not in _warned:
            _warned.add(name)
            warnings.warn(
                f"{err}\nusing the Python step loop (set CYCLIC_ARM_NATIVE=0 to skip the native build)",
                RuntimeWarning,
                stacklevel=3,
            )
        return None


def _start_background(name: str) -> bool:
    """Start building kernel ``name`` in a daemon thread, unless it is built already: whether one started."""
    try:
        if cached(_source(name)) is not None:
            return False
    except NativeBuildError:
        return False  # no toolchain: kernel() raises it, and auto_kernel warns once
    _log.warning(
        "compiling the native kernel %s in the background (%s); this run uses the Python step, "
        "later runs the compiled one",
        name,
        ESTIMATE,
    )
    thread = threading.Thread(
        target=_load,
        args=(name,),
        kwargs={"cancel": _stop, "progress": False},
        name=f"native-build-{name}",
        daemon=True,
    )
    _background[name] = thread
    thread.start()
    return True


@atexit.register
def _stop_background() -> None:
    """At exit, stop the background builds: their compilers are killed and their temporary files removed."""
    _stop.set()
    for thread in list(_background.values()):
        thread.join(timeout=30.0)
