"""Writing files safely: atomically, and never over an existing file unless asked to."""

from __future__ import annotations

import contextlib
import fnmatch
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

from plan2pcd.errors import OutputError


def check_writable(paths: Iterable[Path], force: bool) -> None:
    """Refuse before any work is done: an output that exists (without ``force``) or whose folder is missing
    or unwritable."""
    for path in paths:
        if str(path) in ("", "."):
            raise OutputError("expected an output file name, got an empty name (or the current folder)")
        if path.is_dir():
            raise OutputError(f"expected an output file name, got a directory: {path}")
        if path.exists() and not path.is_file():  # a device, a FIFO, a socket: never replaced by a file
            raise OutputError(f"expected an output file name, got {path}, which exists and is not a regular file")
        if path.exists() and not force:
            raise OutputError(f"{path} exists; use --force to overwrite it")
        parent = path.parent if str(path.parent) else Path(".")
        if not parent.is_dir():
            raise OutputError(f"cannot write {path}: folder {parent} does not exist")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise OutputError(f"cannot write {path}: folder {parent} is not writable")


def check_results_folder(folder: Path, force: bool) -> None:
    """A folder for a run's results: new, empty, or (with ``force``) one whose files may be overwritten; an
    existing file where the folder should be is refused."""
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"expected an output folder, got a file: {folder}")
    if folder.is_dir() and any(folder.iterdir()) and not force:
        raise OutputError(f"{folder} holds earlier results; use --force to overwrite them")
    parent = folder.parent if str(folder.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"cannot write {folder}: folder {parent} does not exist")
    if not folder.exists() and not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write {folder}: folder {parent} is not writable")


