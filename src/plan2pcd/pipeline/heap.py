"""Large arrays from the heap while a map is built (glibc's allocator; elsewhere nothing changes).

glibc gives every allocation above its mmap threshold (128 kB, rising to at most 32 MB as large blocks are freed)
pages of its own, new to the process, and hands them back to the kernel when it is freed. A build of a large
drawing makes dozens of such arrays one after the other (an A0 sheet's masks are 140 MB each; the classification's
work images 9 to 35 MB), and on the virtual machines this project is measured on, memory new to a process can cost
more than the work that fills it (``benchmarks/bench_build.py`` prints both). While :func:`heap_for_builds` is
active the threshold is raised, so that such arrays come from the heap and what one step frees the next one
reuses; when the last build ends the settings are those glibc itself reaches after freeing large arrays
(threshold 32 MB, trim threshold 64 MB) and the heap's free memory goes back to the kernel (``malloc_trim``).
Arrays a build returns (its points, its wall mask) stay on the heap: when they are freed, glibc keeps their
memory for the process's next allocations.
"""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

# mallopt parameters (glibc's malloc.h)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_DURING = (1 << 30, (1 << 31) - 1)  # mmap threshold, trim threshold while a build runs: all but the largest arrays
_AFTER = (32 << 20, 64 << 20)  # glibc's own settings once it has freed arrays of 32 MB or more

_lock = threading.Lock()
_active = 0


def _libc() -> Any | None:
    """The process's C library when it is glibc (with ``mallopt`` and ``malloc_trim``), else None."""
    try:
        libc = ctypes.CDLL(None)  # the symbols of the running process (TypeError where there are none to load)
        gnu = libc.gnu_get_libc_version
    except (OSError, AttributeError, TypeError):
        return None
    gnu.restype = ctypes.c_char_p
    return libc if hasattr(libc, "mallopt") and hasattr(libc, "malloc_trim") and gnu() else None


_LIBC = _libc()


def _set(mmap_threshold: int, trim_threshold: int) -> None:
    assert _LIBC is not None
    _LIBC.mallopt(_M_MMAP_THRESHOLD, ctypes.c_int(mmap_threshold))
    _LIBC.mallopt(_M_TRIM_THRESHOLD, ctypes.c_int(trim_threshold))


@contextmanager
def heap_for_builds() -> Iterator[None]:
    """Large arrays from the heap, reused, for the duration of the block (nested and concurrent blocks share
    one setting, undone when the last ends)."""
    global _active
    if _LIBC is None:
        yield
        return
    with _lock:
        if _active == 0:
            _set(*_DURING)
        _active += 1
    try:
        yield
    finally:
        with _lock:
            _active -= 1
            if _active == 0:
                _set(*_AFTER)
                _LIBC.malloc_trim(ctypes.c_size_t(0))
