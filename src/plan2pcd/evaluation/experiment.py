"""The paper's experiment (Kaneko et al., Table 1 and Fig. 12) on the bundled factory, with what the paper did
not measure: the pose error against ground truth, NVTL, and the fill, outline and survey maps side by side.

Maps of Table 1: NonStairway at gaps 0.5 to 0.025 m (the drawing alone, the paper's way), Stairway 0.4 and
0.025 (with a simulated tablet scan of the stairway merged in), rdm_ variants (random alignment) and LiDARmap
(scans of a drive through the true building at their true poses, voxel filtered at 0.2 m). Scans: simulated
VLP-16 scans in the true building (walls at their real heights, machines, shelving, the stairway), visiting
test points C, F, B, E, A, D for ``dwell_s`` each; ``repetitions`` runs with different noise.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from plan2pcd.edits.merging import merge_points
from plan2pcd.errors import ParameterError
from plan2pcd.evaluation.rules import FailureRules
from plan2pcd.evaluation.sequence import (
    Frame,
    localize_sequence,
    plot_results,
    summarize,
    summary_table,
    timed_sequence,
)
from plan2pcd.geometry.transforms import matrix_from_xyzrpy, transform_points
from plan2pcd.io.outputs import check_results_folder, staged_outputs, write_atomic
from plan2pcd.io.pcd import write_pcd
from plan2pcd.localization.config import NdtConfig
from plan2pcd.localization.matcher import NdtMatcher, prepare_scan
from plan2pcd.modes import WallMode
from plan2pcd.pipeline.build import build_map
from plan2pcd.recipe.model import load_recipe
from plan2pcd.sample import sample_path
from plan2pcd.simulation.lidar import VLP16, Lidar
from plan2pcd.simulation.raycast import Raycaster
from plan2pcd.simulation.run import lidar_map, simulate_scans
from plan2pcd.simulation.scene import Scene, Wall, load_scene
from plan2pcd.simulation.trajectory import TestPointsTrajectory, Trajectory
from plan2pcd.validation import revised

FloatArray = npt.NDArray[np.float64]
GAPS = (0.5, 0.4, 0.3, 0.2, 0.1, 0.05, 0.025)
ORDER = ["C", "F", "B", "E", "A", "D"]
JITTER_M = 0.05  # random alignment: the paper gives no figure; 5 cm, an eighth of the 0.4 m gap

PANELS = {
    "a_gap": [f"NonStairway{g:g}" for g in GAPS] + ["LiDARmap"],
    "b_tablet": ["NonStairway0.4", "Stairway0.4", "NonStairway0.025", "Stairway0.025"],
    "c_random": ["NonStairway0.4", "rdm_NonStairway0.4", "Stairway0.4", "rdm_Stairway0.4"],
    "d_walls": ["fill0.2", "outline_floor0.2", "faces0.2", "survey0.2", "LiDARmap"],
}


def tablet_scan_of_stairway(scene: Any, seed: int = 0) -> FloatArray:
    """A simulated tablet scan (in the map frame) of the stairway and the piece of north wall behind it."""

    st = scene.stairways[0]
    x0, y0, x1, y1 = st.rect_m
    walls = [w for w in scene.walls if w.rect_m[1] > y1 - 0.5 and w.rect_m[0] < x1 + 2 and w.rect_m[2] > x0 - 2]
    keyframe = [Wall(rect_m=(max(w.rect_m[0], x0 - 2), w.rect_m[1], min(w.rect_m[2], x1 + 2), w.rect_m[3]),
                     height_m=2.5) for w in walls]  # fmt: skip
    part = Scene(walls=keyframe, stairways=[st], floor=False)
    tablet = Lidar(name="tablet", elevations_deg=[float(e) for e in range(-70, 41, 2)], azimuth_step_deg=1.0,
                   max_range_m=5.0, range_noise_m=0.01, mount_height_m=1.5)  # fmt: skip
    rc = Raycaster(part, tablet)
    rng = np.random.default_rng(seed)
    views = [((x0 + x1) / 2 + dx, y0 - 1.5, 1.5) for dx in (-2.5, 0.0, 2.5)]
    views += [(x0 - 1.0, (y0 + y1) / 2, 1.5), (x1 + 1.0, (y0 + y1) / 2, 1.5)]
    pts = []
    for x, y, z in views:
        t = matrix_from_xyzrpy(x, y, z, 0, 0, 0)
        pts.append(transform_points(t, rc.scan(t, rng)))
    return np.concatenate(pts)


@dataclass
class PaperResult:
    summary: list[dict[str, Any]]  # per map, over all repetitions
    per_repetition: list[list[dict[str, Any]]]
    out_dir: Path
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        return {"summary": self.summary, "per_repetition": self.per_repetition, "out_dir": str(self.out_dir),
                "seconds": self.seconds}  # fmt: skip


def build_maps(out: Path, scene: Any, lidar_map: FloatArray, progress: Callable[[str], None] | None = None,
               gaps: tuple[float, ...] = GAPS) -> dict[str, FloatArray]:  # fmt: skip
    """The maps of Table 1 and the wall-mode comparison, written as PCD files into ``out``."""

    base = load_recipe(sample_path("factory_recipe.yaml"))

    def recipe(gap: float, walls: WallMode = WallMode.FILL, jitter: float = 0.0, floor: bool = False) -> Any:
        return revised(base, sampling={"gap_m": gap, "walls": walls, "jitter_m": jitter}, extrusion={"floor": floor})

    tablet = tablet_scan_of_stairway(scene)
    maps: dict[str, FloatArray] = {}

    def add(name: str, pts: FloatArray) -> None:
        if progress is not None:
            progress(name)
        maps[name] = pts
        write_pcd(out / f"{name}.pcd", pts, force=True)

    for g in gaps:
        add(f"NonStairway{g:g}", build_map(recipe(g)).points)
    for g in (0.4, 0.025):
        if g in gaps:
            add(f"Stairway{g:g}", merge_points(maps[f"NonStairway{g:g}"], tablet, g).points)
    rdm = build_map(recipe(0.4, jitter=JITTER_M)).points
    add("rdm_NonStairway0.4", rdm)
    add("rdm_Stairway0.4", merge_points(rdm, tablet, 0.4).points)
    add("LiDARmap", lidar_map)
    add("fill0.2", maps["NonStairway0.2"] if "NonStairway0.2" in maps else build_map(recipe(0.2)).points)
    add("outline_floor0.2", build_map(recipe(0.2, WallMode.OUTLINE, floor=True)).points)
    add("faces0.2", build_map(recipe(0.2, WallMode.FACES)).points)
    add("survey0.2", build_map(recipe(0.2, WallMode.SURVEY)).points)
    return maps


def paper_experiment(
    out_dir: str | Path,
    *,
    repetitions: int = 5,
    dwell_s: float = 10.0,
    speed_m_s: float = 1.0,
    seed: int = 0,
    gaps: tuple[float, ...] = GAPS,
    config: NdtConfig | None = None,
    rules: FailureRules = FailureRules(),
    progress: Callable[[str], None] | None = None,
    force: bool = False,
    scheduler: str | None = None,
) -> PaperResult:
    """Run the experiment and write maps, per-frame results, tables and the Fig. 12 panels into ``out_dir``
    (a folder of earlier results only with ``force``). ``scheduler`` (``"local"`` or a Dask scheduler's
    address) localizes each run on each map as one Dask task; the frames are the same as in one process."""

    t_start = time.perf_counter()
    if repetitions < 1:
        raise ParameterError(f"expected at least one repetition, got {repetitions}")
    if not (dwell_s > 0 and speed_m_s > 0) or not (dwell_s < 1e4 and speed_m_s < 100):  # NaN fails these too
        raise ParameterError(f"expected a dwell of 0 to 10,000 s and a speed of 0 to 100 m/s, got {dwell_s} s, "
                             f"{speed_m_s} m/s")  # fmt: skip
    out = Path(out_dir)
    check_results_folder(out, force)
    cfg = config or NdtConfig()
    scene = load_scene(sample_path("factory_scene.yaml"))
    traj = Trajectory(test_points=TestPointsTrajectory(order=ORDER, dwell_s=dwell_s, speed_m_s=speed_m_s))
    names = ["maps", *(f"summary_repetition{r + 1}.md" for r in range(repetitions)), "summary.md", "summary.json"]
    names += [f"fig12_{panel}_{kind}.png" for panel in PANELS for kind in ("tp", "error")]
    # Everything is written into a stage inside ``out`` and moved into place only when the whole run is done:
    # an error or an interrupt leaves the folder as it was (and no folder at all when there was none).
    with staged_outputs(out, names, force=True) as stage:
        (stage / "maps").mkdir()
        summary, per_rep = _run_experiment(stage, scene, traj, repetitions, seed, gaps, cfg, rules, progress,
                                           scheduler)  # fmt: skip
        doc = {"maps": summary, "repetitions": per_rep, "ndt": cfg.model_dump(mode="json"), "dwell_s": dwell_s,
               "speed_m_s": speed_m_s, "seed": seed, "jitter_m": JITTER_M}  # fmt: skip
        write_atomic(stage / "summary.json", json.dumps(doc, indent=2).encode(), force=True)
    return PaperResult(summary, per_rep, out, time.perf_counter() - t_start)


Summaries = list[dict[str, Any]]


def _run_experiment(stage: Path, scene: Scene, traj: Trajectory, repetitions: int, seed: int,
                    gaps: tuple[float, ...], cfg: NdtConfig, rules: FailureRules,
                    progress: Callable[[str], None] | None, scheduler: str | None = None
                    ) -> tuple[Summaries, list[Summaries]]:  # fmt: skip
    """Simulate the runs, build the maps into ``stage / "maps"``, localize every run on every map, and write
    the tables and panels into ``stage``; the summary over all repetitions and the summaries of each."""
    runs = []
    for r in range(repetitions):
        if progress is not None:
            progress(f"simulating repetition {r + 1}")
        runs.append(simulate_scans(scene, VLP16, traj, seed=seed + r))
    maps = build_maps(stage / "maps", scene, lidar_map(runs[0], 0.2),
                      progress=lambda n: progress and progress(f"map {n}"), gaps=gaps)  # fmt: skip
    per_rep: list[list[dict[str, Any]]] = []
    all_frames: dict[str, list[Frame]] = {name: [] for name in maps}
    first: dict[str, list[Frame]] = {}
    prepared = [[prepare_scan(s.astype(np.float64), cfg) for s in sim.scans] for sim in runs]
    results = _localize_all(maps, runs, prepared, cfg, rules, progress, scheduler)
    for r in range(len(runs)):
        rep_summary = []
        for name in maps:
            fr, wall = results[(r, name)]
            rep_summary.append(summarize(fr, wall))
            all_frames[name].extend(fr)
            if r == 0:
                first[name] = fr
        per_rep.append(rep_summary)
        write_atomic(stage / f"summary_repetition{r + 1}.md", summary_table(rep_summary).encode(), force=True)
    summary = [summarize(fr, 1.0) | {"frames_per_s": float(np.mean([s["frames_per_s"] for rs in per_rep for s in rs
                                                                   if s["map"] == name]))}
               for name, fr in all_frames.items()]  # fmt: skip
    for s in summary:
        s["failed_repetitions"] = sum(1 for rs in per_rep for x in rs if x["map"] == s["map"] and x["failures"] > 0)
    write_atomic(stage / "summary.md", summary_table(summary).encode(), force=True)
    for panel, names in PANELS.items():
        shown = {n: first[n] for n in names if n in first}
        if shown:
            plot_results(shown, stage, None, prefix=f"fig12_{panel}_")
    return summary, per_rep


def _localize_all(maps: dict[str, FloatArray], runs: list[Any], prepared: list[list[FloatArray]], cfg: NdtConfig,
                  rules: FailureRules, progress: Callable[[str], None] | None,
                  scheduler: str | None) -> dict[tuple[int, str], tuple[list[Frame], float]]:  # fmt: skip
    """Every run localized on every map: (frames, seconds) by (repetition, map name); in this process, or as one
    Dask task each on ``scheduler``."""
    out: dict[tuple[int, str], tuple[list[Frame], float]] = {}
    if scheduler is None:
        for r, sim in enumerate(runs):
            for name, pts in maps.items():
                if progress is not None:
                    progress(f"repetition {r + 1}: {name}")
                matcher = NdtMatcher(pts, cfg)
                t0 = time.perf_counter()
                fr = localize_sequence(matcher, prepared[r], sim.stamps, sim.poses[0], sim.poses, rules, name)
                out[(r, name)] = (fr, time.perf_counter() - t0)
        return out
    from plan2pcd.evaluation.assess import dask_client

    with dask_client(scheduler) as client:
        map_refs = dict(zip(maps, client.scatter(list(maps.values())), strict=True))
        futures = {}
        for r, sim in enumerate(runs):
            scans, stamps, poses = client.scatter([prepared[r], sim.stamps, sim.poses], broadcast=True)
            for name in maps:
                futures[(r, name)] = client.submit(timed_sequence, map_refs[name], cfg, scans, stamps,
                                                   sim.poses[0], poses, rules, name, None, pure=False)  # fmt: skip
        for (r, name), future in futures.items():
            if progress is not None:
                progress(f"repetition {r + 1}: {name}")
            out[(r, name)] = future.result()
    return out
