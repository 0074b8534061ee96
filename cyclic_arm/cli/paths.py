"""The one check of the output paths the CLI is given (``--out``, ``--plots``, ``--html``)."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ConfigError

__all__ = ["OUTPUT_FLAGS", "check_output_path"]

#: The output flags and whether each names a directory (else a file).
OUTPUT_FLAGS = {"out": True, "plots": True, "html": False}


def check_output_path(path: str, flag: str, *, directory: bool) -> None:
    """Refuse, before any work, an output path that cannot be written.

    A directory path must not be an existing file; a file path must not be a directory;
    the nearest existing ancestor must be a writable directory. Nothing is created here.

    Raises:
        ConfigError: naming ``flag``.
    """
    p = Path(path).expanduser().absolute()
    if directory and p.exists() and not p.is_dir():
        raise ConfigError(f"{path!r} exists and is not a directory", field=flag)
    if not directory and p.is_dir():
        raise ConfigError(f"{path!r} is a directory; give a file name such as run.html", field=flag)
    anc = p if directory else p.parent
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise ConfigError(f"cannot create {path!r}: {str(anc)!r} is not a directory", field=flag)
    if not os.access(anc, os.W_OK | os.X_OK):
        raise ConfigError(f"cannot create {path!r}: {str(anc)!r} is not writable", field=flag)
