"""Hostile results directories: ``Results.load`` refuses them with one ConfigError, and HTML escapes everything.

A hostile pair keeps its checksum: the summary names the SHA-256 of the npz beside it, so
only the checks on what is read stand between the files and the notebook page. Each case
is asserted precisely: the class, its ``field`` (``"results"``) and the words naming the
fault. Inputs that would hang (a FIFO) or read without end (``/dev/zero``) run in a child
process with a timeout and an address-space limit, so a regression fails instead of
taking the test run with it.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import socket
import struct
import subprocess
import sys
import zipfile
import zlib
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from cyclic_arm.errors import ConfigError
from cyclic_arm.results import NPZ, SUMMARY, Results, Trajectory

MARKUP = '<img src=x onerror="alert(1)">'


def _results(cycles: int = 3, samples: int = 30) -> Results:
    """A made-up 2-joint, 3-point run with a trajectory, true position errors and joint points."""
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 3.0 * cycles, samples)
    return Results(robot="two_link_paper", nv=2, r=3, blocks=("position", "velocity"),
                   errors={"position": rng.random((cycles, 3)), "velocity": rng.random((cycles, 3))},
                   states=rng.random((cycles, 3, 4)), targets=rng.random((3, 4)),
                   torques=rng.random((cycles, 3, 2)), controls=rng.random((cycles, 3, 6)),
                   true_position=rng.random((cycles, 3)), durations=np.ones(3), joint_points=rng.random((3, 2)),
                   trajectory=Trajectory(t, rng.random((samples, 2)), rng.random((samples, 2)),
                                         rng.random((samples, 2))),
                   wall_time_s=0.5, steps=9000, meta={"eps": 1e-3, "step": "native"})


def _npy(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.asanyarray(arr), allow_pickle=True)
    return buf.getvalue()


def _header(shape: tuple, descr: str = "<f8", version: tuple[int, int] = (1, 0)) -> bytes:
    """An .npy header claiming ``shape`` of ``descr``, with no data after it."""
    buf = io.BytesIO()
    d = {"descr": descr, "fortran_order": False, "shape": shape}
    if version == (1, 0):
        np.lib.format.write_array_header_1_0(buf, d)
    elif version == (2, 0):
        np.lib.format.write_array_header_2_0(buf, d)
    else:  # the 3.0 layout: a 2.0 header under another version number
        np.lib.format.write_array_header_2_0(buf, d)
        raw = bytearray(buf.getvalue())
        raw[6:8] = bytes(version)
        return bytes(raw)
    return buf.getvalue()


@pytest.fixture
def saved(tmp_path):
    """A good pair on disk: its directory, its summary (dict) and its npz members (raw .npy bytes)."""
    out = tmp_path / "run"
    _results().save(out)
    summary = json.loads((out / SUMMARY).read_text())
    with zipfile.ZipFile(out / NPZ) as zf:
        members = {i.filename[:-4]: zf.read(i) for i in zf.infolist()}
    return out, summary, members


def _zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, raw in members.items():
            zf.writestr(f"{name}.npy", raw)
    return buf.getvalue()


def _write(out: Path, summary: dict, npz: bytes, *, summary_text: str | None = None) -> None:
    """Write the pair with the summary naming the npz's real SHA-256, as a hostile writer would."""
    (out / NPZ).write_bytes(npz)
    summary = {**summary, "npz_sha256": hashlib.sha256(npz).hexdigest()}
    (out / SUMMARY).write_text(json.dumps(summary) if summary_text is None else summary_text)


def _refused(out, *words: str) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        Results.load(out)
    err = info.value
    assert err.field == "results"
    assert str(out) in err.message and all(w in err.message for w in words), err.message
    assert "\n" not in err.message and err.message.count("cannot load results") == 1, err.message
    return err


# ---------------------------------------------------------------- the summary's fields

def _set(key, value):
    def mutate(s):
        s[key] = value
    return mutate


def _drop(key):
    def mutate(s):
        del s[key]
    return mutate


