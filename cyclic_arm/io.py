"""Atomic file writes: write to a temporary file in the target directory, then rename.

Also the shield a command puts around a save (:func:`held_interrupts`): Ctrl-C and SIGTERM
arriving while it writes are held until the write is complete, so an interrupt never turns a
save into nothing.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import secrets
import signal
import stat
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = [
    "INTERRUPTS",
    "FileRefused",
    "HeldInterrupts",
    "StagedFile",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_npz",
    "block_interrupts",
    "held_interrupts",
    "json_bytes",
    "lock_holder",
    "locked_directory",
    "npz_bytes",
    "read_bounded",
    "read_regular_file",
    "remove_stale_temporaries",
    "staged_file",
    "unblock_interrupts",
]


class FileRefused(OSError):
    """A file :func:`read_regular_file` will not read: not a regular file, or larger than its limit.

    Args:
        path: the file.
        reason: what is wrong with it, as a predicate ("is a FIFO, not a regular file").
        oversize: whether it is refused for its size (a limit the caller may let the user raise).
    """

    def __init__(self, path: str | Path, reason: str, *, oversize: bool = False) -> None:
        super().__init__(f"{str(path)!r} {reason}")
        self.path, self.reason, self.oversize = str(path), reason, oversize


_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def read_regular_file(path: str | Path, *, limit: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` bytes, read from one descriptor.

    The file is opened once without blocking (a FIFO would otherwise wait for a writer
    forever), the descriptor is checked to be a regular file (a link to ``/dev/zero`` or
    a FIFO is refused, never read), and no more than ``limit`` + 1 bytes are ever read,
    so a file that grows while it is read is refused rather than followed.

    Args:
        path: the file; a symbolic link is followed to what it names, which must itself
            be a regular file.
        limit: the largest size accepted [bytes].

    Raises:
        FileRefused: not a regular file, or larger than ``limit``.
        OSError: it cannot be opened or read (FileNotFoundError when missing).
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except OSError as err:  # a socket cannot be opened at all: say what it is
        if err.errno != errno.ENXIO:
            raise
        mode = os.stat(path).st_mode
        kind = next((name for test, name in _KINDS if test(mode)), "not a regular file")
        raise FileRefused(path, f"is {kind}, not a regular file") from err
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = next((name for test, name in _KINDS if test(st.st_mode)), "not a regular file")
            raise FileRefused(path, f"is {kind}, not a regular file")
        if st.st_size > limit:
            raise FileRefused(path, f"is {st.st_size} bytes, over the limit of {limit} bytes", oversize=True)
        data = read_bounded(fd, limit)
        if data is None:
            raise FileRefused(path, f"grew past the limit of {limit} bytes while it was read", oversize=True)
        return data
    finally:
        os.close(fd)


def read_bounded(fd: int, limit: int) -> bytes | None:
    """What is left to read of descriptor ``fd``, or None when it holds more than ``limit`` bytes.

    At most ``limit`` + 1 bytes are ever read, in chunks of 1 MiB, so a file that grows
    while it is read (or a device without an end) costs no more than that.
    """
    chunks, size = [], 0
    while size <= limit:
        chunk = os.read(fd, min(1 << 20, limit + 1 - size))
        if not chunk:
            break
        chunks.append(chunk)
        size += len(chunk)
    return None if size > limit else b"".join(chunks)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` so that readers see the old file or the whole new one.

    On a full disk (or any failed write) the old file is left as it was, no temporary file
    remains, and the OSError names ``path``.
    """
    with staged_file(path) as staged:
        staged.file.write(data)
        return staged.commit()


