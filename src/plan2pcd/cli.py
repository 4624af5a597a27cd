"""The ``plan2pcd`` command line: thin wrappers over the library's public functions."""

from __future__ import annotations

import json
import logging
import math
import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from typer.exceptions import TyperException  # typer's usage errors derive from it

from plan2pcd import __version__
from plan2pcd.errors import ParameterError, Plan2PcdError
from plan2pcd.modes import Binarization, NeighborSearch, PcdEncoding, WallMode
from plan2pcd.recipe import Extrusion, Preprocess, Sampling

log = logging.getLogger("plan2pcd")

app = typer.Typer(
    name="plan2pcd",
    help="NDT-ready 3D point cloud (PCD) maps from floor plan drawings.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

SCALE = "Scale and placement"
INK = "Finding the walls"
SAMPLING = "Sampling"
HEIGHT = "Height"
OUT = "Output"


def _default(model: Any, name: str) -> Any:
    value = model.model_fields[name].default
    return value.value if hasattr(value, "value") else value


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


def _floats(text: str, n: int, what: str) -> list[float]:
    parts = text.replace(",", " ").split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != n:
        raise ParameterError(f"expected {what}, got {text!r}")
    return values


def parse_pair(text: str) -> dict[str, Any]:
    """``"X1,Y1 X2,Y2 LENGTH_M"`` as a scale pair."""
    v = _floats(text, 5, '--pair as "X1,Y1 X2,Y2 LENGTH_M" (pixels, pixels, metres)')
    return {"p1_px": (v[0], v[1]), "p2_px": (v[2], v[3]), "length_m": v[4]}


def parse_rect(text: str, option: str) -> tuple[int, int, int, int]:
    """``"X0,Y0,X1,Y1"`` in pixels."""
    v = _floats(text, 4, f"{option} as X0,Y0,X1,Y1 in pixels")
    if not all(x.is_integer() for x in v):
        raise ParameterError(f"expected {option} as whole pixels X0,Y0,X1,Y1, got {text!r}")
    return (int(v[0]), int(v[1]), int(v[2]), int(v[3]))


def _help_default(model: Any, name: str, text: str) -> str:
    return f"{text} [default: {_default(model, name)}]"


@app.command()
def build(
    drawing: Annotated[Path | None, typer.Argument(help="The drawing: PNG, JPEG, TIFF, BMP or PGM.")] = None,
    output: Annotated[Path, typer.Option("--output", "-o", help="The PCD map to write.", rich_help_panel=OUT)] = Path(
        "map.pcd"
    ),
    recipe: Annotated[
        Path | None,
        typer.Option(help="Rebuild exactly from a recipe (the map.yaml written beside a map).", rich_help_panel=OUT),
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing outputs.", rich_help_panel=OUT)] = False,
    preview: Annotated[
        Path | None, typer.Option(help="Write a PNG of what was taken as wall over the drawing.", rich_help_panel=OUT)
    ] = None,
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="No progress and no summary.", rich_help_panel=OUT)
    ] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the report as JSON.", rich_help_panel=OUT)] = False,
    bundle: Annotated[
        Path | None,
        typer.Option(help="Write a site folder: Autoware map (tiles), Nav2 map, recipe, preview.", rich_help_panel=OUT),
    ] = None,
    tile_size: Annotated[
        float, typer.Option(help="--bundle: Autoware tile side, whole metres.", rich_help_panel=OUT)
    ] = 20.0,
    metres_per_pixel: Annotated[
        float | None, typer.Option(help="Scale: metres per pixel.", rich_help_panel=SCALE)
    ] = None,
    dpi: Annotated[
        float | None, typer.Option(help="Scale: scan resolution, with --drawing-scale.", rich_help_panel=SCALE)
    ] = None,
    drawing_scale: Annotated[
        float | None, typer.Option(help="Scale: N of a 1:N drawing, with --dpi.", rich_help_panel=SCALE)
    ] = None,
    pair: Annotated[
        list[str] | None,
        typer.Option(
            help='Scale: "X1,Y1 X2,Y2 LENGTH_M", two pixel positions and their true distance. Repeatable: '
            "least squares, with each pair's residual in the report.",
            rich_help_panel=SCALE,
        ),
    ] = None,
    origin: Annotated[
        str | None,
        typer.Option(
            help="X,Y: the pixel that becomes the map origin [default: bottom-left corner].", rich_help_panel=SCALE
        ),
    ] = None,
    rotate: Annotated[
        float | None, typer.Option(help="Rotate the map by DEG about the origin, anticlockwise.", rich_help_panel=SCALE)
    ] = None,
    binarization: Annotated[
        Binarization | None,
        typer.Option(
            help=_help_default(Preprocess, "binarization", "How ink is told from paper."), rich_help_panel=INK
        ),
    ] = None,
    threshold: Annotated[
        int | None,
        typer.Option(help="Fixed binarization: pixels darker than this (0-255) are ink.", rich_help_panel=INK),
    ] = None,
    block_size: Annotated[
        int | None,
        typer.Option(
            help=_help_default(Preprocess, "block_size_px", "Adaptive binarization: window, odd px."),
            rich_help_panel=INK,
        ),
    ] = None,
    adaptive_offset: Annotated[
        float | None,
        typer.Option(
            help=_help_default(Preprocess, "adaptive_offset", "Adaptive binarization: offset."), rich_help_panel=INK
        ),
    ] = None,
    invert: Annotated[bool, typer.Option("--invert", help="Light ink on dark paper.", rich_help_panel=INK)] = False,
    wall_color: Annotated[
        str | None, typer.Option(help="Take only ink of this colour as wall: #RRGGBB or R,G,B.", rich_help_panel=INK)
    ] = None,
    color_tolerance: Annotated[
        float | None,
        typer.Option(
            help=_help_default(Preprocess, "color_tolerance", "RGB distance for --wall-color."), rich_help_panel=INK
        ),
    ] = None,
    min_area: Annotated[
        int | None,
        typer.Option(help="Drop ink components smaller than this many pixels (text, symbols).", rich_help_panel=INK),
    ] = None,
    min_thickness: Annotated[
        int | None,
        typer.Option(
            help="Drop strokes thinner than this many pixels (dimension lines, hatching).", rich_help_panel=INK
        ),
    ] = None,
    ignore: Annotated[
        list[str] | None,
        typer.Option(
            help="X0,Y0,X1,Y1: a pixel region to ignore (legend, title block). Repeatable.", rich_help_panel=INK
        ),
    ] = None,
    crop: Annotated[
        str | None, typer.Option(help="X0,Y0,X1,Y1: use only this pixel region.", rich_help_panel=INK)
    ] = None,
    walls: Annotated[
        WallMode | None,
        typer.Option(
            help=_help_default(
                Sampling, "walls", "fill: every wall pixel; outline: wall faces only; survey: what a LiDAR sees."
            ),
            rich_help_panel=SAMPLING,
        ),
    ] = None,
    gap: Annotated[
        float | None,
        typer.Option(help=_help_default(Sampling, "gap_m", "Point spacing in metres."), rich_help_panel=SAMPLING),
    ] = None,
    spacing_tolerance: Annotated[
        float | None,
        typer.Option(
            help=_help_default(
                Sampling, "spacing_tolerance", "Neighbours along a wall are at most gap x (1 + this) apart."
            ),
            rich_help_panel=SAMPLING,
        ),
    ] = None,
    jitter: Annotated[
        float | None,
        typer.Option(
            help="Random alignment: Gaussian offset (metres, standard deviation) off the wall lines.",
            rich_help_panel=SAMPLING,
        ),
    ] = None,
    seed: Annotated[int | None, typer.Option(help="Seed of the random alignment.", rich_help_panel=SAMPLING)] = None,
    z_min: Annotated[
        float | None,
        typer.Option(help=_help_default(Extrusion, "z_min_m", "Lowest wall points, metres."), rich_help_panel=HEIGHT),
    ] = None,
    height: Annotated[
        float | None,
        typer.Option(help=_help_default(Extrusion, "height_m", "Highest wall points, metres."), rich_help_panel=HEIGHT),
    ] = None,
    z_gap: Annotated[
        float | None, typer.Option(help="Vertical spacing, metres [default: the gap].", rich_help_panel=HEIGHT)
    ] = None,
    floor: Annotated[
        bool,
        typer.Option(
            "--floor", help="Add floor points over the free space inside the building.", rich_help_panel=HEIGHT
        ),
    ] = False,
    floor_close: Annotated[
        float | None,
        typer.Option(
            help=_help_default(
                Extrusion, "floor_close_m", "Openings narrower than this (m) close the building for --floor."
            ),
            rich_help_panel=HEIGHT,
        ),
    ] = None,
    ceiling: Annotated[
        float | None, typer.Option(help="--walls survey: a ceiling at this height (m).", rich_help_panel=HEIGHT)
    ] = None,
    survey_spacing: Annotated[
        float | None,
        typer.Option(
            help=_help_default(Sampling, "survey_spacing_m", "--walls survey: grid of LiDAR poses (m)."),
            rich_help_panel=SAMPLING,
        ),
    ] = None,
    survey_height: Annotated[
        float | None,
        typer.Option(
            help=_help_default(Sampling, "survey_height_m", "--walls survey: LiDAR height (m)."),
            rich_help_panel=SAMPLING,
        ),
    ] = None,
    survey_clearance: Annotated[
        float | None,
        typer.Option(
            help=_help_default(Sampling, "survey_clearance_m", "--walls survey: distance from walls (m)."),
            rich_help_panel=SAMPLING,
        ),
    ] = None,
    survey_seed: Annotated[
        list[str] | None,
        typer.Option(
            help="--walls survey: X,Y (m), a point of the free space to survey. Repeatable.", rich_help_panel=SAMPLING
        ),
    ] = None,
    survey_lidar: Annotated[
        str | None,
        typer.Option(help="--walls survey: vlp16 or a LiDAR YAML [default: vlp16].", rich_help_panel=SAMPLING),
    ] = None,
    pcd_format: Annotated[
        PcdEncoding | None, typer.Option("--format", help="PCD encoding [default: binary].", rich_help_panel=OUT)
    ] = None,
    intensity: Annotated[
        float | None, typer.Option(help="Add an intensity field with this value.", rich_help_panel=OUT)
    ] = None,
) -> None:
    """Build a PCD map from a drawing (or rebuild one exactly from its recipe)."""
    from plan2pcd.build import STEPS, build_map
    from plan2pcd.drawing import parse_colour
    from plan2pcd.recipe import BuildRecipe, load_recipe

    options: dict[str, Any] = {
        "metres_per_pixel": metres_per_pixel,
        "dpi": dpi,
        "drawing_scale": drawing_scale,
        "pairs": [parse_pair(p) for p in pair] if pair else None,
        "origin_px": tuple(_floats(origin, 2, "--origin as X,Y in pixels")) if origin else None,
        "rotate_deg": rotate,
        "binarization": binarization,
        "threshold": threshold,
        "block_size_px": block_size,
        "adaptive_offset": adaptive_offset,
        "invert": invert or None,
        "wall_color": parse_colour(wall_color) if wall_color else None,
        "color_tolerance": color_tolerance,
        "min_area_px": min_area,
        "min_thickness_px": min_thickness,
        "ignore": [parse_rect(r, "--ignore") for r in ignore] if ignore else None,
        "crop": parse_rect(crop, "--crop") if crop else None,
        "walls": walls,
        "gap_m": gap,
        "spacing_tolerance": spacing_tolerance,
        "jitter_m": jitter,
        "seed": seed,
        "z_min_m": z_min,
        "height_m": height,
        "z_gap_m": z_gap,
        "floor": floor or None,
        "floor_close_m": floor_close,
        "ceiling_m": ceiling,
        "survey_spacing_m": survey_spacing,
        "survey_height_m": survey_height,
        "survey_clearance_m": survey_clearance,
        "survey_seeds_m": [tuple(_floats(p, 2, "--survey-seed as X,Y in metres")) for p in survey_seed]
        if survey_seed
        else None,
        "survey_lidar": survey_lidar,
        "format": pcd_format,
        "intensity": intensity,
    }
    given = {k: v for k, v in options.items() if v is not None}
    if threshold is not None and binarization is None:
        given["binarization"] = Binarization.FIXED
    if recipe is not None:
        if drawing is not None or given:
            raise ParameterError("--recipe rebuilds a map exactly: give only -o, --force, --preview and -q with it")
        the_recipe = load_recipe(recipe)
    else:
        if drawing is None:
            raise ParameterError("expected a DRAWING (or --recipe map.yaml), got neither")
        the_recipe = BuildRecipe.create(drawing, **given)

    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=True, quiet=quiet)
    with Progress(
        TextColumn("{task.description:<8}"), BarColumn(), TimeElapsedColumn(), console=console, transient=True
    ) as bar:
        task = bar.add_task("build", total=len(STEPS))
        seen: list[str] = []

        def on_step(name: str) -> None:
            if seen:
                bar.advance(task)
            seen.append(name)
            bar.update(task, description=name)

        if bundle is not None:
            from plan2pcd.export import build_bundle

            build_bundle(the_recipe, bundle, tile_size_m=tile_size, force=force, progress=on_step)
            bar.stop()
            if not quiet:
                typer.echo(f"site folder written: {bundle} (autoware/, nav2/, plan2pcd/, README.md)")
            return
        result = build_map(the_recipe, output, force=force, preview=preview, progress=on_step)
    if json_out:
        typer.echo(json.dumps(result.report, indent=2))
    elif not quiet:
        _print_build_summary(result)


