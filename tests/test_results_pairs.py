"""result.npz and summary.json are one unit: written together, loaded only as the pair they were saved as."""

from __future__ import annotations

import json
import os
import re

import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm.errors import CyclicArmError
from cyclic_arm.results import Results


def _results(cycles: int, seed: int) -> Results:
    """Results of a made-up 2-joint, 3-point run with ``cycles`` cycles (values from ``seed``)."""
    rng = np.random.default_rng(seed)
    return Results(robot="two_link_paper", nv=2, r=3, blocks=("position", "velocity"),
                   errors={"position": rng.random((cycles, 3)), "velocity": rng.random((cycles, 3))},
                   states=rng.random((cycles, 3, 4)), targets=rng.random((3, 4)),
                   torques=rng.random((cycles, 3, 2)), controls=rng.random((cycles, 3, 6)),
                   durations=np.ones(3), meta={"eps": 1e-3})


def test_a_saved_pair_loads_back(tmp_path):
    a = _results(3, 1)
    a.save(tmp_path)
    back = Results.load(tmp_path)
    assert back.cycles == 3 and back.meta == {"eps": 1e-3}
    np.testing.assert_array_equal(back.states, a.states)
    np.testing.assert_array_equal(back.errors["velocity"], a.errors["velocity"])


@pytest.mark.hostile_api
def test_an_npz_from_another_run_is_refused(tmp_path):
    _results(3, 1).save(tmp_path / "a")
    _results(20, 2).save(tmp_path / "b")
    os.replace(tmp_path / "b" / "result.npz", tmp_path / "a" / "result.npz")
    assert json.loads((tmp_path / "a" / "summary.json").read_text())["cycles"] == 3
    with pytest.raises(CyclicArmError, match=re.escape(str(tmp_path / "a"))):
        Results.load(tmp_path / "a")


@pytest.mark.hostile_api
def test_a_summary_from_another_run_is_refused_even_with_equal_arrays(tmp_path):
    a = _results(3, 1)
    a.save(tmp_path / "a")
    a.save(tmp_path / "b")  # the same arrays, saved twice: two runs, two run ids
    os.replace(tmp_path / "b" / "summary.json", tmp_path / "a" / "summary.json")
    with pytest.raises(CyclicArmError, match="run"):
        Results.load(tmp_path / "a")


@pytest.mark.hostile_api
def test_a_truncated_npz_is_refused(tmp_path):
    _results(3, 1).save(tmp_path)
    npz = tmp_path / "result.npz"
    data = npz.read_bytes()
    npz.write_bytes(data[: len(data) // 2])
    with pytest.raises(CyclicArmError, match=re.escape(str(npz.parent))):
        Results.load(tmp_path)


@pytest.mark.parametrize("setup", ["missing-dir", "empty-dir", "garbage-npz", "garbage-json", "no-summary",
                                   "no-npz", "summary-not-an-object"])
@pytest.mark.hostile_api
def test_a_missing_or_garbage_directory_raises_our_error(tmp_path, setup):
    out = tmp_path / "out"
    if setup != "missing-dir":
        out.mkdir()
    if setup in ("garbage-npz", "garbage-json", "no-summary", "no-npz", "summary-not-an-object"):
        _results(3, 1).save(out)
    if setup == "garbage-npz":
        (out / "result.npz").write_bytes(b"PK\x03\x04 not a zip at all")
    elif setup == "garbage-json":
        (out / "summary.json").write_text("{ not json")
    elif setup == "no-summary":
        (out / "summary.json").unlink()
    elif setup == "no-npz":
        (out / "result.npz").unlink()
    elif setup == "summary-not-an-object":
        (out / "summary.json").write_text("[1, 2, 3]\n")
    with pytest.raises(CyclicArmError) as info:
        Results.load(out)
    assert isinstance(info.value, ca.ConfigError)
    assert str(out) in str(info.value)


def test_leftovers_of_a_killed_writer_are_removed_by_the_next_save(tmp_path):
    stale = [tmp_path / ".result.npz.k1ll3d.tmp", tmp_path / ".summary.json.abc123.tmp"]
    for path in stale:
        path.write_bytes(b"half a file")
    other = tmp_path / ".notes.txt.x.tmp"  # not ours: left alone
    other.write_text("")
    _results(3, 1).save(tmp_path)
    assert not any(p.exists() for p in stale)
    assert other.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".notes.txt.x.tmp", "result.npz", "summary.json"]
    Results.load(tmp_path)


def test_the_summary_names_its_npz_by_hash_and_run_id(tmp_path):
    import hashlib

    _results(3, 1).save(tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["npz_sha256"] == hashlib.sha256((tmp_path / "result.npz").read_bytes()).hexdigest()
    with np.load(tmp_path / "result.npz", allow_pickle=False) as z:
        assert str(z["run_id"]) == summary["run_id"] and len(summary["run_id"]) == 32


def test_an_overwrite_never_leaves_the_old_summary_beside_the_new_npz(tmp_path, monkeypatch):
    from cyclic_arm.io import StagedFile

    _results(3, 1).save(tmp_path)
    real = StagedFile.commit

    def killed(self):  # the writer dies after the npz is renamed, before the summary is
        if self.path.name == "summary.json":
            raise KeyboardInterrupt
        return real(self)

    monkeypatch.setattr(StagedFile, "commit", killed)
    with pytest.raises(KeyboardInterrupt):
        _results(20, 2).save(tmp_path)
    monkeypatch.setattr(StagedFile, "commit", real)
    assert not (tmp_path / "summary.json").exists()  # no summary rather than one of another run
    with pytest.raises(CyclicArmError, match=r"summary\.json"):
        Results.load(tmp_path)