SUMMARY_CASES = {
    "r markup": (_set("r", MARKUP), "'r' must be an integer"),
    "steps markup": (_set("steps", "<script>alert(1)</script>"), "'steps' must be an integer"),
    "nv markup": (_set("nv", "<b>2</b>"), "'nv' must be an integer"),
    "cycles as text": (_set("cycles", "3"), "'cycles' must be an integer"),
    "r float": (_set("r", 3.0), "'r' must be an integer"),
    "r bool": (_set("r", True), "'r' must be an integer"),
    "r zero": (_set("r", 0), "'r' must be an integer"),
    "r huge": (_set("r", 10**30), "'r' must be an integer"),
    "steps negative": (_set("steps", -1), "'steps' must be an integer"),
    "nv fraction": (_set("nv", 2.5), "'nv' must be an integer"),
    "robot list": (_set("robot", [MARKUP]), "'robot' must be a string"),
    "robot object": (_set("robot", {"name": MARKUP}), "'robot' must be a string"),
    "robot null": (_set("robot", None), "'robot' must be a string"),
    "diverged text": (_set("diverged", "false"), "'diverged' must be true or false"),
    "interrupted number": (_set("interrupted", 0), "'interrupted' must be true or false"),
    "stop_reason list": (_set("stop_reason", [MARKUP]), "'stop_reason' must be a string or null"),
    "stop_reason number": (_set("stop_reason", 7), "'stop_reason' must be a string or null"),
    "wall_time_s markup": (_set("wall_time_s", MARKUP), "'wall_time_s' must be a non-negative number"),
    "wall_time_s negative": (_set("wall_time_s", -1.0), "'wall_time_s' must be a non-negative number"),
    "limit_violation text": (_set("limit_violation", MARKUP), "'limit_violation' must be an object"),
    "limit_violation entry": (_set("limit_violation", {"position": MARKUP}), "'limit_violation' must be an object"),
    "limit_violation bool": (_set("limit_violation", {"position": True}), "'limit_violation' must be an object"),
    "max_limit_violation text": (_set("max_limit_violation", MARKUP), "'max_limit_violation' must be a number"),
    "units entry": (_set("units", {"position": 5, "velocity": "rad/s"}), "'units' must be an object of strings"),
    "units text": (_set("units", "rad"), "'units' must be an object of strings"),
    "final list": (_set("final", [MARKUP]), "'final' must be an object"),
    "errors text": (_set("errors", {"position": MARKUP, "velocity": []}), "'errors' must be an object of 3 x 3"),
    "errors shape": (_set("errors", {"position": [[1, 2]], "velocity": [[1, 2]]}), "'errors' must be an object"),
    "errors extra block": (lambda s: s["errors"].update({MARKUP: s["errors"]["position"]}),
                           "'errors' must have one entry per block"),
    "true_position text": (_set("true_position", MARKUP), "'true_position' must be a 3 x 3 table"),
    "final_true_position text": (_set("final_true_position", MARKUP), "'final_true_position' must be a number"),
    "joint_points rows": (_set("joint_points", [[1.0, 2.0]]), "'joint_points' must be a table of 3 rows"),
    "joint_points text": (_set("joint_points", MARKUP), "'joint_points' must be a table of 3 rows"),
    "joint_points width": (_set("joint_points", [[1.0]] * 3), "'joint_points' has rows of another length"),
    "run_id number": (_set("run_id", 12345), "'run_id' must be 32 hexadecimal digits"),
    "run_id markup": (_set("run_id", MARKUP), "'run_id' must be 32 hexadecimal digits"),
    "npz_sha256 list": (_set("npz_sha256", ["x"]), "'npz_sha256' must be 64 hexadecimal digits"),
    "robot missing": (_drop("robot"), "lacks 'robot'"),
    "steps missing": (_drop("steps"), "lacks 'steps'"),
    "cycles disagree": (_set("cycles", 99), "'errors' must be an object of 99 x 3"),
    "r disagrees": (_set("r", 4), "'errors' must be an object of 3 x 4"),
    "nv disagrees": (_set("nv", 3), "'torques' has shape (3, 3, 2), expected (3, 3, 3)"),
    "true_position only here": (_drop("true_position"), "'true_position' is in one of"),
}


