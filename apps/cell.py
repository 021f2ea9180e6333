"""What the applications' generated cells share: a seeded placement and the room around them.

``placed_by_seed`` draws where a seed puts a workpiece; ``FLOOR_ASSETS`` and ``ROOM`` are the
MJCF of the checkered floor and the light every generated cell stands in (the table, the
workpiece and the cameras are each application's).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

#: The floor's checker texture and material, inside ``<asset>``.
FLOOR_ASSETS = """\
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.25 0.28 0.32" rgb2="0.32 0.35 0.40"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>"""
#: The light and the floor, inside ``<worldbody>``.
ROOM = """\
    <light name="sun" pos="0.5 -1 3" dir="-0.2 0.3 -1" directional="true"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="grid"/>"""


def placed_by_seed(rng: np.random.Generator, center: npt.ArrayLike, spread: npt.ArrayLike) -> Array:
    """A point drawn uniformly in the box ``center`` ± ``spread`` (per axis) [m]: the next
    three draws of ``rng``."""
    offset = rng.uniform(-1, 1, 3) * np.asarray(spread, dtype=float)
    return np.asarray(center, dtype=float) + offset  # type: ignore[no-any-return]


__all__ = ["FLOOR_ASSETS", "ROOM", "placed_by_seed"]
