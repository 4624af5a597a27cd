"""Benchmark: the real drawings of every input kind, built as a new user would build them.

For each real file in ``../shared/data`` (a case is skipped when its file is absent), ``plan2pcd.build_map`` at
gap 0.2 m with ``--walls fill`` (the paper's method), every other option at its default unless the case names
it, median wall time of ``--repeats`` runs in this process (after one warm-up run of the bundled factory), beside
the reference measured in the same run: the bundled sample factory drawing (a 2000 x 1250 px PNG) built the same
way. Printed per case: what the file holds,
the classes found, the points written, the build time and its ratio to the reference.

- DXF: ``dxf_cslibs/sand_cleanedup.dxf`` (a university building in metres, layers ``walls``, ``windows``,
  ``doors``, ``stairs``) with ``--walls fill``, ``outline`` and ``survey --accept-partial`` (its coverage
  printed); ``ek.dxf`` (12 LINEs on layer ``0``) with ``--layer walls=0``.
- PDF: the sand DXF plotted to a vector PDF at 1:200 on an A1 sheet by ezdxf's PyMuPDF drawing backend (as a
  CAD program plots it, with its layers), built with ``--drawing-scale 200``, by its layers and by the shape rules
  alone (``--layer annotation='*'``: no layer names walls); the median distances from its wall points to the DXF
  map's and back (the plot places the building on the sheet: both PDF maps are moved by the shift that puts the
  lower-left corner of the one classed by its layers on the DXF map's).
- IFC: ``ifc_rosbim/crane_hall_v10.ifc`` (the default storey) with ``fill``, ``outline`` and ``survey``.
- ROS occupancy maps: ``warehouse_aws/maps/005/map.yaml`` with ``--floor``; ``occupancy_willow_garage``'s
  ``willow-full-0.05.pgm`` under a map_server YAML written here (resolution 0.05 m, origin 0, 0).

Run: ``.venv/bin/python benchmarks/bench_inputs.py [--repeats 3] [--json]`` (survey needs Open3D).
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from plan2pcd import build_map
from plan2pcd.pipeline.build import BuildResult
from plan2pcd.sample import write_sample

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
GAP = 0.2


def plot_pdf(dxf: Path, pdf: Path, scale: float) -> None:
    """The DXF's model space plotted to a vector PDF at 1:``scale`` on an A1 landscape sheet, black on white."""
    import ezdxf
    from ezdxf.addons.drawing import Frontend, RenderContext, config, layout, pymupdf

    doc = ezdxf.readfile(dxf)
    backend = pymupdf.PyMuPdfBackend()
    cfg = config.Configuration(background_policy=config.BackgroundPolicy.WHITE,
                               color_policy=config.ColorPolicy.BLACK)  # fmt: skip
    Frontend(RenderContext(doc), backend, config=cfg).draw_layout(doc.modelspace())
    page = layout.Page(841, 594, layout.Units.mm, margins=layout.Margins.all(10))
    # the layout's scale: output millimetres per drawing unit (metres here)
    pdf.write_bytes(backend.get_pdf_bytes(page, settings=layout.Settings(fit_page=False, scale=1000 / scale)))


def timed(build: Callable[[], BuildResult], repeats: int) -> tuple[BuildResult, float]:
    times, res = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = build()
        times.append(time.perf_counter() - t0)
    assert res is not None
    return res, statistics.median(times)


