"""Benchmark: building a map from a DXF file of 100,000 entities (target: at most 3 s).

A 300 x 198 m office floor in millimetres, drawn with ezdxf (see ``make_dxf``): double-line walls as LINEs, door
swing ARCs, LWPOLYLINE columns with bulges, a desk block inserted many times, floor pattern lines, TEXT labels;
100,000 entities in model space (block contents counted once). Prints, medians of ``--repeats`` runs, each in a fresh
process:
- ``build_map`` (DXF to PCD file, ``--walls fill``, gap 0.2 m), wall time (after the imports, which are timed
  apart: they cost the same for any file) and peak memory;
- beside it, in the same run, the reference: ``ezdxf.readfile`` of the same file alone (the library's own load,
  which the build's reader is measured against), and plan2pcd's DXF reader alone (``read_dxf``).

Run: ``.venv/bin/python benchmarks/bench_dxf.py [--drawing plan|lines] [--repeats 5] [--entities 100000]``
(``lines``: the same floor as a CAD export that explodes everything into LINEs gives it).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import ezdxf


def make_lines_dxf(path: Path, entities: int) -> dict[str, int]:
    """The same floor as :func:`make_dxf` as an export that explodes everything to LINEs gives: per room the
    4 wall LINEs, 6 desks of 4 LINEs (A-FURN) and 32 floor pattern LINEs."""
    doc = ezdxf.new("R2010", units=4)
    for name in ("A-WALL", "A-FURN", "A-FLOR-PATT"):
        doc.layers.add(name)
    msp = doc.modelspace()
    room, t, door = 6000.0, 150.0, 900.0
    for k in range(max(1, entities // 60)):
        x, y = (k % 50) * room, (k // 50) * room
        for a, b in (((x + door, y), (x + room, y)), ((x, y), (x, y + room))):
            off = (0, t) if a[1] == b[1] else (t, 0)
            msp.add_line(a, b, dxfattribs={"layer": "A-WALL"})
            msp.add_line((a[0] + off[0], a[1] + off[1]), (b[0] + off[0], b[1] + off[1]), dxfattribs={"layer": "A-WALL"})
        for d in range(6):
            x0, y0 = x + 600 + (d % 3) * 1800, y + 1200 + (d // 3) * 2500
            corners = [(x0, y0), (x0 + 1600, y0), (x0 + 1600, y0 + 800), (x0, y0 + 800)]
            for i in range(4):
                msp.add_line(corners[i], corners[(i + 1) % 4], dxfattribs={"layer": "A-FURN"})
        for i in range(32):
            msp.add_line((x + 400 + i * 160, y + 5200), (x + 400 + i * 160, y + 5700),
                         dxfattribs={"layer": "A-FLOR-PATT"})  # fmt: skip
    doc.saveas(path)
    return {"entities": len(msp)}


def make_dxf(path: Path, entities: int) -> dict[str, int]:
    """The hall plan with about ``entities`` entities in model space: 6 x 6 m rooms, each with two double-line
    walls (4 LINEs), a door ARC, a round column (LWPOLYLINE with bulges), 6 desks (INSERTs), 40 floor pattern
    LINEs and 8 TEXTs; as many rooms as it takes, in rows of 50 (300 m)."""
    doc = ezdxf.new("R2010", units=4)  # millimetres
    for name in ("A-WALL", "A-DOOR", "S-COLS", "A-FURN", "A-FLOR-PATT", "A-ANNO-TEXT"):
        doc.layers.add(name)
    desk = doc.blocks.new("DESK")
    desk.add_lwpolyline([(0, 0), (1600, 0), (1600, 800), (0, 800)], close=True, dxfattribs={"layer": "0"})
    msp = doc.modelspace()
    room, t, door = 6000.0, 150.0, 900.0
    per_room = 4 + 1 + 1 + 6 + 40 + 8
    for k in range(max(1, entities // per_room)):
        x, y = (k % 50) * room, (k // 50) * room
        for a, b in (((x + door, y), (x + room, y)), ((x, y), (x, y + room))):  # the lower and left walls
            off = (0, t) if a[1] == b[1] else (t, 0)
            msp.add_line(a, b, dxfattribs={"layer": "A-WALL"})
            msp.add_line((a[0] + off[0], a[1] + off[1]), (b[0] + off[0], b[1] + off[1]), dxfattribs={"layer": "A-WALL"})
        msp.add_arc((x, y), door, 0, 90, dxfattribs={"layer": "A-DOOR"})
        msp.add_lwpolyline([(x + 3000, y + 2800, 1), (x + 3000, y + 3200, 1)], format="xyb", close=True,
                           dxfattribs={"layer": "S-COLS"})  # fmt: skip
        for d in range(6):
            msp.add_blockref("DESK", (x + 600 + (d % 3) * 1800, y + 1200 + (d // 3) * 2500),
                             dxfattribs={"layer": "A-FURN"})  # fmt: skip
        for i in range(40):
            msp.add_line((x + 400 + i * 130, y + 5200), (x + 400 + i * 130, y + 5700),
                         dxfattribs={"layer": "A-FLOR-PATT"})
        for i in range(8):
            msp.add_text(f"R{k}.{i}", dxfattribs={"layer": "A-ANNO-TEXT", "insert": (x + 500 + i * 600, y + 500),
                                                 "height": 200})  # fmt: skip
    doc.saveas(path)
    return {"entities": len(msp)}


CHILD = r"""
import json, resource, sys, time
from pathlib import Path
what, dxf, out = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3])
t0 = time.perf_counter()
if what == "build":
    import plan2pcd.io.dxf  # the DXF reader and ezdxf, which a build imports when it meets a DXF file
    from plan2pcd.pipeline.build import build_map
    t1 = time.perf_counter()
    r = build_map(dxf, out, gap_m=0.2, force=True, walls="fill")
    extra = {"points": len(r.points), "timings_s": r.report.timings_s}
