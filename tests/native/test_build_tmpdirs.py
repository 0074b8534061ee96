"""Private build directories in the temporary folder do not outlive their build.

When the cache is not private, a kernel is built into a fresh directory under ``$TMPDIR``.
A failed build removes it at once, a successful one when the process exits, and the
directories that killed processes left behind are removed by the next build (ours, old and
unlocked only). Temporaries that a killed build left in a cache folder go with the next
compile there.
"""

import fcntl
import os
import subprocess
import sys
import sysconfig
import tempfile
import textwrap
import time
import warnings

import pytest

from cyclic_arm import native
from cyclic_arm.errors import NativeBuildError
from cyclic_arm.native import builder as build_mod

#: A kernel that needs only boost.python: compiles in seconds.
TINY = """\
#include <boost/python.hpp>
int twice(int x) { return 2 * x; }
BOOST_PYTHON_MODULE(_tiny) { boost::python::def("twice", &twice); }
"""

pytestmark = pytest.mark.native


@pytest.fixture
def tiny(tmp_path):
    src = tmp_path / "src" / "tiny.cpp"
    src.parent.mkdir()
    src.write_text(TINY)
    return src


@pytest.fixture
def tmpdir_(tmp_path, monkeypatch):
    """An empty folder that tempfile (and so the builder's fresh directories) uses in this test."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


@pytest.fixture
def failing_cxx(tmp_path, monkeypatch):
    """$CXX set to a compiler that reports a version but fails every compile, as a broken toolchain does."""
    fake = tmp_path / "bad-c++"
    fake.write_text(
        '#!/bin/sh\nif [ "$1" = "--version" ]; then echo "bad-c++ 1.0"; exit 0; fi\n'
        'echo "bad-c++: internal compiler error" >&2\nexit 1\n'
    )
    fake.chmod(0o755)
    monkeypatch.setenv("CXX", str(fake))
    native.toolchain.cache_clear()  # the toolchain reads $CXX once per process
    yield fake
    monkeypatch.undo()
    native.toolchain.cache_clear()


def _public_cache(tmp_path):
    """A cache root others may write to: the builder must not use it and builds into $TMPDIR."""
    root = tmp_path / "shared-cache"
    root.mkdir()
    os.chmod(root, 0o777)
    return root


def test_a_failed_build_in_a_fresh_directory_leaves_nothing(tiny, tmp_path, tmpdir_, failing_cxx):
    with (
        pytest.warns(RuntimeWarning, match="building into the private directory"),
        pytest.raises(NativeBuildError, match="internal compiler error"),
    ):
        native.build(tiny, root=_public_cache(tmp_path))
    assert list(tmpdir_.iterdir()) == []


def test_a_module_built_in_a_fresh_directory_is_removed_when_the_process_exits(tiny, tmp_path, tmpdir_):
    code = textwrap.dedent("""
        import sys, warnings
        from pathlib import Path
        from cyclic_arm.native.builder import build, load_module
        warnings.simplefilter("ignore")
        path = build(Path(sys.argv[1]), root=Path(sys.argv[2]))
        print(path, load_module(path, "_tiny").twice(21))
    """)
    env = {**os.environ, "TMPDIR": str(tmpdir_)}
    done = subprocess.run(
        [sys.executable, "-c", code, str(tiny), str(_public_cache(tmp_path))],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    path, answer = done.stdout.split()
    assert answer == "42" and path.startswith(str(tmpdir_))  # it was built there, and loaded
    assert list(tmpdir_.iterdir()) == []


def _left_by_a_killed_build(tmpdir_, name, *, age_s):
    """A fresh build directory as a killed build leaves it: 0700, a lock and a partial module."""
    folder = tmpdir_ / name
    folder.mkdir(mode=0o700)
    (folder / ".lock").write_text("")
    (folder / ".tiny-abc.so").write_bytes(b"partial")
    then = time.time() - age_s
    os.utime(folder, (then, then))
    return folder


def test_stale_fresh_directories_are_removed_by_the_next_build(tiny, tmp_path, tmpdir_, failing_cxx):
    old = 2 * build_mod.STALE_AFTER
    stale = _left_by_a_killed_build(tmpdir_, "cyclic_arm-tiny-killed", age_s=old)
    young = _left_by_a_killed_build(tmpdir_, "cyclic_arm-tiny-running", age_s=10)  # may be a live build
    locked = _left_by_a_killed_build(tmpdir_, "cyclic_arm-steps-locked", age_s=old)
    foreign = None
    if os.getuid() == 0:  # only root can give a directory to another user
        foreign = _left_by_a_killed_build(tmpdir_, "cyclic_arm-tiny-foreign", age_s=old)
        os.chown(foreign, 65534, 65534)
    other = _left_by_a_killed_build(tmpdir_, "something-else", age_s=old)  # not ours by name
    target = tmp_path / "elsewhere"
    target.mkdir()
    link = tmpdir_ / "cyclic_arm-tiny-link"
    link.symlink_to(target)
    with open(locked / ".lock") as held:
        fcntl.flock(held, fcntl.LOCK_EX)  # a build still running there
        with pytest.raises(NativeBuildError):
            native.build(tiny, root=tmp_path / "cache")
    assert not stale.exists()
    assert young.is_dir() and locked.is_dir() and other.is_dir() and link.is_symlink() and target.is_dir()
    assert foreign is None or foreign.is_dir()


def test_temporaries_of_a_killed_build_in_the_cache_go_with_the_next_compile(tiny, tmp_path):
    root = tmp_path / "cache"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        module = native.build(tiny, root=root)
    folder = module.parent
    for leftover in (f".tiny-x1y2{sysconfig.get_config_var('EXT_SUFFIX')}", ".manifest-q9.tmp"):
        (folder / leftover).write_bytes(b"partial")
    module.unlink()  # so that the next build compiles
    assert native.build(tiny, root=root) == module
    assert sorted(p.name for p in folder.iterdir()) == [".lock", module.name, build_mod.MANIFEST]
