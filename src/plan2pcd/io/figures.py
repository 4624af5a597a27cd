"""Matplotlib figures written as PNG files, atomically; the Agg backend, so no display is needed.

Matplotlib is imported on first use, inside these functions: it costs half a second, which ``--help`` and
commands that draw nothing should not pay.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

from plan2pcd.io.outputs import write_atomic


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure_png(fig: Any, dpi: int = 100) -> bytes:
    """The figure as PNG bytes; the figure is closed."""
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=dpi)
    finally:
        pyplot().close(fig)
    return buf.getvalue()


def write_figure(path: str | Path, fig: Any, force: bool, dpi: int = 100) -> Path:
    """Write the figure as a PNG file, atomically (an existing file is kept unless ``force``); closes it."""
    path = Path(path)
    write_atomic(path, figure_png(fig, dpi), force)
    return path
