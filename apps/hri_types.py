"""The task-graph entry types of human-robot interaction (apps/hri_tracking.py): the cell with
its moving person, the run-time condition that ends the run, the metrics. The registry finds
them through the ``wbcf.graph_entries`` entry points (pyproject.toml); the builders are
imported when first used.
"""

from __future__ import annotations

from typing import Any

from wbcf.graph.schema import EntryType, Param, Ref


def _lazy(name: str) -> str:
    return f"wbcf.apps.hri_tracking:{name}"


def _check_cell(params: dict[str, Any], above: Any) -> list[tuple[str, str]]:
    """The moves and the arm's reach, located at the scene's ``moves`` (the builder's checks)."""
    from wbcf.apps.hri_tracking import hri_person
    from wbcf.errors import ConfigurationError

    if any(isinstance(v, Ref) for v in params.values()):
        return []  # read from values: when the builder runs
    try:
        hri_person(**params)
    except ConfigurationError as error:  # before ValueError, its base
        return [("moves", str(error).removeprefix("scene hri_cell: "))]
    except (TypeError, ValueError):  # a parameter missing or malformed: reported already
        return []
    return []


def _position(name: str, doc: str) -> Param:
    """A point [m] (3 numbers)."""
    return Param(name, "vector", "length", size=3, doc=doc)


ENTRIES = (
    EntryType(
        "hri_cell",
        "scene",
        (
            _position("hand", "the hand's centre at the start, world"),
            Param("hand_rpy", "vector", "angle", size=3, doc="the hand's (its marker's) rotation"),
            _position("shoulder", "the person's shoulder, world"),
            Param(
                "moves",
                "list",
                doc="the hand's path: [{to: [m], rotate: [rad, world], duration: s, pause: s}]",
            ),
            Param("wait", dimension="time", default=1.0, low=0.0, doc="at the start"),
            Param("upper_arm", dimension="length", default=0.32, low=0.1, high=0.6),
            Param("forearm", dimension="length", default=0.3, low=0.1, high=0.6),
            Param("hand_radius", dimension="length", default=0.035, low=0.01, high=0.1),
            Param("arm_radius", dimension="length", default=0.04, low=0.01, high=0.1),
        ),
        _lazy("hri_cell_scene"),
        "a table and a person whose hand (a marker in it) and arm move along a human-like path",
        check=_check_cell,
    ),
    EntryType(
        "hri_tracking",
        "metrics",
        (
            Param("task", "text", default="vs", doc="the visual_servo task that tracks"),
            Param("tool_marker", "text", default="tool"),
            Param("hand_marker", "text", default="hand"),
            _position("offset", "the tool marker's desired position in the hand marker's frame"),
            Param("safety_distance", dimension="length", low=0.0, doc="e.g. ${safety}"),
            Param("band", dimension="angle", low=0.0, doc="the q3 band, e.g. ${band}"),
            Param("tolerance", dimension="length", default=0.01, low=0.0),
            Param("hold_delay", dimension="time", default=0.3, low=0.0),
            Param("tracking_phases", "names", default=["track", "hold"]),
            Param("rig_moved_at", dimension="time", default=None, low=0.0),
            Param("obstacles", "names", doc="the scene's geoms the safety distance is kept from"),
        ),
        _lazy("HriMetrics"),
        "tracking error while seen, hold speed, rig recovery, distances, joints (plant truth)",
    ),
)

__all__ = ["ENTRIES"]