@pytest.mark.parametrize("case", list(SUMMARY_CASES))
@pytest.mark.hostile_api
def test_a_summary_field_of_a_wrong_type_or_shape_is_refused_naming_it(saved, case):
    out, summary, members = saved
    mutate, words = SUMMARY_CASES[case]
    npz = _zip(members)
    summary = {**summary, "npz_sha256": hashlib.sha256(npz).hexdigest()}
    mutate(summary)  # after the hash, so a hostile hash field stays as planted
    (out / NPZ).write_bytes(npz)
    (out / SUMMARY).write_text(json.dumps(summary))
    _refused(out, words)


TEXT_CASES = {
    # NaN, Infinity and numbers beyond a float are not strict JSON, or not finite
    "NaN literal": (lambda t: t.replace('"wall_time_s": 0.5', '"wall_time_s": NaN'), "not valid JSON"),
    "Infinity literal": (lambda t: t.replace('"wall_time_s": 0.5', '"wall_time_s": Infinity'), "not valid JSON"),
    "1e400": (lambda t: t.replace('"wall_time_s": 0.5', '"wall_time_s": 1e400'), "'wall_time_s' must be"),
    "5000 digits": (lambda t: t.replace('"steps": 9000', '"steps": ' + "9" * 5000), "not valid JSON"),
    "top-level list": (lambda t: "[" + t + "]", "does not hold an object"),
    "nested arrays, 100000 deep": (lambda t: t[:-1] + ', "x": ' + "[" * 100_000 + "]" * 100_000 + "}",
                                   "nests deeper than 32 levels"),
    "nested objects, 100000 deep": (lambda t: t[:-1] + ', "x": ' + '{"a": ' * 100_000 + "1" + "}" * 100_000 + "}",
                                    "nests deeper than 32 levels"),
    "nested meta, 40 deep": (lambda t: t[:-1] + ', "x": ' + "[" * 40 + "]" * 40 + "}", "nests deeper than 32 levels"),
}


@pytest.mark.parametrize("case", list(TEXT_CASES))
@pytest.mark.hostile_api
def test_a_summary_that_is_not_bounded_strict_json_is_refused(saved, case):
    out, summary, members = saved
    edit, words = TEXT_CASES[case]
    npz = _zip(members)
    text = json.dumps({**summary, "npz_sha256": hashlib.sha256(npz).hexdigest()})
    (out / NPZ).write_bytes(npz)
    (out / SUMMARY).write_text(edit(text))
    _refused(out, words)


# ---------------------------------------------------------------- the npz's arrays

def _put(name, arr):
    def edit(m):
        m[name] = _npy(arr)
    return edit


def _raw(name, raw):
    def edit(m):
        m[name] = raw
    return edit


def _remove(name):
    def edit(m):
        m.pop(name)
    return edit


