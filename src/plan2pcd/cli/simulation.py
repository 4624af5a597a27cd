"""``plan2pcd simulate``, ``evaluate``, ``experiment paper`` and ``recommend-gap``: judging maps by simulated and
recorded scans."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from plan2pcd.cli.app import app, experiment_app
from plan2pcd.cli.options import JudgeResolution, default_of, floats, parse_pair, print_json, progress_console
from plan2pcd.errors import ParameterError
from plan2pcd.evaluation.rules import FailureRules
from plan2pcd.localization.config import NdtConfig
from plan2pcd.modes import Judge, RecordingFormat, WallMode

RULES = FailureRules()  # the defaults shown and taken by --min-tp, --max-jump, --max-error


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
    fmt: Annotated[
        RecordingFormat, typer.Option("--format", help="bag (ROS 2, mcap) or pcd (a folder of PCD files).")
    ] = RecordingFormat.BAG,
    topic: Annotated[str, typer.Option(help="Topic of the PointCloud2 messages in the bag.")] = "/points_raw",
    seed: Annotated[int, typer.Option(help="Seed of the range noise.")] = 0,
    lidar_map_voxel: Annotated[float, typer.Option(help="Voxel of the LiDAR map (0: no map).")] = 0.2,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing outputs.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Simulate LiDAR scans in a scene along a trajectory: a bag or PCD folder, ground truth and a LiDAR map."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from plan2pcd.simulation.lidar import load_lidar
    from plan2pcd.simulation.run import simulate as run
    from plan2pcd.simulation.trajectory import trajectory_from_options
    from plan2pcd.validation import ros_topic

    ros_topic(topic)
    traj = trajectory_from_options(test_points, dwell, speed, trajectory)
    with Progress(TextColumn("scans"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                  console=progress_console(quiet), transient=True) as bar:  # fmt: skip
        task = bar.add_task("scans", total=None)
        rep = run(scene, out, trajectory=traj, lidar=load_lidar(lidar), fmt=fmt, seed=seed,
                  lidar_map_voxel_m=lidar_map_voxel or None, topic=topic, force=force,
                  progress=lambda done, total: bar.update(task, completed=done, total=total))  # fmt: skip
    if json_out:
        print_json(rep.to_dict())
        return
    typer.echo(f"{rep.scans:,} scans over {rep.duration_s:.1f} s ({rep.scans_per_s:.0f} scans/s): {rep.output}, "
               f"{rep.ground_truth}" + (f", {rep.lidar_map}" if rep.lidar_map else ""))  # fmt: skip


PreprocessLeaf = Annotated[
    float | None, typer.Option(help="--judge autoware: the voxel grid of Autoware's preprocessing, metres "
                                    "[default: 3.0, autoware_launch's].")
]
RequiredDistance = Annotated[
    float | None, typer.Option(help="--judge autoware: scans whose farthest point is nearer are not matched, "
                                    "metres [default: 10.0, ndt_scan_matcher's].")
]


def _judge_options(judge: Judge, leaf: float | None, **autoware: float | None) -> None:
    """An error for an option the judge does not have: a scan leaf with autoware (it preprocesses as
    autoware_launch does), or one of Autoware's rules with another judge."""
    if judge == Judge.AUTOWARE and leaf is not None:
        raise ParameterError("--judge autoware filters the scans as autoware_launch does (crop box, 3.0 m voxels, "
                             f"1,500 random points): expected no --leaf, got --leaf {leaf:g}")  # fmt: skip
    for name, value in autoware.items():
        if value is not None and judge != Judge.AUTOWARE:
            flag = "--" + name.replace("_", "-")
            raise ParameterError(f"{flag} is a rule of Autoware's ndt_scan_matcher: expected --judge autoware with "
                                 f"it, got --judge {judge.value}")  # fmt: skip


