"""A task graph's gripper: the command a phase gives it when it starts, what it reports every
tick, and the condition that it holds a part.

A phase may command the tool's parallel gripper (:meth:`wbcf.MujocoPlant.set_gripper`,
:meth:`~wbcf.MujocoPlant.grip`) when it starts::

    close:
      gripper: {grip: 20 N}          # close until the jaws meet something, press with 20 N
      ...
    approach:
      gripper: {width: 30 mm}        # the jaws to a 30 mm opening, with the servos' full force

The command holds until another phase gives one. The loader checks it against the tool (a
gripper at all, the opening within the fingers' range, the force within their drives'), a
``${name}`` of the values included; every tick the phases' context gets the gripper's reading
(:class:`GripperReading`: opening, each jaw's speed and force, the grip force in effect), which
the condition ``grasped`` reads: both jaws still and pressing with the grip force.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf.errors import ConfigurationError
from wbcf.graph.model import Condition, Context
from wbcf.graph.schema import EntryType, Param, Ref, declare, parse, resolve
from wbcf.graph.source import Path_, Problem, Source, show

Array = npt.NDArray[np.float64]

#: The phase key ``gripper:``: one of an opening or a grip force.
GRIPPER = EntryType(
    "gripper",
    "gripper",
    (
        Param(
            "width",
            dimension="length",
            default=None,
            low=0.0,
            high=1.0,
            doc="move the jaws to this opening (the servos' full force)",
        ),
        Param(
            "grip",
            dimension="force",
            default=None,
            low=0.0,
            high=checks.MAX_PUSH,
            low_open=True,
            doc="close until the jaws meet something, each pressing with this force",
        ),
    ),
    dict,
    "the tool's gripper, commanded when the phase starts",
)


@dataclass(frozen=True)
class GripperCommand:
    """What a phase tells the gripper when it starts: an opening [m] or a grip force [N]
    (either may be a :class:`~wbcf.graph.schema.Ref` to a value, read then)."""

    width: float | Ref | None = None
    grip: float | Ref | None = None

    def apply(self, plant: Any, ctx: Context) -> None:
        """Command the plant's gripper (raises ConfigurationError: no gripper, out of range)."""
        if self.grip is not None:
            plant.grip(float(resolve(self.grip, ctx)))
        elif self.width is not None:
            plant.set_gripper(float(resolve(self.width, ctx)))

    def describe(self) -> str:
        key, value = ("grip", self.grip) if self.grip is not None else ("width", self.width)
        shown = value.written if isinstance(value, Ref) else f"{value:g}"
        return f"gripper {key} {shown}"


@dataclass(frozen=True)
class GripperReading:
    """What the gripper reports at a tick: its opening [m], each jaw's speed (opening
    positive) [m/s] and drive force (closing positive) [N], and the grip force in effect [N]
    (None while the jaws are position-controlled)."""

    width: float
    speeds: Array
    forces: Array
    grip: float | None


def read(plant: Any) -> GripperReading:
    """The reading of a plant's gripper (see :class:`GripperReading`)."""
    return GripperReading(
        plant.gripper_width(), plant.finger_speeds(), plant.finger_forces(),
        plant.gripper_force_command,
    )  # fmt: skip


@functools.lru_cache(maxsize=8)
def _limits(description: Any) -> tuple[float, float, float] | None:
    """The opening range [m] and largest grip force [N] of a description's gripper (None:
    its tool has no two own joints, no gripper)."""
    joints = list(description.tool_joints)
    if len(joints) != 2:
        return None
    import mujoco

    model = description.compile_plant()
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints]
    drives = [a for a in range(model.nu) if int(model.actuator_trnid[a, 0]) in ids]
    if min(ids) < 0 or len(drives) != 2:
        return None
    low, high = (float(v) for v in model.jnt_range[ids].sum(axis=0))
    return low, high, float(np.min(np.abs(model.actuator_forcerange[drives])))


