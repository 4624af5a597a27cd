"""Judging maps by localization: every scan of a recording localized in turn on each map, as Autoware's
``ndt_matching`` does (the next guess from the last pose and velocity), with TP, NVTL, iterations, time and,
with ground truth, the pose error; failures and recoveries counted; tables and plots written."""

from __future__ import annotations

import csv
import io
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation, Slerp

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.evaluation.rules import FailureRules
from plan2pcd.geometry.extent import check_extent
from plan2pcd.geometry.transforms import parse_pose, pose_error, xyzrpy_from_matrix
from plan2pcd.io.figures import pyplot, write_figure
from plan2pcd.io.outputs import check_results_folder, make_folder, write_atomic
from plan2pcd.io.pcd import read_pcd
from plan2pcd.io.recordings import read_scans, read_tum
from plan2pcd.localization.config import AutowareRules, NdtConfig
from plan2pcd.localization.matcher import NdtMatcher, prepare_scan
from plan2pcd.modes import Judge
from plan2pcd.validation import revised

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Frame:
    """One scan localized on one map."""

    map: str
    index: int
    stamp: float
    x: float
    y: float
    z: float
    yaw_deg: float
    tp: float
    nvtl: float
    iterations: int
    converged: bool
    ms: float
    error_m: float
    error_xy_m: float
    error_deg: float
    failed: bool
    skipped: bool = False  # autoware judge: not matched (required_distance); the pose is the prediction


def interpolate_poses(stamps: FloatArray, poses: Sequence[FloatArray], at: FloatArray) -> list[FloatArray]:
    """Poses at the times ``at``: translation linear, rotation by spherical interpolation."""

    if len(stamps) == 0 or at.min() < stamps[0] - 1e-6 or at.max() > stamps[-1] + 1e-6:
        raise InputError(
            f"the ground truth covers {stamps[0]:.3f}..{stamps[-1]:.3f} s but the scans run "
            f"{at.min():.3f}..{at.max():.3f} s: expected ground truth for every scan"
        )
    if len(stamps) == 1:
        return [poses[0].copy() for _ in at]
    rots = Rotation.from_matrix(np.stack([p[:3, :3] for p in poses]))
    slerp = Slerp(stamps, rots)
    tt = np.clip(at, stamps[0], stamps[-1])
    trans = np.stack([np.interp(tt, stamps, [p[k, 3] for p in poses]) for k in range(3)], axis=1)
    out = []
    for r, t in zip(slerp(tt).as_matrix(), trans, strict=True):
        m = np.eye(4)
        m[:3, :3] = r
        m[:3, 3] = t
        out.append(m)
    return out


def localize_sequence(
    matcher: NdtMatcher,
    scans: Sequence[FloatArray],
    stamps: FloatArray,
    T_map_sensor_init: FloatArray,
    truth: Sequence[FloatArray] | None = None,
    rules: FailureRules = FailureRules(),
    name: str = "map",
    progress: Callable[[int], None] | None = None,
    autoware: AutowareRules | None = None,
) -> list[Frame]:
    """Localize prepared scans (``matcher.prepare_scan``) one after the other, predicting each initial guess
    from the last two results (constant velocity, as ndt_matching).

    A failure: TP under ``rules.min_tp``, a result farther than ``rules.max_jump_m`` from its prediction, or
    (with ``truth``) an error over ``rules.max_error_m``. With a matcher of the autoware judge the first two are
    ndt_scan_matcher's own instead (:func:`plan2pcd.localization.judge.autoware_align` with ``autoware``, on
    scans already preprocessed): a pose Autoware would not publish fails, and a skipped scan (required_distance)
    fails and leaves the prediction as the pose."""
    from plan2pcd.localization.judge import autoware_align

    judge_autoware = matcher.config.judge == Judge.AUTOWARE
    frames: list[Frame] = []
    prev: FloatArray | None = None
    cur = T_map_sensor_init
    for k, scan in enumerate(scans):
        guess = cur if prev is None else cur @ (np.linalg.inv(prev) @ cur)
        accepted = True
        if judge_autoware:
            found, verdict = autoware_align(matcher, scan, guess, autoware, preprocessing=False)
            if found is None:
                frames.append(_skipped_frame(name, k, float(stamps[k]), guess, truth[k] if truth else None))
                prev, cur = cur, guess
                if progress is not None:
                    progress(k)
                continue
            res, accepted = found, verdict.accepted
        else:
            res = matcher.align(scan, guess)
        t = res.T_map_sensor
        x, y, z, _, _, yaw = xyzrpy_from_matrix(t)
        jump = float(np.linalg.norm(t[:3, 3] - guess[:3, 3]))
        err_t = err_r = err_xy = float("nan")
        if truth is not None:
            err_t, err_r = pose_error(t, truth[k])
            err_xy = float(np.hypot(*(t[:2, 3] - truth[k][:2, 3])))
        if judge_autoware:
            failed = not accepted
        else:
            failed = res.transformation_probability < rules.min_tp or jump > rules.max_jump_m
        if truth is not None:
            failed = failed or err_t > rules.max_error_m
        frames.append(
            Frame(name, k, float(stamps[k]), x, y, z, math.degrees(yaw), res.transformation_probability, res.nvtl,
                  res.iterations, res.converged, res.elapsed_ms, err_t, err_xy, err_r, failed)
        )  # fmt: skip
        prev, cur = cur, t
        if progress is not None:
            progress(k)
    return frames