def make_folder(folder: Path, parents: bool = False) -> list[Path]:
    """Create ``folder`` (and, with ``parents``, the folders above it) if missing; the folders created, the
    deepest last. A file in the way or a folder that refuses it (``/proc``, a read-only disk) is one
    :class:`OutputError`."""
    folder = Path(folder)
    missing = [folder, *folder.parents] if parents else [folder]
    created = [p for p in reversed(missing) if not p.exists()]
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"expected an output folder, got a file: {folder}")
    try:
        folder.mkdir(parents=parents, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create folder {folder}: {exc.strerror or exc}") from None
    for path in created:
        os.chmod(path, 0o777 & ~_umask())
    return created


def remove_created(created: Sequence[Path]) -> None:
    """Remove the folders :func:`make_folder` created, deepest first, where they are still empty."""
    for path in reversed(created):
        with contextlib.suppress(OSError):
            path.rmdir()


def write_atomic(path: Path, data: bytes, force: bool) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename, so that a reader
    sees the old file or the whole new one, and a failure leaves nothing behind."""
    write_files_atomic([(path, data)], force)


def write_files_atomic(files: Sequence[tuple[Path, bytes]], force: bool) -> None:
    """Write several files as one: each goes to a temporary file beside it first, and only when every one of
    them is written whole are they renamed into place; a failure (a full disk, a folder that refuses the file,
    an interrupt) before that leaves none of them behind and the old files as they were."""
    paths = [Path(p) for p, _ in files]
    check_writable(paths, force)
    staged: list[tuple[str, Path]] = []
    try:
        for path, (_, data) in zip(paths, files, strict=True):
            parent = path.parent if str(path.parent) else Path(".")
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=parent)
            staged.append((tmp, path))
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            os.chmod(tmp, 0o666 & ~_umask())
        with _folders_locked({path.parent if str(path.parent) else Path(".") for path in paths}):
            # Renamed together under a lock of their folders: two runs writing the same map and recipe at once
            # leave one run's pair, never one run's map beside the other's recipe.
            for _, path in staged:
                if not force and path.exists():
                    raise OutputError(f"{path} appeared while it was being written; use --force to overwrite it")
            for tmp, path in staged:
                os.replace(tmp, path)
    except BaseException as exc:
        for tmp, _ in staged:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        if isinstance(exc, OSError):
            where = staged[-1][1] if staged else paths[0]
            raise OutputError(f"cannot write {where}: {exc.strerror or exc}") from None
        raise


@contextlib.contextmanager
def _folders_locked(folders: Iterable[Path]) -> Iterator[None]:
    """An exclusive advisory lock (flock) on each folder, in a fixed order, for the body's renames."""
    import fcntl

    fds = []
    try:
        for folder in sorted({f.resolve() for f in folders}):
            fd = os.open(folder, os.O_RDONLY)
            fds.append(fd)
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        for fd in reversed(fds):
            os.close(fd)  # closing releases the lock


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def staged_folder(folder: str | Path, force: bool, owns: Sequence[str] = ()) -> Iterator[Path]:
    """Write a folder whole or not at all: the body writes into a temporary folder beside ``folder``, which
    replaces it when the body ends; on any error (or an interrupt) the temporary folder is removed.

    A folder that exists and is not empty is refused unless ``force``; with ``force`` it is replaced only if
    everything in it is what this command writes (``owns``: glob patterns of paths relative to the folder, such
    as ``"tiles/*.pcd"``), so that no other file (an input, notes, another tool's output) is ever deleted. The
    new folder and its files get the user's umask."""
    folder = Path(folder)
    tmp = _prepare_folder(folder, force, owns)
    try:
        yield tmp
        _commit_folder(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


@contextlib.contextmanager
def staged_outputs(folder: str | Path, names: Sequence[str], force: bool) -> Iterator[Path]:
    """The outputs ``names`` (files or folders) of a run in ``folder``, written whole or not at all: the body
    writes them into a temporary folder inside ``folder``; when it ends they replace the old ones, each moved
    aside only at that moment; on an error, an interrupt (Ctrl-C) or SIGTERM the temporary folder is removed and
    the old outputs stay as they were. An existing output is refused unless ``force``."""
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise OutputError(f"expected an output folder, got a file: {out}")
    for name in names:
        if (out / name).exists() and not force:
            raise OutputError(f"{out / name} exists; use --force to overwrite it")
    parent = out.parent if str(out.parent) else Path(".")
    if not out.exists() and not parent.is_dir():
        raise OutputError(f"cannot write {out}: folder {parent} does not exist")
    created = make_folder(out)
    try:
        stage = Path(tempfile.mkdtemp(prefix=".plan2pcd-run-", dir=out))
    except OSError as exc:
        remove_created(created)
        raise OutputError(f"cannot write {out}: {exc.strerror or exc}") from None
    try:
        yield stage
        for name in names:
            new, target = stage / name, out / name
            if not new.exists():
                continue
            old = stage / f".old-{name}"
            if target.exists():
                target.rename(old)
            new.rename(target)
        shutil.rmtree(stage)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        remove_created(created)
        raise


def _foreign(folder: Path, owns: Sequence[str]) -> Path | None:
    """The first entry of ``folder`` (depth first, sorted) that no pattern of ``owns`` covers."""
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder).as_posix()
        if any(fnmatch.fnmatchcase(rel, pat) for pat in owns):
            continue
        if path.is_dir() and not path.is_symlink() and any(pat.startswith(rel + "/") for pat in owns):
            continue  # a folder this command writes into; its entries are checked one by one
        return path
    return None


def check_folder(folder: Path, force: bool, owns: Sequence[str] = ()) -> None:
    """Refuse, before any work, what :func:`staged_folder` would refuse (so a command that writes several
    folders writes none when one of them cannot be written)."""
    _prepare_folder(folder, force, owns, dry_run=True)


def _prepare_folder(folder: Path, force: bool, owns: Sequence[str] = (), dry_run: bool = False) -> Path:
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"expected an output folder, got a file: {folder}")
    if folder.is_dir() and any(folder.iterdir()):
        if not force:
            raise OutputError(f"{folder} exists and is not empty; use --force to replace it")
        other = _foreign(folder, owns)
        if other is not None:
            raise OutputError(
                f"{folder} holds {other.relative_to(folder)}, which this command does not write: expected an empty "
                "folder or one this command wrote; move that file away or choose another folder (nothing deleted)"
            )
    parent = folder.parent if str(folder.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"cannot write {folder}: folder {parent} does not exist")
    if dry_run:
        return folder
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=parent))
    except OSError as exc:
        raise OutputError(f"cannot write {folder}: {exc.strerror or exc}") from None
    os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes it 0700: others (a ROS container's user) could not read it
    return tmp


def _commit_folder(tmp: Path, folder: Path) -> None:
    if folder.exists():
        old = folder.with_name(f".{folder.name}.old")
        if old.exists():
            shutil.rmtree(old)
        folder.rename(old)
        tmp.rename(folder)
        shutil.rmtree(old)
    else:
        tmp.rename(folder)
