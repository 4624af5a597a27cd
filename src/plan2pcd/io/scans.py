"""Reading tablet and phone scans: PLY (points or mesh), OBJ, PCD, LAS/LAZ, E57 and XYZ/PTS text.

Meshes are sampled on their surface. Units and the up axis are options: scanning apps often export y-up
(ARKit, 3d Scanner App); plan2pcd's frames are z-up. Colour and intensity are kept where the file has them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.geometry.extent import check_extent
from plan2pcd.io.console import native_output
from plan2pcd.io.pcd import read_pcd
from plan2pcd.modes import LengthUnit, UpAxis

FloatArray = npt.NDArray[np.float64]

UNITS = {u.value: u.metres for u in LengthUnit}
SCAN_FORMATS = ".ply .obj .pcd .las .laz .e57 .xyz .pts .txt"


@dataclass(frozen=True)
class Scan:
    """A scan in metres, z up: points, and colours (uint8 RGB) and intensity where the file had them."""

    points: FloatArray
    colors: npt.NDArray[np.uint8] | None = None
    intensity: npt.NDArray[np.float32] | None = None
    from_mesh: bool = False


def _to_z_up(points: FloatArray, up: UpAxis) -> FloatArray:
    if up is UpAxis.Z:
        return points
    # y-up, right-handed (x right, y up, z towards the viewer) to z-up: (x, y, z) -> (x, -z, y).
    return np.stack([points[:, 0], -points[:, 2], points[:, 1]], axis=1)


def sample_mesh(
    vertices: FloatArray, faces: npt.NDArray[np.int64], spacing: float, seed: int = 0, per_cell: int = 4
) -> FloatArray:
    """Points on the surface of a triangle mesh, about ``per_cell`` per ``spacing`` x ``spacing`` of area,
    placed uniformly at random (seeded), area-weighted across triangles."""
    if not spacing > 0:
        raise ParameterError(f"mesh sampling spacing must be positive, got {spacing}")
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    total = float(area.sum())
    if not total > 0:
        raise InputError("the mesh has no area: all its faces are degenerate")
    n = max(int(np.ceil(total / spacing**2 * per_cell)), len(faces) and 1)
    rng = np.random.default_rng(seed)
    which = rng.choice(len(faces), size=n, p=area / total)
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    a, b, c = tri[which, 0], tri[which, 1], tri[which, 2]
    return np.asarray((1 - s)[:, None] * a + (s * (1 - r2))[:, None] * b + (s * r2)[:, None] * c)


def length_unit(units: LengthUnit | str) -> LengthUnit:
    """A unit by its name (m, cm, mm, ft, in), or a :class:`ParameterError` listing them."""
    try:
        return LengthUnit(units)
    except ValueError:
        raise ParameterError(f"unknown units {units!r}: expected one of {', '.join(UNITS)}") from None


def up_axis(up: UpAxis | str) -> UpAxis:
    """An up axis by its name (z or y), or a :class:`ParameterError`."""
    try:
        return UpAxis(up)
    except ValueError:
        raise ParameterError(f"unknown up axis {up!r}: expected z or y") from None


def read_scan(
    path: str | Path,
    units: LengthUnit | str = LengthUnit.M,
    up: UpAxis | str = UpAxis.Z,
    mesh_spacing_m: float = 0.05,
    seed: int = 0,
) -> Scan:
    """Read a scan file into metres, z up. Meshes are sampled at ``mesh_spacing_m``."""
    path = Path(path)
    unit = length_unit(units)
    up = up_axis(up)
    if not path.is_file():
        raise InputError(f"scan not found: {path}")
    ext = path.suffix.lower()
    if ext in (".ply", ".obj"):
        scan = _read_open3d(path, ext, mesh_spacing_m / unit.metres, seed)
    elif ext == ".pcd":

        cloud = read_pcd(path)
        scan = Scan(cloud.points, None, cloud.intensity)
    elif ext in (".las", ".laz"):
        scan = _read_las(path)
    elif ext == ".e57":
        scan = _read_e57(path)
    elif ext in (".xyz", ".pts", ".txt"):
        scan = _read_text(path, ext)
    else:
        raise InputError(f"{path}: {ext or 'no extension'} is not a scan format plan2pcd reads ({SCAN_FORMATS})")
    pts = scan.points
    if len(pts) == 0:
        raise InputError(f"{path}: the scan has no points")
    if not np.isfinite(pts).all():
        raise InputError(
            f"{path}: {int((~np.isfinite(pts).all(axis=1)).sum())} points have NaN or infinite coordinates"
        )
    pts = _to_z_up(np.ascontiguousarray(pts, dtype=np.float64) * unit.metres, up)
    check_extent(pts, f"{path}: the scan")
    return Scan(pts, scan.colors, scan.intensity, scan.from_mesh)


def _read_open3d(path: Path, ext: str, spacing: float, seed: int) -> Scan:
    try:
        import open3d as o3d
    except ImportError:  # pragma: no cover - depends on the installation
        raise InputError("reading PLY and OBJ scans needs Open3D: pip install 'plan2pcd[open3d]'") from None
    # Open3D reports what it skips on the console (in colour codes); its errors are turned into ours instead.
    quiet = o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error)
    if ext == ".obj" or _ply_faces(path) > 0:
        with quiet, native_output(stdout=True):
            mesh = o3d.io.read_triangle_mesh(path)
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.triangles, dtype=np.int64)
        if len(faces):
            pts = sample_mesh(vertices, faces, spacing, seed)
            return Scan(pts, None, None, True)
        if ext == ".obj":
            raise InputError(f"{path}: the OBJ mesh has no faces (expected a triangle mesh)")
    with quiet, native_output(stdout=True):  # a PLY of vertices only: what scanning apps export as a point cloud
        cloud = o3d.io.read_point_cloud(path)
    pts = np.asarray(cloud.points, dtype=np.float64)
    if len(pts) == 0:
        raise InputError(f"{path}: the PLY file has no points and no faces")
    colors = (np.asarray(cloud.colors) * 255).round().astype(np.uint8) if cloud.has_colors() else None
    return Scan(pts, colors, None)


def _ply_faces(path: Path) -> int:
    """The face count a PLY header declares (0 for a point cloud); an :class:`InputError` if it is no PLY."""
    with path.open("rb") as f:
        head = f.read(65536)
    if not head.startswith(b"ply"):
        raise InputError(f"{path}: not a PLY file (expected it to start with 'ply')")
    end = head.find(b"end_header")
    if end < 0:
        raise InputError(f"{path}: the PLY header has no end_header line")
    for line in head[:end].decode("ascii", "replace").splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0] == "element" and parts[1] == "face":
            try:
                return int(parts[2])
            except ValueError:
                raise InputError(f"{path}: the PLY header's face count is {parts[2]!r}, not a number") from None
    return 0


def _read_las(path: Path) -> Scan:
    try:
        import laspy
    except ImportError:
        raise InputError("reading LAS/LAZ scans needs laspy: pip install 'plan2pcd[las]'") from None
    try:
        las = laspy.read(str(path))
    except Exception as exc:  # laspy raises several kinds on broken files
        raise InputError(f"{path}: cannot read the LAS data: {exc}") from None
    pts = np.stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)], axis=1)
    dims = set(las.point_format.dimension_names)
    inten = np.asarray(las.intensity, dtype=np.float32) if "intensity" in dims else None
    colors = None
    if {"red", "green", "blue"} <= dims:
        rgb = np.stack([las.red, las.green, las.blue], axis=1).astype(np.float64)
        colors = (rgb / 257 if rgb.max() > 255 else rgb).round().astype(np.uint8)
    return Scan(pts, colors, inten)


def _read_e57(path: Path) -> Scan:
    try:
        import pye57
    except ImportError:
        raise InputError("reading E57 scans needs pye57: pip install 'plan2pcd[e57]'") from None
    try:
        with native_output(stdout=True) as printed:  # libE57Format prints its errors on the console too
            e57 = pye57.E57(str(path))
            parts = [e57.read_scan(i, ignore_missing_fields=True, colors=True, intensity=True, transform=True)
                     for i in range(e57.scan_count)]  # fmt: skip
    except Exception as exc:
        said = printed.lines()
        raise InputError(f"{path}: cannot read the E57 data: {said[-1] if said else exc}") from None
    pts = np.concatenate([np.stack([p["cartesianX"], p["cartesianY"], p["cartesianZ"]], axis=1) for p in parts])
    inten = (
        np.concatenate([p["intensity"] for p in parts]).astype(np.float32)
        if all("intensity" in p for p in parts)
        else None
    )
    colors = None
    if all("colorRed" in p for p in parts):
        colors = np.concatenate([np.stack([p["colorRed"], p["colorGreen"], p["colorBlue"]], axis=1) for p in parts])
        colors = colors.astype(np.uint8)
    return Scan(pts, colors, inten)


def _read_text(path: Path, ext: str) -> Scan:
    try:
        lines = [ln for ln in path.read_text(encoding="utf-8", errors="replace").splitlines() if ln.strip()]
        if ext == ".pts" and lines and len(lines[0].split()) == 1:
            lines = lines[1:]  # the point count
        if not lines:
            raise InputError(f"{path}: the scan has no points")
        data = np.loadtxt(
            lines,
            dtype=np.float64,
            ndmin=2,
            comments="#",
            delimiter=None if "," not in (lines[0] if lines else "") else ",",
        )
    except ValueError as exc:
        raise InputError(f"{path}: expected lines of numbers (x y z [...]), got: {str(exc).splitlines()[0]}") from None
    if data.size == 0:
        raise InputError(f"{path}: the scan has no points")
    if data.shape[1] < 3:
        raise InputError(f"{path}: expected at least x y z on each line, got {data.shape[1]} columns")
    pts, rest = data[:, :3], data[:, 3:]
    inten = colors = None
    if ext == ".pts" and rest.shape[1] in (1, 4):  # x y z intensity [r g b]
        inten = rest[:, 0].astype(np.float32)
        rest = rest[:, 1:]
    if rest.shape[1] >= 3:
        colors = np.clip(rest[:, :3], 0, 255).round().astype(np.uint8)
    return Scan(pts, colors, inten)