@app.command()
def evaluate(
    maps: Annotated[list[Path], typer.Option("--map", help="A map (PCD) to judge; repeatable.")],
    scans: Annotated[Path, typer.Option(help="A bag (ROS 1 .bag, ROS 2 folder, .mcap, .db3) or a PCD folder.")],
    out: Annotated[Path, typer.Option(help="Folder for the results.")],
    topic: Annotated[str | None, typer.Option(help="PointCloud2 topic [default: the only one].")] = None,
    ground_truth: Annotated[Path | None, typer.Option(help="True sensor poses, TUM format.")] = None,
    init: Annotated[str | None, typer.Option(help="Initial pose x,y,yaw (deg) [default: the first true pose].")] = None,
    judge: Annotated[
        Judge, typer.Option(help="Whose NDT and rules: PCL's (a failure by --min-tp and --max-jump), or Autoware "
                                 "Universe's ndt_scan_matcher (its preprocessing, required_distance, NVTL 2.3).")
    ] = Judge.PCL,
    resolution: JudgeResolution = None,
    leaf: Annotated[
        float | None, typer.Option(help="Scan voxel grid filter, metres [default: 2.0; --judge autoware "
                                        "preprocesses as autoware_launch does instead].")
    ] = None,
    threads: Annotated[
        int, typer.Option(help="Threads of the NDT kernel (0: as many as pay for the scan's size).")
    ] = default_of(NdtConfig, "threads"),
    preprocess_leaf: PreprocessLeaf = None,
    required_distance: RequiredDistance = None,
    scheduler: Annotated[
        str | None, typer.Option(help="Dask: 'local' (a cluster of this machine's cores) or tcp://HOST:8786, one "
                                      "task per map [default: one process].")
    ] = None,
    min_tp: Annotated[float, typer.Option(help="A frame with a lower TP is a failure.")] = RULES.min_tp,
    max_jump: Annotated[
        float, typer.Option(help="A result this far (m) from its prediction is a failure.")
    ] = RULES.max_jump_m,
    max_error: Annotated[
        float, typer.Option(help="With ground truth: an error above this (m) is a failure.")
    ] = RULES.max_error_m,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite earlier results in --out.")] = False,
) -> None:
    """Localize every scan of a recording on each map, as Autoware's ndt_matching does (or, with --judge autoware,
    Autoware Universe's ndt_scan_matcher); tables and plots."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from plan2pcd.evaluation.sequence import evaluate_maps, parse_init, summary_table

    _judge_options(judge, leaf, preprocess_leaf=preprocess_leaf, required_distance=required_distance)
    cfg = NdtConfig.create(resolution_m=resolution, leaf_m=leaf, threads=threads, judge=judge)
    rules = FailureRules(min_tp=min_tp, max_jump_m=max_jump, max_error_m=max_error)
    from plan2pcd.localization.config import AutowareRules

    autoware = AutowareRules.create(voxel_leaf_m=preprocess_leaf, required_distance_m=required_distance)
    console = progress_console(quiet)
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                  console=console, transient=True) as bar:  # fmt: skip
        tasks: dict[str, Any] = {}

        def on(name: str, done: int, total: int) -> None:
            if name not in tasks:
                tasks[name] = bar.add_task(name, total=total)
            bar.update(tasks[name], completed=done)

        ev = evaluate_maps(maps, scans, out, topic=topic, ground_truth=ground_truth,
                           T_map_sensor_init=parse_init(init) if init else None, config=cfg, rules=rules,
                           progress=on, force=force, scheduler=scheduler, autoware=autoware)  # fmt: skip
    if json_out:
        print_json(ev.to_dict())
        return
    typer.echo(summary_table(ev.summary))
    typer.echo(f"results in {ev.out_dir}: summary.md, summary.json, frames_*.csv/json, tp.png, error.png, top_*.png")


@experiment_app.command("paper")
def experiment_paper(
    out: Annotated[Path, typer.Option(help="Folder for the maps, results and figures.")],
    repetitions: Annotated[int, typer.Option(help="Runs of the test-point drive (different noise).")] = 5,
    dwell: Annotated[float, typer.Option(help="Seconds at each test point.")] = 10.0,
    seed: Annotated[int, typer.Option(help="Seed of the first run.")] = 0,
    scheduler: Annotated[
        str | None, typer.Option(help="Dask: 'local' (a cluster of this machine's cores) or tcp://HOST:8786, one "
                                      "task per run and map [default: one process].")
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite earlier results in --out.")] = False,
) -> None:
    """The paper's Table 1 / Fig. 12 study on the bundled factory, with pose errors and the wall modes."""

    from plan2pcd.evaluation.experiment import paper_experiment
    from plan2pcd.evaluation.sequence import summary_table

    console = progress_console(quiet)
    with console.status("experiment") as status:
        res = paper_experiment(out, repetitions=repetitions, dwell_s=dwell, seed=seed,
                               progress=lambda text: status.update(text), force=force,
                               scheduler=scheduler)  # fmt: skip
    if json_out:
        print_json(res.to_dict())
        return
    typer.echo(summary_table(res.summary))
    typer.echo(f"{res.seconds:.0f} s; results in {res.out_dir}: summary.md, summary.json, fig12_*.png, maps/")


