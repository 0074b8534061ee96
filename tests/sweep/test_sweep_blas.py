"""A serial sweep runs its simulations with one BLAS thread in this process, then restores the count."""

import numpy as np
import pytest
from problems import TINY

from cyclic_arm.sweep import parse_sweep, run_sweep
from cyclic_arm.sweep import run as sweep_run
from cyclic_arm.sweep.executors import _openblas_pools


def _counts() -> list[int]:
    return [int(get()) for get, _ in _openblas_pools()]


def test_a_serial_sweep_runs_with_one_blas_thread(monkeypatch):
    np.dot(np.ones((2, 2)), np.ones((2, 2)))  # numpy's OpenBLAS is loaded
    before = _counts()
    if not before:
        pytest.skip("no OpenBLAS loaded in this process")
    seen = []
    real = sweep_run.run_point

    def run_point(base, point):
        seen.append(_counts())
        return real(base, point)

    monkeypatch.setattr(sweep_run, "run_point", run_point)
    spec = parse_sweep(TINY)
    run_sweep(spec)
    assert len(seen) == spec.size
    assert all(c == [1] * len(before) for c in seen), seen
    assert _counts() == before  # restored for the rest of the process
