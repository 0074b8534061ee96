"""The staged writes a save streams its npz through: the temporary file never outlives a failed write."""

from __future__ import annotations

import hashlib
import signal

import numpy as np
import pytest

from cyclic_arm.io import atomic_write_npz, held_interrupts, staged_file


def test_a_committed_file_replaces_the_old_one_and_its_hash_is_the_files(tmp_path):
    path = tmp_path / "f.bin"
    path.write_bytes(b"old")
    with staged_file(path) as staged:
        staged.file.write(b"new contents")
        digest = staged.sha256()
        assert path.read_bytes() == b"old"  # nothing is published before the commit
        staged.commit()
    assert path.read_bytes() == b"new contents"
    assert digest == hashlib.sha256(b"new contents").hexdigest()
    assert list(tmp_path.glob(".*.tmp")) == []


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt, MemoryError])
def test_a_write_that_fails_leaves_the_old_file_and_no_temporary(tmp_path, exc):
    path = tmp_path / "f.bin"
    path.write_bytes(b"old")
    with pytest.raises(exc), staged_file(path) as staged:
        staged.file.write(b"half")
        raise exc
    assert path.read_bytes() == b"old"
    assert list(tmp_path.iterdir()) == [path]


def test_a_block_left_without_commit_publishes_nothing(tmp_path):
    with staged_file(tmp_path / "f.bin") as staged:
        staged.file.write(b"never published")
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_npz_streams_a_loadable_file(tmp_path):
    arrays = {"a": np.arange(10.0), "b": np.eye(3)}
    path = atomic_write_npz(tmp_path / "x.npz", arrays)
    with np.load(path, allow_pickle=False) as z:
        np.testing.assert_array_equal(z["a"], arrays["a"])
        np.testing.assert_array_equal(z["b"], arrays["b"])
    assert [p.name for p in tmp_path.iterdir()] == ["x.npz"]


def test_held_interrupts_hold_then_abort_on_the_third(tmp_path):
    seen = []
    with held_interrupts(on_hold=lambda sig, n: seen.append((sig, n))) as held:
        signal.raise_signal(signal.SIGINT)
        signal.raise_signal(signal.SIGTERM)
    assert held.signals == [signal.SIGINT, signal.SIGTERM] and seen == [(signal.SIGINT, 1), (signal.SIGTERM, 2)]
    assert signal.getsignal(signal.SIGINT) == signal.default_int_handler  # put back
    with pytest.raises(KeyboardInterrupt), held_interrupts() as held:
        for _ in range(3):
            signal.raise_signal(signal.SIGINT)
    assert len(held.signals) == 3
    with pytest.raises(KeyboardInterrupt):  # delivering the held one is the interrupt it would have been
        held.deliver()


def test_a_staged_file_never_touches_the_process_umask(tmp_path, monkeypatch):
    """Reading the umask means setting it (os.umask), which other threads would see for a moment."""
    import os

    calls = []
    real = os.umask
    monkeypatch.setattr(os, "umask", lambda mask: calls.append(mask) or real(mask))
    with staged_file(tmp_path / "f.bin") as staged:
        staged.file.write(b"x")
        staged.commit()
    atomic_write_npz(tmp_path / "x.npz", {"a": np.zeros(2)})
    assert calls == []


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002, 0o027, 0o000])
def test_a_staged_file_gets_the_mode_a_new_file_gets(tmp_path, umask):
    import os
    import stat

    previous = os.umask(umask)
    try:
        with staged_file(tmp_path / "f.bin") as staged:
            staged.commit()
        with open(tmp_path / "plain", "wb"):
            pass
    finally:
        os.umask(previous)
    mode = stat.S_IMODE(os.stat(tmp_path / "f.bin").st_mode)
    assert mode == 0o666 & ~umask == stat.S_IMODE(os.stat(tmp_path / "plain").st_mode)

