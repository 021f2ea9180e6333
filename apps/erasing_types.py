"""The task-graph entry type of erasing (apps/erasing.py): the wiping metrics. The registry
finds it through the ``wbcf.graph_entries`` entry points (pyproject.toml); the metrics are
imported when first used.
"""

from __future__ import annotations

import math

from wbcf import checks
from wbcf.graph.schema import EntryType, Param

ENTRIES = (
    EntryType(
        "wiping",
        "metrics",
        (
            Param("frame", "text", default="tool/tip"),
            Param("phase", "text", default="wipe", doc="the phase that runs the rectangle"),
            Param(
                "force",
                dimension="force",
                low=0.0,
                high=checks.MAX_PUSH,
                doc="the push on the surface, e.g. |${push}|",
            ),
            Param("settle", dimension="time", default=1.0, low=0.0, doc="left out at the start"),
            Param(
                "corner_margin",
                dimension="length",
                default=0.010,
                low=0.0,
                doc="left out beyond each corner's rounding",
            ),
            Param(
                "max_force_rms",
                dimension="force",
                default=None,
                low=0.0,
                high=checks.MAX_PUSH,
                doc="3 % of force",
            ),
            Param(
                "max_force_peak",
                dimension="force",
                default=None,
                low=0.0,
                high=checks.MAX_PUSH,
                doc="15 % of force",
            ),
            Param("max_path_error", dimension="length", default=0.001, low=0.0),
            Param("max_tilt", dimension="angle", default=math.radians(1.0), low=0.0),
        ),
        "wbcf.apps.erasing:WipingMetrics",
        "normal force on the straight segments, path error and tool tilt of a wipe",
    ),
)

__all__ = ["ENTRIES"]
