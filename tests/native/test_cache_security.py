"""The native cache is trusted only when it is private to the user and each module matches its recorded hash."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import stat
import tempfile
import warnings

import pytest

from cyclic_arm.errors import NativeBuildError
from cyclic_arm.native import builder as build_mod

#: A kernel that needs only boost.python (compiles in seconds); PLANTED is what an attacker would put there.
TINY = """\
#include <boost/python.hpp>
int twice(int x) { return 2 * x; }
BOOST_PYTHON_MODULE(_tiny) { boost::python::def("twice", &twice); }
"""
PLANTED = TINY.replace("2 * x", "1000 * x")

pytestmark = pytest.mark.native


@pytest.fixture(scope="module")
def builds(tmp_path_factory):
    """The tiny kernel and a planted variant, each compiled once for the module: (source, module, planted module).

    The cache key holds the source's path, so the tests below reuse that source.
    """
    base = tmp_path_factory.mktemp("tiny-builds")
    out = []
    for i, text in enumerate((TINY, PLANTED)):
        src = base / f"src{i}" / "tiny.cpp"
        src.parent.mkdir()
        src.write_text(text)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out.append((src, build_mod.build(src, root=base / f"cache{i}")))
    return out[0][0], out[0][1], out[1][1]


@pytest.fixture
def cache(tmp_path, builds, monkeypatch):
    """A cache in tmp_path holding a copy of the good build, laid out as build() would find it.

    Returns (source, root, module path); fresh private directories go under tmp_path/tmp.
    """
    monkeypatch.setenv("CYCLIC_ARM_CACHE", str(tmp_path / "cache"))
    fresh = tmp_path / "tmp"
    fresh.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(fresh))
    src, good, _ = builds
    root = tmp_path / "cache"
    folder = root / "native" / good.parent.name  # the key does not depend on where the source lives
    shutil.copytree(good.parent, folder, symlinks=True)
    for d in (root, root / "native", folder):
        os.chmod(d, 0o700)
    assert build_mod.build(src) == folder / good.name  # trusted as it is
    return src, root, folder / good.name


def _twice(path):
    return build_mod.load_module(path, "_tiny").twice(21)


def test_a_module_and_its_cache_are_private_and_recorded(tmp_path, builds):
    good = builds[1]
    chain = [good.parent, good.parent.parent, good.parent.parent.parent]
    for d in chain:
        assert stat.S_IMODE(os.stat(d).st_mode) == 0o700, d
    manifest = json.loads((good.parent / "manifest.json").read_text())
    assert manifest["module"] == good.name
    assert manifest["sha256"] == hashlib.sha256(good.read_bytes()).hexdigest()


@pytest.mark.hostile_api
def test_a_world_writable_cache_directory_is_not_imported_from(cache, builds, tmp_path):
    src, _root, module = cache
    # someone who may write there plants another module, with a manifest that matches it
    shutil.copyfile(builds[2], module)
    shutil.copyfile(builds[2].parent / "manifest.json", module.parent / "manifest.json")
    os.chmod(module.parent, 0o777)
    with pytest.raises(NativeBuildError, match="writable by group or others"):
        build_mod.load_module(module, "_tiny")
    with pytest.warns(RuntimeWarning, match="writable by group or others") as caught:
        path = build_mod.build(src)
    assert len(caught) == 1 and str(caught[0].message).count("\n") == 0
    assert path != module and path.is_relative_to(tmp_path / "tmp")
    assert stat.S_IMODE(os.stat(path.parent).st_mode) == 0o700
    assert _twice(path) == 42


@pytest.mark.parametrize("where", ["root", "native"])
def test_a_writable_directory_higher_in_the_chain_is_not_trusted(cache, where):
    src, root, module = cache
    os.chmod(root if where == "root" else root / "native", 0o757)
    with pytest.warns(RuntimeWarning, match="writable by group or others"):
        path = build_mod.build(src)
    assert path != module


@pytest.mark.hostile_api
def test_a_module_replaced_after_the_build_is_not_imported(cache, builds):
    src, _root, module = cache
    shutil.copyfile(builds[2], module)  # the bytes change, the manifest does not
    with pytest.raises(NativeBuildError, match="SHA-256"):
        build_mod.load_module(module, "_tiny")
    with pytest.warns(RuntimeWarning, match="SHA-256") as caught:
        path = build_mod.build(src)
    assert len(caught) == 1 and str(caught[0].message).count("\n") == 0
    assert _twice(path) == 42
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert build_mod.build(src) == path  # the rebuilt module is trusted again


@pytest.mark.hostile_api
def test_a_module_without_a_manifest_is_not_imported(cache):
    src, _root, module = cache
    (module.parent / "manifest.json").unlink()
    with pytest.raises(NativeBuildError, match="manifest"):
        build_mod.load_module(module, "_tiny")
    with pytest.warns(RuntimeWarning, match="manifest"):
        path = build_mod.build(src)
    assert _twice(path) == 42


@pytest.mark.hostile_api
def test_a_directory_of_another_user_is_not_trusted(cache):
    src, _root, module = cache
    if os.getuid() != 0:
        pytest.skip("changing a directory's owner needs root")
    os.chown(module.parent, 65534, 65534)
    with pytest.raises(NativeBuildError, match="owned by uid 65534"):
        build_mod.load_module(module, "_tiny")
    with pytest.warns(RuntimeWarning, match="owned by uid 65534"):
        path = build_mod.build(src)
    assert path != module and _twice(path) == 42


@pytest.mark.hostile_api
def test_a_symlinked_module_folder_is_not_trusted(cache, tmp_path):
    src, _root, module = cache
    moved = tmp_path / "moved"
    os.replace(module.parent, moved)
    module.parent.symlink_to(moved, target_is_directory=True)
    with pytest.raises(NativeBuildError, match=r"symbolic link|not a directory"):
        build_mod.load_module(module, "_tiny")
    with pytest.warns(RuntimeWarning):
        path = build_mod.build(src)
    assert path != module


@pytest.mark.hostile_api
def test_a_fake_module_with_a_wrong_hash_is_refused_before_import(tmp_path):
    folder = tmp_path / "native" / "fake"
    folder.mkdir(parents=True, mode=0o700)
    fake = folder / "_fake.so"
    fake.write_bytes(b"\x7fELF pretend")
    os.chmod(fake, 0o700)
    (folder / "manifest.json").write_text(json.dumps({"module": fake.name, "sha256": "0" * 64}))
    with pytest.raises(NativeBuildError, match="SHA-256"):
        build_mod.load_module(fake, "_fake")
