"""Compiled kernels: C++ loops on Pinocchio, built on first use and cached (see :mod:`.builder`).

    kernel(name)      the loaded module of ``name.cpp`` in this package, built if needed
    auto_kernel(name) the same for ``step="auto"``: None when disabled or unbuildable (warns once)
    enabled()         False when ``$CYCLIC_ARM_NATIVE`` is 0, off, false or no
    KERNELS           the kernels this package ships

Each kernel replaces a Python loop that stays in the package as its reference: the tests hold
the two equal. A failed build is remembered for the process, so it is attempted once.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from types import ModuleType

from ..errors import NativeBuildError
from .builder import build, cache_root, load_module, toolchain

__all__ = ["KERNELS", "NativeBuildError", "auto_kernel", "build", "cache_root", "enabled", "kernel", "toolchain"]

#: The kernels of this package (``<name>.cpp`` next to this file).
KERNELS = ("steps",)

_loaded: dict[str, ModuleType | NativeBuildError] = {}
_warned: set[str] = set()


def enabled() -> bool:
    """Whether ``step="auto"`` may use compiled kernels (``$CYCLIC_ARM_NATIVE`` unset or not 0/off/false/no)."""
    return os.environ.get("CYCLIC_ARM_NATIVE", "1").strip().lower() not in {"0", "off", "false", "no"}


def kernel(name: str) -> ModuleType:
    """The kernel module ``name``, compiled on first use.

    Raises:
        NativeBuildError: the kernel cannot be built or loaded here (the same error on every
            call of the process after the first failure).
    """
    if name not in KERNELS:
        raise NativeBuildError(f"unknown kernel {name!r}; valid: {', '.join(KERNELS)}", field="native")
    if name not in _loaded:
        try:
            _loaded[name] = load_module(build(Path(__file__).with_name(f"{name}.cpp")), f"_{name}")
        except NativeBuildError as err:
            _loaded[name] = err
    found = _loaded[name]
    if isinstance(found, NativeBuildError):
        raise found
    return found


def auto_kernel(name: str) -> ModuleType | None:
    """:func:`kernel` for ``step="auto"``: None when :func:`enabled` is False or the build fails.

    A failed build warns (``RuntimeWarning``, with the reason) once per kernel and process;
    the caller then runs its Python loop.
    """
    if not enabled():
        return None
    try:
        return kernel(name)
    except NativeBuildError as err:
        if name not in _warned:
            _warned.add(name)
            warnings.warn(f"{err}\nusing the Python step loop (set CYCLIC_ARM_NATIVE=0 to skip the native build)",
                          RuntimeWarning, stacklevel=3)
        return None