def summary(res: BuildResult) -> dict[str, Any]:
    figures = res.report.figures
    src = figures.get("source", {})
    out: dict[str, Any] = {"points": len(res.points)}
    for key in ("entities", "paths", "strokes", "solids", "storey", "units", "classed_by", "occupied_cells",
                "free_cells", "unknown_cells"):
        if key == "strokes" and "classes" in src and src.get("format") == "PDF":
            out["paths_by_class"] = src["classes"]
        if key in src:
            out[key] = src[key]
    out["classes"] = {name: c.get("points", c.get("pixels")) for name, c in figures.get("classes", {}).items()}
    for key in ("survey_poses", "survey_coverage", "floor_points", "walls_chosen"):
        if key in figures:
            out[key] = figures[key]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = ap.parse_args()
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        write_sample(tmp / "sample")
        factory = tmp / "sample" / "factory_recipe.yaml"
        build_map(_recipe(factory, GAP))  # warm-up: numba's caches, imports
        ref, ref_s = timed(lambda: build_map(_recipe(factory, GAP)), args.repeats)
        rows.append({"case": "reference: the bundled factory PNG, fill", "s": ref_s, **summary(ref)})
        cases: list[tuple[str, Path, dict[str, Any]]] = []
        sand = DATA / "dxf_cslibs" / "sand_cleanedup.dxf"
        if sand.is_file():
            for walls in ("fill", "outline"):
                cases.append((f"DXF sand_cleanedup.dxf, {walls}", sand, {"walls": walls}))
            cases.append(("DXF sand_cleanedup.dxf, survey --accept-partial", sand,
                          {"walls": "survey", "survey_accept_partial": True}))  # fmt: skip
            pdf = tmp / "sand_1to200.pdf"
            plot_pdf(sand, pdf, 200.0)
            cases.append(("PDF sand plotted at 1:200 (A1), outline", pdf, {"walls": "outline", "drawing_scale": 200}))
            cases.append(("PDF sand plotted at 1:200 (A1), outline, by shape (--layer annotation='*')", pdf,
                          {"walls": "outline", "drawing_scale": 200, "layers": {"annotation": ["*"]}}))
        ek = DATA / "dxf_cslibs" / "ek.dxf"
        if ek.is_file():
            cases.append(("DXF ek.dxf --layer walls=0, fill", ek, {"layers": {"walls": ["0"]}}))
        ifc = DATA / "ifc_rosbim" / "crane_hall_v10.ifc"
        if ifc.is_file():
            for walls in ("fill", "outline", "survey"):
                cases.append((f"IFC crane_hall_v10.ifc, {walls}", ifc, {"walls": walls}))
        wh = DATA / "warehouse_aws" / "maps" / "005" / "map.yaml"
        if wh.is_file():
            cases.append(("map.yaml warehouse_aws 005, fill --floor", wh, {"floor": True}))
        willow = DATA / "occupancy_willow_garage" / "willow-full-0.05.pgm"
        if willow.is_file():
            yaml = tmp / "willow.yaml"
            yaml.write_text(f"image: {willow}\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
                            "occupied_thresh: 0.65\nfree_thresh: 0.196\n")  # fmt: skip
            cases.append(("map.yaml willow-full-0.05.pgm, fill", yaml, {}))
        results: dict[str, BuildResult] = {}
        for name, path, opts in cases:
            res, s = timed(lambda p=path, o=opts: build_map(p, gap_m=GAP, **{"walls": "fill", **o}),  # type: ignore[misc]
                           args.repeats)
            results[name] = res
            rows.append({"case": name, "s": s, "vs_reference": s / ref_s, **summary(res)})
        dxf_name = "DXF sand_cleanedup.dxf, outline"
        pdfs = [n for n in results if n.startswith("PDF sand")]
        # The page placement, from the map classed by its layers (the same walls as the DXF's): applied to both.
        shift = None
        for pdf_name in pdfs:
            a, b = results[pdf_name].wall_points_xy, results[dxf_name].wall_points_xy
            shift = b.min(axis=0) - a.min(axis=0) if shift is None else shift
            a = a + shift
            d, _ = cKDTree(b).query(a)
            row = next(r for r in rows if r["case"] == pdf_name)
            row["to_dxf_map_m"] = {"median": float(np.median(d)), "p95": float(np.percentile(d, 95))}
            d, _ = cKDTree(a).query(b)
            row["dxf_map_to_it_m"] = {"median": float(np.median(d)), "p95": float(np.percentile(d, 95))}
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    for r in rows:
        ratio = f" ({r['vs_reference']:.1f} x reference)" if "vs_reference" in r else ""
        print(f"{r['case']}: {r['s']:.2f} s{ratio}, {r['points']:,} points")
        rest = {k: v for k, v in r.items() if k not in ("case", "s", "vs_reference", "points")}
        print("    " + json.dumps(rest))


def _recipe(factory: Path, gap: float) -> Any:
    from plan2pcd.recipe.model import load_recipe

    return load_recipe(factory).model_copy(update={"gap_m": gap})


if __name__ == "__main__":
    main()
