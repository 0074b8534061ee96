"""A full disk during a save: the previous pair survives until the new one is whole, and no temporary file remains.

Two disks: a small real tmpfs (the kernel's ENOSPC, page by page) at every fill level around the
pair's size, and a byte quota that fails the writes at any offset. At every level the directory
loads as the old pair or as the new one (told apart by run id), never as nothing, and the error
names the file that could not be written.
"""

from __future__ import annotations

import errno
import os

import numpy as np
import pytest
from fulldisk import Quota, fill, free_bytes, temporaries, tmpfs

from cyclic_arm.io import atomic_write_bytes, staged_file
from cyclic_arm.results import NPZ, SUMMARY, Results, Trajectory

pytestmark = pytest.mark.hostile_api


def _results(cycles: int, seed: int, *, samples: int = 0) -> Results:
    """A made-up 2-joint, 3-point run; ``samples`` > 0 adds a recorded trajectory (random, so it compresses badly)."""
    rng = np.random.default_rng(seed)
    traj = None
    if samples:
        traj = Trajectory(np.linspace(0, 1, samples), *(rng.random((samples, 2)) for _ in range(3)))
    return Results(
        robot="two_link_paper",
        nv=2,
        r=3,
        blocks=("position", "velocity"),
        errors={"position": rng.random((cycles, 3)), "velocity": rng.random((cycles, 3))},
        states=rng.random((cycles, 3, 4)),
        targets=rng.random((3, 4)),
        torques=rng.random((cycles, 3, 2)),
        controls=rng.random((cycles, 3, 6)),
        durations=np.ones(3),
        trajectory=traj,
    )


def _which(out, old: Results, new: Results) -> str:
    """Which pair ``out`` loads as: "old" or "new" (they differ in cycles and in every array)."""
    got = Results.load(out)  # raises ConfigError when neither loads
    name, ref = ("old", old) if got.cycles == old.cycles else ("new", new)
    np.testing.assert_array_equal(got.states, ref.states)
    return name


def _pair_size(res: Results, where) -> int:
    res.save(where)
    return sum((where / name).stat().st_size for name in (NPZ, SUMMARY))


#: (cycles of the old run, of the new one, trajectory samples): a long new run has a summary
#: larger than the old npz whose pages its rename frees
SIZES = {"cycles-only": (30, 40, 0), "with-trajectory": (30, 40, 400), "long-new-run": (5, 400, 0)}


@pytest.mark.parametrize("sizes", SIZES.values(), ids=SIZES.keys())
def test_a_full_tmpfs_keeps_the_old_pair_or_the_new_one_at_every_fill_level(tmp_path, sizes):
    old_cycles, new_cycles, samples = sizes
    old, new = _results(old_cycles, 1, samples=samples), _results(new_cycles, 2, samples=samples)
    size = _pair_size(new, tmp_path / "probe")
    seen = {"old": 0, "new": 0}
    with tmpfs(tmp_path / "fs") as fs:
        out = fs / "out"
        step = max(1024, size // 60)
        levels = range(0, size + 3 * 4096, step)  # [bytes] left free: from nothing to the pair and some pages more
        for leave in levels:
            old.save(out)
            filler = fill(fs, leave)
            try:
                new.save(out)
            except OSError as err:
                assert err.errno == errno.ENOSPC, err
                assert err.filename in (str(out / NPZ), str(out / SUMMARY)), err  # names the file, never None
            seen[_which(out, old, new)] += 1
            assert temporaries(out) == [], (leave, temporaries(out))
            filler.unlink()
        assert free_bytes(fs) > size  # the temporaries' pages were given back too
    assert seen["old"] > 0 and seen["new"] > 0, seen  # the levels straddle the pair's size


@pytest.mark.parametrize("samples", [0, 400], ids=["cycles-only", "with-trajectory"])
def test_a_quota_that_ends_at_any_byte_keeps_the_old_pair_or_the_new_one(tmp_path, monkeypatch, samples):
    old, new = _results(30, 1, samples=samples), _results(40, 2, samples=samples)
    size = _pair_size(new, tmp_path / "probe")
    out = tmp_path / "out"
    seen = {"old": 0, "new": 0}
    # [bytes] the disk takes before it is full (zipfile rewrites its headers, so the writes pass the files' size)
    for left in np.unique(np.linspace(0, 2 * size + 64, 81).astype(int)):
        old.save(out)
        with monkeypatch.context() as m:
            Quota(int(left)).install(m)
            try:
                new.save(out)
            except OSError as err:
                assert err.errno == errno.ENOSPC and err.filename in (str(out / NPZ), str(out / SUMMARY)), err
        seen[_which(out, old, new)] += 1
        assert temporaries(out) == [], (left, temporaries(out))
    assert seen["old"] > 0 and seen["new"] > 0, seen


@pytest.mark.parametrize("left", [0, 1, 4095, 4096, 8191, 100_000])
def test_a_staged_write_that_fills_the_disk_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch, left):
    """The buffered bytes are dropped, not written again by the close (which raised again and skipped the clean-up)."""
    path = tmp_path / "f.bin"
    path.write_bytes(b"old")
    Quota(left).install(monkeypatch)
    with pytest.raises(OSError) as info:
        atomic_write_bytes(path, os.urandom(200_000))
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(path)
    assert path.read_bytes() == b"old" and temporaries(tmp_path) == []


@pytest.mark.parametrize("chunks", [2, 3, 50])
def test_a_streamed_write_that_fills_the_disk_leaves_no_temporary(tmp_path, monkeypatch, chunks):
    Quota(5000).install(monkeypatch)
    with pytest.raises(OSError) as info, staged_file(tmp_path / "x.npz") as staged:
        for _ in range(chunks):
            staged.file.write(b"\1" * 3000)
        staged.commit()
    assert info.value.filename == str(tmp_path / "x.npz")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("run_id", [123, "", "xyz", "A" * 32, "a" * 31, "a" * 33, None.__class__, b"a" * 32])
def test_a_run_id_that_is_not_32_hex_digits_is_refused(tmp_path, run_id):
    from cyclic_arm.errors import ConfigError

    with pytest.raises(ConfigError, match="run_id"):
        _results(2, 1).save(tmp_path, run_id=run_id)
    assert list(tmp_path.iterdir()) == []
