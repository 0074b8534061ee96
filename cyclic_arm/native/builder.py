"""Compile a kernel of :mod:`cyclic_arm.native` against the installed Pinocchio, once, and load it.

The ``pin`` wheel ships Pinocchio's headers, ``libpinocchio_default`` (the algorithms
instantiated for ``double``) and boost.python under its ``cmeel.prefix``; ``cmeel-eigen`` adds
Eigen's headers. A kernel is compiled with the system C++ compiler against exactly those, so
that its ``pinocchio::Model`` is the one the Python bindings hold, and the module goes into a
cache directory named after a hash of the source, the command and the Pinocchio version: a
change in any of them builds a new module, and an unchanged one is loaded without compiling.
A kernel may be several translation units (``name.cpp`` and ``name.*.cpp``, with its headers
``name.*.hpp``): they are compiled in parallel, one per CPU, and linked (:func:`units`).

Builds write to a temporary file and rename it into place under a file lock, so concurrent
processes (e.g. the workers of a sweep) build once and never load a half-written module.

Trust: a module is imported, and so runs as the user, only from a directory chain (the cache
root down to the module's folder) that the user owns and that group and others cannot write;
the cache directories are created 0700. Each build records the module's SHA-256 in
``manifest.json`` beside it (written atomically), checked right before the import. A cache that
fails a check is not used: a one-line ``RuntimeWarning`` says why, and the module is rebuilt in
place (the chain is private but the module or its manifest is not as built) or into a fresh
private temporary directory (the chain itself is not private). Such a directory serves one
process: it is removed when the build fails, and when the process exits after a successful one
(the loaded module stays mapped); those that killed processes left behind are removed by the next
build (see :func:`remove_stale_builds`).

ABI: Pinocchio's ``Model`` and ``Data`` must have the same layout on both sides. The kernel is
compiled with the definitions of Pinocchio's CMake export, Eigen 3.4 (the ``pin`` wheels'),
and Eigen's static alignment pinned to 16 bytes (the wheels' x86-64/aarch64 baseline), so
that architecture flags in ``$CXX`` cannot change it. The cache key also holds the compiler's
version and the identity (path, size, mtime) of the linked libraries and Eigen's headers.
"""

from __future__ import annotations

import atexit
import contextlib
import fcntl
import functools
import hashlib
import importlib.util
import json
import logging
import os
import re
import shlex
import shutil
import site
import stat
import subprocess
import sys
import sysconfig
import tempfile
import threading
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TextIO

import pinocchio as pin

from ..errors import NativeBuildError

__all__ = ["Toolchain", "build", "cache_root", "cached", "load_module", "remove_stale_builds", "toolchain", "units"]

_log = logging.getLogger(__name__)

#: Pinocchio's interface definitions when its CMake export cannot be read (those of pin 3 and 4).
_DEFAULT_DEFINES = (
    "BOOST_MPL_LIMIT_LIST_SIZE=30",
    "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12",
)
#: Definitions added to Pinocchio's: use libpinocchio_default's instantiations; fix Eigen's alignment.
_OWN_DEFINES = ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", "EIGEN_MAX_STATIC_ALIGN_BYTES=16")
#: The Eigen version (world, major) the pin wheels are built with.
EIGEN_VERSION = (3, 4)
#: Longest compile allowed [s] (the lock is held meanwhile).
COMPILE_TIMEOUT = 1800.0
#: What a first build of ``steps.cpp`` costs, in the build's first line (benchmarks/compile_time.py).
ESTIMATE = "under a minute"
#: Seconds between the "still compiling" lines on stderr during a build [s].
PROGRESS_EVERY = 10.0
#: The file beside a module that records its SHA-256.
MANIFEST = "manifest.json"
#: How the private build directories in the temporary folder are named: ``<prefix><kernel>-<random>``.
FRESH_PREFIX = "cyclic_arm-"
#: Age after which such a directory that no build has locked was left by a killed process [s]: a build
#: holds its folder's lock for at most COMPILE_TIMEOUT, and a live process has long loaded its module.
STALE_AFTER = 2 * COMPILE_TIMEOUT