def _skipped_frame(name: str, k: int, stamp: float, guess: FloatArray, truth: FloatArray | None) -> Frame:
    x, y, z, _, _, yaw = xyzrpy_from_matrix(guess)
    err_t = err_r = err_xy = float("nan")
    if truth is not None:
        err_t, err_r = pose_error(guess, truth)
        err_xy = float(np.hypot(*(guess[:2, 3] - truth[:2, 3])))
    return Frame(name, k, stamp, x, y, z, math.degrees(yaw), 0.0, 0.0, 0, False, 0.0, err_t, err_xy, err_r, True,
                 True)  # fmt: skip


def summarize(frames: Sequence[Frame], wall_s: float) -> dict[str, Any]:
    """Per map: TP and NVTL (mean, min), failures and recoveries, error percentiles, frames per second."""
    tp = np.array([f.tp for f in frames])
    nvtl = np.array([f.nvtl for f in frames])
    failed = np.array([f.failed for f in frames])
    err = np.array([f.error_m for f in frames])
    err_xy = np.array([f.error_xy_m for f in frames])
    errd = np.array([f.error_deg for f in frames])
    recoveries = int(np.sum(failed[:-1] & ~failed[1:])) if len(failed) > 1 else 0
    out: dict[str, Any] = {
        "map": frames[0].map if frames else "",
        "frames": len(frames),
        "tp_mean": float(tp.mean()), "tp_min": float(tp.min()),
        "nvtl_mean": float(nvtl.mean()), "nvtl_min": float(nvtl.min()),
        "failures": int(failed.sum()),
        "skipped": int(sum(f.skipped for f in frames)),
        "recoveries": recoveries,
        "frames_per_s": len(frames) / wall_s if wall_s > 0 else float("nan"),
        "align_ms_median": float(np.median([f.ms for f in frames])),
    }  # fmt: skip
    if np.isfinite(err).any():
        out.update({
            "error_m_median": float(np.nanmedian(err)), "error_m_p95": float(np.nanpercentile(err, 95)),
            "error_m_max": float(np.nanmax(err)), "error_xy_m_median": float(np.nanmedian(err_xy)),
            "error_xy_m_p95": float(np.nanpercentile(err_xy, 95)), "error_deg_median": float(np.nanmedian(errd)),
            "error_deg_p95": float(np.nanpercentile(errd, 95)),
        })  # fmt: skip
    return out


@dataclass
class Evaluation:
    """The results of ``evaluate_maps``."""

    frames: dict[str, list[Frame]]
    summary: list[dict[str, Any]]
    out_dir: Path

    def to_dict(self) -> dict[str, Any]:
        """The summary per map and where the frames and plots are (the frames themselves are in the files)."""
        return {"summary": self.summary, "out_dir": str(self.out_dir)}


def load_sequence(
    scans_path: Path, topic: str | None, ground_truth: Path | None, limit: int | None = None
) -> tuple[FloatArray, list[npt.NDArray[np.float32]], list[FloatArray] | None]:
    """Stamps and scans of a recording, and the true poses at the scans' stamps (or None)."""

    stamps: list[float] = []
    scans: list[npt.NDArray[np.float32]] = []
    for k, (stamp, pts) in enumerate(read_scans(scans_path, topic)):
        if limit is not None and k >= limit:
            break
        if len(pts) == 0:
            raise InputError(f"{scans_path}: scan {k} (at {stamp:.3f} s) has no points")
        stamps.append(stamp)
        scans.append(pts.astype(np.float32))
    if not scans:
        raise InputError(f"{scans_path}: no scans")
    st = np.array(stamps, dtype=np.float64)
    truth = None
    if ground_truth is not None:
        gs, gp = read_tum(ground_truth)
        truth = interpolate_poses(gs, gp, st)
    return st, scans, truth


