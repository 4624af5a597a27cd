"""The studio's API, endpoint by endpoint, bad input included."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from plan2pcd import build_map
from plan2pcd.recipe.model import load_recipe
from plan2pcd.sample import write_sample
from plan2pcd.studio import create_app, new_studio
from plan2pcd.studio.app import Studio, sniff

TOKEN = "test-token"
H = {"X-Plan2pcd-Token": TOKEN}
PAIR = {"p1": [200, 1510], "p2": [2200, 1510], "length": "40"}


@pytest.fixture
def studio(tmp_path: Path) -> Studio:
    write_sample(tmp_path / "drawings")
    (tmp_path / "drawings" / "notes.png").write_text("not an image")
    (tmp_path / "secret.txt").write_text("outside the folder")
    return new_studio(tmp_path / "drawings", tmp_path / "work", max_upload_mb=1.0, token=TOKEN)


@pytest.fixture
def client(studio: Studio) -> TestClient:
    return TestClient(create_app(studio))


def _open(client: TestClient, name: str = "factory.png") -> dict[str, Any]:
    r = client.post("/api/open", json={"name": name}, headers=H)
    assert r.status_code == 200, r.text
    return dict(r.json())


def _built(client: TestClient, options: dict[str, Any]) -> dict[str, Any]:
    r = client.post("/api/build", json={"options": options}, headers=H)
    assert r.status_code == 200, r.text
    job = r.json()
    for _ in range(600):
        job = client.get(f"/api/build/{job['id']}", headers=H).json()
        if job["state"] != "running":
            break
        time.sleep(0.05)
    return dict(job)


def test_token_is_needed(client: TestClient) -> None:
    assert client.get("/api/files").status_code == 403
    assert client.get("/api/files", headers={"X-Plan2pcd-Token": "wrong"}).status_code == 403
    assert client.get("/").status_code == 403
    assert client.get(f"/?token={TOKEN}").status_code == 200
    assert client.get(f"/api/files?token={TOKEN}").status_code == 200


def test_files_and_open(client: TestClient) -> None:
    names = [f["name"] for f in client.get("/api/files", headers=H).json()["files"]]
    assert "factory.png" in names and "factory_recipe.yaml" in names
    info = _open(client)
    assert info == {"name": "factory.png", "kind": "image", "pixels": True, "width": 2400, "height": 1800,
                    "format": "PNG", "exif_orientation": 1}  # fmt: skip
    png = client.get("/api/drawing.png", headers=H)
    assert png.status_code == 200 and png.content.startswith(b"\x89PNG")


@pytest.mark.parametrize("name", ["../secret.txt", "/etc/passwd", "..%2Fsecret.txt", "", "a\0b"])
def test_paths_stay_in_the_folder(client: TestClient, name: str) -> None:
    r = client.post("/api/open", json={"name": name}, headers=H)
    assert r.status_code in (400, 404) and "error" in r.json()
    assert "outside the folder" not in r.text


def test_a_file_that_is_not_an_image(client: TestClient) -> None:
    r = client.post("/api/open", json={"name": "notes.png"}, headers=H)
    assert r.status_code == 400 and "not an image" in r.json()["error"]


def test_uploads_by_content_and_capped(client: TestClient, studio: Studio) -> None:
    png = (studio.root / "factory.png").read_bytes()
    r = client.post("/api/upload", files={"file": ("plan.txt", png)}, headers=H)  # named .txt, is a PNG
    assert r.status_code == 200 and r.json()["name"] == "plan.png" and r.json()["width"] == 2400
    r = client.post("/api/upload", files={"file": ("plan.png", b"GIF89a not ours")}, headers=H)
    assert r.status_code == 400 and "whose content is none of them" in r.json()["error"]
    r = client.post("/api/upload", files={"file": ("big.png", png + b"\0" * 1_000_000)}, headers=H)
    assert r.status_code == 413 and "at most 1 MB" in r.json()["error"]
    r = client.post("/api/upload", files={"file": ("../../evil.png", png)}, headers=H)
    assert r.status_code == 200 and r.json()["name"] == "evil.png"
    assert (studio.work / "uploads" / "evil.png").is_file()  # the name's folders are dropped
    cut = png[: len(png) // 3]
    r = client.post("/api/upload", files={"file": ("cut.png", cut)}, headers=H)
    assert r.status_code == 200 and r.json()["width"] == 2400  # a PNG whose header is whole probes ...
    job = _built(client, {"pairs": [PAIR]})
    assert job["state"] == "error" and "corrupt or truncated" in job["error"]  # ... and its pixels fail the build


def test_sniff() -> None:
    assert sniff(b"%PDF-1.7") == ".pdf" and sniff(b"ISO-10303-21;\nHEADER;") == ".ifc"
    assert sniff(b"  0\r\nSECTION\r\n  2\r\nHEADER") == ".dxf" and sniff(b"\xff\xd8\xff\xe0") == ".jpg"
    assert sniff(b"hello") is None


def test_scale_pairs_residuals_and_area(client: TestClient) -> None:
    _open(client)
    r = client.post("/api/scale", json={"pairs": [PAIR, {"p1": [1700, 1740], "p2": [2200, 1740],
                                                          "length": "1000cm"}]}, headers=H)  # fmt: skip
    assert r.status_code == 200
    assert r.json()["metres_per_pixel"] == pytest.approx(0.02) and len(r.json()["pairs"]) == 2
    r = client.post("/api/scale", json={"pairs": [PAIR, {"p1": [200, 1510], "p2": [700, 1510], "length": "16.3"}]},
                    headers=H)  # fmt: skip
    assert r.status_code == 400 and "pair 2" in r.json()["error"] and "accept-residuals" in r.json()["error"]
    r = client.post("/api/scale", json={"pairs": [{"p1": [5, 5], "p2": [5, 5], "length": "3"}]}, headers=H)
    assert r.status_code == 400 and "both points are at" in r.json()["error"]
    r = client.post("/api/scale", json={"pairs": [{"p1": [5, 5], "p2": [50, 5], "length": "3 yards"}]}, headers=H)
    assert r.status_code == 400 and "expected a length" in r.json()["error"]
    r = client.post("/api/scale", json={"pairs": [{"p1": [5, "x"], "p2": [50, 5], "length": "3"}]}, headers=H)
    assert r.status_code == 400 and "expected a point" in r.json()["error"]
    hall = [[200, 200], [2200, 200], [2200, 1450], [200, 1450]]
    r = client.post("/api/scale", json={"area": {"polygon": hall, "area": "1000 m2"}}, headers=H)
    assert r.status_code == 200 and r.json()["metres_per_pixel"] == pytest.approx(0.02)


def test_build_progress_outputs_and_the_same_map_as_the_command_line(client: TestClient, studio: Studio,
                                                                      tmp_path: Path) -> None:  # fmt: skip
    _open(client)
    job = _built(client, {"pairs": [PAIR], "gap_m": 0.4, "ignore": [[1640, 1560, 2360, 1780]]})
    assert job["state"] == "done" and job["steps_done"] >= 3 and job["report"]["figures"]["points"] > 0
    pcd = client.get("/api/out/map.pcd", headers=H)
    assert pcd.status_code == 200 and pcd.content.startswith(b"VERSION 0.7\n")
    again = build_map(load_recipe(studio.out / "map.yaml"), tmp_path / "cli.pcd")
    assert (tmp_path / "cli.pcd").read_bytes() == pcd.content  # the recipe rebuilds the studio's map exactly
    assert len(again.points) == job["report"]["figures"]["points"]
    shown = client.get("/api/out/display.pcd?max_points=1000", headers=H)
    assert shown.status_code == 200 and b"POINTS 1000\n" in shown.content
    assert client.get("/api/out/preview.png", headers=H).content.startswith(b"\x89PNG")
    assert client.get("/api/out/map.yaml", headers=H).status_code == 200
    import io
    import zipfile

    for what, inside in (("autoware.zip", "autoware/pointcloud_map_metadata.yaml"), ("nav2.zip", "nav2/map.yaml")):
        z = client.get(f"/api/out/{what}", headers=H)
        assert z.status_code == 200, z.text
        names = zipfile.ZipFile(io.BytesIO(z.content)).namelist()
        assert inside in names, names
    assert client.get("/api/out/..%2Fuploads", headers=H).status_code == 404
    assert client.get("/api/build/nope", headers=H).status_code == 404


def test_bad_builds(client: TestClient) -> None:
    r = client.post("/api/build", json={"options": {"pairs": [PAIR]}}, headers=H)
    assert r.status_code == 400 and "no drawing open" in r.json()["error"]
    _open(client)
    r = client.post("/api/build", json={"options": {"pairs": [PAIR], "gap_m": 0}}, headers=H)
    assert r.status_code == 400 and "gap_m" in r.json()["error"]
    r = client.post("/api/build", json={"options": {"gap_m": 0.2}}, headers=H)
    assert r.status_code == 400 and "no scale given" in r.json()["error"]
    r = client.post("/api/build", json={"options": {"pairs": [PAIR], "no_such": 1}}, headers=H)
    assert r.status_code == 400 and "unknown build option" in r.json()["error"]
    assert client.get("/api/out/map.pcd", headers=H).status_code == 404  # nothing built


def test_opening_a_recipe_restores_the_session(client: TestClient, studio: Studio) -> None:
    r = client.post("/api/recipe", files={"file": ("r.yaml", (studio.root / "factory_recipe.yaml").read_bytes())},
                    headers=H)  # fmt: skip
    assert r.status_code == 200, r.text
    data = r.json()
    assert data["drawing"]["name"] == "factory.png" and len(data["options"]["pairs"]) == 2
    assert data["options"]["ignore"] == [[1640, 1560, 2360, 1780]] and data["options"]["min_thickness_px"] == 4
    r = client.post("/api/recipe", files={"file": ("r.yaml", b"drawing: [unclosed")}, headers=H)
    assert r.status_code == 400 and "does not parse" in r.json()["error"]
    r = client.post("/api/recipe", files={"file": ("r.yaml", b"drawing: ../secret.txt\n")}, headers=H)
    assert r.status_code in (400, 404)


def test_a_dxf_with_its_layers(client: TestClient, studio: Studio) -> None:
    from ezdxf.filemanagement import new as new_dxf

    doc = new_dxf("R2010", units=6)
    for a, b in (((0, 0), (10, 0)), ((10, 0), (10, 8)), ((10, 8), (0, 8)), ((0, 8), (0, 0))):
        doc.modelspace().add_line(a, b, dxfattribs={"layer": "0"})
    doc.saveas(studio.root / "hall.dxf")
    info = _open(client, "hall.dxf")
    assert info["kind"] == "dxf" and info["pixels"] is False and {"name": "0", "class": None, "entities": 4} in \
        info["layers"]  # fmt: skip
    assert client.get("/api/drawing.png", headers=H).status_code == 400  # no pixels to click
    job = _built(client, {"gap_m": 0.5})
    assert job["state"] == "error" and "--layer walls=PATTERN" in job["error"]  # layer 0 has no class
    job = _built(client, {"gap_m": 0.5, "layers": {"walls": ["0"]}, "walls": "fill"})
    assert job["state"] == "done" and job["report"]["figures"]["points"] == 72 * 7  # 36 m of wall, every 0.5 m