def parse_command(
    raw: Any,
    path: Path_,
    source: Source,
    problems: list[Problem],
    robot: Any = None,
    values: dict[str, Any] | None = None,
    tool: Any = None,
) -> GripperCommand | None:
    """A phase's ``gripper:`` (None if it has none, or after recording a problem), checked
    against the tool of ``robot`` (a :class:`~wbcf.graph.loader.RobotInfo`, if known): a
    gripper, the opening within its range, the force within its drives' (a ``${name}`` of
    ``values`` read as the run will); ``tool`` names the tool in messages."""
    if raw is None:
        return None
    if not isinstance(raw, dict):
        return None  # the phase's own parse reported it (a mapping)
    found: list[Problem] = []
    params = parse(GRIPPER, raw, path, source, found, skip=())
    given = [key for key in ("width", "grip") if raw.get(key) is not None]
    if len(given) != 1 and not found:
        found.append(
            source.problem(
                path,
                f"a gripper command is {{width: <length>}} or {{grip: <force>}}, one of them; "
                f"got {show(raw)}",
            )
        )
    problems.extend(found)
    if found:
        return None
    key = given[0]
    if robot is not None:
        limits = _limits(robot.description)
        if limits is None:
            problems.append(
                source.problem(
                    path,
                    f"the tool {show(tool)} has no gripper (two slide "
                    "joints, each with a force-limited position servo; models/tools/gripper.xml "
                    "is one)",
                )
            )
            return None
        value = params[key]
        if isinstance(value, Ref) and values is not None and value.name in values:
            try:
                value = float(resolve(value, values))
            except ConfigurationError:
                value = None  # out of the parameter's range: the loader's check says so
        if isinstance(value, float):
            low, high, force = limits
            if key == "width" and not low - 1e-12 <= value <= high + 1e-12:
                why = (
                    f"an opening of {value:g} m is outside the fingers' range [{low:g}, {high:g}] m"
                )
                problems.append(source.problem((*path, key), why))
            if key == "grip" and value > force:
                why = f"a grip of {value:g} N is more than the drives give: at most {force:g} N"
                problems.append(source.problem((*path, key), why))
    return GripperCommand(**{key: params[key]})


# ------------------------------------------------------------------------------- condition
class Grasped(Condition):
    """The gripper holds a part: both jaws still (slower than ``speed`` [m/s]) and pressing
    with ``force`` [N] (default: the grip force in effect) within ``tolerance`` (relative),
    for ``dwell`` [s]. Never holds while the jaws are position-controlled (no grip)."""

    def __init__(
        self,
        force: float | None = None,
        speed: float = 5e-3,
        tolerance: float = 0.01,
        dwell: float = 0.0,
    ) -> None:
        super().__init__(dwell)
        self.force, self.speed, self.tolerance = force, speed, tolerance
        self._check_numbers()

    def holds(self, ctx: Context) -> bool:
        reading: GripperReading | None = ctx.gripper
        if reading is None or reading.grip is None:
            return False
        force = reading.grip if self.force is None else self.force
        # np.all(np.abs(speeds) < speed) and np.all(np.abs(forces - force) <= tolerance *
        # force), jaw by jaw in floats (numpy's per-call cost is most of the time on 2 entries)
        if not all(abs(x) < self.speed for x in np.asarray(reading.speeds).tolist()):
            return False
        bound = self.tolerance * force
        return all(abs(x - force) <= bound for x in np.asarray(reading.forces).tolist())

    def describe(self) -> str:
        force = "the grip force" if self.force is None else f"{self.force:g} N"
        return f"grasped: jaws still and pressing with {force} for {self.dwell:g} s"


Grasped.declared = declare(
    "condition",
    "grasped",
    Grasped,
    "the gripper's jaws still and pressing with the grip force",
    Param(
        "force",
        dimension="force",
        default=None,
        low=0.0,
        high=checks.MAX_PUSH,
        low_open=True,
        doc="default: the grip force in effect, e.g. ${grip_force}",
    ),
    Param(
        "speed",
        dimension="speed",
        default=5e-3,
        low=0.0,
        doc="each jaw slower than this (on a part they creep, < 1 mm/s, spikes of 2 mm/s)",
    ),
    Param("tolerance", default=0.01, low=0.0, high=1.0, doc="of the force, relative"),
    Param("dwell", dimension="time", default=0.0, low=0.0, high=3600.0),
)

__all__ = ["GRIPPER", "Grasped", "GripperCommand", "GripperReading", "parse_command", "read"]
