"""Writing files safely: atomically, and never over an existing file unless asked to."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from plan2pcd.errors import OutputError


def check_writable(paths: Iterable[Path], force: bool) -> None:
    """Refuse before any work is done: an output that exists (without ``force``) or whose folder is missing
    or unwritable."""
    for path in paths:
        if path.is_dir():
            raise OutputError(f"expected an output file name, got a directory: {path}")
        if path.exists() and not force:
            raise OutputError(f"{path} exists; use --force (force=True) to overwrite it")
        parent = path.parent if str(path.parent) else Path(".")
        if not parent.is_dir():
            raise OutputError(f"cannot write {path}: folder {parent} does not exist")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise OutputError(f"cannot write {path}: folder {parent} is not writable")


def write_atomic(path: Path, data: bytes, force: bool) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename, so that a reader
    sees the old file or the whole new one, and a failure leaves nothing behind."""
    check_writable([path], force)
    parent = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if not force and path.exists():
            raise OutputError(f"{path} appeared while it was being written; use --force to overwrite it")
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
