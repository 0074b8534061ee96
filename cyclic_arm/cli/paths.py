"""The one check of the output paths the CLI is given (``--out``, ``--plots``, ``--html``)."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ..errors import ConfigError

__all__ = ["OUTPUT_FLAGS", "check_output_path"]

#: The output flags and whether each names a directory (else a file).
OUTPUT_FLAGS = {"out": True, "plots": True, "html": False}


def check_output_path(path: str, flag: str, *, directory: bool) -> None:
    """Refuse, before any work, an output path that cannot be written.

    The path itself must be new, a regular file (for a file flag) or a directory (for a
    directory flag), and not a symbolic link: results are written by renaming a temporary file
    onto the path, which would replace a link, a FIFO or a device node with a regular file.
    The nearest existing ancestor must be a writable directory. Nothing is created here.

    Raises:
        ConfigError: naming ``flag``.
    """
    p = Path(path).expanduser().absolute()
    try:
        mode = os.lstat(p).st_mode
    except (FileNotFoundError, NotADirectoryError):  # new, or under a file: the ancestor check below says so
        mode = None
    except OSError as err:
        raise ConfigError(f"cannot inspect {path!r}: {err.strerror or err}", field=flag) from err
    if mode is not None and stat.S_ISLNK(mode):
        raise ConfigError(f"{path!r} is a symbolic link; give the path it points to, or a new path", field=flag)
    if directory and mode is not None and not stat.S_ISDIR(mode):
        raise ConfigError(f"{path!r} exists and is not a directory", field=flag)
    if not directory and mode is not None and stat.S_ISDIR(mode):
        raise ConfigError(f"{path!r} is a directory; give a file name such as run.html", field=flag)
    if not directory and mode is not None and not stat.S_ISREG(mode):
        raise ConfigError(f"{path!r} is not a regular file (a FIFO, socket or device); give a regular file "
                          "or a new path", field=flag)
    anc = p if directory else p.parent
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise ConfigError(f"cannot create {path!r}: {str(anc)!r} is not a directory", field=flag)
    if not os.access(anc, os.W_OK | os.X_OK):
        raise ConfigError(f"cannot create {path!r}: {str(anc)!r} is not writable", field=flag)
