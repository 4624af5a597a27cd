"""``plan2pcd build``, ``inspect``, ``export`` and ``sample``: maps from drawings, and what robots load."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from plan2pcd.cli.app import app
from plan2pcd.cli.options import (
    HEIGHT,
    INK,
    OUT,
    SAMPLING,
    SCALE,
    SOURCE,
    floats,
    help_default,
    parse_area,
    parse_layers,
    parse_pair,
    parse_rect,
    print_json,
    progress_console,
)
from plan2pcd.errors import ParameterError
from plan2pcd.modes import Binarization, InkClass, InkMode, InsideClass, LengthUnit, PcdEncoding, WallMode
from plan2pcd.recipe.model import Extrusion, Preprocess, Sampling, Scale


@app.command()
def build(
    drawing: Annotated[
        Path | None,
        typer.Argument(
            help="The drawing: an image (PNG, JPEG, TIFF, BMP, PGM), a DXF file, a PDF page, an IFC model, or a ROS "
            "map_server YAML (an occupancy map)."
        ),
    ] = None,
    output: Annotated[
        Path | None,
        typer.Option("--output", "-o", help="The PCD map to write [default: map.pcd].", rich_help_panel=OUT),
    ] = None,
    recipe: Annotated[
        Path | None,
        typer.Option(
            help="Rebuild from a recipe (the map.yaml written beside a map): exactly, or with the options given "
            "beside it changed.",
            rich_help_panel=OUT,
        ),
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
        typer.Option(
            help="Write a site folder instead of -o: Autoware map (tiles), Nav2 map, recipe, preview.",
            rich_help_panel=OUT,
        ),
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
            help='Scale: "X1,Y1 X2,Y2 LENGTH", two pixel positions and their true distance, in metres or with a '
            """unit: 4.2, 420cm, 4200mm, 10'1", 3' 6 1/2". Repeatable: least squares, with each pair's residual """
            "in the report.",
            rich_help_panel=SCALE,
        ),
    ] = None,
    area: Annotated[
        str | None,
        typer.Option(
            help='Scale: "X1,Y1 X2,Y2 X3,Y3 ... AREA", a room\'s corners in pixels (in order around it) and its '
            "true area: m², or with a unit (24.5m2, 263sqft).",
            rich_help_panel=SCALE,
        ),
    ] = None,
    max_pair_residual: Annotated[
        float | None,
        typer.Option(
            help=help_default(Scale, "max_pair_residual", "With several pairs, a pair whose residual is above this "
                              "share of its length stops the build."),
            rich_help_panel=SCALE,
        ),
    ] = None,
    accept_residuals: Annotated[
        bool, typer.Option("--accept-residuals", help="Build with pairs that disagree.", rich_help_panel=SCALE)
    ] = False,
    origin: Annotated[
        str | None,
        typer.Option(
            help="X,Y: the pixel that becomes the map origin [default: bottom-left corner]; for DXF in drawing "
            "units, for PDF in page points, for IFC in metres [default: the file's own origin].",
            rich_help_panel=SCALE,
        ),
    ] = None,
    rotate: Annotated[
        float | None, typer.Option(help="Rotate the map by DEG about the origin, anticlockwise.", rich_help_panel=SCALE)
    ] = None,
    binarization: Annotated[
        Binarization | None,
        typer.Option(
            help=help_default(Preprocess, "binarization", "How ink is told from paper (edges: where the colour "
                         "changes, for colour-coded plans)."), rich_help_panel=INK
        ),
    ] = None,
    threshold: Annotated[
        int | None,
        typer.Option(help="Fixed binarization: pixels darker than this (0-255) are ink.", rich_help_panel=INK),
    ] = None,
    block_size: Annotated[
        int | None,
        typer.Option(
            help=help_default(Preprocess, "block_size_px", "Adaptive binarization: window, odd px."),
            rich_help_panel=INK,
        ),
    ] = None,
    adaptive_offset: Annotated[
        float | None,
        typer.Option(
            help=help_default(Preprocess, "adaptive_offset", "Adaptive binarization: offset."), rich_help_panel=INK
        ),
    ] = None,
    edge_step: Annotated[
        int | None,
        typer.Option(
            help=help_default(Preprocess, "edge_step", "Edge binarization: neighbouring pixels whose colours differ "
                              "by more than this (0-255, any channel) give ink, the darker of the two."),
            rich_help_panel=INK,
        ),
    ] = None,
    invert: Annotated[bool, typer.Option("--invert", help="Light ink on dark paper.", rich_help_panel=INK)] = False,
    wall_color: Annotated[
        str | None, typer.Option(help="Take only ink of this colour as wall: #RRGGBB or R,G,B.", rich_help_panel=INK)
    ] = None,
    color_tolerance: Annotated[
        float | None,
        typer.Option(
            help=help_default(Preprocess, "color_tolerance", "RGB distance for --wall-color."), rich_help_panel=INK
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
    ink: Annotated[
        InkMode | None,
        typer.Option(
            help=help_default(
                Preprocess, "ink", "classify: only ink told apart as walls and columns is wall; all: every pixel."
            ),
            rich_help_panel=INK,
        ),
    ] = None,
    max_wall_thickness: Annotated[
        float | None,
        typer.Option(
            help=help_default(
                Preprocess, "max_wall_thickness_m", "--ink classify: walls are at most this thick (metres)."
            ),
            rich_help_panel=INK,
        ),
    ] = None,
    occupied_inside: Annotated[
        InsideClass | None,
        typer.Option(
            help=help_default(
                Preprocess, "occupied_inside", "Occupancy maps: the class of the occupied cells inside the building, "
                "away from its outer walls (machines: up to --machine-height; furniture; walls)."
            ),
            rich_help_panel=INK,
        ),
    ] = None,
    envelope_depth: Annotated[
        float | None,
        typer.Option(
            help=help_default(
                Preprocess, "envelope_m", "With --occupied-inside: occupied cells within this of the building's "
                "outside (m; openings up to --floor-close closed) are its outer walls."
            ),
            rich_help_panel=INK,
        ),
    ] = None,
    keep: Annotated[
        list[InkClass] | None,
        typer.Option(
            help="--ink classify: keep this class of ink too (door, text, dimension, dashed, fill as wall; "
            "furniture at --furniture-height). Repeatable.",
            rich_help_panel=INK,
        ),
    ] = None,
    classes: Annotated[
        list[str] | None,
        typer.Option(
            "--class",
            help="NAME=#RRGGBB: ink of this colour (within --color-tolerance) is of class NAME (walls, columns, "
            "windows, doors, furniture, machines, annotation), whatever its shape; the rest goes by --ink. "
            "Repeatable.",
            rich_help_panel=INK,
        ),
    ] = None,
    scanned: Annotated[
        bool,
        typer.Option(
            "--scanned",
            help="A scanned sheet: even out the paper's light (shadows, show-through) before finding the ink, and "
            "report the sheet's skew, frame and title block with the --rotate, --crop and --ignore that handle them.",
            rich_help_panel=INK,
        ),
    ] = False,
    walls: Annotated[
        WallMode | None,
        typer.Option(
            help=help_default(
                Sampling,
                "walls",
                "fill: every wall pixel (the paper's); outline: wall faces only; faces: the faces toward the "
                "building's inside, over its floor; survey: what a virtual LiDAR sees; auto: the survey of a building "
                "of at most 300 poses that it covers, else faces.",
            ),
            rich_help_panel=SAMPLING,
        ),
    ] = None,
    gap: Annotated[
        float | None,
        typer.Option(help=help_default(Sampling, "gap_m", "Point spacing in metres."), rich_help_panel=SAMPLING),
    ] = None,
    spacing_tolerance: Annotated[
        float | None,
        typer.Option(
            help=help_default(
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
        typer.Option(help=help_default(Extrusion, "z_min_m", "Lowest wall points, metres."), rich_help_panel=HEIGHT),
    ] = None,
    height: Annotated[
        float | None,
        typer.Option(help=help_default(Extrusion, "height_m", "Highest wall points, metres."), rich_help_panel=HEIGHT),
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
            help=help_default(
                Extrusion, "floor_close_m", "Openings narrower than this (m) close the building for --floor and faces."
            ),
            rich_help_panel=HEIGHT,
        ),
    ] = None,
    ceiling: Annotated[
        float | None, typer.Option(help="--walls survey: a ceiling at this height (m).", rich_help_panel=HEIGHT)
    ] = None,
    furniture_height: Annotated[
        float | None,
        typer.Option(
            help=help_default(Extrusion, "furniture_height_m", "Furniture (kept or by colour) up to this, m above "
                              "z-min."),
            rich_help_panel=HEIGHT,
        ),
    ] = None,
    machine_height: Annotated[
        float | None,
        typer.Option(
            help=help_default(Extrusion, "machine_height_m", "Machines (--class machines=...) up to this, m above "
                              "z-min."),
            rich_help_panel=HEIGHT,
        ),
    ] = None,
    sill: Annotated[
        float | None,
        typer.Option(
            help=help_default(Extrusion, "sill_m", "Windows (--class windows=...): wall below this, m above z-min."),
            rich_help_panel=HEIGHT,
        ),
    ] = None,
    head: Annotated[
        float | None,
        typer.Option(help=help_default(Extrusion, "head_m", "Windows: wall above this, m above z-min."),
                     rich_help_panel=HEIGHT),
    ] = None,
    survey_spacing: Annotated[
        float | None,
        typer.Option(
            help=help_default(Sampling, "survey_spacing_m", "--walls survey: grid of LiDAR poses (m)."),
            rich_help_panel=SAMPLING,
        ),
    ] = None,
    survey_height: Annotated[
        float | None,
        typer.Option(
            help=help_default(Sampling, "survey_height_m", "--walls survey: LiDAR height (m)."),
            rich_help_panel=SAMPLING,
        ),
    ] = None,
    survey_clearance: Annotated[
        float | None,
        typer.Option(
            help=help_default(Sampling, "survey_clearance_m", "--walls survey: distance from walls (m)."),
            rich_help_panel=SAMPLING,
        ),
    ] = None,
    survey_seed: Annotated[
        list[str] | None,
        typer.Option(
            help="--walls survey: X,Y (m), a point of the free space to survey. Repeatable.", rich_help_panel=SAMPLING
        ),
    ] = None,
    accept_partial: Annotated[
        bool,
        typer.Option(
            "--accept-partial",
            help="--walls survey: build even when the survey saw less than 90% of the walls (the report says so).",
            rich_help_panel=SAMPLING,
        ),
    ] = False,
    survey_lidar: Annotated[
        str | None,
        typer.Option(help="--walls survey: vlp16 or a LiDAR YAML [default: vlp16].", rich_help_panel=SAMPLING),
    ] = None,
    units: Annotated[
        LengthUnit | None,
        typer.Option(help="DXF: the drawing unit [default: the file's $INSUNITS].", rich_help_panel=SOURCE),
    ] = None,
    layer: Annotated[
        list[str] | None,
        typer.Option(
            help="DXF, or PDF plotted with layers: CLASS=PATTERN, the layers (glob, any case) of a class (walls, "
            "columns, windows, doors, furniture, machines, annotation), before the names plan2pcd knows (see "
            "plan2pcd layers). Repeatable.",
            rich_help_panel=SOURCE,
        ),
    ] = None,
    paper_space: Annotated[
        bool, typer.Option("--paper-space", help="DXF: read the paper space layouts too.", rich_help_panel=SOURCE)
    ] = False,
    page: Annotated[
        int | None, typer.Option(help="PDF: the page, from 1 [default: 1].", rich_help_panel=SOURCE)
    ] = None,
    storey: Annotated[
        str | None,
        typer.Option(help="IFC: the storey by name [default: the only one, else the lowest with walls].",
                     rich_help_panel=SOURCE),
    ] = None,
    pcd_format: Annotated[
        PcdEncoding | None, typer.Option("--format", help="PCD encoding [default: binary].", rich_help_panel=OUT)
    ] = None,
    intensity: Annotated[
        float | None, typer.Option(help="Add an intensity field with this value.", rich_help_panel=OUT)
    ] = None,
) -> None:
    """Build a PCD map from a drawing (or rebuild one from its recipe)."""
    from plan2pcd.drawing.colours import parse_classes
    from plan2pcd.pipeline.build import STEPS, build_map
    from plan2pcd.recipe.model import recipe_from
    from plan2pcd.validation import parse_colour

    if bundle is not None and output is not None:
        raise ParameterError("expected -o FILE.pcd or --bundle DIR, got both: a bundle holds its own map")
    options: dict[str, Any] = {
        "metres_per_pixel": metres_per_pixel,
        "dpi": dpi,
        "drawing_scale": drawing_scale,
        "pairs": [parse_pair(p) for p in pair] if pair else None,
        "area": parse_area(area) if area else None,
        "max_pair_residual": max_pair_residual,
        "accept_residuals": accept_residuals or None,
        **_origin_option(origin, drawing, recipe),
        "rotate_deg": rotate,
        "binarization": binarization,
        "threshold": threshold,
        "block_size_px": block_size,
        "adaptive_offset": adaptive_offset,
        "edge_step": edge_step,
        "invert": invert or None,
        "wall_color": parse_colour(wall_color) if wall_color else None,
        "color_tolerance": color_tolerance,
        "min_area_px": min_area,
        "min_thickness_px": min_thickness,
        "ignore": [parse_rect(r, "--ignore") for r in ignore] if ignore else None,
        "crop": parse_rect(crop, "--crop") if crop else None,
        "ink": ink,
        "max_wall_thickness_m": max_wall_thickness,
        "keep": keep,
        "occupied_inside": occupied_inside,
        "envelope_m": envelope_depth,
        "classes": parse_classes(classes) if classes else None,
        "scanned": scanned or None,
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
        "furniture_height_m": furniture_height,
        "machine_height_m": machine_height,
        "sill_m": sill,
        "head_m": head,
        "survey_spacing_m": survey_spacing,
        "survey_height_m": survey_height,
        "survey_clearance_m": survey_clearance,
        "survey_seeds_m": [tuple(floats(p, 2, "--survey-seed as X,Y in metres")) for p in survey_seed]
        if survey_seed
        else None,
        "survey_lidar": survey_lidar,
        "survey_accept_partial": accept_partial or None,
        "units": units,
        "layers": parse_layers(layer) if layer else None,
        "paper_space": paper_space or None,
        "page": page,
        "storey": storey,
        "format": pcd_format,
        "intensity": intensity,
    }
    the_recipe = recipe_from(drawing, recipe, **options)
    changed = sorted(k for k, v in options.items() if v is not None) if recipe is not None else []

    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    console = progress_console(quiet)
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
            from plan2pcd.pipeline.bundle import build_bundle

            build_bundle(the_recipe, bundle, tile_size_m=tile_size, force=force, progress=on_step)
            bar.stop()
            if not quiet:
                typer.echo(f"site folder written: {bundle} (autoware/, nav2/, plan2pcd/, README.md)")
            return
        result = build_map(the_recipe, output or Path("map.pcd"), force=force, preview=preview, progress=on_step,
                           changed_options=changed)  # fmt: skip
    if json_out:
        print_json(result.report.to_dict())
    elif not quiet:
        _print_build_summary(result)


def _origin_option(origin: str | None, drawing: Path | None, recipe: Path | None) -> dict[str, Any]:
    """``--origin`` as the recipe field it sets: a pixel of an image (or a scanned page), a point in the units
    of a DXF, PDF or IFC file."""
    from plan2pcd.modes import DrawingKind, drawing_kind

    if not origin:
        return {}
    if drawing is None and recipe is not None:
        from plan2pcd.recipe.model import load_recipe

        drawing = load_recipe(recipe).drawing
    if drawing is not None and drawing_kind(drawing) in (DrawingKind.DXF, DrawingKind.PDF, DrawingKind.IFC):
        return {"origin": tuple(floats(origin, 2, "--origin as X,Y in the drawing's units"))}
    return {"origin_px": tuple(floats(origin, 2, "--origin as X,Y in pixels"))}


def _print_build_summary(result: Any) -> None:
    from rich.console import Console
    from rich.table import Table

    rep = result.report.to_dict()
    fig = rep["figures"]
    table = Table(title="plan2pcd build", show_header=False, title_justify="left")
    table.add_column(style="bold")
    table.add_column()
    table.add_row("map", str(result.map_path))
    table.add_row("recipe", str(result.recipe_path))
    if result.preview_path:
        table.add_row("preview", str(result.preview_path))
    if "exif_applied" in rep["drawing"]:
        table.add_row("drawing", rep["drawing"]["exif_applied"])
    table.add_row("scale", f"{rep['scale']['metres_per_pixel']:.6g} m/px ({rep['scale']['source']})")
    for i, p in enumerate(rep["scale"]["pairs"], 1):
        table.add_row(
            f"  pair {i}",
            f"{p['length_m']:g} m measured, {p['scaled_m']:.4f} m scaled, residual {p['residual_m']:+.4f} m",
        )
    if "survey_poses" in fig:
        what = f"surveyed from {fig['survey_poses']} LiDAR poses, {fig['floor_points']:,} on the floor"
        partial = " (partial, accepted)" if fig["survey_partial_accepted"] else ""
        seen = f"{fig['survey_coverage']:.1%} of the walls seen{partial}"
        missed = len(fig["survey_rooms_missed"])
        table.add_row("survey", f"{seen}, {fig['survey_rooms']} rooms, {missed} without a pose")
    else:
        levels = "each class at its own levels" if len(fig.get("classes", {})) > 1 else f"{fig['z_levels']} levels"
        what = f"{fig['wall_points_2d']:,} wall points x {levels}" + (
            f" + {fig['floor_points']:,} floor" if fig["floor_points"] else ""
        )
    table.add_row("points", f"{fig['points']:,} ({what})")
    for name, c in fig.get("classes", {}).items():
        z = ", ".join(f"{lo:g}..{hi:g}" for lo, hi in c["z_m"])
        table.add_row(f"  {name}", f"{c['points']:,} points from {c['pixels']:,} px, z {z} m")
    if "walls_reason" in fig:
        table.add_row("walls", fig["walls_reason"])
    sheet = fig.get("sheet")
    if sheet is not None:
        found = f"skew {sheet['skew_deg']:+.2f} deg"
        found += ", a frame" if sheet["frame_inside_px"] else ""
        found += ", a title block" if sheet["title_block_px"] else ""
        give = " ".join(sheet["suggested_options"])
        table.add_row("scanned sheet", found + (f"; to straighten and leave them out: {give}" if give else ""))
    tint = fig.get("source", {}).get("flat_tint_share")
    if tint is not None:
        give = " ".join(fig["source"]["suggested_options"])
        table.add_row("colour zones", f"{tint:.0%} of the sheet is flat tint, a plan of coloured zones: their borders "
                                      f"are walls a grey threshold misses; to take them: {give}")  # fmt: skip
    lo, hi = fig["bounds_min"], fig["bounds_max"]
    table.add_row("bounds", f"x {lo[0]:.2f}..{hi[0]:.2f}  y {lo[1]:.2f}..{hi[1]:.2f}  z {lo[2]:.2f}..{hi[2]:.2f} m")
    table.add_row("time", f"{sum(rep['timings_s'].values()):.2f} s")
    Console().print(table)


@app.command()
def layers(
    drawing: Annotated[Path, typer.Argument(help="A DXF file.")],
    units: Annotated[
        LengthUnit | None, typer.Option(help="The drawing unit [default: the file's $INSUNITS].")
    ] = None,
    layer: Annotated[
        list[str] | None,
        typer.Option(help="CLASS=PATTERN, as plan2pcd build takes it: the classes the build would give. Repeatable."),
    ] = None,
    paper_space: Annotated[bool, typer.Option("--paper-space", help="Count the paper space layouts too.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the layers as JSON.")] = False,
) -> None:
    """The layers of a DXF file: entities, extents, length of lines, and the class a build gives each."""
    from plan2pcd.io.dxf import dxf_layers

    found, _, words = dxf_layers(drawing, units=units, paper_space=paper_space,
                                 layers={c.ink_class: p for c, p in parse_layers(layer).items()} if layer else None)
    if json_out:
        print_json({"units": words, "layers": found})
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{drawing.name}: layers ({words})", title_justify="left")
    for col in ("layer", "class", "entities", "by type", "extent (m)", "lines (m)"):
        table.add_column(col, justify="right" if col in ("entities", "lines (m)") else "left")
    for lay in found:
        ext = "" if lay.extents_m is None else \
            f"{lay.extents_m[2] - lay.extents_m[0]:.1f} x {lay.extents_m[3] - lay.extents_m[1]:.1f}"  # fmt: skip
        kinds = ", ".join(f"{k} {n:,}" for k, n in lay.counts.items())
        hidden = f" ({lay.hidden:,} hidden)" if lay.hidden else ""
        table.add_row(lay.name, lay.ink_class.value if lay.ink_class else "-", f"{lay.entities:,}{hidden}", kinds,
                      ext, f"{lay.length_m:,.1f}")  # fmt: skip
    Console().print(table)
    typer.echo("classes in the map: wall, column, window, furniture, machine; '-' and the rest are left out "
               "(give a class with --layer CLASS=PATTERN)")


@app.command()
def inspect(
    pcd: Annotated[Path, typer.Argument(help="A PCD file.")],
    json_out: Annotated[bool, typer.Option("--json", help="Print as JSON.")] = False,
) -> None:
    """Points, bounds, fields, encoding and nearest-neighbour spacing of a PCD map."""
    from plan2pcd.io.info import inspect_pcd

    info = inspect_pcd(pcd)
    if json_out:
        print_json(info.to_dict())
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
    json_out: Annotated[bool, typer.Option("--json", help="Print what was written as JSON.")] = False,
) -> None:
    """Export a map for Autoware (one file or tiles with metadata), Nav2 (PGM + YAML) or viewers (PLY)."""
    from plan2pcd.pipeline.bundle import export_map

    rep = export_map(map_pcd, autoware=autoware, tile_size_m=None if single else tile_size, downsample_m=downsample,
                     nav2=nav2, nav2_resolution_m=nav2_resolution, ply=ply, force=force)  # fmt: skip
    if json_out:
        print_json(rep.to_dict())
        return
    if rep.autoware is not None:
        what = f"{len(rep.autoware.tiles)} tiles" if rep.autoware.tiles else "pointcloud_map.pcd"
        typer.echo(f"Autoware map: {autoware} ({what}, {rep.autoware.points:,} points)")
    if rep.nav2_yaml is not None:
        typer.echo(f"Nav2 map: {rep.nav2_yaml}")
    if rep.ply is not None:
        typer.echo(f"PLY: {rep.ply}")


@app.command()
def sample(
    folder: Annotated[Path, typer.Argument(help="Folder to write the sample into (created if missing).")],
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing files.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the files written as JSON.")] = False,
) -> None:
    """Write the bundled sample factory drawing, its ground truth and a build recipe into FOLDER."""
    from plan2pcd.sample import write_sample

    written = write_sample(folder, force=force)
    if json_out:
        print_json({"written": [str(p) for p in written]})
        return
    for path in written:
        typer.echo(str(path))


