"""The constrained MuJoCo kernel's loader: its toolchain, numpy's BLAS routines, and the background build."""

from __future__ import annotations

import ctypes
import threading
import types

import numpy as np
import pytest

from cyclic_arm.native import mujoco_kernel as mk

pytest.importorskip("mujoco")


def test_numpy_blas_gives_numpys_own_routines():
    """The two addresses call numpy's dgemv: y = S x through them equals np.matmul's, to the bit."""
    found = mk.numpy_blas()
    if isinstance(found, str):
        pytest.skip(found)
    gemv_addr, _ = found
    gemv = ctypes.CFUNCTYPE(
        None,
        ctypes.c_int,
        ctypes.c_int,
        ctypes.c_int64,
        ctypes.c_int64,
        ctypes.c_double,
        ctypes.c_void_p,
        ctypes.c_int64,
        ctypes.c_void_p,
        ctypes.c_int64,
        ctypes.c_double,
        ctypes.c_void_p,
        ctypes.c_int64,
    )(gemv_addr)
    rng = np.random.default_rng(3)
    s, x, out = rng.standard_normal((7, 6)), rng.standard_normal(6), np.zeros(7)
    gemv(101, 111, 7, 6, 1.0, s.ctypes.data, 6, x.ctypes.data, 1, 0.0, out.ctypes.data, 1)
    np.testing.assert_array_equal(out, np.matmul(s, x))


def test_the_toolchain_is_pinocchios_with_mujocos_headers_and_library():
    try:
        tools = mk.hybrid_toolchain()
    except mk.NativeBuildError as err:
        pytest.skip(str(err))
    mj = mk.mujoco_toolchain()
    assert (mj.library_dir / "include") in tools.include_dirs
    assert set(mj.libraries) <= set(tools.libraries) and "pinocchio_default" in tools.libraries
    assert "-ffp-contract=off" in tools.compiler and f"-Wl,-rpath,{mj.library_dir}" in tools.compiler


def test_a_first_use_builds_in_the_background_and_runs_the_tick_loop_meanwhile(monkeypatch):
    """No module in the cache: auto_… starts one build thread, returns None, and the module once it is built."""
    release, calls = threading.Event(), []
    module = types.ModuleType("_mujoco_hybrid")

    def fake_build(source, *, tools, cancel=None, progress=True):
        calls.append((source.name, progress))
        release.wait(10.0)
        return source

    monkeypatch.setattr(mk, "build", fake_build)
    monkeypatch.setattr(mk, "load_module", lambda path, name: module)
    monkeypatch.setattr(mk, "hybrid_toolchain", lambda: None)
    monkeypatch.setattr("cyclic_arm.native.builder.cached", lambda source, tools=None: None)
    monkeypatch.setattr("cyclic_arm.native._wait_wanted", lambda: False)
    monkeypatch.setenv("CYCLIC_ARM_NATIVE", "1")
    monkeypatch.setattr(mk, "_hybrid", [])
    monkeypatch.setattr(mk, "_hybrid_thread", [])
    assert mk.auto_mujoco_hybrid_kernel() is None
    assert mk.auto_mujoco_hybrid_kernel() is None  # still building: no second build
    release.set()
    mk._hybrid_thread[0].join(10.0)
    assert mk.auto_mujoco_hybrid_kernel() is module
    assert calls == [("mujoco_hybrid.cpp", False)]


def test_switched_off_there_is_no_kernel(monkeypatch):
    monkeypatch.setenv("CYCLIC_ARM_NATIVE", "0")
    assert mk.auto_mujoco_hybrid_kernel() is None
