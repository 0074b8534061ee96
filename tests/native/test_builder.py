"""Building and loading compiled kernels: the toolchain, the cache, failures and concurrency."""

import subprocess
import sys
import threading
from pathlib import Path

import pytest

from cyclic_arm import native
from cyclic_arm.errors import CyclicArmError, NativeBuildError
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
def counted(monkeypatch):
    """Count the compiler runs of build()."""
    calls = []
    real = subprocess.run

    def run(cmd, **kwargs):
        calls.append(cmd)
        return real(cmd, **kwargs)

    monkeypatch.setattr(build_mod.subprocess, "run", run)
    return calls


def test_toolchain_points_at_the_installed_pinocchio_eigen_and_python():
    tools = native.toolchain()
    headers = [Path("pinocchio/multibody.hpp"), Path("Eigen/Core"), Path("Python.h")]
    for header in headers:
        assert any((d / header).is_file() for d in tools.include_dirs), header
    assert (tools.library_dir / "libpinocchio_default.so").exists()
    # the definitions come from Pinocchio's CMake export, not from the fallback list
    exported = build_mod.cmake_defines(tools.library_dir.parent)
    assert exported is not None and "BOOST_MPL_LIMIT_LIST_SIZE=30" in exported
    assert tools.defines[: len(exported)] == exported
    assert build_mod.eigen_version(tools.include_dirs[1])[:2] == build_mod.EIGEN_VERSION
    assert "libpinocchio_default.so" in tools.fingerprint


def fake_prefix(root, *, targets=None, eigen=None):
    if targets is not None:
        cmake = root / "lib" / "cmake" / "pinocchio"
        cmake.mkdir(parents=True)
        (cmake / "pinocchioTargets.cmake").write_text(targets)
    if eigen is not None:
        core = root / "include" / "eigen3" / "Eigen"
        (core / "src" / "Core" / "util").mkdir(parents=True)
        (core / "Core").write_text("")
        macros = "".join(f"#define EIGEN_{name}_VERSION {value}\n"
                         for name, value in zip(("WORLD", "MAJOR", "MINOR"), eigen, strict=True))
        (core / "src" / "Core" / "util" / "Macros.h").write_text(macros)
    return root


def test_cmake_defines_are_read_from_the_headers_target(tmp_path):
    text = """set_target_properties(pinocchio::pinocchio_headers PROPERTIES
  INTERFACE_COMPILE_DEFINITIONS "FOO=1;BAR"
  INTERFACE_INCLUDE_DIRECTORIES "${_IMPORT_PREFIX}/include"
)
set_target_properties(pinocchio::pinocchio_default PROPERTIES
  INTERFACE_COMPILE_DEFINITIONS "OTHER"
)"""
    assert build_mod.cmake_defines(fake_prefix(tmp_path / "a", targets=text)) == ("FOO=1", "BAR")
    assert build_mod.cmake_defines(fake_prefix(tmp_path / "b", targets="nothing here")) is None
    assert build_mod.cmake_defines(tmp_path / "c") is None


def test_an_eigen_other_than_the_wheels_is_refused(tmp_path):
    prefix = fake_prefix(tmp_path, eigen=(5, 0, 0))
    assert build_mod.eigen_version(prefix / "include" / "eigen3") == (5, 0, 0)
    with pytest.raises(NativeBuildError, match=r"Eigen 5\.0\.0 under .*built with 3\.4"):
        build_mod._eigen_include(prefix)


