"""LiDAR scans cast in a scene (or any triangle mesh) with Open3D's ``RaycastingScene``."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import numpy.typing as npt

from plan2pcd.simulation.base import FloatArray
from plan2pcd.simulation.lidar import VLP16, Lidar
from plan2pcd.simulation.scene import Scene, scene_triangles


class Raycaster:
    """Casts LiDAR scans in a scene (or in a triangle mesh given as vertices and faces)."""

    def __init__(self, scene: Scene | tuple[FloatArray, npt.NDArray[np.int64]], lidar: Lidar = VLP16) -> None:
        # open3d is imported here, not at the top, so that importing this module stays fast.
        import open3d as o3d

        v, f = scene_triangles(scene) if isinstance(scene, Scene) else scene
        mesh = o3d.t.geometry.TriangleMesh()
        mesh.vertex.positions = o3d.core.Tensor(v.astype(np.float32))  # type: ignore[call-overload]
        mesh.triangle.indices = o3d.core.Tensor(f.astype(np.int32))  # type: ignore[call-overload]
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(mesh)
        self._o3c = o3d.core
        self.lidar = lidar
        self.directions, self.rings = lidar.directions()
        self._d32 = self.directions.astype(np.float32)

    def scans(
        self, T_map_sensors: Sequence[FloatArray], rng: np.random.Generator, batch: int = 16,
        moved: Callable[[FloatArray, FloatArray], FloatArray] | None = None,
    ) -> Iterator[tuple[npt.NDArray[np.float32], npt.NDArray[np.uint16]]]:
        """For each ``T_map_sensor``, the scan's points in the sensor frame (float32) and their rings.

        ``moved(hits, sensor)`` takes the hits (map frame, before the range noise) of rays cast from ``sensor``
        (x, y, z) to where the surfaces they stand for lie (an occupancy map's, behind the faces of its cells'
        boxes; a drawing's, on its ink within them); the noise is then added along each ray."""  # fmt: skip
        d = self._d32
        n = len(d)
        lo, hi = np.float32(self.lidar.min_range_m), np.float32(self.lidar.max_range_m)
        sigma = np.float32(self.lidar.range_noise_m)

        def cast(chunk: Sequence[FloatArray]) -> npt.NDArray[np.float32]:
            rays = np.empty((len(chunk), n, 6), dtype=np.float32)
            for k, T_map_sensor in enumerate(chunk):
                rays[k, :, :3] = T_map_sensor[:3, 3]
                rays[k, :, 3:] = d @ T_map_sensor[:3, :3].T.astype(np.float32)
            out: Any = self._scene.cast_rays(self._o3c.Tensor(rays.reshape(-1, 6)))  # type: ignore[call-overload]
            return np.asarray(out["t_hit"].numpy().reshape(len(chunk), n))

        # The next batch is cast in a worker thread while this one's hits become points.
        chunks = [T_map_sensors[s : s + batch] for s in range(0, len(T_map_sensors), batch)]
        with ThreadPoolExecutor(max_workers=1) as pool:
            pending = pool.submit(cast, chunks[0]) if chunks else None
            for i in range(len(chunks)):
                assert pending is not None
                hit = pending.result()
                pending = pool.submit(cast, chunks[i + 1]) if i + 1 < len(chunks) else None
                for k in range(len(hit)):
                    r = hit[k]
                    idx = np.flatnonzero((r >= lo) & (r <= hi))  # misses are inf
                    noise = rng.standard_normal(len(idx), dtype=np.float32) * sigma
                    if moved is None:
                        yield d[idx] * (r[idx] + noise)[:, None], self.rings[idx]
                        continue
                    T = chunks[i][k]
                    rot, at = T[:3, :3], T[:3, 3]
                    surface = (moved((d[idx] * r[idx, None]).astype(np.float64) @ rot.T + at, at) - at) @ rot
                    yield (surface + d[idx] * noise[:, None]).astype(np.float32), self.rings[idx]

    def scan(self, T_map_sensor: FloatArray, rng: np.random.Generator,
             moved: Callable[[FloatArray, FloatArray], FloatArray] | None = None) -> FloatArray:  # fmt: skip
        """One scan's points in the sensor frame (float64); ``moved`` as :meth:`scans` takes it."""
        return np.asarray(next(self.scans([T_map_sensor], rng, moved=moved))[0], dtype=np.float64)
