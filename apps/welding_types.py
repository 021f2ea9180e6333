"""The task-graph entry types of seam and point welding (apps/welding.py): two scenes built per
seed, four torch tasks that read the scene's fixture, two metrics. The registry finds them
through the ``wbcf.graph_entries`` entry points (pyproject.toml); the builders are imported when
first used (apps/welding.py imports the simulation).
"""

from __future__ import annotations

import math
from typing import Any

from wbcf.graph.schema import REQUIRED, EntryType, Param
from wbcf.tasks.line import END_STIFFNESS, SPEED, SPEED_GAIN
from wbcf.tasks.params import KD as _KD
from wbcf.tasks.params import KP as _KP
from wbcf.tasks.params import MAX_ANGULAR_SPEED
from wbcf.tasks.params import MAX_SPEED as _MAX_SPEED
from wbcf.tasks.params import WEIGHT as _WEIGHT


def _lazy(name: str) -> str:
    return f"wbcf.apps.welding:{name}"


def _phase(ctx: Any, kwargs: dict[str, Any]) -> dict[str, Any]:
    """The torch tasks read the scene's fixture from the phase's context."""
    return {"ctx": ctx}


_FRAME = Param("frame", "text", default="tool/tip", doc="the torch's tool-centre point")
_SEAM = Param("seam", "text", default="seam", doc="the scene's sites <seam>_start, <seam>_end")
_SITE = Param("site", "text", doc="a site of the scene (the fixture's weld feature)")


def _angle(name: str, default: Any = REQUIRED, doc: str = "") -> Param:
    return Param(name, dimension="angle", default=default, low=-math.pi, high=math.pi, doc=doc)


ENTRIES = (
    EntryType(
        "weld_plate",
        "scene",
        (
            Param("center", "vector", "length", default=[0.62, 0.05, 0.45], size=3),
            Param(
                "spread",
                "vector",
                "length",
                default=[0.04, 0.05, 0.03],
                size=3,
                doc="the seam's centre is uniform in center ± spread, by the run's seed",
            ),
            Param("length", "vector", "length", default=[0.2, 0.4], size=2, doc="its range"),
            _angle("heading", default=-math.pi / 2, doc="the nominal travel direction"),
            Param(
                "heading_spread", dimension="angle", default=math.radians(30), low=0.0, high=math.pi
            ),
            Param(
                "max_incline",
                dimension="angle",
                default=math.radians(15),
                low=0.0,
                high=math.radians(45),
                doc="the plate's tilt, uniform in [0, max]",
            ),
        ),
        _lazy("weld_plate_scene"),
        "a plate on a post with a straight seam, placed, oriented and inclined by the seed",
    ),
    EntryType(
        "weld_block",
        "scene",
        (
            Param(
                "center",
                "vector",
                "length",
                default=[0.62, 0.05, 0.42],
                size=3,
                doc="the top face's nominal centre",
            ),
            Param("spread", "vector", "length", default=[0.04, 0.05, 0.02], size=3),
            Param("yaw_spread", dimension="angle", default=math.radians(30), low=0.0, high=math.pi),
            Param("size", "vector", "length", default=[0.24, 0.18, 0.05], size=3),
            Param("points", "int", default=6, low=1, high=50),
            Param("min_spacing", dimension="length", default=0.03, low=0.0),
            Param(
                "margin",
                dimension="length",
                default=0.02,
                low=0.0,
                doc="the points stay this far inside the face's edges",
            ),
        ),
        _lazy("weld_block_scene"),
        "a block with weld points on its top face, placed and turned by the seed",
    ),
    EntryType(
        "seam_line",
        "task",
        (_FRAME, _SEAM, _KP, _KD, _MAX_SPEED, _WEIGHT),
        _lazy("seam_line"),
        "keep the tip on the scene's seam (point_on_line from the fixture)",
        context=_phase,
    ),
    EntryType(
        "seam_travel",
        "task",
        (
            _FRAME,
            _SEAM,
            SPEED,
            SPEED_GAIN,
            END_STIFFNESS,
            _WEIGHT,
        ),
        _lazy("seam_travel"),
        "travel the scene's seam to its end at a speed (line_velocity from the fixture)",
        context=_phase,
    ),
    EntryType(
        "torch_angles",
        "task",
        (
            _FRAME,
            _SITE,
            _angle("travel_angle", default=0.0, doc="push > 0, along the site's x"),
            _angle("work_angle", default=math.pi / 2, doc="from the surface, across"),
            _angle("jog", default=0.0, doc="an operator's tilt about the site's x"),
            _KP,
            _KD,
            MAX_ANGULAR_SPEED,
            _WEIGHT,
        ),
        _lazy("torch_angles"),
        "the torch's travel and work angles on a weld feature (orientation from the fixture)",
        context=_phase,
    ),
    EntryType(
        "weld_point",
        "task",
        (
            _FRAME,
            _SITE,
            Param("standoff", dimension="length", default=0.0, doc="along the site's z"),
            _KP,
            _KD,
            _MAX_SPEED,
            _WEIGHT,
        ),
        _lazy("weld_point"),
        "the tip onto a site of the scene, or standoff above it (coincident_point)",
        context=_phase,
    ),
    EntryType(
        "seam_welding",
        "metrics",
        (
            _FRAME,
            _SEAM,
            Param("arc_phases", "names", default=["arc_start", "weld", "crater_fill"]),
            Param("weld_phase", "text", default="weld"),
            Param("speed", dimension="speed", doc="the travel speed, e.g. ${speed}"),
            _angle("travel_angle"),
            _angle("work_angle"),
            Param("angle_band", dimension="angle", low=0.0),
            Param("settle", dimension="time", default=0.2, low=0.0, doc="the speed's ramp"),
            Param(
                "end_margin",
                dimension="length",
                default=0.01,
                low=0.0,
                doc="the stop at the seam's end, left out of the speed",
            ),
            Param("max_distance", dimension="length", default=2e-4, low=0.0),
            Param("speed_tolerance", default=0.02, low=0.0, doc="relative"),
        ),
        _lazy("SeamMetrics"),
        "tip-to-seam distance, travel speed, torch angles and safety violations (plant truth)",
    ),
    EntryType(
        "point_welding",
        "metrics",
        (
            _FRAME,
            Param("sites", "names"),
            Param("weld_phases", "names", doc="one per site, in the same order"),
            Param("dwell", dimension="time", doc="the weld's dwell, e.g. ${dwell}"),
            Param("jog_phase", "text", default="jog"),
            Param("jog_site", "text"),
            _angle("jog"),
            Param("max_distance", dimension="length", default=2e-4, low=0.0),
            Param("jog_tolerance", dimension="angle", default=math.radians(0.5), low=0.0),
        ),
        _lazy("PointMetrics"),
        "each point's tip error over its dwell, and the tip during the torch's jog (plant truth)",
    ),
)

__all__ = ["ENTRIES"]