@dataclass
class StagedFile:
    """A temporary file beside ``path`` (:func:`staged_file`): write into ``file``, then :meth:`commit`.

    Attributes:
        path: the file it will replace.
        temporary: the temporary file, named ``.<name>.<random>.tmp`` like those of
            :func:`atomic_write_bytes`, so :func:`remove_stale_temporaries` finds a killed writer's.
        file: the open binary file to write into.
    """

    path: Path
    temporary: Path
    file: IO[bytes]
    committed: bool = False

    def sync(self) -> None:
        """Flush and fsync what was written, so the rename that follows publishes complete data.

        After it, every byte is on the disk: a full disk shows here, never in :meth:`commit`'s rename.
        """
        self.file.flush()
        os.fsync(self.file.fileno())

    def sha256(self) -> str:
        """The SHA-256 of the bytes written so far (read back from the file, after :meth:`sync`)."""
        self.sync()
        digest = hashlib.sha256()
        with open(self.temporary, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                digest.update(chunk)
        return digest.hexdigest()

    def commit(self) -> Path:
        """Rename the temporary file onto ``path`` (synced first): readers see the old file or the whole new one."""
        self.sync()
        self.file.close()
        os.replace(self.temporary, self.path)
        self.committed = True
        return self.path


#: Flags of a staged file: created here and now (never an existing file, nor through a link).
_CREATE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC


def _create_temporary(path: Path) -> tuple[int, Path]:
    """A new temporary file ``.<name>.<random>.tmp`` beside ``path``, opened for writing.

    Created with mode 0o666, which the kernel narrows by the process's umask: the file gets the
    mode any new file gets, and the umask is never read (reading it means setting it, which
    changes it for every thread for a moment).
    """
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
        try:
            return os.open(tmp, _CREATE, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no unused temporary name found", str(path))


@contextlib.contextmanager
def staged_file(path: str | Path) -> Iterator[StagedFile]:
    """A :class:`StagedFile` for ``path``, for writers that stream (an ``.npz`` written by numpy).

    The temporary file is removed when the block ends without :meth:`StagedFile.commit`,
    whether by an exception (a full disk included: the bytes still buffered are dropped, not
    written again), or an interrupt. An OSError that names no file is given ``path``'s name, so
    the message says which file could not be written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_temporary(path)
    staged = None
    try:
        staged = StagedFile(path, tmp, os.fdopen(fd, "wb"))
        yield staged
    except OSError as err:
        if err.filename is None:
            err.filename = str(path)
        raise
    finally:
        if staged is None:
            os.close(fd)
        elif not staged.committed:
            _discard(staged.file)
        if staged is None or not staged.committed:
            tmp.unlink(missing_ok=True)


def _discard(file: IO[bytes]) -> None:
    """Close a file whose contents are abandoned: a flush that fails again (a full disk) is not an error."""
    with contextlib.suppress(OSError):
        file.close()
    if not file.closed:  # the flush failed before the descriptor was released
        with contextlib.suppress(OSError, ValueError):
            os.close(file.fileno())


def json_bytes(obj: Any) -> bytes:
    """Strict JSON (NaN and inf refused), indented, as the bytes :func:`atomic_write_json` writes."""
    return (json.dumps(obj, indent=2, allow_nan=False) + "\n").encode()


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    """Write strict JSON (NaN and inf refused) atomically."""
    return atomic_write_bytes(path, json_bytes(obj))


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """The bytes of a compressed ``.npz`` holding ``arrays`` (no pickled objects)."""
    import io

    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def atomic_write_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> Path:
    """Write a compressed ``.npz`` atomically (no pickled objects), streamed: no copy of it is held in memory."""
    with staged_file(path) as staged:
        np.savez_compressed(staged.file, **arrays)
        return staged.commit()


@dataclass
class HeldInterrupts:
    """The signals :func:`held_interrupts` has held so far (their numbers, in order of arrival).

    Attributes:
        signals: the held signals.
        abort_after: the count of held signals that interrupts the block after all; a caller may
            lower it for a stretch where nothing is being written (1 while waiting for a lock).
        aborted: the block was interrupted by the ``abort_after``-th signal.
    """

    signals: list[int] = field(default_factory=list)
    abort_after: int = 3
    aborted: bool = False

    def deliver(self) -> None:
        """Deliver the first held signal now, to the handler it would have reached (no-op when none)."""
        if self.signals:
            signal.raise_signal(self.signals[0])


#: The signals a save holds: Ctrl-C and a polite kill.
INTERRUPTS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def held_interrupts(
    *, on_hold: Callable[[int, int], None] | None = None, abort_after: int = 3
) -> Iterator[HeldInterrupts]:
    """Hold SIGINT and SIGTERM for the block, so that what it writes is written completely.

    A held signal is recorded, not acted on; after the block the caller decides (usually: report
    what was written, then :meth:`HeldInterrupts.deliver`). The ``abort_after``-th signal held
    in one block raises KeyboardInterrupt there, so a user who insists can still stop a save
    that hangs; the atomic writers then remove their temporary files. SIGKILL is never held, and
    leaves at worst a temporary file that the next save into the directory removes.

    Outside the main thread (where Python cannot set signal handlers) nothing is held.

    Args:
        on_hold: called as ``on_hold(signum, count)`` when a signal is held (count from 1).
        abort_after: the number of signals after which the block is interrupted after all.
    """
    held = HeldInterrupts(abort_after=abort_after)
    if threading.current_thread() is not threading.main_thread():
        yield held
        return

    def hold(signum: int, frame: object) -> None:
        held.signals.append(signum)
        if len(held.signals) >= held.abort_after:
            held.aborted = True
            raise KeyboardInterrupt
        if on_hold is not None:
            on_hold(signum, len(held.signals))

    # the handlers change with both signals blocked (a signal then waits in the kernel), so
    # none can land between two of the changes; a signal the process ignores stays ignored;
    # None means a handler not set from Python, which cannot be put back, so the default
    # takes its place
    signal.pthread_sigmask(signal.SIG_BLOCK, INTERRUPTS)
    try:
        previous = {sig: signal.getsignal(sig) for sig in INTERRUPTS}
        previous = {sig: handler for sig, handler in previous.items() if handler != signal.SIG_IGN}
        for sig in previous:
            signal.signal(sig, hold)
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, INTERRUPTS)  # one queued before the block reaches hold now
    try:
        yield held
    finally:
        signal.pthread_sigmask(signal.SIG_BLOCK, INTERRUPTS)
        try:
            for sig, handler in previous.items():
                signal.signal(sig, signal.SIG_DFL if handler is None else handler)
        finally:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, INTERRUPTS)


def block_interrupts() -> None:
    """Queue SIGINT and SIGTERM in the kernel until :func:`held_interrupts` (or :func:`unblock_interrupts`).

    Work finished just before a save cannot be lost to a signal that lands in the few
    statements before the save's shield is up: the signal waits and reaches the shield.
    Only the main thread's mask changes (signals go to it).
    """
    if threading.current_thread() is threading.main_thread():
        signal.pthread_sigmask(signal.SIG_BLOCK, INTERRUPTS)


def unblock_interrupts() -> None:
    """Undo :func:`block_interrupts`: a queued signal is delivered now."""
    if threading.current_thread() is threading.main_thread():
        signal.pthread_sigmask(signal.SIG_UNBLOCK, INTERRUPTS)


@contextlib.contextmanager
def locked_directory(
    path: str | Path,
    *,
    wait: bool = True,
    while_waiting: Callable[[str], contextlib.AbstractContextManager] | None = None,
) -> Iterator[Path]:
    """Hold an exclusive lock on the directory ``path`` (created if needed) for the block.

    The lock is taken on the directory itself (``flock`` on its descriptor), so no lock file
    is left beside the results; writers that hold it see each other's files only complete.

    Args:
        path: the directory.
        wait: wait for another holder to finish (a save takes seconds); False refuses at once
            (a sweep may hold it for hours).
        while_waiting: when the lock is held by another, called as ``while_waiting(holder)``
            (``holder`` says who, from :func:`lock_holder`); the wait happens inside the context
            manager it returns, which may say so and let an interrupt end the wait.

    Raises:
        BlockingIOError: ``wait`` is False and another process holds the lock.
    """
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if not wait:
                raise
            with while_waiting(lock_holder(fd)) if while_waiting is not None else contextlib.nullcontext():
                fcntl.flock(fd, fcntl.LOCK_EX)
        yield path
    finally:
        os.close(fd)  # closing releases the lock


def lock_holder(fd: int) -> str:
    """Who holds the ``flock`` on the file open at ``fd``: "process PID (its command line)".

    Read from ``/proc/locks`` (the holder's line names the file's device and inode) and
    ``/proc/PID/cmdline``; "another process" where those are not readable (not Linux, or
    another PID namespace).
    """
    st = os.fstat(fd)
    inode = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    try:
        with open("/proc/locks", encoding="ascii", errors="replace") as fh:
            lines = fh.read(1 << 20).splitlines()
    except OSError:
        return "another process"
    for line in lines:
        parts = line.split()
        if "->" in parts or len(parts) < 6 or parts[1] != "FLOCK" or parts[5] != inode:
            continue  # a waiter (like this process), another kind of lock, or another file
        pid = parts[4]
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as fh:
                argv = [a.decode(errors="replace") for a in fh.read(4096).split(b"\0") if a]
        except OSError:
            return f"process {pid}"
        # one line: arguments may hold newlines or control characters
        command = " ".join("".join(c if c.isprintable() else " " for c in " ".join(argv)).split())
        command = command if len(command) <= 100 else command[:97] + "..."
        return f"process {pid} ({command})" if command else f"process {pid}"
    return "another process"


def remove_stale_temporaries(directory: str | Path, names: tuple[str, ...]) -> list[Path]:
    """Delete the temporary files :func:`atomic_write_bytes` leaves when killed, for the files ``names``.

    Call it only while holding :func:`locked_directory` on ``directory``, where every writer of
    ``names`` holds that lock: then a temporary found is one whose writer died.

    Returns:
        The paths removed.
    """
    removed = []
    for name in names:
        for tmp in Path(directory).glob(f".{name}.*.tmp"):
            if tmp.is_file() and not tmp.is_symlink():
                tmp.unlink(missing_ok=True)
                removed.append(tmp)
    return removed
