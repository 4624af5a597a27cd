"""The typer app of the ``plan2pcd`` command line, its version option and its command groups."""

from __future__ import annotations

from typing import Annotated

import typer

from plan2pcd import __version__

app = typer.Typer(
    name="plan2pcd",
    help="NDT-ready 3D point cloud (PCD) maps from floor plan drawings.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
experiment_app = typer.Typer(help="Reproduce published experiments.", no_args_is_help=True)
app.add_typer(experiment_app, name="experiment")


def _version(value: bool) -> None:
    if value:
        typer.echo(f"plan2pcd {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    """NDT-ready 3D point cloud (PCD) maps from floor plan drawings."""
