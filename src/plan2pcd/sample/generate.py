"""Generator of the bundled sample: a 40 x 25 m factory floor plan, its ground truth and a build recipe.

Run ``python -m plan2pcd.sample.generate DIR`` to write ``factory.png``, ``factory_truth.yaml`` and
``factory_recipe.yaml``; the copies shipped in this package were made that way. Every wall is a rectangle
of whole pixels, so the ground truth (metres) and the drawing (pixels) agree exactly.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
import yaml

MPP = 0.02  # metres per pixel: a 1:100 drawing scanned at 127 dpi
WIDTH_PX, HEIGHT_PX = 2400, 1800
ORIGIN_PX = (200, 1450)  # the building's outer bottom-left corner
BUILDING_M = (40.0, 25.0)
OUTER_T, INNER_T = 0.30, 0.12
TITLE_BLOCK_PX = (1640, 1560, 2360, 1780)  # x0, y0, x1, y1
SCALE_BAR_PX = ((1700, 1740), (2200, 1740))  # 10 m
SCALE_BAR_M = 10.0

Rect = tuple[float, float, float, float]  # x0, y0, x1, y1 in metres (map frame: y up)


def _walls() -> list[dict[str, Any]]:
    w, h = BUILDING_M
    t, i = OUTER_T, INNER_T
    walls: list[dict[str, Any]] = []

    def wall(name: str, kind: str, x0: float, y0: float, x1: float, y1: float) -> None:
        walls.append({"name": name, "kind": kind, "rect_m": [round(v, 4) for v in (x0, y0, x1, y1)]})

    # Outer walls, with a 4 m gate in the south wall and doors in the west and east walls.
    wall("south-west", "outer", 0, 0, 18, t)
    wall("south-east", "outer", 22, 0, w, t)
    wall("north", "outer", 0, h - t, w, h)
    wall("west-low", "outer", 0, t, t, 5)
    wall("west-high", "outer", 0, 6, t, h - t)
    wall("east-low", "outer", w - t, t, w - t + t, 20)
    wall("east-high", "outer", w - t, 21, w, h - t)
    # Office block in the north-west corner: a corridor wall with a door, two offices.
    wall("office-south-a", "inner", t, 18, 5, 18 + i)
    wall("office-south-b", "inner", 6, 18, 12 + i, 18 + i)
    wall("office-east-a", "inner", 12, 18 + i, 12 + i, 20)
    wall("office-east-b", "inner", 12, 21, 12 + i, h - t)
    wall("office-partition", "inner", 6, 18 + i, 6 + i, h - t)
    # Store room in the south-east corner.
    wall("store-west-a", "inner", 30, t, 30 + i, 3)
    wall("store-west-b", "inner", 30, 4.5, 30 + i, 8)
    wall("store-north", "inner", 30, 8, w - t, 8 + i)
    # Pillars of the hall, 0.5 m square.
    for k, (cx, cy) in enumerate([(10, 6), (20, 6), (10, 13), (20, 13), (30, 13)], 1):
        wall(f"pillar-{k}", "pillar", cx - 0.25, cy - 0.25, cx + 0.25, cy + 0.25)
    return walls


DOORS: list[dict[str, Any]] = [
    {"name": "gate", "from_m": [18.0, 0.15], "to_m": [22.0, 0.15]},
    {"name": "west-door", "from_m": [0.15, 5.0], "to_m": [0.15, 6.0]},
    {"name": "east-door", "from_m": [39.85, 20.0], "to_m": [39.85, 21.0]},
    {"name": "office-door", "from_m": [5.0, 18.06], "to_m": [6.0, 18.06]},
    {"name": "office-east-door", "from_m": [12.06, 20.0], "to_m": [12.06, 21.0]},
    {"name": "store-door", "from_m": [30.06, 3.0], "to_m": [30.06, 4.5]},
]
MACHINES: list[dict[str, Any]] = [
    {"name": "CNC-1", "rect_m": [14.0, 8.5, 18.0, 10.5], "height_m": 2.2},
    {"name": "CNC-2", "rect_m": [23.0, 8.5, 27.0, 10.5], "height_m": 2.2},
    {"name": "PRESS", "rect_m": [24.0, 15.0, 28.0, 18.0], "height_m": 3.5},
    {"name": "SHELF-1", "rect_m": [33.0, 10.0, 38.5, 11.0], "height_m": 2.5},
]
STAIRWAY: dict[str, Any] = {
    "name": "stairway",
    "rect_m": [14.0, 21.5, 20.0, 24.5],
    "steps": 12,
    "rise_m": 3.0,
    "direction": "+x",
}


def m_to_px(x: float, y: float) -> tuple[float, float]:
    """Map metres to pixel position (u, v) of the sample drawing."""
    return ORIGIN_PX[0] + x / MPP, ORIGIN_PX[1] - y / MPP


def _rect_px(r: list[float]) -> tuple[int, int, int, int]:
    u0, v1 = m_to_px(r[0], r[1])
    u1, v0 = m_to_px(r[2], r[3])
    return round(u0), round(v0), round(u1), round(v1)


def _line(img: npt.NDArray[np.uint8], p: tuple[float, float], q: tuple[float, float], t: int = 1) -> None:
    cv2.line(img, (round(p[0]), round(p[1])), (round(q[0]), round(q[1])), 0, t, cv2.LINE_8)


def _text(img: npt.NDArray[np.uint8], s: str, at: tuple[float, float], size: float = 0.6, t: int = 1) -> None:
    cv2.putText(img, s, (round(at[0]), round(at[1])), cv2.FONT_HERSHEY_SIMPLEX, size, 0, t, cv2.LINE_8)


def render() -> npt.NDArray[np.uint8]:
    """The drawing: white paper, black wall ink, thin lines for everything that is not a wall."""
    img = np.full((HEIGHT_PX, WIDTH_PX), 255, dtype=np.uint8)
    for w in _walls():
        u0, v0, u1, v1 = _rect_px(w["rect_m"])
        img[v0:v1, u0:u1] = 0
    # Door swings: quarter arcs, 1 px.
    for d in DOORS:
        (a, b), (c, e) = m_to_px(*d["from_m"]), m_to_px(*d["to_m"])
        radius = round(max(abs(c - a), abs(e - b)))
        if d["name"] == "gate":
            continue
        horizontal = abs(c - a) > abs(e - b)
        centre = (round(a), round(b))
        start = 270 if horizontal else 0
        cv2.ellipse(img, centre, (radius, radius), 0, start, start + 90, 0, 1, cv2.LINE_8)
    # Machines and shelving: 2 px outlines with a label, as drawings show equipment.
    for mach in MACHINES:
        u0, v0, u1, v1 = _rect_px(mach["rect_m"])
        cv2.rectangle(img, (u0, v0), (u1, v1), 0, 2, cv2.LINE_8)
        _line(img, (u0, v0), (u1, v1))
        _text(img, mach["name"], (u0 + 6, v0 - 8), 0.5, 1)
    # Stairway: outline and treads, 1 px.
    u0, v0, u1, v1 = _rect_px(STAIRWAY["rect_m"])
    cv2.rectangle(img, (u0, v0), (u1, v1), 0, 1, cv2.LINE_8)
    for k in range(1, STAIRWAY["steps"]):
        u = u0 + (u1 - u0) * k / STAIRWAY["steps"]
        _line(img, (u, v0), (u, v1))
    _text(img, "UP", (u0 + 10, (v0 + v1) / 2 + 6), 0.6, 2)
    # Dimension lines with ticks and text, 1 px, outside the building.
    uw0, vb = m_to_px(0, 0)
    uw1, vt = m_to_px(BUILDING_M[0], BUILDING_M[1])
    vd = vb + 60
    _line(img, (uw0, vd), (uw1, vd))
    for u in (uw0, uw1):
        _line(img, (u, vd - 12), (u, vd + 12))
    _text(img, "40.00", ((uw0 + uw1) / 2 - 30, vd - 8))
    ud = uw0 - 70
    _line(img, (ud, vt), (ud, vb))
    for v in (vt, vb):
        _line(img, (ud - 12, v), (ud + 12, v))
    _text(img, "25.00", (ud - 60, (vt + vb) / 2))
    for name, (x, y) in {
        "HALL": (20.0, 4.0),
        "OFFICE 1": (1.0, 21.5),
        "OFFICE 2": (7.5, 21.5),
        "STORE": (33.0, 5.0),
    }.items():
        _text(img, name, m_to_px(x, y), 0.7, 2)
    # Title block with the scale bar (thick enough to pass for a wall: it must be ignored).
    x0, y0, x1, y1 = TITLE_BLOCK_PX
    cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), 0, 3, cv2.LINE_8)
    _line(img, (x0, y0 + 60), (x1 - 1, y0 + 60), 2)
    _text(img, "PLAN2PCD SAMPLE FACTORY - GROUND FLOOR", (x0 + 15, y0 + 25), 0.6, 1)
    _text(img, "SCALE 1:100   UNITS m   SHEET 1/1", (x0 + 15, y0 + 50), 0.5, 1)
    (a, b), (c, _) = SCALE_BAR_PX
    for k in range(5):
        seg0 = a + (c - a) * k / 5
        seg1 = a + (c - a) * (k + 1) / 5
        if k % 2 == 0:
            img[b - 10 : b, round(seg0) : round(seg1)] = 0
        else:
            cv2.rectangle(img, (round(seg0), b - 10), (round(seg1) - 1, b - 1), 0, 1, cv2.LINE_8)
    _text(img, "0", (a - 5, b - 18), 0.5, 1)
    _text(img, "10 m", (c - 20, b - 18), 0.5, 1)
    return img


def truth() -> dict[str, Any]:
    """The ground truth of the drawing, in metres in the map frame (origin at the building's outer corner)."""
    return {
        "description": "plan2pcd sample factory: wall geometry in metres, map frame x right, y up",
        "drawing": "factory.png",
        "metres_per_pixel": MPP,
        "origin_px": list(ORIGIN_PX),
        "size_px": [WIDTH_PX, HEIGHT_PX],
        "building_m": list(BUILDING_M),
        "wall_height_m": {"outer": 6.0, "inner": 3.0, "pillar": 6.0},
        "walls": _walls(),
        "doors": DOORS,
        "machines": MACHINES,
        "stairway": STAIRWAY,
        "title_block_px": list(TITLE_BLOCK_PX),
        "scale_bar": {"p1_px": list(SCALE_BAR_PX[0]), "p2_px": list(SCALE_BAR_PX[1]), "length_m": SCALE_BAR_M},
    }


def recipe() -> dict[str, Any]:
    """A build recipe for the sample: scale from the scale bar and the 40 m dimension, title block ignored; the
    paper's method (every ink pixel left by the cleanup filters is wall, filled)."""
    (uw0, _), (uw1, _) = m_to_px(0, 0), m_to_px(BUILDING_M[0], 0)
    return {
        "version": 1,
        "drawing": "factory.png",
        "preprocess": {"ink": "all", "min_thickness_px": 4, "min_area_px": 200, "ignore": [list(TITLE_BLOCK_PX)]},
        "scale": {
            "pairs": [
                {"p1_px": list(SCALE_BAR_PX[0]), "p2_px": list(SCALE_BAR_PX[1]), "length_m": SCALE_BAR_M},
                {"p1_px": [uw0, ORIGIN_PX[1] + 60], "p2_px": [uw1, ORIGIN_PX[1] + 60], "length_m": BUILDING_M[0]},
            ],
            "origin_px": list(ORIGIN_PX),
        },
        "sampling": {"walls": "fill", "gap_m": 0.2},
        "extrusion": {"z_min_m": 0.0, "height_m": 3.0},
    }


TEST_POINTS = {  # the paper's A-F, placed so that straight drives in the order C, F, B, E, A, D miss everything
    "A": (5.0, 3.0, 0.0),
    "B": (18.5, 3.0, 90.0),
    "C": (21.0, 11.5, 0.0),
    "D": (34.0, 4.0, 180.0),  # in the store, reached through its door
    "E": (22.0, 19.5, -90.0),
    "F": (6.0, 14.5, 45.0),
}


def scene() -> dict[str, Any]:
    """The true building of the sample, for simulation: the walls at their real heights, the floor, the
    machines and shelving the drawing only outlines, the stairway (open below the flight) and test points."""
    heights = {"outer": 6.0, "inner": 3.0, "pillar": 6.0}
    return {
        "walls": [{"name": w["name"], "rect_m": w["rect_m"], "height_m": heights[w["kind"]]} for w in _walls()],
        "floor": True,
        "ceiling_m": None,
        "boxes": [
            {"name": m["name"], "rect_m": m["rect_m"], "height_m": m["height_m"]}
            for m in MACHINES
            if not m["name"].startswith("SHELF")
        ],
        "shelving": [
            {"name": m["name"], "rect_m": m["rect_m"], "height_m": m["height_m"], "levels": 4}
            for m in MACHINES
            if m["name"].startswith("SHELF")
        ],
        "stairways": [
            {
                "name": STAIRWAY["name"],
                "rect_m": STAIRWAY["rect_m"],
                "steps": STAIRWAY["steps"],
                "rise_m": STAIRWAY["rise_m"],
                "direction": STAIRWAY["direction"],
            }
        ],
        "meshes": [],
        "test_points": {k: list(v) for k, v in TEST_POINTS.items()},
    }


def write(folder: Path) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    png = folder / "factory.png"
    if not cv2.imwrite(str(png), render()):
        raise OSError(f"cannot write {png}")
    paths = [png]
    for name, data in (("factory_truth.yaml", truth()), ("factory_recipe.yaml", recipe()),
                       ("factory_scene.yaml", scene())):  # fmt: skip
        p = folder / name
        p.write_text(yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=110), encoding="utf-8")
        paths.append(p)
    return paths


if __name__ == "__main__":
    for p in write(Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).parent)):
        print(p)