def _print_build_summary(result: Any) -> None:
    from rich.console import Console
    from rich.table import Table

    rep = result.report
    fig = rep["figures"]
    table = Table(title="plan2pcd build", show_header=False, title_justify="left")
    table.add_column(style="bold")
    table.add_column()
    table.add_row("map", str(result.map_path))
    table.add_row("recipe", str(result.recipe_path))
    if result.preview_path:
        table.add_row("preview", str(result.preview_path))
    table.add_row("scale", f"{rep['scale']['metres_per_pixel']:.6g} m/px ({rep['scale']['source']})")
    for i, p in enumerate(rep["scale"]["pairs"], 1):
        table.add_row(
            f"  pair {i}",
            f"{p['length_m']:g} m measured, {p['scaled_m']:.4f} m scaled, residual {p['residual_m']:+.4f} m",
        )
    if "survey_poses" in fig:
        what = f"surveyed from {fig['survey_poses']} LiDAR poses, {fig['floor_points']:,} on the floor"
    else:
        what = f"{fig['wall_points_2d']:,} wall points x {fig['z_levels']} levels" + (
            f" + {fig['floor_points']:,} floor" if fig["floor_points"] else ""
        )
    table.add_row("points", f"{fig['points']:,} ({what})")
    lo, hi = fig["bounds_min"], fig["bounds_max"]
    table.add_row("bounds", f"x {lo[0]:.2f}..{hi[0]:.2f}  y {lo[1]:.2f}..{hi[1]:.2f}  z {lo[2]:.2f}..{hi[2]:.2f} m")
    table.add_row("time", f"{sum(rep['timings_s'].values()):.2f} s")
    Console().print(table)