def test_an_unwritable_cache_is_a_build_error(tiny, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(NativeBuildError, match=r"cannot build into .*CYCLIC_ARM_CACHE"):
        native.build(tiny, root=blocker)


def test_a_kernel_is_compiled_once_and_then_loaded_from_the_cache(tiny, tmp_path, counted):
    path = native.build(tiny, root=tmp_path / "cache")
    assert len(counted) == 1 and path.is_file()
    assert path.parent.parent == tmp_path / "cache" / "native"
    assert native.build(tiny, root=tmp_path / "cache") == path
    assert len(counted) == 1  # the second call found the module
    module = build_mod.load_module(path, "_tiny")
    assert module.twice(21) == 42
    assert not [p for p in path.parent.iterdir() if p.name.startswith(".tiny-")]  # no temporary left


def test_a_changed_source_builds_a_new_module(tiny, tmp_path, counted):
    first = native.build(tiny, root=tmp_path)
    tiny.write_text(TINY.replace("2 * x", "3 * x"))
    second = native.build(tiny, root=tmp_path)
    assert second != first and len(counted) == 2
    assert build_mod.load_module(second, "_tiny").twice(2) == 6


def test_concurrent_builds_compile_once(tiny, tmp_path, counted):
    paths, errors = [], []

    def go():
        try:
            paths.append(native.build(tiny, root=tmp_path))
        except Exception as err:
            errors.append(err)

    threads = [threading.Thread(target=go) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(set(paths)) == 1 and len(paths) == 3
    assert len(counted) == 1


def test_concurrent_processes_compile_once(tiny, tmp_path):
    code = ("import logging, sys; from pathlib import Path; logging.basicConfig(level=logging.WARNING); "
            "from cyclic_arm.native import build; print(build(Path(sys.argv[1]), root=Path(sys.argv[2])))")
    procs = [subprocess.Popen([sys.executable, "-c", code, str(tiny), str(tmp_path)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert len({out.strip() for out, _ in outs}) == 1
    assert sum("compiling the native kernel" in err for _, err in outs) == 1


def test_a_compiler_error_is_reported_with_its_output(tiny, tmp_path):
    tiny.write_text(TINY.replace("return 2 * x;", "return 2 * undefined_name;"))
    with pytest.raises(NativeBuildError, match=r"compiling tiny\.cpp failed") as info:
        native.build(tiny, root=tmp_path)
    assert "undefined_name" in str(info.value) and info.value.field == "native"
    assert isinstance(info.value, CyclicArmError)
    folder = next((tmp_path / "native").iterdir())
    assert [p.name for p in folder.iterdir()] == [".lock"]  # neither a module nor a temporary left


def test_a_missing_compiler_is_named(monkeypatch):
    monkeypatch.setenv("CXX", "/nonexistent/c++")
    native.toolchain.cache_clear()
    try:
        with pytest.raises(NativeBuildError, match="no C\\+\\+ compiler '/nonexistent/c\\+\\+'"):
            native.toolchain()
    finally:
        monkeypatch.undo()
        native.toolchain.cache_clear()
    assert native.toolchain().compiler  # restored


@pytest.mark.hostile_api
def test_a_corrupt_module_is_refused(tmp_path):
    bogus = tmp_path / "_tiny.so"
    bogus.write_bytes(b"not an ELF file")
    with pytest.raises(NativeBuildError, match="delete it to rebuild"):
        build_mod.load_module(bogus, "_tiny")


def test_cache_root_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("CYCLIC_ARM_CACHE", str(tmp_path / "c"))
    assert native.cache_root() == tmp_path / "c"
    monkeypatch.delenv("CYCLIC_ARM_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert native.cache_root() == tmp_path / "x" / "cyclic_arm"


@pytest.mark.parametrize(("value", "on"), [(None, True), ("1", True), ("0", False), ("off", False), ("No", False)])
def test_enabled_reads_cyclic_arm_native(monkeypatch, value, on):
    if value is None:
        monkeypatch.delenv("CYCLIC_ARM_NATIVE", raising=False)
    else:
        monkeypatch.setenv("CYCLIC_ARM_NATIVE", value)
    assert native.enabled() is on


@pytest.mark.hostile_api
def test_unknown_kernel_is_refused():
    with pytest.raises(NativeBuildError, match="unknown kernel 'nope'; valid: steps"):
        native.kernel("nope")
