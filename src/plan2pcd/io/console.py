"""What compiled libraries print, kept off the user's terminal.

libjpeg, libpng, OpenCV, Open3D (RPly) and libE57Format write warnings and errors straight to the process's
standard output and error (file descriptors 1 and 2), below Python's ``sys.stderr``: ``contextlib.redirect_*``
cannot catch them. :func:`native_output` points those descriptors at a temporary file while a library call
runs, and hands the text back, so that the caller can turn what matters into its one error line (a truncated
JPEG, for one, is only reported there) and drop the rest.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import threading
from collections.abc import Iterator
from dataclasses import dataclass

_LOCK = threading.Lock()  # the descriptors are the process's: one capture at a time


@dataclass
class NativeOutput:
    """The text the libraries printed inside the ``with`` block (read once the block has ended)."""

    text: str = ""

    def lines(self) -> list[str]:
        return [line.strip() for line in self.text.splitlines() if line.strip()]


@contextlib.contextmanager
def native_output(stdout: bool = False) -> Iterator[NativeOutput]:
    """Capture descriptor 2 (and 1 with ``stdout``) for the block; the text is in the yielded object after it.
    Python's own ``sys.stdout``/``sys.stderr`` are flushed first, so nothing printed before is swallowed."""
    fds = (1, 2) if stdout else (2,)
    captured = NativeOutput()
    with _LOCK, tempfile.TemporaryFile(mode="w+b") as sink:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        saved = [os.dup(fd) for fd in fds]
        try:
            for fd in fds:
                os.dup2(sink.fileno(), fd)
            yield captured
        finally:
            for stream in (sys.stdout, sys.stderr):
                with contextlib.suppress(Exception):
                    stream.flush()
            for fd, copy in zip(fds, saved, strict=True):
                os.dup2(copy, fd)
                os.close(copy)
            sink.seek(0)
            captured.text = sink.read(1 << 20).decode("utf-8", errors="replace")
