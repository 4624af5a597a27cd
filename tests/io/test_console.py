from __future__ import annotations

import ctypes
import os

import pytest

from plan2pcd.io.console import native_output


def test_native_output_captures_the_descriptors_and_restores_them(capfd: pytest.CaptureFixture[str]) -> None:
    libc = ctypes.CDLL(None)
    with native_output(stdout=True) as printed:
        os.write(2, b"libfoo warning: bad chunk\n")
        os.write(1, b"[Open3D WARNING] skipped\n")
        libc.fflush(None)
    assert printed.lines() == ["libfoo warning: bad chunk", "[Open3D WARNING] skipped"]
    os.write(2, b"after\n")
    out, err = capfd.readouterr()
    assert out == "" and err == "after\n"


def test_native_output_restores_on_an_exception(capfd: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(RuntimeError), native_output() as printed:
        os.write(2, b"said before failing\n")
        raise RuntimeError("library failed")
    assert printed.lines() == ["said before failing"]
    os.write(2, b"visible\n")
    assert capfd.readouterr().err == "visible\n"