def evaluate_maps(
    maps: Sequence[Path],
    scans_path: Path,
    out_dir: Path,
    *,
    topic: str | None = None,
    ground_truth: Path | None = None,
    T_map_sensor_init: FloatArray | None = None,
    config: NdtConfig | None = None,
    rules: FailureRules = FailureRules(),
    names: Sequence[str] | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    plots: bool = True,
    force: bool = False,
    autoware: AutowareRules | None = None,
    scheduler: str | None = None,
) -> Evaluation:
    """Localize every scan on each map and write per-frame CSV/JSON, ``summary.md``/``summary.json`` and plots
    into ``out_dir``. Every input is read and checked first (each map, the scans, the ground truth), so that a
    bad one stops the run before anything is written; then each map's results are written as soon as it is
    done. A folder of earlier results is overwritten only with ``force``.

    With ``config.judge`` autoware every scan is first preprocessed as autoware_launch does (``autoware``'s
    rules; each scan's random downsampling seeded by its index) and judged by ndt_scan_matcher's rules.
    ``scheduler`` (``"local"`` or a Dask scheduler's address) localizes the maps in parallel, one Dask task per
    map; the frames are the same as in one process."""

    if not maps:
        raise ParameterError("expected at least one --map")
    labels = list(names) if names is not None else [Path(m).stem for m in maps]
    if len(labels) != len(maps):
        raise ParameterError(f"expected one name per map ({len(maps)}), got {len(labels)}")
    if len(set(labels)) != len(labels):
        raise ParameterError(f"map names must differ, got {', '.join(labels)}")
    out_dir = Path(out_dir)
    check_results_folder(out_dir, force)
    cfg = config or NdtConfig()
    clouds = [read_pcd(Path(path)).points for path in maps]
    for path, points in zip(maps, clouds, strict=True):
        check_extent(points, str(path))
    if cfg.judge == Judge.AUTOWARE:
        from plan2pcd.localization.judge import check_threshold

        check_threshold(cfg, autoware or AutowareRules())
    matchers = [NdtMatcher(points, cfg) for points in clouds]  # an empty or far-flung map is refused here
    stamps, raw, truth = load_sequence(Path(scans_path), topic, ground_truth)
    if T_map_sensor_init is None:
        if truth is None:
            raise ParameterError("expected an initial pose (--init x,y,yaw) or ground truth to start from")
        T_map_sensor_init = truth[0]
    if cfg.judge == Judge.AUTOWARE:
        from plan2pcd.localization.judge import preprocess

        aw = autoware or AutowareRules()
        prepared = [prepare_scan(preprocess(s.astype(np.float64), aw, seed=k), cfg) for k, s in enumerate(raw)]
    else:
        prepared = [prepare_scan(s.astype(np.float64), cfg) for s in raw]  # the same for every map
    make_folder(out_dir, parents=True)
    frames: dict[str, list[Frame]] = {}
    summary: list[dict[str, Any]] = []
    if scheduler is not None:
        from plan2pcd.evaluation.assess import dask_client

        with dask_client(scheduler) as client:
            shared = client.scatter([prepared, stamps, T_map_sensor_init, truth], broadcast=True)
            futures = [client.submit(timed_sequence, clouds[i], cfg, *shared, rules, name, autoware, pure=False)
                       for i, name in enumerate(labels)]  # fmt: skip
            for name, future in zip(labels, futures, strict=True):
                fr, wall = future.result()
                if progress is not None:
                    progress(name, len(prepared), len(prepared))
                frames[name] = fr
                summary.append(summarize(fr, wall))
                _write_frames(out_dir / f"frames_{name}", fr)
                _write_summary(out_dir, summary, cfg, rules)
    else:
        for name, matcher in zip(labels, matchers, strict=True):
            t0 = time.perf_counter()
            n = len(prepared)
            cb = (lambda k, name=name, n=n: progress(name, k + 1, n)) if progress is not None else None
            fr = localize_sequence(matcher, prepared, stamps, T_map_sensor_init, truth, rules, name, cb, autoware)
            frames[name] = fr
            summary.append(summarize(fr, time.perf_counter() - t0))
            _write_frames(out_dir / f"frames_{name}", fr)
            _write_summary(out_dir, summary, cfg, rules)
    if plots:
        plot_results(frames, out_dir, dict(zip(labels, clouds, strict=True)))
    return Evaluation(frames, summary, out_dir)


def timed_sequence(points: FloatArray, cfg: NdtConfig, scans: Sequence[FloatArray], stamps: FloatArray,
                    init: FloatArray, truth: Sequence[FloatArray] | None, rules: FailureRules, name: str,
                    autoware: AutowareRules | None) -> tuple[list[Frame], float]:  # fmt: skip
    """One map's sequence in a Dask worker: (frames, seconds). The matcher is built there, from the points."""
    from plan2pcd.localization.ndt import start_threads

    start_threads()
    matcher = NdtMatcher(points, revised(cfg, threads=1))
    t0 = time.perf_counter()
    frames = localize_sequence(matcher, scans, stamps, init, truth, rules, name, None, autoware)
    return frames, time.perf_counter() - t0