@dataclass(frozen=True)
class Toolchain:
    """How kernels are compiled: the compiler and where Pinocchio, Eigen and Python live.

    Attributes:
        compiler: the C++ compiler command (``$CXX``, else ``c++``).
        include_dirs: Pinocchio's and boost's prefix, Eigen's headers, Python's headers.
        library_dir: the prefix's ``lib`` (libpinocchio_default, boost.python), also the rpath.
        libraries: the libraries linked.
        defines: the preprocessor definitions of ``pinocchio::pinocchio_headers`` in
            Pinocchio's CMake export, plus ``_OWN_DEFINES``.
        pinocchio_version: ``pinocchio.__version__``.
        fingerprint: the compiler's version and the identity of the libraries and headers
            used, for the cache key.
    """

    compiler: tuple[str, ...]
    include_dirs: tuple[Path, ...]
    library_dir: Path
    libraries: tuple[str, ...]
    defines: tuple[str, ...]
    pinocchio_version: str
    fingerprint: str

    def command(self, source: Path, output: Path) -> list[str]:
        """The compile-and-link command building ``source`` into the extension module ``output``."""
        return [*self.compile_command(source, output, link=True), *self._link_flags()]

    def compile_command(self, unit: Path, output: Path, *, link: bool = False) -> list[str]:
        """The command compiling the translation unit ``unit`` into the object file ``output``.

        The folder of ``unit`` is on the include path (a kernel's own headers sit beside it).
        With ``link``, the command makes the shared module instead (:meth:`command`).
        """
        return [
            *self.compiler,
            "-std=c++17",
            "-O2",
            "-DNDEBUG",
            "-fPIC",
            "-shared" if link else "-c",
            "-Wno-deprecated-declarations",
            *(f"-D{d}" for d in self.defines),
            *(f"-I{d}" for d in self.include_dirs),
            *([] if link else [f"-I{unit.parent}"]),
            str(unit),
            "-o",
            str(output),
        ]

    def link_command(self, objects: list[Path], output: Path) -> list[str]:
        """The command linking ``objects`` into the extension module ``output``."""
        return [*self.compiler, "-shared", *map(str, objects), "-o", str(output), *self._link_flags()]

    def _link_flags(self) -> list[str]:
        return [
            f"-L{self.library_dir}",
            f"-Wl,-rpath,{self.library_dir}",
            *(f"-l{lib}" for lib in self.libraries),
        ]


def _pinocchio_prefix() -> Path:
    """The install prefix of the imported Pinocchio (``…/cmeel.prefix`` for the ``pin`` wheel)."""
    for parent in Path(pin.__file__).resolve().parents:
        if (parent / "include" / "pinocchio").is_dir() and (parent / "lib").is_dir():
            return parent
    raise NativeBuildError(
        f"Pinocchio's C++ headers were not found above {pin.__file__}; the native step needs "
        "the `pin` wheel (or a Pinocchio install with headers)",
        field="native",
    )


def eigen_version(include: Path) -> tuple[int, int, int]:
    """(world, major, minor) of the Eigen headers under ``include`` (from ``Eigen/src/Core/util/Macros.h``)."""
    text = (include / "Eigen" / "src" / "Core" / "util" / "Macros.h").read_text()
    parts = [re.search(rf"#define EIGEN_{name}_VERSION (\d+)", text) for name in ("WORLD", "MAJOR", "MINOR")]
    if not all(parts):
        raise NativeBuildError(f"cannot read Eigen's version under {include}", field="native")
    return tuple(int(m.group(1)) for m in parts)  # type: ignore[union-attr, return-value]


def _eigen_include(prefix: Path) -> Path:
    """The ``cmeel-eigen`` wheel's Eigen headers (3.4, as the ``pin`` wheels'); the system's are not used."""
    sites = [*site.getsitepackages(), site.getusersitepackages()]
    for path in [prefix / "include" / "eigen3", *(Path(s) / "cmeel.prefix" / "include" / "eigen3" for s in sites)]:
        if (path / "Eigen" / "Core").is_file():
            found = eigen_version(path)
            if found[:2] != EIGEN_VERSION:
                have, want = ".".join(map(str, found)), ".".join(map(str, EIGEN_VERSION))
                raise NativeBuildError(
                    f"Eigen {have} under {path}, but Pinocchio's wheel is built with {want}: "
                    "`pip install 'cmeel-eigen>=3.4,<3.5'`",
                    field="native",
                )
            return path
    raise NativeBuildError(
        "Eigen's headers were not found; install them with `pip install 'cmeel-eigen>=3.4,<3.5'`", field="native"
    )


