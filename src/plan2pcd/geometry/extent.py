"""How far from the origin map coordinates may lie: farther points are a corrupt or foreign file, not a map.

Voxel and tile indices are 64-bit integers of coordinate / cell size; at 1e19 m they overflow, which crashed the
compiled NDT kernels. A building or a campus spans kilometres, so 1e6 m (1,000 km) from the map origin is far
beyond any site and far inside what the indices hold.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from plan2pcd.errors import InputError

MAX_COORDINATE_M = 1e6


def check_extent(points: npt.ArrayLike, what: str) -> None:
    """An :class:`InputError` naming ``what`` when a coordinate is not finite or lies more than
    :data:`MAX_COORDINATE_M` from the origin."""
    p = np.asarray(points)
    if p.size == 0:
        return
    lo, hi = float(np.min(p)), float(np.max(p))
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise InputError(f"{what} has NaN or infinite coordinates")
    if max(-lo, hi) > MAX_COORDINATE_M:
        far = lo if -lo > hi else hi
        raise InputError(
            f"{what}: expected coordinates within {MAX_COORDINATE_M:.0e} m of the map origin, got one of {far:.3g} m "
            "(a corrupt file, or coordinates in another frame or unit)"
        )
