"""``plan2pcd match``, ``merge``, ``update`` and ``diff``: localizing on a map, and editing it."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from plan2pcd.cli.app import app
from plan2pcd.cli.options import JudgeResolution, default_of, print_json
from plan2pcd.errors import ParameterError
from plan2pcd.localization.config import NdtConfig
from plan2pcd.modes import Judge, LengthUnit, NeighborSearch, UpAxis


@app.command()
def match(
    map_pcd: Annotated[Path, typer.Argument(metavar="MAP", help="The map, a PCD file.")],
    scan_pcd: Annotated[Path, typer.Argument(metavar="SCAN", help="The scan, a PCD file in the sensor frame.")],
    init: Annotated[
        str, typer.Option(help="Initial pose of the sensor in the map: x,y,z,roll,pitch,yaw (or x,y,yaw).")
    ] = "0,0,0,0,0,0",
    deg: Annotated[bool, typer.Option("--deg", help="Angles of --init in degrees (default: radians).")] = False,
    judge: Annotated[
        Judge, typer.Option(help="Whose NDT: PCL 1.13's, or Autoware Universe's (tier4 ndt_omp's multigrid NDT "
                                 "and ndt_scan_matcher's acceptance rules).")
    ] = Judge.PCL,
    resolution: JudgeResolution = None,
    leaf: Annotated[
        float | None,
        typer.Option(help="Scan voxel grid filter, metres, 0: off [default: 2.0; 0 with --judge autoware].")
    ] = None,
    preprocess: Annotated[
        bool, typer.Option("--preprocess", help="--judge autoware: filter the scan as autoware_launch does (crop "
                                                "box, 3.0 m voxel grid, 1,500 random points) and skip it under "
                                                "required_distance (10 m).")
    ] = False,
    step_size: Annotated[float, typer.Option(help="Largest Newton step (More-Thuente line search).")] = default_of(
        NdtConfig, "step_size"
    ),
    trans_epsilon: Annotated[
        float, typer.Option(help="Stop when the parameter step is shorter than this.")
    ] = default_of(NdtConfig, "trans_epsilon"),
    max_iterations: Annotated[int, typer.Option(help="Most Newton iterations.")] = default_of(
        NdtConfig, "max_iterations"
    ),
    outlier_ratio: Annotated[float, typer.Option(help="NDT outlier ratio.")] = default_of(NdtConfig, "outlier_ratio"),
    search: Annotated[NeighborSearch, typer.Option(help="Neighbour voxels of a point.")] = NdtConfig.model_fields[
        "search"
    ].default,
    threads: Annotated[
        int, typer.Option(help="Threads of the NDT kernel (0: as many as pay for the scan's size).")
    ] = default_of(NdtConfig, "threads"),
    min_range: Annotated[float | None, typer.Option(help="Drop scan points nearer than this, metres.")] = None,
    max_range: Annotated[float | None, typer.Option(help="Drop scan points farther than this, metres.")] = None,
    search_initial: Annotated[
        bool, typer.Option("--search-initial", help="--init is rough: search around it (random, then TPE "
                                                    "particles, each aligned; the best NVTL wins).")
    ] = False,
    particles: Annotated[
        int | None, typer.Option(help="--search-initial: particles (alignments), the first half random [default: "
                                      "100; 200 with --judge autoware, as ndt_scan_matcher's particles_num].")
    ] = None,
    search_radius: Annotated[float, typer.Option(help="--search-initial: x and y within this of --init, m.")] = 2.0,
    json_out: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """Align a scan to a map by NDT (PCL's, or Autoware Universe's with --judge autoware) and print the pose, TP,
    NVTL and iterations."""
    from plan2pcd.geometry.transforms import parse_pose
    from plan2pcd.localization.matcher import match_files

    config = NdtConfig.create(
        resolution_m=resolution, leaf_m=leaf, step_size=step_size, trans_epsilon=trans_epsilon,
        max_iterations=max_iterations, outlier_ratio=outlier_ratio, search=search, min_range_m=min_range,
        max_range_m=max_range, threads=threads, judge=judge,
    )  # fmt: skip
    if preprocess and judge != Judge.AUTOWARE:
        raise ParameterError("--preprocess is Autoware's sensor preprocessing: expected --judge autoware, got "
                             f"--judge {judge.value}")  # fmt: skip
    found = None
    verdict = None
    n_particles = particles if particles is not None else (200 if judge == Judge.AUTOWARE else 100)
    if judge == Judge.AUTOWARE and not search_initial:
        from plan2pcd.localization.judge import autoware_match_files

        result, verdict = autoware_match_files(map_pcd, scan_pcd, parse_pose(init, degrees=deg), config, preprocess)
    elif search_initial:
        from plan2pcd.io.pcd import read_pcd
        from plan2pcd.localization.initial import search_initial as search_around
        from plan2pcd.localization.matcher import NdtMatcher

        scan = read_pcd(scan_pcd).points
        if preprocess:  # ndt_align_srv aligns the preprocessed scan, as the scan matcher does
            from plan2pcd.localization.config import AutowareRules
            from plan2pcd.localization.judge import preprocess as autoware_preprocess

            scan = autoware_preprocess(scan, AutowareRules())
        found = search_around(NdtMatcher(read_pcd(map_pcd).points, config), scan, parse_pose(init, degrees=deg),
                              particles=n_particles, startup=n_particles // 2, radius_m=search_radius)  # fmt: skip
        result = found.best
    else:
        result = match_files(map_pcd, scan_pcd, parse_pose(init, degrees=deg), config)
    data = result.to_dict()
    if verdict is not None:
        data["autoware"] = verdict.to_dict()
    if found is not None:
        data["search_initial"] = {"particles": found.particles, "best_nvtl": found.best.nvtl}
    if json_out:
        print_json(data)
        return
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
    filtered = "Autoware's preprocessing" if preprocess else f"the {config.leaf_m:g} m filter"
    table.add_row("scan points", f"{data['scan_points_used']:,} after {filtered}")
    if verdict is not None:
        table.add_row("autoware", "accepted" if verdict.accepted else f"rejected: {verdict.reason}")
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
    units: Annotated[LengthUnit, typer.Option(help="Units of the scan file.")] = LengthUnit.M,
    up: Annotated[UpAxis, typer.Option(help="The scan's up axis: z, or y (phone and tablet apps).")] = UpAxis.Z,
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
    from plan2pcd.edits.registration import parse_matches
    from plan2pcd.geometry.transforms import parse_at
    from plan2pcd.pipeline.edit import merge_scan

    if (at is None) == (not match_):
        raise ParameterError('expected a rough pose: --at x,y,yaw, or two --match "SX,SY MX,MY" (one of them)')
    t0 = parse_at(at, z) if at is not None else parse_matches(match_ or [], z)
    rep = merge_scan(
        map_pcd, scan, output, T_map_scan_init=t0, units=units, up=up, replace_footprint=replace_footprint,
        keyframe_radius_m=keyframe_radius, min_fitness=min_fitness, accept=accept, refine=not no_refine, force=force,
        preview=preview,
    )  # fmt: skip
    if json_out:
        print_json(rep.to_dict())
        return
    from plan2pcd.geometry.transforms import xyzrpy_from_matrix

    p = rep.placement
    x, y, zz, _, _, yaw = xyzrpy_from_matrix(p.T_map_scan)
    typer.echo(
        f"placed at x {x:.3f} y {y:.3f} z {zz:.3f} m, yaw {math.degrees(yaw):.2f} deg: {p.verdict.value} ({p.reason})"
    )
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
    units: Annotated[LengthUnit, typer.Option(help="Units of the scan file.")] = LengthUnit.M,
    up: Annotated[UpAxis, typer.Option(help="The scan's up axis: z, or y (phone and tablet apps).")] = UpAxis.Z,
    no_refine: Annotated[bool, typer.Option("--no-refine", help="Use the scan's pose as given.")] = False,
    accept: Annotated[bool, typer.Option("--accept", help="Insert the scan even when its fit is poor.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing outputs.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Change a map inside a region only: remove, rebuild from an updated drawing, or insert a scan."""
    from plan2pcd.edits.region import parse_polygon
    from plan2pcd.geometry.transforms import parse_at
    from plan2pcd.modes import UpdateAction
    from plan2pcd.pipeline.edit import update_map

    chosen = [act for act, on in ((UpdateAction.REMOVE, remove), (UpdateAction.DRAWING, drawing),
                                  (UpdateAction.SCAN, scan)) if on]  # fmt: skip
    if len(chosen) != 1:
        names = ", ".join(f"--{a.value}" for a in chosen) or "none"
        raise ParameterError(f"expected one of --remove, --drawing, --scan, got {names}")
    action = chosen[0]
    t0 = None
    if action is UpdateAction.SCAN:
        if at is None:
            raise ParameterError("--scan needs the scan's rough pose: --at x,y,yaw")
        t0 = parse_at(at, z)
    rep = update_map(
        map_pcd, output, parse_polygon(region), action=action, pixels=pixels, drawing=drawing, scan=scan,
        T_map_scan_init=t0, units=units, up=up, refine=not no_refine, accept=accept, force=force,
    )  # fmt: skip
    if json_out:
        print_json(rep.to_dict())
        return
    typer.echo(
        f"{rep.action.value}: removed {rep.removed:,} and added {rep.added:,} points in the region, kept {rep.kept:,} "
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
    from plan2pcd.pipeline.edit import diff_maps

    d = diff_maps(old, new, tolerance, preview, force)
    if json_out:
        print_json(d.to_dict())
        return
    typer.echo(f"unchanged {d.unchanged:,}, removed {d.removed:,}, added {d.added:,} points")
    for name, box in (("removed", d.bounds_removed), ("added", d.bounds_added)):
        if box:
            typer.echo(f"  {name} within x {box[0]:.2f}..{box[3]:.2f}, y {box[1]:.2f}..{box[4]:.2f}, "
                       f"z {box[2]:.2f}..{box[5]:.2f} m")  # fmt: skip
    for cell in d.changed_cells[:10]:
        typer.echo(f"  1 m cell at x {cell['x']:.1f}, y {cell['y']:.1f}: -{cell['removed']:,} +{cell['added']:,}")