def cmake_defines(prefix: Path) -> tuple[str, ...] | None:
    """The INTERFACE_COMPILE_DEFINITIONS of ``pinocchio::pinocchio_headers`` in Pinocchio's CMake export, if found."""
    targets = prefix / "lib" / "cmake" / "pinocchio" / "pinocchioTargets.cmake"
    if not targets.is_file():
        return None
    found = re.search(
        r"pinocchio::pinocchio_headers PROPERTIES\s+INTERFACE_COMPILE_DEFINITIONS \"([^\"]*)\"", targets.read_text()
    )
    return tuple(found.group(1).split(";")) if found else None


def _identity(path: Path) -> str:
    """``realpath:size:mtime_ns`` of a file: changes when a package upgrade replaces it."""
    real = path.resolve()
    st = real.stat()
    return f"{real}:{st.st_size}:{st.st_mtime_ns}"


def _compiler_version(compiler: tuple[str, ...]) -> str:
    try:
        done = subprocess.run([*compiler, "--version"], capture_output=True, text=True, timeout=60, check=False)
    except (OSError, subprocess.TimeoutExpired) as err:
        raise NativeBuildError(f"cannot run the C++ compiler {' '.join(compiler)!r}: {err}", field="native") from err
    if done.returncode != 0:
        raise NativeBuildError(f"`{' '.join(compiler)} --version` failed: {done.stderr.strip()[:200]}", field="native")
    return done.stdout.strip().splitlines()[0] if done.stdout.strip() else ""


@functools.cache
def toolchain() -> Toolchain:
    """The toolchain for this interpreter and Pinocchio; raises :class:`~cyclic_arm.errors.NativeBuildError`."""
    compiler = tuple(shlex.split(os.environ.get("CXX", "c++")))
    if not compiler or shutil.which(compiler[0]) is None:
        raise NativeBuildError(
            f"no C++ compiler {compiler[0] if compiler else ''!r} on PATH (set CXX, or install g++)", field="native"
        )
    prefix = _pinocchio_prefix()
    libdir = prefix / "lib"
    libraries = ("pinocchio_default", f"boost_python{sys.version_info.major}{sys.version_info.minor}")
    for lib in libraries:
        if not (libdir / f"lib{lib}.so").exists():
            raise NativeBuildError(f"lib{lib}.so is not in {libdir}", field="native")
    python_include = Path(sysconfig.get_paths()["include"])
    if not (python_include / "Python.h").is_file():
        raise NativeBuildError(
            f"Python's headers are not in {python_include} (install the python3-dev package)", field="native"
        )
    eigen = _eigen_include(prefix)
    fingerprint = "\0".join(
        [
            _compiler_version(compiler),
            *(_identity(libdir / f"lib{lib}.so") for lib in libraries),
            _identity(eigen / "Eigen" / "src" / "Core" / "util" / "Macros.h"),
        ]
    )
    return Toolchain(
        compiler=compiler,
        include_dirs=(prefix / "include", eigen, python_include),
        library_dir=libdir,
        libraries=libraries,
        defines=(*(cmake_defines(prefix) or _DEFAULT_DEFINES), *_OWN_DEFINES),
        pinocchio_version=pin.__version__,
        fingerprint=fingerprint,
    )