def _write_frames(stem: Path, frames: Sequence[Frame]) -> None:

    rows = [asdict(f) for f in frames]

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    write_atomic(stem.with_suffix(".csv"), buf.getvalue().encode(), force=True)
    write_atomic(stem.with_suffix(".json"), json.dumps(rows).encode(), force=True)


def _write_summary(out_dir: Path, summary: list[dict[str, Any]], cfg: NdtConfig, rules: FailureRules) -> None:

    doc = {"maps": summary, "ndt": cfg.model_dump(mode="json"), "failure_rules": asdict(rules)}
    write_atomic(out_dir / "summary.json", json.dumps(doc, indent=2).encode(), force=True)
    write_atomic(out_dir / "summary.md", summary_table(summary).encode(), force=True)


def summary_table(summary: Sequence[dict[str, Any]]) -> str:
    """A Markdown table of the per-map summaries."""
    has_err = any("error_m_median" in s for s in summary)
    head = "| map | frames | TP mean | TP min | NVTL mean | failures | recoveries |"
    sep = "|---|---|---|---|---|---|---|"
    if has_err:
        head += " error median (cm) | error p95 (cm) | error max (cm) | horizontal median (cm) | rotation p95 (deg) |"
        sep += "---|---|---|---|---|"
    head += " frames/s |"
    sep += "---|"
    lines = [head, sep]
    for s in summary:
        row = (f"| {s['map']} | {s['frames']} | {s['tp_mean']:.3f} | {s['tp_min']:.3f} | {s['nvtl_mean']:.3f} | "
               f"{s['failures']} | {s['recoveries']} |")  # fmt: skip
        if has_err:
            nan = float("nan")
            med, p95 = s.get("error_m_median", nan) * 100, s.get("error_m_p95", nan) * 100
            worst, rot = s.get("error_m_max", nan) * 100, s.get("error_deg_p95", nan)
            xy = s.get("error_xy_m_median", nan) * 100
            row += f" {med:.1f} | {p95:.1f} | {worst:.1f} | {xy:.1f} | {rot:.2f} |"
        row += f" {s['frames_per_s']:.0f} |"
        lines.append(row)
    return "\n".join(lines) + "\n"


def plot_results(frames: dict[str, list[Frame]], out_dir: Path, maps: dict[str, FloatArray] | None = None,
                 prefix: str = "") -> list[Path]:  # fmt: skip
    """TP over time (one line per map, as the paper's Fig. 12), the error over time (with ground truth), and a
    top view of each map with the trajectory coloured by TP."""

    plt = pyplot()
    written: list[Path] = []

    def save(fig: Any, name: str) -> None:
        written.append(write_figure(out_dir / name, fig, force=True))

    t0 = min(f[0].stamp for f in frames.values() if f)
    fig, ax = plt.subplots(figsize=(11, 5), constrained_layout=True)
    for name, fr in frames.items():
        ax.plot([f.stamp - t0 for f in fr], [f.tp for f in fr], lw=1, label=name)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("transformation probability")
    ax.set_title("TP over time")
    ax.legend(fontsize=8, ncol=2)
    save(fig, f"{prefix}tp.png")
    if any(np.isfinite(f.error_m) for fr in frames.values() for f in fr):
        fig, ax = plt.subplots(figsize=(11, 5), constrained_layout=True)
        for name, fr in frames.items():
            ax.plot([f.stamp - t0 for f in fr], [f.error_m * 100 for f in fr], lw=1, label=name)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("position error [cm]")
        ax.set_yscale("log")
        ax.set_title("pose error over time")
        ax.legend(fontsize=8, ncol=2)
        save(fig, f"{prefix}error.png")
    if maps:
        for name, fr in frames.items():
            pts = maps.get(name)
            if pts is None:
                continue
            fig, ax = plt.subplots(figsize=(10, 7), constrained_layout=True)
            step = max(1, len(pts) // 150_000)
            ax.scatter(pts[::step, 0], pts[::step, 1], s=0.3, c="0.7")
            sc = ax.scatter([f.x for f in fr], [f.y for f in fr], c=[f.tp for f in fr], s=6, cmap="viridis")
            fig.colorbar(sc, ax=ax, label="TP")
            ax.set_aspect("equal")
            ax.set_title(f"{name}: trajectory coloured by TP")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
            save(fig, f"{prefix}top_{name}.png")
    return written


def parse_init(text: str) -> FloatArray:
    """``x,y,yaw`` (degrees) or ``x,y,z,roll,pitch,yaw`` (degrees)."""

    return parse_pose(text, degrees=True)


__all__ = ["Evaluation", "Frame", "evaluate_maps", "localize_sequence", "summarize"]