NPZ_CASES = {
    "states complex": (_put("states", np.ones((3, 3, 4), complex)), "'states' must hold real numbers"),
    "states text": (_put("states", np.full((3, 3, 4), "x")), "'states' must hold real numbers"),
    "states bool": (_put("states", np.ones((3, 3, 4), bool)), "'states' must hold real numbers"),
    "states structured": (_put("states", np.zeros((3, 3, 4), [("a", "<f8")])), "not plain numbers or text"),
    "states pickled objects": (_put("states", np.array([{"a": 1}], dtype=object)), "not plain numbers or text"),
    "torques of 5 joints": (_put("torques", np.ones((3, 3, 5))), "'torques' has shape (3, 3, 5)"),
    "errors of 2 cycles": (_put("errors_position", np.ones((2, 3))), "'errors_position' has shape (2, 3)"),
    "targets of other columns": (_put("targets", np.ones((3, 5))), "'targets' has shape (3, 5)"),
    "joint_points 3-D": (_put("joint_points", np.ones((3, 2, 1))), "'joint_points' has shape (3, 2, 1)"),
    "traj_v of 3 joints": (_put("traj_v", np.ones((30, 3))), "'traj_v' has shape (30, 3)"),
    "traj_q of other samples": (_put("traj_q", np.ones((31, 2))), "'traj_q' has shape (31, 2)"),
    "durations of 4": (_put("durations", np.ones(4)), "'durations' has shape (4,)"),
    "blocks 2-D": (_put("blocks", np.array([["position"], ["velocity"]])), "'blocks' must be a list of names"),
    "blocks numbers": (_put("blocks", np.array([1, 2])), "'blocks' must be a list of names"),
    "blocks duplicate": (_put("blocks", np.array(["position", "position"])), "'blocks' must be 1 to 64 distinct"),
    "blocks markup": (lambda m: m.update(blocks=_npy(np.array([MARKUP])), **{f"errors_{MARKUP}": m["errors_position"]}),
                      "'blocks' must be 1 to 64 distinct"),
    "blocks empty": (_put("blocks", np.array([], dtype="<U8")), "'blocks' must be 1 to 64 distinct"),
    "run_id a number": (_put("run_id", np.array(5)), "'run_id' must be one string"),
    "header claims 1e12 elements": (_raw("states", _header((10**12,)) + bytes(8)), "header claims (1000000000000,)"),
    "header claims 1e6 x 1e6": (_raw("traj_t", _header((10**6, 10**6)) + bytes(8)), "header claims (1000000, 1000000)"),
    "header claims 2**62 x 4": (_raw("states", _header((2**62, 4)) + bytes(64)), "header claims"),
    "header claims 1e12 text": (_raw("blocks", _header((10**12,), "<U8")), "header claims"),
    "header claims less than held": (_raw("durations", _header((1,)) + bytes(800)), "holds 800 bytes of data"),
    "header of version 3.0": (_raw("durations", _header((3,), version=(3, 0)) + bytes(24)), "not 1.0 or 2.0"),
    "states missing": (_remove("states"), "has no 'states' array"),
    "errors missing": (_remove("errors_velocity"), "has no 'errors_velocity' array"),
    "trajectory partial": (_remove("traj_tau"), "not the whole trajectory"),
}


@pytest.mark.parametrize("case", list(NPZ_CASES))
@pytest.mark.hostile_api
def test_an_npz_array_of_a_wrong_dtype_shape_or_size_is_refused_naming_it(saved, case):
    out, summary, members = saved
    edit, words = NPZ_CASES[case]
    edit(members)
    _write(out, summary, _zip(members))
    _refused(out, words)


@pytest.mark.hostile_api
def test_an_npz_that_is_not_a_zip_is_refused(saved):
    out, summary, _ = saved
    _write(out, summary, os.urandom(4096))
    _refused(out, "incomplete or corrupt", "BadZipFile")


def _zero_bomb(header: bytes, chunk: int, repeats: int) -> tuple[bytes, int, int]:
    """Raw deflate of ``header`` + ``chunk * repeats`` zero bytes, built without compressing them all.

    After a full flush the compressor starts afresh, so one compressed zero chunk repeats as is.

    Returns:
        The deflate stream, the CRC-32 of the data and its length [bytes].
    """
    comp = zlib.compressobj(9, zlib.DEFLATED, -15)
    head = comp.compress(header) + comp.flush(zlib.Z_FULL_FLUSH)
    zeros = bytes(chunk)
    block = comp.compress(zeros) + comp.flush(zlib.Z_FULL_FLUSH)
    crc = zlib.crc32(header)
    for _ in range(repeats):
        crc = zlib.crc32(zeros, crc)
    return head + block * repeats + comp.flush(), crc, len(header) + chunk * repeats