def cache_root() -> Path:
    """The cache directory: ``$CYCLIC_ARM_CACHE``, else ``$XDG_CACHE_HOME/cyclic_arm``, else ``~/.cache/cyclic_arm``.

    Kernels are built under its ``native/`` subdirectory.
    """
    if os.environ.get("CYCLIC_ARM_CACHE"):
        return Path(os.environ["CYCLIC_ARM_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "cyclic_arm"


def _untrusted_dir(path: Path, *, follow: bool = False) -> str | None:
    """Why the directory ``path`` may not hold code we import, or None when it may.

    It must be a directory (not a symbolic link, unless ``follow``: the cache root may be one),
    owned by the current user and not writable by group or others.
    """
    st = os.stat(path) if follow else os.lstat(path)
    if stat.S_ISLNK(st.st_mode):
        return f"{path} is a symbolic link"
    if not stat.S_ISDIR(st.st_mode):
        return f"{path} is not a directory"
    return _not_private(path, st)


def _not_private(path: Path, st: os.stat_result) -> str | None:
    """Why ``path`` (with its stat ``st``) is not ours alone: another owner, or writable by group or others."""
    if st.st_uid != os.getuid():
        return f"{path} is owned by uid {st.st_uid}, not by you (uid {os.getuid()})"
    if st.st_mode & 0o022:
        return f"{path} is writable by group or others (mode {stat.S_IMODE(st.st_mode):04o})"
    return None


def _untrusted_file(path: Path) -> str | None:
    """Why the file ``path`` may not be read as ours, or None: a regular file we own that only we may write."""
    st = os.lstat(path)
    if not stat.S_ISREG(st.st_mode):
        return f"{path} is not a regular file"
    return _not_private(path, st)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _untrusted_module(module: Path) -> str | None:
    """Why ``module`` may not be imported, or None: its folder, itself and its manifest are checked.

    The folder and both files must be the user's and not writable by group or others, and the
    manifest must name the module and hold the SHA-256 of its bytes.
    """
    try:
        why = _untrusted_dir(module.parent) or _untrusted_file(module)
        if why:
            return why
        manifest = module.parent / MANIFEST
        if not os.path.lexists(manifest):
            return f"{module} has no {MANIFEST} recording its SHA-256"
        why = _untrusted_file(manifest)
        if why:
            return why
        record = json.loads(manifest.read_text())
        if not isinstance(record, dict) or record.get("module") != module.name:
            return f"{manifest} does not describe {module.name}"
        if record.get("sha256") != _sha256(module):
            return f"the SHA-256 of {module} differs from the one recorded when it was built"
    except (OSError, ValueError) as err:
        return f"cannot check {module}: {err}"
    return None


def _private_chain(root: Path, folder: Path) -> str | None:
    """Create the missing directories from ``root`` down to ``folder`` (0700) and check each of them.

    Returns:
        why the chain may not hold code we import, or None.
    """
    root.parent.mkdir(parents=True, exist_ok=True)
    chain = [root, *reversed(folder.relative_to(root).parents[:-1]), folder.relative_to(root)]
    for i, part in enumerate(chain):
        path = part if i == 0 else root / part
        try:
            path.mkdir(mode=0o700)
            os.chmod(path, 0o700)  # the umask may have kept bits from mkdir's mode; set exactly
        except FileExistsError:
            if i == 0 and not path.is_dir():  # an unusable root: a build error, not a trust question
                raise NotADirectoryError(20, "not a directory", str(path)) from None
        why = _untrusted_dir(path, follow=i == 0)
        if why:
            return why
    return None


def build(
    source: Path,
    *,
    root: Path | None = None,
    tools: Toolchain | None = None,
    cancel: threading.Event | None = None,
    progress: bool = True,
) -> Path:
    """The extension module built from ``source`` (``name.cpp`` defining module ``_name``), compiling it if needed.

    A cached module is returned only when its directory chain is private to the user and its
    SHA-256 matches its manifest; otherwise a one-line ``RuntimeWarning`` gives the reason and
    the module is rebuilt (in place, or in a fresh private temporary directory when the chain
    itself is not private).

    Args:
        source: the kernel's C++ file.
        root: the cache directory (default :func:`cache_root`).
        tools: the toolchain (default :func:`toolchain`).
        cancel: an event that stops the compilers when set (a background build, at exit).
        progress: print the "still compiling" lines (not for a background build).

    Returns:
        the path of the module, ``root/native/<name>-<hash>/_<name><EXT_SUFFIX>`` (or the same
        file name in a fresh private directory under ``$TMPDIR``, removed when this process
        exits: load it before then).

    Raises:
        NativeBuildError: no toolchain, the compiler failed or timed out (the message ends with
            its output), or the cache directory cannot be written.
    """
    tools = tools or toolchain()
    remove_stale_builds()
    name = source.stem
    base = root or cache_root()
    folder, module = _location(source, base, tools)
    fresh: Path | None = None
    try:
        why = _private_chain(base, folder)
        if why is None and os.path.lexists(module):
            bad = _untrusted_module(module)
            if bad is None:
                return module
            warnings.warn(f"not loading the cached native module: {bad}; rebuilding it", RuntimeWarning, stacklevel=2)
        elif why is not None:
            fresh = Path(tempfile.mkdtemp(prefix=f"{FRESH_PREFIX}{name}-"))  # 0700, a new name: ours alone
            warnings.warn(
                f"not using the native cache: {why}; building into the private directory {fresh}",
                RuntimeWarning,
                stacklevel=2,
            )
            folder, module = fresh, fresh / module.name
        try:
            _compile(tools, source, folder, module, cancel=cancel, progress=progress)
        except BaseException:
            if fresh is not None:  # nothing in it is of use to anyone
                shutil.rmtree(fresh, ignore_errors=True)
            raise
        if fresh is not None:  # no other process ever looks there; ours keeps the module mapped once loaded
            atexit.register(shutil.rmtree, fresh, ignore_errors=True)
    except OSError as err:
        raise NativeBuildError(
            f"cannot build into {folder}: {err} (set CYCLIC_ARM_CACHE to a writable directory)", field="native"
        ) from err
    return module


def units(source: Path) -> tuple[Path, ...]:
    """The translation units of the kernel ``source``: ``name.cpp``, then every ``name.*.cpp`` beside it.

    They are compiled in parallel and linked into one module; the kernel's own headers
    (``name.*.hpp`` beside it) are part of its cache key.
    """
    return (source, *sorted(source.parent.glob(f"{source.stem}.*.cpp")))


def _location(source: Path, base: Path, tools: Toolchain) -> tuple[Path, Path]:
    """(folder, module) of the kernel ``source`` in the cache ``base``.

    The folder is named after a hash of the sources, the commands, Pinocchio's version, the
    toolchain's fingerprint and Python's version.
    """
    name = source.stem
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    output = Path(f"_{name}{suffix}")
    parts = units(source)
    if len(parts) == 1:  # the key of a one-file kernel is the one it always had
        texts, probe = [source.read_text()], tools.command(source, output)
    else:
        headers = sorted(source.parent.glob(f"{name}.*.hpp"))
        texts = [p.read_text() for p in (*parts, *headers)]
        probe = [
            *(a for u in parts for a in tools.compile_command(u, Path(f"{u.name}.o"))),
            *tools.link_command([Path(f"{u.name}.o") for u in parts], output),
        ]
    key = hashlib.sha256("\0".join([*texts, *probe, tools.pinocchio_version, tools.fingerprint, sys.version]).encode())
    folder = base / "native" / f"{name}-{key.hexdigest()[:16]}"
    return folder, folder / output.name


def cached(source: Path, *, root: Path | None = None, tools: Toolchain | None = None) -> Path | None:
    """The module :func:`build` would return for ``source`` without compiling, or None when it would compile.

    No directory is created and nothing is written; :func:`build` makes the full checks again.

    Raises:
        NativeBuildError: no toolchain.
    """
    _, module = _location(source, root or cache_root(), tools or toolchain())
    try:
        if os.path.lexists(module) and _untrusted_module(module) is None:
            return module
    except OSError:
        pass
    return None


def remove_stale_builds() -> list[Path]:
    """Remove the private build directories that killed processes left in the temporary folder.

    A directory of ``tempfile.gettempdir()`` goes when its name starts with
    :data:`FRESH_PREFIX`, it is a directory (not a link) owned by the user with mode 0700 (as
    ``mkdtemp`` made it), it was last modified more than :data:`STALE_AFTER` seconds ago, and
    no build holds its lock. Anything else is left alone; errors are ignored (another process
    may be removing the same directory).

    Returns:
        the directories removed.
    """
    removed = []
    cutoff = time.time() - STALE_AFTER
    try:
        entries = [e for e in os.scandir(tempfile.gettempdir()) if e.name.startswith(FRESH_PREFIX)]
    except OSError:
        return removed
    for entry in entries:
        try:
            st = entry.stat(follow_symlinks=False)
            if (
                not stat.S_ISDIR(st.st_mode)
                or st.st_uid != os.getuid()
                or stat.S_IMODE(st.st_mode) != 0o700
                or st.st_mtime > cutoff
                or _build_running(Path(entry.path))
            ):
                continue
            shutil.rmtree(entry.path)
            removed.append(Path(entry.path))
        except OSError:
            continue
    return removed


def _build_running(folder: Path) -> bool:
    """Whether a build holds ``folder``'s lock (True also when that cannot be told)."""
    try:
        fd = os.open(folder / ".lock", os.O_RDONLY | os.O_NOFOLLOW)
    except FileNotFoundError:
        return False
    except OSError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)  # releases the lock taken just to test it
    return False


def _write_manifest(module: Path, digest: str) -> None:
    """Record ``module``'s SHA-256 beside it, atomically (a temporary file renamed into place)."""
    fd, tmp = tempfile.mkstemp(dir=module.parent, prefix=".manifest-", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump({"module": module.name, "sha256": digest}, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, module.parent / MANIFEST)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@contextlib.contextmanager
def compile_progress(name: str, *, every: float | None = None, out: TextIO | None = None) -> Iterator[None]:
    """Print ``still compiling NAME: 40 s`` every ``every`` seconds while the block runs.

    A first build of ``steps.cpp`` keeps the compiler busy for up to a minute with no
    output of its own; a line with the elapsed time tells the user it is still working.
    The lines come from a daemon thread, so the compile itself (``subprocess.run`` in the
    calling thread) is unchanged, and the thread stops as soon as the block ends.

    Args:
        name: the source file's name, for the message.
        every: seconds between lines [s]; default :data:`PROGRESS_EVERY`.
        out: the stream written to; default ``sys.stderr`` (looked up when a line is written).
    """
    period = PROGRESS_EVERY if every is None else float(every)
    done = threading.Event()
    start = time.monotonic()

    def tick() -> None:
        while not done.wait(period):
            stream = out if out is not None else sys.stderr
            stream.write(f"still compiling {name}: {time.monotonic() - start:.0f} s\n")
            stream.flush()

    thread = threading.Thread(target=tick, name=f"compile-progress-{name}", daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()


def _run_compilers(
    tools: Toolchain, parts: tuple[Path, ...], output: Path, *, cancel: threading.Event | None = None
) -> tuple[int, str]:
    """Compile ``parts`` into the module ``output``: (exit status, the compiler's stderr).

    One unit is one compile-and-link command. Several are compiled in parallel (as many at a
    time as there are CPUs) into objects in a temporary folder beside ``output``, then linked.
    Every compiler is stopped when the build ends early: a timeout, an exception (Ctrl-C), or
    ``cancel`` set (the process is exiting, see :func:`cancel_builds`); it dies with this process
    too (Linux). The objects' folder is removed in every case.

    Raises:
        NativeBuildError: the build took over :data:`COMPILE_TIMEOUT` or was cancelled.
    """
    deadline = time.monotonic() + COMPILE_TIMEOUT
    if len(parts) == 1:
        jobs = [tools.command(parts[0], output)]
        return _run_jobs(jobs, deadline, parts[0].name, cancel)
    objdir = Path(tempfile.mkdtemp(dir=output.parent, prefix=output.name.split("-")[0] + "-objs-"))
    try:
        objects = [objdir / f"{u.name}.o" for u in parts]
        code, err = _run_jobs(
            [tools.compile_command(u, o) for u, o in zip(parts, objects, strict=True)], deadline, parts[0].name, cancel
        )
        if code != 0:
            return code, err
        return _run_jobs([tools.link_command(objects, output)], deadline, parts[0].name, cancel)
    finally:
        shutil.rmtree(objdir, ignore_errors=True)


def _death_signal() -> object | None:
    """A ``preexec_fn`` that makes the child get SIGTERM when the thread that started it exits (Linux), else None.

    ``prctl`` is looked up here, in the parent: the child, between fork and exec, only calls it.
    """
    if not sys.platform.startswith("linux"):
        return None
    try:
        import ctypes
        import signal

        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    sig = int(signal.SIGTERM)
    return lambda: prctl(1, sig, 0, 0, 0)  # PR_SET_PDEATHSIG = 1


def _run_jobs(jobs: list[list[str]], deadline: float, name: str, cancel: threading.Event | None) -> tuple[int, str]:
    """Run the commands ``jobs``, at most ``os.cpu_count()`` at a time: (first non-zero status or 0, stderr)."""
    if len(jobs) == 1 and cancel is None:  # a lone command, as it always ran (tests count subprocess.run)
        try:
            done = subprocess.run(
                jobs[0], capture_output=True, text=True, check=False, timeout=max(deadline - time.monotonic(), 0.001)
            )
        except subprocess.TimeoutExpired as err:
            raise NativeBuildError(f"compiling {name} took over {COMPILE_TIMEOUT:g} s", field="native") from err
        return done.returncode, done.stderr
    width = max(1, min(len(jobs), os.cpu_count() or 1))
    waiting, running, errors, code = list(jobs), [], [], 0
    preexec = _death_signal()
    try:
        while waiting or running:
            while waiting and len(running) < width and code == 0:
                running.append(
                    subprocess.Popen(
                        waiting.pop(0), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, preexec_fn=preexec
                    )
                )
            if code != 0:
                waiting.clear()
            for proc in list(running):
                try:
                    _, err = proc.communicate(timeout=0.2)
                except subprocess.TimeoutExpired:
                    continue
                running.remove(proc)
                errors.append(err or "")
                if proc.returncode != 0 and code == 0:
                    code = proc.returncode
            if cancel is not None and cancel.is_set():
                raise NativeBuildError(f"compiling {name} was stopped: the process is exiting", field="native")
            if time.monotonic() > deadline:
                raise NativeBuildError(f"compiling {name} took over {COMPILE_TIMEOUT:g} s", field="native")
    finally:
        for proc in running:
            proc.kill()
            proc.wait()
    return code, "\n".join(errors)


def _compile(
    tools: Toolchain,
    source: Path,
    folder: Path,
    module: Path,
    *,
    cancel: threading.Event | None = None,
    progress: bool = True,
) -> None:
    """Compile ``source`` into ``module`` under ``folder``'s lock, unless another process did meanwhile.

    ``cancel``: an event that stops the compilers when set (a background build at exit);
    ``progress``: print the "still compiling" lines.
    """
    name, suffix = source.stem, "".join(module.suffixes)
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if os.path.lexists(module) and _untrusted_module(module) is None:  # another process built it meanwhile
            return
        # under the lock, a temporary here is one that a killed build left
        for leftover in [*folder.glob(f".{name}-*"), *folder.glob(".manifest-*.tmp")]:
            if leftover.is_dir() and not leftover.is_symlink():
                shutil.rmtree(leftover, ignore_errors=True)
            else:
                leftover.unlink(missing_ok=True)
        # benchmarks/compile_time.py: steps.cpp compiles in under a minute on an idle 2-core machine
        _log.warning(
            "compiling the native kernel %s against Pinocchio %s (once; %s) into %s",
            source.name,
            tools.pinocchio_version,
            ESTIMATE,
            folder,
        )
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}-", suffix=suffix)
        os.close(fd)
        try:
            with compile_progress(source.name) if progress else contextlib.nullcontext():
                code, stderr = _run_compilers(tools, units(source), Path(tmp), cancel=cancel)
            if code != 0:
                tail = "\n".join(stderr.strip().splitlines()[-15:])
                raise NativeBuildError(f"compiling {source.name} failed (exit {code}):\n{tail}", field="native")
            os.chmod(tmp, 0o755)  # readable and executable; writable by the owner only
            digest = _sha256(Path(tmp))
            os.replace(tmp, module)
            _write_manifest(module, digest)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)


def load_module(path: Path, name: str) -> ModuleType:
    """Import the extension module at ``path`` as ``cyclic_arm.native.<name>``.

    Its folder must be private to the user and its bytes must match the SHA-256 of its
    manifest (checked right before the import): importing runs the module's code as the user.
    """
    why = _untrusted_module(Path(path))
    if why:
        raise NativeBuildError(f"refusing to load {path}: {why}; delete it to rebuild", field="native")
    spec = importlib.util.spec_from_file_location(f"cyclic_arm.native.{name}", path)
    if spec is None or spec.loader is None:
        raise NativeBuildError(f"{path} is not an extension module", field="native")
    try:
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    except ImportError as err:
        raise NativeBuildError(f"loading {path} failed: {err}; delete it to rebuild", field="native") from err
    return module
