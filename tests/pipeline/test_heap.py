from __future__ import annotations

import threading
from typing import Any

import numpy as np
import pytest

from plan2pcd.errors import Plan2PcdError
from plan2pcd.pipeline import heap
from plan2pcd.pipeline.build import build_map


class _Libc:
    """Stands for glibc: records the allocator settings asked for."""

    def __init__(self) -> None:
        self.calls: list[tuple[Any, ...]] = []

    def mallopt(self, param: int, value: Any) -> int:
        self.calls.append(("mallopt", param, value.value))
        return 1

    def malloc_trim(self, pad: Any) -> int:
        self.calls.append(("malloc_trim", pad.value))
        return 1


def test_settings_for_the_outermost_build_only_and_undone_after_an_error(monkeypatch: pytest.MonkeyPatch) -> None:
    libc = _Libc()
    monkeypatch.setattr(heap, "_LIBC", libc)
    during = [("mallopt", -3, 1 << 30), ("mallopt", -1, (1 << 31) - 1)]
    after = [("mallopt", -3, 32 << 20), ("mallopt", -1, 64 << 20), ("malloc_trim", 0)]
    with heap.heap_for_builds():
        assert libc.calls == during
        with heap.heap_for_builds():  # a build inside a build (or beside it, in another thread): no change
            assert libc.calls == during
        assert libc.calls == during
    assert libc.calls == during + after and heap._active == 0
    libc.calls.clear()
    with pytest.raises(RuntimeError), heap.heap_for_builds():
        raise RuntimeError("a failed build")
    assert libc.calls == during + after and heap._active == 0


def test_concurrent_builds_share_one_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    libc = _Libc()
    monkeypatch.setattr(heap, "_LIBC", libc)
    inside, release = threading.Barrier(3), threading.Event()

    def build() -> None:
        with heap.heap_for_builds():
            inside.wait()
            release.wait()

    threads = [threading.Thread(target=build) for _ in range(2)]
    for t in threads:
        t.start()
    inside.wait()
    assert heap._active == 2 and len(libc.calls) == 2  # set once
    release.set()
    for t in threads:
        t.join()
    assert heap._active == 0 and [c[0] for c in libc.calls].count("malloc_trim") == 1


def test_without_glibc_nothing_is_asked(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(heap, "_LIBC", None)
    with heap.heap_for_builds():
        assert heap._active == 0


def test_build_map_undoes_the_setting_when_the_drawing_is_refused(tmp_path: Any,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    import cv2

    libc = _Libc()
    monkeypatch.setattr(heap, "_LIBC", libc)
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((40, 40), 255, np.uint8))
    with pytest.raises(Plan2PcdError, match="all white"):
        build_map(blank, metres_per_pixel=0.05)
    assert [c[0] for c in libc.calls] == ["mallopt"] * 4 + ["malloc_trim"] and heap._active == 0