@app.command("recommend-gap")
def recommend_gap_cmd(
    drawing: Annotated[Path | None, typer.Argument(help="The drawing (or --recipe).")] = None,
    recipe: Annotated[Path | None, typer.Option(help="A build recipe (the map.yaml beside a map).")] = None,
    metres_per_pixel: Annotated[float | None, typer.Option(help="Scale: metres per pixel.")] = None,
    dpi: Annotated[float | None, typer.Option(help="Scale: scan resolution, with --drawing-scale.")] = None,
    drawing_scale: Annotated[float | None, typer.Option(help="Scale: N of a 1:N drawing, with --dpi.")] = None,
    pair: Annotated[
        list[str] | None,
        typer.Option(help='Scale: "X1,Y1 X2,Y2 LENGTH", two pixel positions and their distance (4.2, 420cm, '
                     "10'1\"). Repeatable."),
    ] = None,
    origin: Annotated[
        str | None, typer.Option(help="X,Y: the pixel that becomes the map origin [default: bottom-left corner].")
    ] = None,
    walls: Annotated[WallMode | None, typer.Option(help="Wall mode of the maps to compare.")] = None,
    scene: Annotated[Path | None, typer.Option(help="The true building (scene YAML) [default: the drawing's].")] = None,
    gaps: Annotated[str, typer.Option(help="Candidate gaps, metres.")] = "0.5,0.4,0.3,0.2,0.1",
    seed: Annotated[int, typer.Option(help="Seed of the simulated scans.")] = 0,
    scheduler: Annotated[
        str | None, typer.Option(help="Dask: 'local' (a cluster of this machine's cores) or tcp://HOST:8786, a gap "
                                      "per task [default: one process].")
    ] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the table as JSON.")] = False,
) -> None:
    """Simulate scans in the drawing's building and report the gap that localizes best, with the table."""
    from plan2pcd.evaluation.recommend import recommend_gap
    from plan2pcd.recipe.model import recipe_from
    from plan2pcd.simulation.scene import load_scene

    the_recipe = recipe_from(
        drawing, recipe, metres_per_pixel=metres_per_pixel, dpi=dpi, drawing_scale=drawing_scale,
        pairs=[parse_pair(p) for p in pair] if pair else None,
        origin_px=tuple(floats(origin, 2, "--origin as X,Y in pixels")) if origin else None, walls=walls,
    )  # fmt: skip
    cand = tuple(floats(gaps, len(gaps.split(",")), "--gaps as G1,G2,... metres"))
    rec = recommend_gap(the_recipe, load_scene(scene) if scene else None, cand, seed=seed, scheduler=scheduler)
    if json_out:
        print_json(rec.to_dict())
        return
    typer.echo(rec.table())
    typer.echo(f"recommended gap: {rec.gap_m:g} m (by median pose error over {rec.scans} simulated VLP-16 scans)")




