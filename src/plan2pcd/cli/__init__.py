"""The ``plan2pcd`` command line: thin wrappers over the library's public functions.

Each command module only parses options and prints results; the work, and every rule about the options, is in
the library. Heavy modules (OpenCV, numba, Open3D, rosbags, matplotlib) are imported inside the commands, so
``plan2pcd --help`` stays fast.
"""

from __future__ import annotations

import logging
import sys

import typer
from click.exceptions import NoArgsIsHelpError
from typer.exceptions import TyperException  # typer's usage errors derive from it

from plan2pcd.cli import build, maps, simulation  # noqa: F401  (the commands register themselves on the app)
from plan2pcd.cli.app import app
from plan2pcd.errors import Plan2PcdError

__all__ = ["app", "main"]


def main(argv: list[str] | None = None) -> int:
    """Run the command line; known errors print one line and exit with status 1."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s: %(message)s")
    try:
        code = app(args=argv, prog_name="plan2pcd", standalone_mode=False)
    except Plan2PcdError as exc:
        typer.echo(f"plan2pcd: error: {exc}", err=True)
        code = 1
    except typer.Abort:
        typer.echo("plan2pcd: aborted", err=True)
        code = 130
    except TyperException as exc:
        ctx = getattr(exc, "ctx", None)
        if isinstance(exc, NoArgsIsHelpError) and ctx is not None:
            typer.echo(ctx.get_help())
            code = 0
        else:
            message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
            typer.echo(f"plan2pcd: error: {' '.join(message.split())}", err=True)
            code = 1
    except MemoryError:
        typer.echo("plan2pcd: error: out of memory (crop the drawing or use a larger gap)", err=True)
        code = 1
    if argv is None:
        sys.exit(code if isinstance(code, int) else 0)
    return code if isinstance(code, int) else 0
