"""Full disks for the tests: a small real tmpfs, and a byte quota on the files the atomic writers open.

The tmpfs is the real thing (the kernel's ENOSPC, page by page, short writes included) but needs
root and ``mount``; the quota runs everywhere and fails a write at any byte offset, as a disk
that fills up mid-write does (a short write first, then ENOSPC).
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

#: Size of the tmpfs the tests mount [bytes].
TMPFS_SIZE = 512 * 1024


@contextlib.contextmanager
def tmpfs(path: Path, size: int = TMPFS_SIZE) -> Iterator[Path]:
    """A tmpfs of ``size`` bytes mounted on ``path`` for the block; skips the test where it cannot be mounted."""
    path.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


def free_bytes(path: Path) -> int:
    """Bytes an unprivileged writer can still allocate on the file system of ``path``."""
    st = os.statvfs(path)
    return st.f_bavail * st.f_frsize


def fill(fs: Path, leave: int) -> Path:
    """Fill the file system ``fs`` with one file until at most ``leave`` bytes are free; return that file."""
    filler = fs / "filler"
    want = free_bytes(fs) - leave
    with open(filler, "ab") as fh:
        with contextlib.suppress(OSError):
            fh.write(b"\0" * max(want, 0))
            fh.flush()
    return filler


def temporaries(directory: Path) -> list[str]:
    """The temporary files of the atomic writers left in ``directory``."""
    return sorted(p.name for p in directory.glob(".*.tmp"))


class _QuotaFile(io.RawIOBase):
    """A raw file on ``fd`` whose writes share the byte budget of a :class:`Quota`."""

    def __init__(self, fd: int, quota: Quota) -> None:
        self.fd, self.quota = fd, quota

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def fileno(self) -> int:
        return self.fd

    def seek(self, offset: int, whence: int = 0) -> int:
        return os.lseek(self.fd, offset, whence)

    def tell(self) -> int:
        return os.lseek(self.fd, 0, os.SEEK_CUR)

    def write(self, b) -> int:
        data = bytes(b)
        room = self.quota.left
        if room <= 0 and data:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = os.write(self.fd, data[:room])
        self.quota.left -= n
        return n  # a short write when the quota ends inside data, as a real disk does

    def close(self) -> None:
        if not self.closed:
            os.close(self.fd)
        super().close()


class Quota:
    """Make the files opened with ``os.fdopen(fd, "wb")`` share ``left`` bytes, then fail with ENOSPC."""

    def __init__(self, left: int) -> None:
        self.left = left

    def install(self, monkeypatch: pytest.MonkeyPatch) -> None:
        real = os.fdopen

        def fdopen(fd, mode="r", *args, **kwargs):
            if mode == "wb":
                return io.BufferedWriter(_QuotaFile(fd, self))
            return real(fd, mode, *args, **kwargs)

        monkeypatch.setattr(os, "fdopen", fdopen)