def _zip_with_bomb(members: dict[str, bytes], name: str, shape: tuple, chunk: int, repeats: int) -> bytes:
    """A zip of ``members`` plus one member ``name`` of zeros (``shape`` float64), written by hand."""
    header = _header(shape)
    assert len(header) + chunk * repeats == len(header) + 8 * int(np.prod(shape))
    stream, crc, size = _zero_bomb(header, chunk, repeats)
    entries = [(f"{k}.npy", zlib.compressobj(6, zlib.DEFLATED, -15), raw) for k, raw in members.items()]
    out, central = io.BytesIO(), io.BytesIO()
    items = [(fn, c.compress(raw) + c.flush(), zlib.crc32(raw), len(raw)) for fn, c, raw in entries]
    items.append((f"{name}.npy", stream, crc, size))
    for fn, data, crc_, usize in items:
        offset = out.tell()
        fname = fn.encode()
        out.write(struct.pack("<4s5H3L2H", b"PK\x03\x04", 20, 0, 8, 0, 0, crc_, len(data), usize, len(fname), 0))
        out.write(fname + data)
        central.write(struct.pack("<4s6H3L5H2L", b"PK\x01\x02", 20, 20, 0, 8, 0, 0, crc_, len(data), usize,
                                  len(fname), 0, 0, 0, 0, 0, offset) + fname)
    start = out.tell()
    out.write(central.getvalue())
    out.write(struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, len(items), len(items), len(central.getvalue()), start, 0))
    return out.getvalue()


@pytest.mark.hostile_api
def test_an_npz_that_expands_over_100_times_its_size_is_refused_before_it_expands(saved):
    """128 MiB of zeros in about 130 kB: over the 64 MiB floor and 100 times the file."""
    out, summary, members = saved
    members.pop("traj_t")
    npz = _zip_with_bomb(members, "traj_t", (16 * 1024**2,), 1 << 20, 128)
    assert len(npz) < 1_000_000
    _write(out, summary, npz)
    _refused(out, "expands to 128 MiB", "over the limit of 64 MiB")


@pytest.mark.hostile_api
def test_the_memory_budget_bounds_both_files(tmp_path, monkeypatch):
    out = _results(samples=5000).save(tmp_path / "big")
    assert Results.load(out).cycles == 3 and (out / NPZ).stat().st_size > 8 * (out / SUMMARY).stat().st_size
    monkeypatch.setenv("CYCLIC_ARM_MAX_MEMORY", str((out / SUMMARY).stat().st_size * 4 - 4))
    _refused(out, f"{SUMMARY} is ", "bytes, over the limit of",
             "(a quarter of the memory budget; set CYCLIC_ARM_MAX_MEMORY")
    monkeypatch.setenv("CYCLIC_ARM_MAX_MEMORY", str((out / NPZ).stat().st_size - 1))
    _refused(out, f"{NPZ} is ", "bytes, over the limit of", "(all of the memory budget; set CYCLIC_ARM_MAX_MEMORY")


# ---------------------------------------------------------------- what is not a regular file

#: Loads the directory argv[1] under a 3 GiB address-space limit and prints the outcome as JSON.
CHILD = """
import json, resource, sys
resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
from cyclic_arm.errors import ConfigError
from cyclic_arm.results import Results
try:
    res = Results.load(sys.argv[1])
    print(json.dumps({"loaded": res.cycles}))
except ConfigError as err:
    print(json.dumps({"error": type(err).__name__, "field": err.field, "message": err.message}))
"""


