"""The task-graph entry types of peg-in-hole (apps/peg_in_hole.py): the task board, built per
seed, and the insertion metrics. The registry finds them through the ``wbcf.graph_entries``
entry points (pyproject.toml); the builders are imported when first used.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf.graph.schema import EntryType, Param


def peg_board(
    hole_diameter: float,
    nominal: npt.ArrayLike = (0.640, 0.050),
    surface_height: float = 0.490,
    offset_radius: float = 0.010,
) -> Any:
    """The ``peg_board`` scene type: a seed → the board's MJCF, its hole offset from
    ``nominal`` (x, y [m]) uniformly in a disk of ``offset_radius`` [m] by the seed."""
    from wbcf.apps.peg_board import peg_board_xml
    from wbcf.apps.peg_in_hole import hole_offset

    nominal_xy = np.asarray(nominal, dtype=float)

    def build(seed: int) -> str:
        position = nominal_xy + hole_offset(seed, offset_radius)
        return peg_board_xml(hole_diameter, position, surface_height)

    return build


ENTRIES = (
    EntryType(
        "peg_board",
        "scene",
        (
            Param("hole_diameter", dimension="length", low=1e-3, high=0.1),
            Param("nominal", "vector", "length", default=(0.640, 0.050), size=2),
            Param("surface_height", dimension="length", default=0.490, low=0.1, high=1.5),
            Param(
                "offset_radius",
                dimension="length",
                default=0.010,
                low=0.0,
                high=0.05,
                doc="the hole is offset from nominal, uniform in this disk, by the run's seed",
            ),
        ),
        peg_board,
        "task board with a chamfer-free round hole (built from boxes) at a seeded offset",
    ),
    EntryType(
        "peg_in_hole",
        "metrics",
        (
            Param("frame", "text", default="tool/tip"),
            Param("hole_site", "text", default="hole", doc="the scene's site at the hole's top"),
            Param("depth", dimension="length", low=0.0, doc="e.g. ${insert_depth}"),
            Param("lateral", dimension="length", default=0.001, low=0.0),
            Param("tilt", dimension="angle", default=math.radians(5.0), low=0.0),
            Param(
                "force",
                dimension="force",
                low=0.0,
                high=checks.MAX_PUSH,
                doc="the push while searching, e.g. |${push}|",
            ),
            Param(
                "surface_band",
                dimension="length",
                default=1e-5,
                low=0.0,
                doc="the tip less than this below the surface is on it",
            ),
            Param("surface", "text", default="surface_z", doc="stored value: surface height"),
            Param("search_phases", "names", default=("search", "confirm")),
            Param("insert_phase", "text", default="insert"),
        ),
        "wbcf.apps.peg_in_hole:InsertionMetrics",
        "inserted (depth, lateral error, tilt against the true hole) and the search force",
    ),
)

__all__ = ["ENTRIES", "peg_board"]
