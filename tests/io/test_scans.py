from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from plan2pcd.errors import InputError, ParameterError
from plan2pcd.io.scans import read_scan, sample_mesh

PTS = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0], [1.5, -2.0, 0.5]])
RGB = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [10, 20, 30], [200, 100, 50]], dtype=np.uint8)


def test_ply_points_with_colours(tmp_path: Path) -> None:
    o3d = pytest.importorskip("open3d")
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(PTS))
    pc.colors = o3d.utility.Vector3dVector(RGB / 255.0)
    o3d.io.write_point_cloud(str(tmp_path / "p.ply"), pc)
    s = read_scan(tmp_path / "p.ply")
    np.testing.assert_allclose(s.points, PTS, atol=1e-6)
    np.testing.assert_array_equal(s.colors, RGB)
    assert not s.from_mesh


@pytest.mark.parametrize("ext", [".ply", ".obj"])
def test_meshes_are_sampled_on_their_surface(tmp_path: Path, ext: str) -> None:
    o3d = pytest.importorskip("open3d")
    box = o3d.geometry.TriangleMesh.create_box(2.0, 1.0, 0.5)
    o3d.io.write_triangle_mesh(str(tmp_path / f"b{ext}"), box)
    s = read_scan(tmp_path / f"b{ext}", mesh_spacing_m=0.05)
    assert s.from_mesh
    p = s.points
    on_face = np.minimum.reduce([np.abs(p[:, 0]), np.abs(p[:, 0] - 2), np.abs(p[:, 1]), np.abs(p[:, 1] - 1),
                                 np.abs(p[:, 2]), np.abs(p[:, 2] - 0.5)])  # fmt: skip
    assert on_face.max() < 1e-6
    area = 2 * (2 * 1 + 2 * 0.5 + 1 * 0.5)
    assert len(p) == pytest.approx(area / 0.05**2 * 4, rel=0.01)


def test_sample_mesh_is_seeded_and_area_weighted() -> None:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [10, 0, 0], [14, 0, 0], [10, 4, 0]], dtype=float)
    f = np.array([[0, 1, 2], [3, 4, 5]])
    a, b = sample_mesh(v, f, 0.1, seed=1), sample_mesh(v, f, 0.1, seed=1)
    np.testing.assert_array_equal(a, b)
    share_big = (a[:, 0] >= 10).mean()
    assert share_big == pytest.approx(8 / 8.5, abs=0.02)


def test_units_and_up_axis(tmp_path: Path) -> None:
    np.savetxt(tmp_path / "p.xyz", PTS * 100)
    s = read_scan(tmp_path / "p.xyz", units="cm", up="y")
    # y-up (x right, y up, z towards the viewer) becomes z-up: (x, y, z) -> (x, -z, y)
    np.testing.assert_allclose(s.points, np.c_[PTS[:, 0], -PTS[:, 2], PTS[:, 1]], atol=1e-12)
    with pytest.raises(ParameterError, match="unknown units"):
        read_scan(tmp_path / "p.xyz", units="yards")


def test_text_formats(tmp_path: Path) -> None:
    np.savetxt(tmp_path / "c.xyz", np.c_[PTS, RGB], fmt="%.6f")
    s = read_scan(tmp_path / "c.xyz")
    np.testing.assert_array_equal(s.colors, RGB)
    inten = np.arange(5, dtype=float)
    body = "\n".join(" ".join(f"{v:g}" for v in row) for row in np.c_[PTS, inten, RGB])
    (tmp_path / "p.pts").write_text(f"5\n{body}\n")
    s = read_scan(tmp_path / "p.pts")
    np.testing.assert_allclose(s.points, PTS)
    np.testing.assert_array_equal(s.intensity, inten.astype(np.float32))
    np.testing.assert_array_equal(s.colors, RGB)


def test_pcd_with_intensity(tmp_path: Path) -> None:
    from plan2pcd.io.pcd import write_pcd

    write_pcd(tmp_path / "s.pcd", PTS, intensity=np.arange(5, dtype=np.float32))
    s = read_scan(tmp_path / "s.pcd")
    np.testing.assert_allclose(s.points, PTS)
    np.testing.assert_array_equal(s.intensity, np.arange(5, dtype=np.float32))


@pytest.mark.parametrize("ext", [".las", ".laz"])
def test_las(tmp_path: Path, ext: str) -> None:
    laspy = pytest.importorskip("laspy")
    if ext == ".laz":
        pytest.importorskip("lazrs")
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = np.array([0.001, 0.001, 0.001])
    las = laspy.LasData(header)
    las.x, las.y, las.z = PTS[:, 0], PTS[:, 1], PTS[:, 2]
    las.intensity = np.arange(5, dtype=np.uint16) * 100
    las.red, las.green, las.blue = (RGB[:, k].astype(np.uint16) * 257 for k in range(3))
    las.write(str(tmp_path / f"s{ext}"))
    s = read_scan(tmp_path / f"s{ext}")
    np.testing.assert_allclose(s.points, PTS, atol=1e-3)
    np.testing.assert_array_equal(s.intensity, np.arange(5) * 100.0)
    np.testing.assert_array_equal(s.colors, RGB)


def test_e57(tmp_path: Path) -> None:
    pye57 = pytest.importorskip("pye57")
    e57 = pye57.E57(str(tmp_path / "s.e57"), mode="w")
    e57.write_scan_raw({"cartesianX": PTS[:, 0], "cartesianY": PTS[:, 1], "cartesianZ": PTS[:, 2],
                        "intensity": np.arange(5, dtype=float)})  # fmt: skip
    e57.close()
    s = read_scan(tmp_path / "s.e57")
    np.testing.assert_allclose(s.points, PTS, atol=1e-6)


def test_bad_scans(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        read_scan(tmp_path / "none.ply")
    (tmp_path / "e.xyz").write_text("")
    with pytest.raises(InputError, match="no points"):
        read_scan(tmp_path / "e.xyz")
    (tmp_path / "n.xyz").write_text("0 0 0\n1 nan 0\n")
    with pytest.raises(InputError, match="NaN"):
        read_scan(tmp_path / "n.xyz")
    (tmp_path / "v.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(InputError, match="no faces"):
        read_scan(tmp_path / "v.obj")
    (tmp_path / "s.stl").write_text("solid")
    with pytest.raises(InputError, match="not a scan format"):
        read_scan(tmp_path / "s.stl")
    (tmp_path / "t.xyz").write_text("a b c\n")
    with pytest.raises(InputError, match="expected lines of numbers"):
        read_scan(tmp_path / "t.xyz")


def test_real_chair_scan(shared_data: Path) -> None:
    s = read_scan(shared_data / "tablet_scan_chair" / "export.obj", up="y", mesh_spacing_m=0.05)
    assert s.from_mesh
    lo, hi = s.points.min(axis=0), s.points.max(axis=0)
    # 3d Scanner App exports y-up metres: after the change of axes z is up, the floor at z ~ -0.1 and the
    # scan about a metre high (the chair), several metres across.
    assert -0.2 < lo[2] < 0.0 and 0.8 < hi[2] < 1.0
    assert (hi - lo)[:2].min() > 4.0