def _load_in_child(out: Path, timeout: float = 60.0) -> dict:
    """The outcome of ``Results.load(out)`` in a child process; fails (killing it) if it hangs."""
    try:
        proc = subprocess.run([sys.executable, "-c", CHILD, str(out)], capture_output=True, text=True,
                              timeout=timeout, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:  # subprocess.run has killed the child it started
        pytest.fail(f"Results.load({str(out)!r}) did not return within {timeout:g} s")
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _fifo(path: Path) -> None:
    path.unlink(missing_ok=True)
    os.mkfifo(path)


def _link(target: str):
    def plant(path: Path) -> None:
        path.unlink(missing_ok=True)
        path.symlink_to(target)
    return plant


SPECIAL_CASES = {
    "summary a FIFO": (SUMMARY, _fifo, "is a FIFO"),
    "npz a FIFO": (NPZ, _fifo, "is a FIFO"),
    "summary a link to /dev/zero": (SUMMARY, _link("/dev/zero"), "is a character device"),
    "npz a link to /dev/zero": (NPZ, _link("/dev/zero"), "is a character device"),
    "summary a link to /dev/urandom": (SUMMARY, _link("/dev/urandom"), "is a character device"),
}


@pytest.mark.parametrize("case", list(SPECIAL_CASES))
@pytest.mark.hostile_api
def test_a_fifo_or_a_device_is_refused_without_reading_it(saved, case):
    out, _, _ = saved
    name, plant, words = SPECIAL_CASES[case]
    plant(out / name)
    got = _load_in_child(out)
    assert got.get("error") == "ConfigError" and got["field"] == "results", got
    assert got["message"].endswith(f": {name} {words}, not a regular file"), got


@pytest.mark.hostile_api
def test_the_1_6_gb_npz_of_1_5_mb_is_refused_in_a_child_under_a_memory_limit(saved):
    """The size of the bomb seen in review: 1.5 MB on disk, 1.6 GB of zeros once read."""
    out, summary, members = saved
    members.pop("traj_t")
    npz = _zip_with_bomb(members, "traj_t", (200 * 1024**2,), 1 << 24, 100)
    assert len(npz) < 2_000_000
    _write(out, summary, npz)
    got = _load_in_child(out)
    assert got.get("error") == "ConfigError" and got["field"] == "results", got
    assert "expands to 1.56 GiB" in got["message"], got


@pytest.mark.hostile_api
def test_a_directory_or_a_socket_is_refused(saved):
    out, _, _ = saved
    (out / SUMMARY).unlink()
    (out / SUMMARY).mkdir()
    _refused(out, f"{SUMMARY} is a directory, not a regular file")
    (out / SUMMARY).rmdir()
    sock = socket.socket(socket.AF_UNIX)
    try:
        sock.bind(str(out / SUMMARY))
        _refused(out, f"{SUMMARY} is a socket, not a regular file")
    finally:
        sock.close()


def test_a_link_to_a_regular_file_still_loads(saved, tmp_path):
    out, _, _ = saved
    kept = tmp_path / "elsewhere.json"
    os.replace(out / SUMMARY, kept)
    (out / SUMMARY).symlink_to(kept)
    assert Results.load(out).cycles == 3


ARGUMENTS = [123, None, 1.5, b"/tmp", ["dir"], {"dir": 1}, object(), "", "a\0b"]


@pytest.mark.parametrize("arg", ARGUMENTS, ids=[type(a).__name__ + str(i) for i, a in enumerate(ARGUMENTS)])
@pytest.mark.hostile_api
def test_an_argument_that_is_not_a_path_is_a_config_error(arg):
    with pytest.raises(ConfigError) as info:
        Results.load(arg)
    assert info.value.field == "results"
    assert info.value.message.startswith("must be a directory path (str or os.PathLike), got ")


# ---------------------------------------------------------------- what still loads

def test_a_fortran_ordered_or_big_endian_array_loads_as_saved(saved):
    out, summary, members = saved
    a = np.load(io.BytesIO(members["states"]))
    members["states"] = _npy(np.asfortranarray(a))
    members["torques"] = _npy(np.load(io.BytesIO(members["torques"])).astype(">f8"))
    _write(out, summary, _zip(members))
    back = Results.load(out)
    np.testing.assert_array_equal(back.states, a)
    assert back.torques.dtype == np.dtype(">f8")


def test_a_member_load_does_not_read_is_ignored_unread(saved):
    out, summary, members = saved
    members["unknown"] = _header((10**12,))
    _write(out, summary, _zip(members))
    assert Results.load(out).cycles == 3


def test_a_loaded_pair_keeps_every_field(saved):
    out, _, _ = saved
    a, back = _results(), Results.load(out)
    assert (back.robot, back.nv, back.r, back.blocks, back.steps, back.wall_time_s) == \
        (a.robot, a.nv, a.r, a.blocks, a.steps, a.wall_time_s)
    assert back.meta == a.meta and back.limit_violation == {} and back.stop_reason is None
    for key in ("states", "targets", "torques", "controls", "true_position", "durations", "joint_points"):
        np.testing.assert_array_equal(getattr(back, key), getattr(a, key))
    np.testing.assert_array_equal(back.trajectory.q, a.trajectory.q)


# ---------------------------------------------------------------- the notebook's HTML and repr

class _Tags(HTMLParser):
    """The tags and attribute names of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: set[str] = set()
        self.attrs: set[str] = set()

    def handle_starttag(self, tag, attrs):
        self.tags.add(tag)
        self.attrs.update(name for name, _ in attrs)


#: The elements and attributes _repr_html_ writes itself.
TAGS = {"div", "p", "b", "svg", "rect", "text", "polyline", "table", "thead", "tbody", "tr", "th", "td"}
ATTRS = {"xmlns", "width", "height", "style", "x", "y", "fill", "stroke", "stroke-width", "points", "text-anchor"}

HTML_FIELDS = ["robot", "r", "steps", "wall_time_s", "stop_reason", "step", "nv", "block"]


@pytest.mark.parametrize("key", HTML_FIELDS)
@pytest.mark.hostile_api
def test_repr_html_escapes_every_value(key):
    res = _results()
    if key == "step":
        res.meta["step"] = MARKUP
    elif key == "block":
        res.blocks = (MARKUP,)
        res.errors = {MARKUP: res.errors["position"]}
    else:
        setattr(res, key, MARKUP)
    page = res._repr_html_()
    tags = _Tags()
    tags.feed(page)
    assert tags.tags <= TAGS and tags.attrs <= ATTRS, (tags.tags - TAGS, tags.attrs - ATTRS)
    assert "<img" not in page and ("&lt;img src=x onerror=&quot;alert(1)&quot;&gt;" in page) == (key != "nv")


@pytest.mark.hostile_api
def test_a_loaded_summary_with_markup_in_its_strings_is_shown_escaped(saved):
    out, summary, members = saved
    summary.update(robot=MARKUP, stop_reason="<script>alert(1)</script>", step=MARKUP)
    _write(out, summary, _zip(members))
    page = Results.load(out)._repr_html_()
    assert "<img" not in page and "<script" not in page
    assert page.count("&lt;img src=x onerror=&quot;alert(1)&quot;&gt;") == 2 and "&lt;script&gt;" in page


def test_repr_is_one_short_line():
    res = _results(cycles=40, samples=12_000)
    text = repr(res)
    assert len(text) < 300 and "\n" not in text, text
    assert text.startswith("<Results 'two_link_paper': 40 cycles of 3 points, finished; final position ")
    assert text.endswith("9000 steps in 0.50 s, trajectory of 12000 samples>")
    assert str(res) == text



@pytest.mark.parametrize("value", [None, "", "4096", "1e9", "3.5e10"])
def test_the_load_budget_is_the_run_budget(monkeypatch, value):
    from cyclic_arm.results import memory_budget
    from cyclic_arm.sim.budget import limits

    if value is None:
        monkeypatch.delenv("CYCLIC_ARM_MAX_MEMORY", raising=False)
    else:
        monkeypatch.setenv("CYCLIC_ARM_MAX_MEMORY", value)
    assert memory_budget() == limits()[0]


@pytest.mark.parametrize("value", ["lots", "-1", "0", "nan", "inf"])
@pytest.mark.hostile_api
def test_a_bad_budget_variable_is_refused_as_the_run_budget_refuses_it(monkeypatch, value, saved):
    from cyclic_arm.sim.budget import limits

    monkeypatch.setenv("CYCLIC_ARM_MAX_MEMORY", value)
    with pytest.raises(ConfigError) as run:
        limits()
    with pytest.raises(ConfigError) as load:
        Results.load(saved[0])
    assert (load.value.field, load.value.message) == (run.value.field, run.value.message) == \
        ("CYCLIC_ARM_MAX_MEMORY", run.value.message)