elif what == "read_dxf":
    from plan2pcd.io.dxf import read_dxf
    t1 = time.perf_counter()
    d = read_dxf(dxf)
    extra = {"strokes": len(d.strokes)}
else:
    import ezdxf
    t1 = time.perf_counter()
    doc = ezdxf.readfile(dxf)
    extra = {"entities": len(doc.modelspace())}
t2 = time.perf_counter()
print(json.dumps({"s": t2 - t1, "import_s": t1 - t0,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, **extra}))
"""


def run(what: str, dxf: Path, out: Path) -> dict[str, Any]:
    proc = subprocess.run([sys.executable, "-c", CHILD, what, str(dxf), str(out)], capture_output=True, text=True,
                          check=True)  # fmt: skip
    return dict(json.loads(proc.stdout.strip().splitlines()[-1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--entities", type=int, default=100_000)
    ap.add_argument("--drawing", choices=("plan", "lines"), default="plan",
                    help="plan: walls, doors, columns, desks, patterns and text; lines: wall LINEs only")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        dxf = Path(tmp) / "hall.dxf"
        made = (make_dxf if args.drawing == "plan" else make_lines_dxf)(dxf, args.entities)
        print(f"DXF ({args.drawing}): {made['entities']:,} model space entities, {dxf.stat().st_size / 1e6:.1f} MB")
        runs: dict[str, list[dict[str, Any]]] = {"build": [], "read_dxf": [], "ezdxf": []}
        for _ in range(args.repeats):  # alternated, so that the machine's slow moments fall on all three
            for what in runs:
                runs[what].append(run(what, dxf, Path(tmp) / "map.pcd"))
    med = {w: statistics.median(r["s"] for r in rs) for w, rs in runs.items()}
    imp = {w: statistics.median(r["import_s"] for r in rs) for w, rs in runs.items()}
    peak = {w: statistics.median(r["peak_mb"] for r in rs) for w, rs in runs.items()}
    print(f"build_map (fill, gap 0.2 m): {med['build']:.2f} s median (after {imp['build']:.2f} s of imports), "
          f"peak {peak['build']:.0f} MB, {runs['build'][-1]['points']:,} points")
    print(f"  steps of the last run: {runs['build'][-1]['timings_s']}")
    print(f"  read_dxf alone:          {med['read_dxf']:.2f} s ({med['read_dxf'] / med['ezdxf']:.2f} x ezdxf.readfile)")
    print(f"  ezdxf.readfile alone:    {med['ezdxf']:.2f} s (reference), peak {peak['ezdxf']:.0f} MB")
    print(f"  build / ezdxf.readfile:  {med['build'] / med['ezdxf']:.2f}; target: build at most 3 s -> "
          f"{'met' if med['build'] <= 3.0 else 'NOT met'} (with the imports: {med['build'] + imp['build']:.2f} s)")


if __name__ == "__main__":
    main()