@app.command()
def inspect(
    pcd: Annotated[Path, typer.Argument(help="A PCD file.")],
    json_out: Annotated[bool, typer.Option("--json", help="Print as JSON.")] = False,
) -> None:
    """Points, bounds, fields, encoding and nearest-neighbour spacing of a PCD map."""
    from plan2pcd.inspect import inspect_pcd

    info = inspect_pcd(pcd)
    if json_out:
        typer.echo(json.dumps(info.to_dict(), indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{pcd}", show_header=False, title_justify="left")
    table.add_column(style="bold")
    table.add_column()
    table.add_row("points", f"{info.points:,}")
    table.add_row("fields", " ".join(info.fields))
    table.add_row("encoding", info.encoding)
    lo, hi = info.bounds_min, info.bounds_max
    table.add_row("bounds", f"x {lo[0]:.3f}..{hi[0]:.3f}  y {lo[1]:.3f}..{hi[1]:.3f}  z {lo[2]:.3f}..{hi[2]:.3f} m")
    if info.spacing:
        s = info.spacing
        table.add_row(
            "spacing",
            f"nearest neighbour min {s.min:.3f}  median {s.median:.3f}  mean {s.mean:.3f}  p95 {s.p95:.3f}  "
            f"max {s.max:.3f} m ({s.sampled:,} points)",
        )
    Console().print(table)


@app.command()
def match(
    map_pcd: Annotated[Path, typer.Argument(metavar="MAP", help="The map, a PCD file.")],
    scan_pcd: Annotated[Path, typer.Argument(metavar="SCAN", help="The scan, a PCD file in the sensor frame.")],
    init: Annotated[
        str, typer.Option(help="Initial pose of the sensor in the map: x,y,z,roll,pitch,yaw (or x,y,yaw).")
    ] = "0,0,0,0,0,0",
    deg: Annotated[bool, typer.Option("--deg", help="Angles of --init in degrees (default: radians).")] = False,
    resolution: Annotated[float, typer.Option(help="Map voxel side, metres.")] = 1.0,
    leaf: Annotated[float, typer.Option(help="Scan voxel grid filter, metres (0: off).")] = 2.0,
    step_size: Annotated[float, typer.Option(help="Largest Newton step (More-Thuente line search).")] = 0.1,
    trans_epsilon: Annotated[float, typer.Option(help="Stop when the parameter step is shorter than this.")] = 0.01,
    max_iterations: Annotated[int, typer.Option(help="Most Newton iterations.")] = 30,
    outlier_ratio: Annotated[float, typer.Option(help="NDT outlier ratio.")] = 0.55,
    search: Annotated[NeighborSearch, typer.Option(help="Neighbour voxels of a point.")] = NeighborSearch.KDTREE,
    min_range: Annotated[float | None, typer.Option(help="Drop scan points nearer than this, metres.")] = None,
    max_range: Annotated[float | None, typer.Option(help="Drop scan points farther than this, metres.")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """Align a scan to a map by NDT (PCL's algorithm) and print the pose, TP, NVTL and iterations."""
    from plan2pcd.localize import NdtConfig, match_files
    from plan2pcd.transforms import parse_pose

    config = NdtConfig.create(
        resolution_m=resolution, leaf_m=leaf, step_size=step_size, trans_epsilon=trans_epsilon,
        max_iterations=max_iterations, outlier_ratio=outlier_ratio, search=search, min_range_m=min_range,
        max_range_m=max_range,
    )  # fmt: skip
    result = match_files(map_pcd, scan_pcd, parse_pose(init, degrees=deg), config)
    data = result.to_dict()
    if json_out:
        typer.echo(json.dumps(data))
        return
    import math

    from rich.console import Console
    from rich.table import Table

    table = Table(title="plan2pcd match", show_header=False, title_justify="left")
    table.add_column(style="bold")
    table.add_column()
    table.add_row("position", f"x {data['x']:.4f}  y {data['y']:.4f}  z {data['z']:.4f} m")
    table.add_row(
        "rotation",
        f"roll {math.degrees(data['roll']):.4f}  pitch {math.degrees(data['pitch']):.4f}  "
        f"yaw {math.degrees(data['yaw']):.4f} deg",
    )
    table.add_row("TP", f"{data['transformation_probability']:.4f}")
    table.add_row("NVTL", f"{data['nvtl']:.4f}")
    stop = (
        "converged" if data["converged"] else "stopped at max iterations" if data["hit_max_iterations"] else "stopped"
    )
    table.add_row("iterations", f"{data['iterations']} ({stop})")
    table.add_row("scan points", f"{data['scan_points_used']:,} after the {leaf:g} m filter")
    table.add_row("time", f"{data['elapsed_ms']:.1f} ms align, {data['filter_ms']:.1f} ms filter")
    Console().print(table)


@app.command()
def merge(
    map_pcd: Annotated[
        Path, typer.Argument(metavar="MAP", help="The map, a PCD file (its recipe MAP.yaml beside it).")
    ],
    scan: Annotated[Path, typer.Argument(metavar="SCAN", help="The scan: PLY, OBJ, PCD, LAS/LAZ, E57, XYZ or PTS.")],
    output: Annotated[Path, typer.Option("--output", "-o", help="The merged map to write.")],
    at: Annotated[
        str | None, typer.Option(help="Rough pose of the scan in the map: x,y,yaw (metres, degrees).")
    ] = None,
    z: Annotated[float, typer.Option(help="Height of the scan's origin in the map, metres.")] = 0.0,
    match_: Annotated[
        list[str] | None,
        typer.Option("--match", help='"SX,SY MX,MY": a scan point and the map point it is (twice or more).'),
    ] = None,
    units: Annotated[str, typer.Option(help="Units of the scan file: m, cm, mm, ft, in.")] = "m",
    up: Annotated[str, typer.Option(help="The scan's up axis: z, or y (phone and tablet apps).")] = "z",
    replace_footprint: Annotated[
        bool, typer.Option("--replace-footprint", help="Remove map points under the scanned object.")
    ] = False,
    keyframe_radius: Annotated[
        float | None,
        typer.Option(help="Scan points this near a map point duplicate it and are dropped [default: gap]."),
    ] = None,
    min_fitness: Annotated[float, typer.Option(help="Least share of the scan that must overlap the map.")] = 0.2,
    accept: Annotated[bool, typer.Option("--accept", help="Merge even when the fit is poor or ambiguous.")] = False,
    no_refine: Annotated[
        bool, typer.Option("--no-refine", help="Use the given pose as it is (no registration).")
    ] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing outputs.")] = False,
    preview: Annotated[Path | None, typer.Option(help="PNG: top and side views before and after refinement.")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Place a tablet scan into a map (registration refines the rough pose) and write the merged map."""
    from plan2pcd.merge import merge_scan, pose_from_at, pose_from_correspondences

    if (at is None) == (not match_):
        raise ParameterError('expected a rough pose: --at x,y,yaw, or two --match "SX,SY MX,MY" (one of them)')
    if at is not None:
        x, y, yaw = _floats(at, 3, "--at as x,y,yaw (metres, degrees)")
        t0 = pose_from_at(x, y, yaw, z)
    else:
        pairs = [_floats(m, 4, '--match as "SX,SY MX,MY"') for m in match_ or []]
        t0 = pose_from_correspondences([p[:2] for p in pairs], [p[2:] for p in pairs], z)
    rep = merge_scan(
        map_pcd, scan, output, T_map_scan_init=t0, units=units, up=up, replace_footprint=replace_footprint,
        keyframe_radius_m=keyframe_radius, min_fitness=min_fitness, accept=accept, refine=not no_refine, force=force,
        preview=preview,
    )  # fmt: skip
    if json_out:
        typer.echo(json.dumps(rep.to_dict()))
        return
    from plan2pcd.transforms import xyzrpy_from_matrix

    p = rep.placement
    x, y, zz, _, _, yaw = xyzrpy_from_matrix(p.T_map_scan)
    typer.echo(f"placed at x {x:.3f} y {y:.3f} z {zz:.3f} m, yaw {math.degrees(yaw):.2f} deg: {p.verdict} ({p.reason})")
    typer.echo(
        f"added {rep.outcome.added:,} points, dropped {rep.outcome.keyframe_dropped:,} that duplicate the map, "
        f"removed {rep.outcome.map_removed:,} map points; wrote {rep.output} and {rep.recipe_path}"
        + ("" if rep.rebuildable else " (a record only: the base map has no matching recipe)")
    )


@app.command()
def update(
    map_pcd: Annotated[
        Path, typer.Argument(metavar="MAP", help="The map, a PCD file (its recipe MAP.yaml beside it).")
    ],
    region: Annotated[str, typer.Option(help='The region: "X1,Y1 X2,Y2 X3,Y3 ..." in map metres (or pixels).')],
    output: Annotated[Path, typer.Option("--output", "-o", help="The updated map to write.")],
    pixels: Annotated[bool, typer.Option("--pixels", help="The region's corners are drawing pixels.")] = False,
    remove: Annotated[bool, typer.Option("--remove", help="Remove everything in the region.")] = False,
    drawing: Annotated[
        Path | None, typer.Option(help="Rebuild the region from this updated drawing (the map's recipe otherwise).")
    ] = None,
    scan: Annotated[Path | None, typer.Option(help="Insert this scan in the region (with --at).")] = None,
    at: Annotated[str | None, typer.Option(help="Rough pose of the scan: x,y,yaw (metres, degrees).")] = None,
    z: Annotated[float, typer.Option(help="Height of the scan's origin, metres.")] = 0.0,
    units: Annotated[str, typer.Option(help="Units of the scan file: m, cm, mm, ft, in.")] = "m",
    up: Annotated[str, typer.Option(help="The scan's up axis: z or y.")] = "z",
    no_refine: Annotated[bool, typer.Option("--no-refine", help="Use the scan's pose as given.")] = False,
    accept: Annotated[bool, typer.Option("--accept", help="Insert the scan even when its fit is poor.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing outputs.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Change a map inside a region only: remove, rebuild from an updated drawing, or insert a scan."""
    from plan2pcd.merge import pose_from_at
    from plan2pcd.update import parse_polygon, update_map

    chosen = [name for name, on in (("--remove", remove), ("--drawing", drawing), ("--scan", scan)) if on]
    if len(chosen) != 1:
        raise ParameterError(f"expected one of --remove, --drawing, --scan, got {', '.join(chosen) or 'none'}")
    action = {"--remove": "remove", "--drawing": "drawing", "--scan": "scan"}[chosen[0]]
    t0 = None
    if action == "scan":
        if at is None:
            raise ParameterError("--scan needs the scan's rough pose: --at x,y,yaw")
        x, y, yaw = _floats(at, 3, "--at as x,y,yaw (metres, degrees)")
        t0 = pose_from_at(x, y, yaw, z)
    rep = update_map(
        map_pcd, output, parse_polygon(region), action=action, pixels=pixels, drawing=drawing, scan=scan,
        T_map_scan_init=t0, units=units, up=up, refine=not no_refine, accept=accept, force=force,
    )  # fmt: skip
    if json_out:
        typer.echo(json.dumps(rep.to_dict()))
        return
    typer.echo(
        f"{rep.action}: removed {rep.removed:,} and added {rep.added:,} points in the region, kept {rep.kept:,} "
        f"outside it unchanged; wrote {rep.output} and {rep.recipe_path} in {rep.elapsed_s:.2f} s"
        + ("" if rep.rebuildable else " (a record only: the map has no matching recipe)")
    )


@app.command()
def diff(
    old: Annotated[Path, typer.Argument(help="The old map, a PCD file.")],
    new: Annotated[Path, typer.Argument(help="The new map, a PCD file.")],
    tolerance: Annotated[float, typer.Option(help="Points nearer than this (metres) count as the same.")] = 1e-4,
    preview: Annotated[Path | None, typer.Option(help="PNG: top view with removed and added points.")] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite the preview.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """What changed between two maps, and where."""
    from plan2pcd.update import diff_maps

    d = diff_maps(old, new, tolerance, preview, force)
    if json_out:
        typer.echo(json.dumps(d.to_dict()))
        return
    typer.echo(f"unchanged {d.unchanged:,}, removed {d.removed:,}, added {d.added:,} points")
    for name, box in (("removed", d.bounds_removed), ("added", d.bounds_added)):
        if box:
            typer.echo(f"  {name} within x {box[0]:.2f}..{box[3]:.2f}, y {box[1]:.2f}..{box[4]:.2f}, "
                       f"z {box[2]:.2f}..{box[5]:.2f} m")  # fmt: skip
    for cell in d.changed_cells[:10]:
        typer.echo(f"  1 m cell at x {cell['x']:.1f}, y {cell['y']:.1f}: -{cell['removed']:,} +{cell['added']:,}")


@app.command()
def simulate(
    scene: Annotated[Path, typer.Argument(help="The scene YAML (the true building).")],
    out: Annotated[Path, typer.Option("--out", help="Folder to write into.")],
    test_points: Annotated[
        str | None, typer.Option(help="Visit the scene's test points in this order, e.g. C,F,B,E,A,D.")
    ] = None,
    dwell: Annotated[float, typer.Option(help="Seconds at each test point.")] = 10.0,
    speed: Annotated[float, typer.Option(help="Speed between test points, m/s.")] = 0.5,
    trajectory: Annotated[
        Path | None, typer.Option(help="A trajectory YAML (test points or a path of via points).")
    ] = None,
    lidar: Annotated[str, typer.Option(help="vlp16, or a LiDAR model YAML.")] = "vlp16",
    fmt: Annotated[str, typer.Option("--format", help="bag (ROS 2, mcap) or pcd (a folder of PCD files).")] = "bag",
    topic: Annotated[str, typer.Option(help="Topic of the PointCloud2 messages in the bag.")] = "/points_raw",
    seed: Annotated[int, typer.Option(help="Seed of the range noise.")] = 0,
    lidar_map_voxel: Annotated[float, typer.Option(help="Voxel of the LiDAR map (0: no map).")] = 0.2,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing outputs.")] = False,
) -> None:
    """Simulate LiDAR scans in a scene along a trajectory: a bag or PCD folder, ground truth and a LiDAR map."""
    from plan2pcd.sim import load_lidar, trajectory_from_options
    from plan2pcd.sim import simulate as run

    traj = trajectory_from_options(test_points, dwell, speed, trajectory)
    rep = run(scene, out, trajectory=traj, lidar=load_lidar(lidar), fmt=fmt, seed=seed,
              lidar_map_voxel_m=lidar_map_voxel or None, topic=topic, force=force)  # fmt: skip
    typer.echo(f"{rep.scans:,} scans over {rep.duration_s:.1f} s ({rep.scans_per_s:.0f} scans/s): {rep.output}, "
               f"{rep.ground_truth}" + (f", {rep.lidar_map}" if rep.lidar_map else ""))  # fmt: skip


@app.command()
def evaluate(
    maps: Annotated[list[Path], typer.Option("--map", help="A map (PCD) to judge; repeatable.")],
    scans: Annotated[Path, typer.Option(help="A bag (ROS 1 .bag, ROS 2 folder, .mcap, .db3) or a PCD folder.")],
    out: Annotated[Path, typer.Option(help="Folder for the results.")],
    topic: Annotated[str | None, typer.Option(help="PointCloud2 topic [default: the only one].")] = None,
    ground_truth: Annotated[Path | None, typer.Option(help="True sensor poses, TUM format.")] = None,
    init: Annotated[str | None, typer.Option(help="Initial pose x,y,yaw (deg) [default: the first true pose].")] = None,
    resolution: Annotated[float, typer.Option(help="NDT voxel side, metres.")] = 1.0,
    leaf: Annotated[float, typer.Option(help="Scan voxel grid filter, metres.")] = 2.0,
    min_tp: Annotated[float, typer.Option(help="A frame with a lower TP is a failure.")] = 1.0,
    max_jump: Annotated[float, typer.Option(help="A result this far (m) from its prediction is a failure.")] = 1.0,
    max_error: Annotated[float, typer.Option(help="With ground truth: an error above this (m) is a failure.")] = 0.5,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Localize every scan of a recording on each map, as Autoware's ndt_matching does; tables and plots."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from plan2pcd.evaluate import FailureRules, parse_init, summary_table
    from plan2pcd.evaluate import evaluate as run
    from plan2pcd.localize import NdtConfig

    cfg = NdtConfig.create(resolution_m=resolution, leaf_m=leaf)
    rules = FailureRules(min_tp=min_tp, max_jump_m=max_jump, max_error_m=max_error)
    console = Console(stderr=True, quiet=quiet)
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                  console=console, transient=True) as bar:  # fmt: skip
        tasks: dict[str, Any] = {}

        def on(name: str, done: int, total: int) -> None:
            if name not in tasks:
                tasks[name] = bar.add_task(name, total=total)
            bar.update(tasks[name], completed=done)

        ev = run(maps, scans, out, topic=topic, ground_truth=ground_truth,
                 T_init=parse_init(init) if init else None, config=cfg, rules=rules, progress=on)  # fmt: skip
    typer.echo(summary_table(ev.summary))
    typer.echo(f"results in {ev.out_dir}: summary.md, summary.json, frames_*.csv/json, tp.png, error.png, top_*.png")


experiment_app = typer.Typer(help="Reproduce published experiments.", no_args_is_help=True)
app.add_typer(experiment_app, name="experiment")


@experiment_app.command("paper")
def experiment_paper(
    out: Annotated[Path, typer.Option(help="Folder for the maps, results and figures.")],
    repetitions: Annotated[int, typer.Option(help="Runs of the test-point drive (different noise).")] = 5,
    dwell: Annotated[float, typer.Option(help="Seconds at each test point.")] = 10.0,
    seed: Annotated[int, typer.Option(help="Seed of the first run.")] = 0,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress.")] = False,
) -> None:
    """The paper's Table 1 / Fig. 12 study on the bundled factory, with pose errors and the wall modes."""
    from rich.console import Console

    from plan2pcd.evaluate import summary_table
    from plan2pcd.experiment import paper_experiment

    console = Console(stderr=True, quiet=quiet)
    with console.status("experiment") as status:
        res = paper_experiment(out, repetitions=repetitions, dwell_s=dwell, seed=seed,
                               progress=lambda text: status.update(text))  # fmt: skip
    typer.echo(summary_table(res.summary))
    typer.echo(f"{res.seconds:.0f} s; results in {res.out_dir}: summary.md, summary.json, fig12_*.png, maps/")


@app.command("recommend-gap")
def recommend_gap_cmd(
    drawing: Annotated[Path | None, typer.Argument(help="The drawing (or --recipe).")] = None,
    recipe: Annotated[Path | None, typer.Option(help="A build recipe (the map.yaml beside a map).")] = None,
    metres_per_pixel: Annotated[float | None, typer.Option(help="Scale: metres per pixel.")] = None,
    dpi: Annotated[float | None, typer.Option(help="Scale: scan resolution, with --drawing-scale.")] = None,
    drawing_scale: Annotated[float | None, typer.Option(help="Scale: N of a 1:N drawing, with --dpi.")] = None,
    walls: Annotated[WallMode | None, typer.Option(help="Wall mode of the maps to compare.")] = None,
    scene: Annotated[Path | None, typer.Option(help="The true building (scene YAML) [default: the drawing's].")] = None,
    gaps: Annotated[str, typer.Option(help="Candidate gaps, metres.")] = "0.5,0.4,0.3,0.2,0.1",
    seed: Annotated[int, typer.Option(help="Seed of the simulated scans.")] = 0,
) -> None:
    """Simulate scans in the drawing's building and report the gap that localizes best, with the table."""
    from plan2pcd.recipe import BuildRecipe, load_recipe
    from plan2pcd.recommend import recommend_gap
    from plan2pcd.sim import load_scene

    if recipe is not None:
        the_recipe = load_recipe(recipe)
        if walls is not None:
            the_recipe = the_recipe.model_copy(
                update={"sampling": the_recipe.sampling.model_copy(update={"walls": walls})}
            )
    elif drawing is not None:
        opts = {k: v for k, v in {"metres_per_pixel": metres_per_pixel, "dpi": dpi, "drawing_scale": drawing_scale,
                                  "walls": walls}.items() if v is not None}  # fmt: skip
        the_recipe = BuildRecipe.create(drawing, **opts)
    else:
        raise ParameterError("expected a DRAWING (or --recipe map.yaml), got neither")
    cand = tuple(_floats(gaps, len(gaps.split(",")), "--gaps as G1,G2,... metres"))
    rec = recommend_gap(the_recipe, load_scene(scene) if scene else None, cand, seed=seed)
    typer.echo(rec.table())
    typer.echo(f"recommended gap: {rec.gap_m:g} m (by median pose error over {rec.scans} simulated VLP-16 scans)")


@app.command()
def export(
    map_pcd: Annotated[Path, typer.Argument(metavar="MAP", help="The map, a PCD file.")],
    autoware: Annotated[Path | None, typer.Option(help="Write an Autoware map folder here.")] = None,
    tile_size: Annotated[float, typer.Option(help="Autoware tiles: side in whole metres.")] = 20.0,
    single: Annotated[bool, typer.Option("--single", help="Autoware: one pointcloud_map.pcd, no tiles.")] = False,
    downsample: Annotated[
        float | None, typer.Option(help="Autoware: also a downsampled map at this voxel (m).")
    ] = None,
    nav2: Annotated[
        Path | None, typer.Option(help="Write Nav2's map.pgm and map.yaml here (needs the recipe).")
    ] = None,
    nav2_resolution: Annotated[float, typer.Option(help="Nav2 map resolution, metres per cell.")] = 0.05,
    ply: Annotated[Path | None, typer.Option(help="Write the map as PLY (CloudCompare and other viewers).")] = None,
    force: Annotated[bool, typer.Option("--force", help="Replace existing outputs.")] = False,
) -> None:
    """Export a map for Autoware (one file or tiles with metadata), Nav2 (PGM + YAML) or viewers (PLY)."""
    from plan2pcd.build import recipe_path_for
    from plan2pcd.export import export_autoware, export_nav2, export_ply
    from plan2pcd.pcd import read_pcd
    from plan2pcd.recipe import load_recipe

    if autoware is None and nav2 is None and ply is None:
        raise ParameterError("expected --autoware DIR, --nav2 DIR or --ply FILE (or several)")
    cloud = read_pcd(map_pcd)
    if autoware is not None:
        rep = export_autoware(cloud.points, autoware, tile_size_m=None if single else tile_size,
                              downsample_m=downsample, force=force)  # fmt: skip
        what = f"{len(rep.tiles)} tiles" if rep.tiles else "pointcloud_map.pcd"
        typer.echo(f"Autoware map: {autoware} ({what}, {rep.points:,} points)")
    if nav2 is not None:
        rpath = recipe_path_for(map_pcd)
        if not rpath.is_file():
            raise ParameterError(f"a Nav2 map is made from the drawing: expected the recipe {rpath} beside the map")
        typer.echo(f"Nav2 map: {export_nav2(load_recipe(rpath), nav2, resolution_m=nav2_resolution, force=force)}")
    if ply is not None:
        export_ply(cloud.points, ply, force=force)
        typer.echo(f"PLY: {ply}")


@app.command()
def sample(
    folder: Annotated[Path, typer.Argument(help="Folder to write the sample into (created if missing).")],
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing files.")] = False,
) -> None:
    """Write the bundled sample factory drawing, its ground truth and a build recipe into FOLDER."""
    from plan2pcd.sample import write_sample

    for path in write_sample(folder, force=force):
        typer.echo(str(path))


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
        if type(exc).__name__ == "NoArgsIsHelpError" and ctx is not None:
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