@app.command()
def assess(
    map_pcd: Annotated[Path, typer.Argument(help="The map (PCD) to judge.")],
    out: Annotated[Path, typer.Option("--out", help="Folder to write heatmap.png, cells.csv/.geojson, summary.json.")],
    drawing: Annotated[
        Path | None, typer.Option("--drawing", help="The map's recipe (the map.yaml beside it): its floor.")
    ] = None,
    scene: Annotated[
        Path | None, typer.Option(help="The true building (scene YAML) [default: the drawing's]; without --drawing "
                                       "its free space is the floor.")
    ] = None,
    spacing: Annotated[float, typer.Option(help="Grid of places, metres.")] = 2.0,
    headings: Annotated[int, typer.Option(help="Headings per place.")] = 4,
    trials: Annotated[int, typer.Option(help="Starts per heading.")] = 2,
    drift: Annotated[float, typer.Option(help="Each start this far off the truth, m: the drift to survive.")] = 0.3,
    drift_deg: Annotated[float, typer.Option(help="... and turned by this much, degrees.")] = 3.0,
    max_error: Annotated[float, typer.Option(help="A start passes within this of the truth, metres.")] = 0.1,
    judge: Annotated[
        Judge, typer.Option(help="Whose NDT and rules pass a start: PCL's (converged within the limit), or "
                                 "Autoware Universe's ndt_scan_matcher (preprocessing, required_distance, NVTL 2.3).")
    ] = Judge.PCL,
    resolution: Annotated[float, typer.Option(help="NDT voxel side, metres.")] = 2.0,
    leaf: Annotated[
        float | None, typer.Option(help="The scans' voxel grid filter, metres [default: 1.0; --judge autoware "
                                        "preprocesses as autoware_launch does instead].")
    ] = None,
    preprocess_leaf: PreprocessLeaf = None,
    required_distance: RequiredDistance = None,
    initial_particles: Annotated[
        int, typer.Option(help="Also try the initial pose search at each place with this many particles (0: off).")
    ] = 0,
    initial_radius: Annotated[
        float, typer.Option(help="... within this radius, metres, from a guess half of it off, any heading.")
    ] = 2.0,
    seed: Annotated[int, typer.Option(help="Seed of the simulated scans and starts.")] = 0,
    scheduler: Annotated[
        str | None, typer.Option(help="Dask: 'local' (a cluster of this machine's cores) or tcp://HOST:8786 "
                                      "[default: one process].")
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Replace the files of an earlier run in --out.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
) -> None:
    """Where on the floor NDT holds: a grid of simulated scans aligned to the map from drifted starts; a heat map
    over the drawing, the cells as CSV and GeoJSON, and a summary with the worst places."""
    from plan2pcd.evaluation.assess import AssessConfig, assess_map, json_safe, write_assessment
    from plan2pcd.io.pcd import read_pcd
    from plan2pcd.recipe.model import load_recipe
    from plan2pcd.simulation.scene import load_scene

    _judge_options(judge, leaf, preprocess_leaf=preprocess_leaf, required_distance=required_distance)
    if drawing is None and scene is None:
        raise ParameterError("expected the map's recipe (--drawing map.yaml) or the building's scene (--scene), "
                             "got neither")  # fmt: skip
    rec = load_recipe(drawing) if drawing is not None else None
    given = {"leaf_m": leaf, "autoware_leaf_m": preprocess_leaf, "required_distance_m": required_distance}
    cfg = AssessConfig(spacing_m=spacing, headings=headings, trials=trials, drift_m=drift, drift_deg=drift_deg,
                       max_error_m=max_error, resolution_m=resolution, seed=seed, judge=judge.value,
                       initial_particles=initial_particles, initial_radius_m=initial_radius,
                       **{k: v for k, v in given.items() if v is not None})  # AssessConfig's defaults otherwise
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    with Progress(TextColumn("places"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                  console=progress_console(quiet), transient=True) as bar:  # fmt: skip
        task = bar.add_task("places", total=None)
        a = assess_map(read_pcd(map_pcd).points, rec, load_scene(scene) if scene else None, cfg, scheduler,
                       progress=lambda done, total: bar.update(task, completed=done, total=total))  # fmt: skip
    write_assessment(out, a, rec, force)
    s = json_safe(a.summary())
    if json_out:
        print_json(s)
        return
    typer.echo(f"{s['share_localized']:.0%} of {s['cells']} places localize ({s['passes']} of {s['starts']} starts "
               f"{drift:g} m / {drift_deg:g} deg off ended within {max_error:g} m); {out}/heatmap.png")
    if s["skipped_starts"]:
        typer.echo(f"  {s['skipped_starts']} starts skipped: the scan nearer than Autoware's required_distance")
    if s["initial_pose_found"] is not None:
        typer.echo(f"  initial pose search from {initial_radius / 2:g} m off, any heading: found at "
                   f"{s['initial_pose_found']:.0%} of the places")  # fmt: skip
    for w in s["worst"]:
        error = "no start matched" if w["error_m_median"] is None else f"median error {w['error_m_median']:.3f} m"
        typer.echo(f"  ({w['x']:g}, {w['y']:g}) m: {w['pass_rate']:.0%} pass, {error}: {w['advice']}")
