"""From a task-graph file to a :class:`~wbcf.graph.model.TaskGraph`, checking everything first.

Every problem is reported with the file, line, column and field, and what was expected:
unknown types (with the known ones), missing parameters, values out of range or in the wrong
unit, undefined or unreachable phases, unknown frames (with the robot's), values referenced
but never stored. Nothing runs before the whole file is known to be right.
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wbcf import models
from wbcf._lazy import LazyModule
from wbcf.description import Description, FramesUnknown, MujocoFrames
from wbcf.errors import ConfigurationError, WbcfError
from wbcf.graph.gripper import parse_command
from wbcf.graph.model import OUTCOMES, Condition, Context, Not, Phase, TaskGraph, Transition
from wbcf.graph.schema import (
    TARGET_POSITION,
    EntryType,
    Param,
    Ref,
    TargetSpec,
    parse,
    parse_value,
)
from wbcf.graph.source import (
    Location,
    Path_,
    Problem,
    Source,
    TaskGraphError,
    field_name,
    is_file,
    load,
    loads,
    show,
)
from wbcf.graph.types import GROUP, REGISTRY, PathSpec
from wbcf.graph.units import UnitError, describe, to_si, to_si_any
from wbcf.graph.vision import check_graph, parse_sections
from wbcf.sim import _check_dt as physics_steps
from wbcf.solvers import SOLVERS

if TYPE_CHECKING:
    import pinocchio as pin
else:  # a user's robot file only: a shipped one is checked on MuJoCo's model (MujocoFrames)
    pin = LazyModule("pinocchio", globals(), "pin")

SOLVER_NAMES = tuple(SOLVERS)
_NOT_DWELL = Param("dwell", dimension="time", low=0.0, high=3600.0)

TOP = EntryType(
    "graph",
    "graph",
    (
        Param("name", "text", default="task graph"),
        Param("robot", "text"),
        Param("tool", "text", default=None),
        Param("scene", "text", default=None, doc="a scene name, MJCF file, or {type: ...}"),
        Param("solver", "text", default="hqp", choices=SOLVER_NAMES),
        Param("control_dt", dimension="time", default=0.002, low=1e-4, high=0.1),
        Param("physics_dt", dimension="time", default=0.001, low=1e-5, high=0.01),
        Param("max_duration", dimension="time", default=60.0, low=0.0, high=1e5),
        Param("q0", "vector", "angle"),
        Param("start", "text"),
        Param("phases", "mapping"),
        Param("defaults", "mapping", default=None, doc="a place for YAML anchors"),
        Param("values", "mapping", default=None, doc="named constants, read as ${name}"),
        Param(
            "sensor_cutoff",
            dimension="rate",
            default=None,
            low=0.1,
            high=1e4,
            doc="wrist sensor low-pass cut-off [Hz]",
        ),
        Param("metrics", "mapping", default=None, doc="how a run is scored: {type: ...}"),
        Param("camera", "text", default=None, doc="the scene's camera for videos"),
        Param("cameras", "mapping", default=None, doc="stereo rigs: name: {eye, look_at, ...}"),
        Param("markers", "mapping", default=None, doc="markers: name: {size, frame, ...}"),
    ),
    target=dict,
)
PHASE = EntryType(
    "phase",
    "phase",
    (
        Param("stack", "list"),
        Param("transitions", "list", default=None),
        Param("max_visits", "int", default=None, low=1),
        Param("solver", "text", default=None, choices=SOLVER_NAMES),
        Param("gripper", "mapping", default=None, doc="on entry: {width: 30 mm} | {grip: 20 N}"),
    ),
    target=dict,
)


#: Free-form mappings: a --set there may only change a name the file has (a typo is no new name).
_FREE_FORM = ("values", "defaults")


def apply_sets(source: Source, sets: Sequence[str]) -> None:
    """Apply ``key.path=value`` overrides (``phases.search.stack[1].force=-6``) in place.

    A value is read as YAML (with the limits of a file) and located as ``--set <key>``; a key
    path must lead through the file's mappings and lists, and a name of ``values:`` or
    ``defaults:`` must exist. Raises TaskGraphError.
    """
    for index, item in enumerate(sets):
        where = Location("--set", index + 1, 1)
        key, equals, text = item.partition("=")
        parts = _set_path(key) if equals else None
        if not parts:
            raise TaskGraphError(
                [Problem(where, "(--set)", f"{show(item)}: expected key.path=value")]
            )
        node: Any = source.data
        for depth, part in enumerate(parts):
            here = field_name(tuple(parts[:depth])) if depth else "the file"
            last = depth == len(parts) - 1
            if isinstance(node, dict) and isinstance(part, str):
                if part in node or (last and not (depth and parts[0] in _FREE_FORM)):
                    if last:
                        break
                    node = node[part]
                    continue
                raise TaskGraphError(
                    [
                        Problem(
                            where,
                            field_name(tuple(parts)),
                            f"--set: no {show(part)} in {here}; there: {show(sorted(node))}",
                        )
                    ]
                )
            if isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
                if last:
                    break
                node = node[part]
                continue
            what = f"a list of {len(node)}" if isinstance(node, list) else show(node)
            raise TaskGraphError(
                [
                    Problem(
                        where,
                        field_name(tuple(parts)),
                        f"--set: {here} is {what}, it has no {show(part)}",
                    )
                ]
            )
        path = tuple(parts)
        if text.strip():
            value = loads(text, file=f"--set {key}")
            node[parts[-1]] = value.data
            for sub in [p for p in source.locations if p[: len(path)] == path]:
                del source.locations[sub]
            for sub, location in value.locations.items():
                source.locations[(*path, *sub)] = location
        else:
            node[parts[-1]] = None
            source.locations[path] = Location(f"--set {key}", 1, 1)


def _set_path(key: str) -> list[str | int] | None:
    """['phases', 'search', 'stack', 1, 'force'] of 'phases.search.stack[1].force'."""
    parts: list[str | int] = []
    for token in key.strip().split("."):
        name, bracket, rest = token.partition("[")
        if not name and not bracket:
            return None
        if name:
            parts.append(name)
        while bracket:
            index, close, rest = rest.partition("]")
            if not close or not index.isdigit():
                return None
            parts.append(int(index))
            if not rest:
                break
            if not rest.startswith("["):
                return None
            rest = rest[1:]
    return parts


#: The size of a value a transition stores, by the part of the frame it reads.
_STORED_SIZE = {"x": 1, "y": 1, "z": 1, "xy": 2, "position": 3}


@dataclass(frozen=True)
class RobotInfo:
    """What a file is checked against: the robot's (and tool's) frames, joints and limits.

    ``mujoco_frames`` computes the frames' placements, Jacobians and the gravity torques on
    MuJoCo's model (no pinocchio: a shipped robot and tool, whose frames tests/test_startup.py
    checks equal pinocchio's); without it (a user's robot file, read by pinocchio too, so that
    validate refuses what the controller cannot read) pinocchio's model computes them.
    """

    frames: list[str]
    joints: list[str]
    q_min: np.ndarray
    q_max: np.ndarray
    tau_max: np.ndarray
    description: Description
    mujoco_frames: MujocoFrames | None = None

    def push_capability(self, q: np.ndarray, frame: str) -> np.ndarray:
        """The largest force [N] the torque limits can apply at a frame along world x, y, z
        in configuration q, what gravity leaves of each joint's limit counted."""
        if self.mujoco_frames is not None:
            J = self.mujoco_frames.jacobian(frame, q)
            gravity = self.mujoco_frames.gravity(q)
        else:
            model = self.description.pin_model
            data = model.createData()
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            frame_id = model.getFrameId(frame)
            J = pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
            gravity = pin.computeGeneralizedGravity(model, data, q)
        room = self.tau_max - np.abs(gravity)
        lever = np.abs(J.T)  # |∂tau_i / ∂f_axis|
        return np.array([float(np.min(room / np.maximum(lever[:, k], 1e-12))) for k in range(3)])

    def placement(self, frame: str, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A frame's rotation (3, 3) and position (3,) [m] in the world frame at q."""
        if self.mujoco_frames is not None:
            return self.mujoco_frames.placement(frame, q)
        model = self.description.pin_model
        data = model.createData()
        pin.framesForwardKinematics(model, data, q)
        pose = data.oMf[model.getFrameId(frame)]
        return np.array(pose.rotation), np.array(pose.translation)


def _shipped(robot: Any, tool: Any) -> bool:
    return robot in models.available("robot") and tool in (None, *models.available("tool"))


@functools.lru_cache(maxsize=8)
def robot_info(robot: str, tool: str | None) -> RobotInfo:
    """Frames, joints and limits of a robot (+ tool), for checking a file against them.

    A shipped robot and tool are read by MuJoCo alone (:class:`MujocoFrames`); a robot or tool
    file by pinocchio as well, whose frames are then the names checked."""
    shipped = _shipped(robot, tool)
    description = Description(robot, tool=tool, pinocchio=not shipped)
    try:
        frames: MujocoFrames | None = MujocoFrames(description.robot_model)
    except FramesUnknown:
        frames = None
    if shipped and frames is not None:
        names = frames.names
    else:
        names = [f.name for f in description.pin_model.frames if f.name != "universe"]
        if frames is not None and frames.names != names:
            frames = None  # a file pinocchio names otherwise: its model computes the checks
    limits = description.limits
    return RobotInfo(
        names,
        list(description.joint_names),
        limits.q_min,
        limits.q_max,
        limits.tau_max,
        description,
        frames,
    )


#: The sections made before the run: their references read the graph's constants only.
_BEFORE_THE_RUN = (("metrics",), ("scene",), ("cameras",), ("markers",))


class _Checker:
    def __init__(self, source: Source, robot: RobotInfo | None) -> None:
        self.source = source
        self.problems: list[Problem] = []
        self.robot = robot
        self.frames = robot.frames if robot is not None else None
        self.stored: dict[str, list[tuple[str, Path_]]] = {}
        self.constants: dict[str, Any] = {}
        self.bad_constants: set[str] = set()
        self.referenced: list[Ref] = []
        self.vectors: list[tuple[Param, list[Any], Path_]] = []
        self.conditions: list[tuple[str, dict[str, Any], Path_]] = []

    def note_refs(self, value: Any, param: Param | None = None, path: Path_ = ()) -> None:
        if isinstance(value, Ref):
            self.referenced.append(value)
        elif isinstance(value, list):
            refs = [v for v in value if isinstance(v, Ref)]
            if refs and refs[0].item and refs[0].param is not None:
                self.vectors.append((refs[0].param, value, refs[0].path[:-1]))
            for v in value:
                self.note_refs(v)
        elif isinstance(value, TargetSpec):
            for v in (value.position, value.rpy, value.offset):
                self.note_refs(v)
        elif isinstance(value, dict):
            for v in value.values():
                self.note_refs(v)

    def frame(self, name: Any, path: Path_) -> None:
        if self.frames is not None and isinstance(name, str) and name not in self.frames:
            self.problems.append(
                self.source.problem(
                    path, f"frame {show(name)} not in the robot; frames are: {self.frames}"
                )
            )

    def entry(
        self, raw: Any, kinds: tuple[str, ...], path: Path_
    ) -> tuple[EntryType, dict[str, Any]] | None:
        """An entry's type and parameters (None for those with a problem), or None after
        recording a problem with its type."""
        if not isinstance(raw, dict) or "type" not in raw:
            known = {k: REGISTRY.names(k) for k in kinds}
            self.problems.append(
                self.source.problem(path, f"expected a mapping with a 'type'; types are: {known}")
            )
            return None
        entry = next(
            (
                e
                for k in kinds
                if isinstance(raw["type"], str) and (e := REGISTRY.get(k, raw["type"])) is not None
            ),
            None,
        )
        if entry is None:
            known = {k: REGISTRY.names(k) for k in kinds}
            hint = (
                f" (entry types that applications register through the {GROUP!r} entry "
                "points: is the package installed, pip install -e .?)"
                if not any(known.values())
                else ""
            )
            self.problems.append(
                self.source.problem(
                    (*path, "type"), f"unknown type {show(raw['type'])}; known: {known}{hint}"
                )
            )
            return None
        before = len(self.problems)
        params = parse(entry, raw, path, self.source, self.problems)
        valid = len(self.problems) == before  # each of its parameters
        if entry.check is not None and entry.kind in ("scene", "metrics") and valid:
            for key, message in entry.check(params, ()):  # what only the builder knows
                self.problems.append(self.source.problem((*path, key) if key else path, message))
        if "name" in raw and not isinstance(raw["name"], str):
            self.problems.append(self.source.problem((*path, "name"), "a name is a text"))
        if isinstance(params.get("frame"), str):
            self.frame(params["frame"], (*path, "frame"))
        if params.get("path") is not None:
            params["path"] = self.path_spec(params["path"], (*path, "path"))
        self.note_refs(params)
        return entry, params

    def condition(self, when: Any, path: Path_) -> Condition | None:
        """The condition of ``when: {<condition>: {...}}``, or ``{not: {<condition>: ...},
        dwell: ...}``; None after recording a problem."""
        if not isinstance(when, dict) or len(when) != 1:
            self.problems.append(
                self.source.problem(
                    path,
                    "one condition, e.g. {timeout: {after: 5 s}} or {not: {...}}; conditions: "
                    f"{REGISTRY.names('condition')}",
                )
            )
            return None
        ((name, params),) = when.items()
        if name == "not":
            inner = dict(params) if isinstance(params, dict) else params
            dwell = 0.0
            if isinstance(inner, dict) and "dwell" in inner:
                dwell = (
                    parse_value(
                        _NOT_DWELL,
                        inner.pop("dwell"),
                        (*path, "not", "dwell"),
                        self.source,
                        self.problems,
                    )
                    or 0.0
                )
            condition = self.condition(inner, (*path, "not"))
            return None if condition is None else Not(condition, dwell)
        checked = self.entry(
            {"type": name, **(params or {})}
            if isinstance(params, dict) or params is None
            else {"type": name, "": params},
            ("condition",),
            (*path, name),
        )
        if checked is None:
            return None
        self.conditions.append((name, checked[1], (*path, name)))
        return _LazyCondition(*checked)

    def path_spec(self, raw: Any, path: Path_) -> PathSpec | None:
        checked = self.entry(raw, ("path",), path)
        return None if checked is None else PathSpec(*checked)

    def phase_uses(self, levels: list, path: Path_, first_condition: int) -> None:
        """A phase's stack names each entry once (the name it runs under: ``name``, or its
        type's default); its path_done needs a path in the stack, its error_below names a
        task of the stack."""
        names: dict[str, str] = {}
        frames: dict[str, Any] = {}  # of the entries by name (a plane_alignment's default)
        for i, level in enumerate(levels):
            for j, (entry, params, item_name) in enumerate(level):
                name = item_name or entry.default_name(params, frames)
                frames.setdefault(name, params.get("frame"))
                where = (*path, "stack", i) if len(level) == 1 else (*path, "stack", i, j)
                if name in names:
                    self.problems.append(
                        self.source.problem(
                            where,
                            f"a second entry named {show(name)} in this phase's stack (the "
                            f"first is a {names[name]}); give each a name: ...",
                        )
                    )
                names[name] = entry.name
        entries = [item for level in levels for item in level]
        for name, params, where in self.conditions[first_condition:]:
            if name == "path_done" and not any(p.get("path") for _, p, _ in entries):
                self.problems.append(
                    self.source.problem(
                        where, "path_done never fires in a phase with no path in its stack"
                    )
                )
            task = params.get("task")
            if name == "error_below" and isinstance(task, str) and task not in names:
                self.problems.append(
                    self.source.problem(
                        (*where, "task"),
                        f"no task {show(task)} in this phase's stack; its entries: {list(names)}",
                    )
                )

    def check_refs(self) -> None:
        """Every value a ``${name}`` can take (a constant of values:, what a transition
        stores) checked against the parameter it gives, as the reference reads it (its
        magnitude, scaled and shifted): unit, range, size, norm. Metrics and a scene, made
        before the run, read constants only."""
        known = sorted(set(self.stored) | set(self.constants))
        for ref in self.referenced:
            if ref.name in self.bad_constants:
                continue
            if ref.name not in self.stored and ref.name not in self.constants:
                self.problems.append(
                    self.source.problem(
                        ref.path, f"${{{ref.name}}} is never stored; stored values: {known}"
                    )
                )
                continue
            if ref.path[:1] in _BEFORE_THE_RUN and ref.name not in self.constants:
                self.problems.append(
                    self.source.problem(
                        ref.path,
                        f"{ref.path[0]} read the graph's values ({sorted(self.constants)}), "
                        f"not ${{{ref.name}}}, stored during a run",
                    )
                )
                continue
            if ref.param is None:
                continue
            what = ref.written
            if ref.name in self.constants:
                raw = self.constants[ref.name]
                for problem in self._constant(ref, ref.param, raw):
                    self.problems.append(
                        Problem(
                            problem.location,
                            problem.field,
                            f"{what} (values.{ref.name} = {show(raw)}): {problem.message}",
                        )
                    )
            for expression, where in self.stored.get(ref.name, []):
                size = _STORED_SIZE[expression.rpartition(".")[2]]
                stored = (
                    f"{what} is stored as {size} length [m] value(s) ({expression} at "
                    f"{self.source.where(where)})"
                )
                message = None
                if ref.param.kind == "direction" or ref.param.dimension != "length":
                    message = f"{stored}; {ref.param.name} is a {ref.param.describe()}"
                elif not ref.item and (1 if ref.magnitude else size) not in _sizes(ref.param):
                    reads = "; its magnitude is one" if ref.magnitude else ""
                    message = f"{stored}{reads}; {ref.param.name} takes {_sizes(ref.param)}"
                if message is not None:
                    self.problems.append(self.source.problem(ref.path, message))
        for param, items, path in self.vectors:
            if param.size is None:
                continue
            size = 0
            for item in items:
                if not isinstance(item, Ref) or item.magnitude:
                    size += 1
                elif item.name in self.constants:
                    raw = self.constants[item.name]
                    size += len(raw) if isinstance(raw, list) else 1
                elif self.stored.get(item.name):
                    size += _STORED_SIZE[self.stored[item.name][0][0].rpartition(".")[2]]
                else:
                    size = -1
                    break
            if size >= 0 and size != param.size:
                self.problems.append(
                    self.source.problem(
                        path, f"{param.name}: its items make {size} values, expected {param.size}"
                    )
                )

    def _constant(self, ref: Ref, param: Param, raw: Any) -> list[Problem]:
        """The problems of what a reference reads of a constant (``raw``, as written in
        values:), checked as if written where the reference is."""
        problems: list[Problem] = []
        if not ref.plain:
            try:
                raw = _reads(ref, raw, param.dimension)
            except UnitError as exc:
                return [self.source.problem(ref.path, str(exc))]
        if ref.item:
            item = Param(param.name, "vector", param.dimension, low=param.low, high=param.high)
            parse_value(
                item, raw if isinstance(raw, list) else [raw], ref.path, self.source, problems
            )
        elif param.kind == "quantity" and isinstance(raw, list) and len(raw) != 1:
            problems.append(
                self.source.problem(
                    ref.path,
                    f"{len(raw)} values where {param.name} is one {describe(param.dimension)} "
                    f"(|${{{ref.name}}}| reads their magnitude)",
                )
            )
        elif param.kind == "quantity" and isinstance(raw, list):
            parse_value(param, raw[0], ref.path, self.source, problems)
        elif param.kind == "vector" and not isinstance(raw, list):
            parse_value(param, [raw], ref.path, self.source, problems)
        elif param is TARGET_POSITION and isinstance(raw, list) and len(raw) == 2:
            parse_value(replace(param, size=2), raw, ref.path, self.source, problems)
        else:
            parse_value(param, raw, ref.path, self.source, problems)
        return problems

    def pushes(self, graph: TaskGraph, levels_of: dict[str, list]) -> None:
        """Each contact force within what the torque limits can apply at q0 along its axes."""
        robot = self.robot
        if robot is None or graph.q0.shape != robot.q_min.shape:
            return
        capability: dict[str, np.ndarray] = {}
        for phase, levels in levels_of.items():
            for i, level in enumerate(levels):
                for j, (entry, params, _) in enumerate(level):
                    if entry.name != "contact_force":
                        continue
                    force = params["force"]
                    if isinstance(force, Ref):
                        ref, force = force, self.constants.get(force.name)
                        force = None if force is None else to_si_vector(force, "force")
                        force = None if force is None else np.atleast_1d(ref.value(force))
                    if force is None or isinstance(force, list):
                        continue
                    where = ("phases", phase, "stack", i) + ((j,) if len(level) > 1 else ())
                    axes = params["force_axes"]
                    if len(force) != len(axes):
                        self.problems.append(
                            self.source.problem(
                                (*where, "force"),
                                f"{len(force)} force values for {len(axes)} force_axes {axes}",
                            )
                        )
                        continue
                    frame = params["frame"]
                    if frame not in capability:
                        capability[frame] = robot.push_capability(graph.q0, frame)
                    for value, axis in zip(force, axes, strict=True):
                        most = capability[frame]["xyz".index(axis)]
                        if abs(value) > most:
                            self.problems.append(
                                self.source.problem(
                                    (*where, "force"),
                                    f"a push of {value:g} N along {axis} needs more torque than "
                                    f"the joints give: at q0 the torque limits apply at most "
                                    f"{max(most, 0.0):.0f} N along {axis} at {frame}",
                                )
                            )


def _sizes(param: Param) -> list[int]:
    if param.kind == "quantity":
        return [1]
    if param is TARGET_POSITION:
        return [2, 3]
    return [param.size or 1] if param.kind == "direction" or param.size else [1, 2, 3]


def to_si_vector(raw: Any, dimension: str) -> np.ndarray | None:
    """A constant's SI values (None if it has none of that dimension)."""
    try:
        return np.array([to_si(v, dimension) for v in (raw if isinstance(raw, list) else [raw])])
    except UnitError:
        return None


def build(source: Source, robot: RobotInfo | None = None) -> TaskGraph:
    """The TaskGraph of a loaded file (checked against a robot's frames, joints and limits if
    given); raises TaskGraphError listing every problem."""
    chk = _Checker(source, robot)
    data = source.data
    if not isinstance(data, dict):
        raise TaskGraphError(
            [source.problem((), "a task graph is a mapping (robot, q0, start, phases, ...)")]
        )
    top_data = dict(data)
    scene = None
    if isinstance(data.get("scene"), dict):
        scene = chk.entry(top_data.pop("scene"), ("scene",), ("scene",))
    top = parse(TOP, top_data, (), source, chk.problems, skip=())
    metrics = None
    if top.get("metrics") is not None:
        metrics = chk.entry(top["metrics"], ("metrics",), ("metrics",))
    values = _values(top.get("values") or {}, source, chk)
    _top_refs(top, source, chk)
    phases_raw: dict[str, Any] = data["phases"] if isinstance(data.get("phases"), dict) else {}
    if (
        top.get("robot") is not None
        and top["robot"] not in models.available("robot")
        and not Path(str(top["robot"])).suffix
    ):
        chk.problems.append(
            source.problem(
                ("robot",),
                f"unknown robot {show(top['robot'])}; robots: {models.available('robot')}",
            )
        )
    for key, kind in (("tool", "tool"), ("scene", "scene")):
        value = top.get(key)
        if (
            isinstance(value, str)
            and not value.lstrip().startswith("<")
            and not Path(value).suffix
            and value not in models.available(kind)
        ):
            chk.problems.append(
                source.problem(
                    (key,), f"unknown {kind} {show(value)}; {kind}s: {models.available(kind)}"
                )
            )
    for kind in ("robot", "tool", "scene"):
        value = top.get(kind)
        if (
            isinstance(value, str)
            and not value.lstrip().startswith("<")
            and Path(value).suffix
            and not is_file(value)
        ):
            chk.problems.append(
                source.problem(
                    (kind,),
                    f"no {kind} file {show(value)}; a {kind} is a name "
                    f"({models.available(kind)}) or an MJCF file",
                )
            )
    _check_periods(top, source, chk)
    vision = parse_sections(data, source, chk.problems, chk.frames, values, chk.note_refs, REGISTRY)
    visual_phases: dict[str, Any] = {}
    graph_phases: list[Phase] = []
    levels_of: dict[str, list] = {}
    for name, raw_phase in phases_raw.items():
        path = ("phases", name)
        if name in OUTCOMES:
            chk.problems.append(source.problem(path, f"{name!r} is an outcome, not a phase name"))
            continue
        if not isinstance(raw_phase, dict):
            chk.problems.append(
                source.problem(path, "a phase is a mapping with stack and transitions")
            )
            continue
        params = parse(
            PHASE, {k: v for k, v in raw_phase.items()}, path, source, chk.problems, skip=()
        )
        params["gripper"] = parse_command(
            params.get("gripper"), (*path, "gripper"), source, chk.problems, chk.robot, values,
            top.get("tool"),
        )  # fmt: skip
        chk.note_refs(vars(params["gripper"]) if params["gripper"] is not None else None)
        stack_raw = raw_phase.get("stack", [])
        if not isinstance(stack_raw, list) or not stack_raw:
            chk.problems.append(
                source.problem((*path, "stack"), "a stack is a non-empty list of levels")
            )
            stack_raw = []
        levels: list[list[tuple[EntryType, dict[str, Any], str | None]]] = []
        for i, level in enumerate(stack_raw):
            items = level if isinstance(level, list) else [level]
            entries = []
            for j, item in enumerate(items):
                item_path = (
                    (*path, "stack", i, j) if isinstance(level, list) else (*path, "stack", i)
                )
                checked = chk.entry(item, ("task", "constraint"), item_path)
                if checked is not None:
                    name_ = item.get("name")
                    entries.append((*checked, name_ if isinstance(name_, str) else None))
            levels.append(entries)
        _check_references(levels, path, source, chk)
        levels_of[name] = levels
        first_condition = len(chk.conditions)
        transitions: list[Transition] = []
        transitions_raw = raw_phase.get("transitions")
        for k, raw_tr in enumerate(transitions_raw if isinstance(transitions_raw, list) else []):
            tr_path = (*path, "transitions", k)
            if not isinstance(raw_tr, dict) or "when" not in raw_tr or "to" not in raw_tr:
                chk.problems.append(
                    source.problem(
                        tr_path,
                        "a transition is {when: {<condition>: {...}}, to: <phase>, store: {...}}",
                    )
                )
                continue
            unknown = set(raw_tr) - {"when", "to", "store"}
            if unknown:
                chk.problems.append(
                    source.problem(
                        tr_path,
                        f"unknown keys {show(sorted(unknown))}; a transition has when, to, store",
                    )
                )
            if not isinstance(raw_tr["to"], str):
                chk.problems.append(
                    source.problem(
                        (*tr_path, "to"), f"expected a phase name, got {show(raw_tr['to'])}"
                    )
                )
            condition = chk.condition(raw_tr["when"], (*tr_path, "when"))
            store = raw_tr.get("store") or {}
            if not isinstance(store, dict):
                chk.problems.append(
                    source.problem(
                        (*tr_path, "store"), "store is a mapping name: <frame>.x|y|z|xy|position"
                    )
                )
                store = {}
            for key, expression in store.items():
                frame, _, part = (
                    expression.rpartition(".") if isinstance(expression, str) else ("", "", "")
                )
                if part not in _STORED_SIZE or not frame:
                    chk.problems.append(
                        source.problem(
                            (*tr_path, "store", key),
                            f"{show(expression)}: expected <frame>.x|y|z|xy|position",
                        )
                    )
                    continue
                if not key.isidentifier():
                    chk.problems.append(
                        source.problem(
                            (*tr_path, "store", key),
                            f"{show(key)} is not a name (letters, _, digits)",
                        )
                    )
                chk.frame(frame, (*tr_path, "store", key))
                chk.stored.setdefault(key, []).append((expression, (*tr_path, "store", key)))
            if condition is not None:
                transitions.append(Transition(condition, str(raw_tr["to"]), dict(store)))
        chk.phase_uses(levels, path, first_condition)
        visual_phases[name] = (levels, chk.conditions[first_condition:])
        graph_phases.append(_make_phase(name, levels, transitions, params))
    chk.check_refs()
    graph = None
    if not chk.problems:
        graph = TaskGraph(
            robot=top["robot"],
            tool=top["tool"],
            scene=top["scene"],
            solver=top["solver"],
            control_dt=top["control_dt"],
            physics_dt=top["physics_dt"],
            max_duration=top["max_duration"],
            q0=np.asarray(top["q0"], dtype=float),
            start=top["start"],
            name=top["name"],
            values=values,
            sensor_cutoff=top["sensor_cutoff"],
            scene_builder=_made_before_the_run(scene, values),
            metrics=_made_before_the_run(metrics, values),
            camera=top["camera"],
            vision=vision,
        )
        for phase in graph_phases:
            graph.add(phase)
        for text in graph.check():
            where: tuple[str, ...] = ("start",) if text.startswith("start") else ("phases",)
            for name in graph.phases:
                if f"phase {name!r}" in text:
                    where = ("phases", name)
                    break
            chk.problems.append(source.problem(where, text))
        _check_q0(graph, top, source, chk)
        chk.pushes(graph, levels_of)
    robot, q0 = chk.robot, graph.q0 if graph is not None else None
    frame_pose = None
    if robot is not None and q0 is not None and q0.shape == robot.q_min.shape:
        frame_pose = functools.partial(robot.placement, q=q0)
    check_graph(vision, visual_phases, source, chk.problems, frame_pose)
    if chk.problems:
        raise TaskGraphError(chk.problems)
    assert graph is not None
    return graph


def _top_refs(top: dict[str, Any], source: Source, chk: _Checker) -> None:
    """``${name}`` at the top level: only a constant of values: is known before the run, and
    its value replaces the reference, checked as if written there."""
    for param in TOP.params:
        value = top.get(param.name)
        items = value if isinstance(value, list) else [value]
        refs = [v for v in items if isinstance(v, Ref)]
        if not refs:
            continue
        unknown = [r for r in refs if r.name not in chk.constants]
        if unknown:
            if unknown[0].name not in chk.bad_constants:
                chk.problems.append(
                    source.problem(
                        unknown[0].path,
                        f"${{{unknown[0].name}}}: the top level reads only values: constants; "
                        f"they are {sorted(chk.constants)}",
                    )
                )
            top[param.name] = None
            continue
        read = []
        for ref in refs:
            raw = chk.constants[ref.name]
            try:
                read.append(_reads(ref, raw, param.dimension))
            except UnitError as exc:
                message = f"{ref.written} (values.{ref.name} = {show(raw)}): {exc}"
                chk.problems.append(source.problem(ref.path, message))
        if len(read) < len(refs):
            top[param.name] = None
            continue
        if isinstance(value, Ref):
            written = read[0]
        else:
            written = []
            constants = iter(read)
            for item in items:  # SI numbers and references
                constant = next(constants) if isinstance(item, Ref) else item
                written.extend(constant if isinstance(constant, list) else [constant])
        top[param.name] = parse_value(param, written, (param.name,), source, chk.problems)


def _reads(ref: Ref, raw: Any, dimension: str) -> Any:
    """What a reference reads of a constant (``raw``, as written in values:): the constant
    itself for a plain reference, else SI numbers (a float, or a list where it reads
    several); raises UnitError for a unit of another dimension."""
    if ref.plain:
        return raw
    numbers = np.array([to_si(v, dimension) for v in (raw if isinstance(raw, list) else [raw])])
    read = np.asarray(ref.value(numbers if isinstance(raw, list) else numbers[0]))
    return float(read) if read.ndim == 0 else read.tolist()


def _made_before_the_run(
    checked: tuple[EntryType, dict[str, Any]] | None, values: dict[str, Any]
) -> Any:
    """A scene builder or metrics factory (or None), its references read from the graph's
    values (checked by :meth:`_Checker.check_refs`): a run is scored against what its file
    sets, ``--set values.push=...`` included."""
    if checked is None:
        return None
    entry, params = checked
    if entry.kind == "metrics":  # a fresh one for each run
        return functools.partial(entry.build, values, params)
    return _SceneBuilder(entry, values, params)


class _SceneBuilder:
    """A scene type's builder (a seed → the scene's MJCF), made when a run first uses it and
    not when the file loads: its module (an application's, which imports what its runs need,
    pinocchio among them) is not needed to check the file; the scene type's parameters are
    checked at load (their declaration, its ``check``, the references by ``check_refs``).
    Its other attributes are the builder's (``hook``: a scene that moves)."""

    def __init__(self, entry: EntryType, values: dict[str, Any], params: dict[str, Any]) -> None:
        self._entry, self._values, self._params = entry, values, params

    @functools.cached_property
    def _builder(self) -> Any:
        return self._entry.build(self._values, self._params)

    def __call__(self, seed: int) -> str:
        return self._builder(seed)  # type: ignore[no-any-return]

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):  # its own (unpickling looks up __setstate__ before __init__)
            raise AttributeError(name)
        return getattr(self._builder, name)


def _check_periods(top: dict[str, Any], source: Source, chk: _Checker) -> None:
    """control_dt a whole multiple of physics_dt, max_duration at least one control period."""
    control_dt, physics_dt, duration = (
        top.get(k) for k in ("control_dt", "physics_dt", "max_duration")
    )
    if control_dt is not None and physics_dt is not None:
        try:
            physics_steps(control_dt, physics_dt)
        except ConfigurationError as exc:
            chk.problems.append(source.problem(("control_dt",), str(exc)))
    if control_dt is not None and duration is not None and duration < control_dt:
        chk.problems.append(
            source.problem(
                ("max_duration",),
                f"max_duration = {duration:g} s is shorter than one control period "
                f"(control_dt = {control_dt:g} s)",
            )
        )


def _check_q0(graph: TaskGraph, top: dict[str, Any], source: Source, chk: _Checker) -> None:
    robot = chk.robot
    if robot is None:
        return
    joints = robot.joints
    if graph.q0.shape[0] != len(joints):
        chk.problems.append(
            source.problem(
                ("q0",),
                f"expected {len(joints)} joint positions for {top['robot']} ({joints}), "
                f"got {graph.q0.shape[0]}",
            )
        )
        return
    for i, (q, low, high) in enumerate(zip(graph.q0, robot.q_min, robot.q_max, strict=True)):
        if not low <= q <= high:
            chk.problems.append(
                source.problem(
                    ("q0", i),
                    f"{q:g} rad is outside the limits of joint {joints[i]!r} of "
                    f"{top['robot']}: [{low:.4g}, {high:.4g}] rad",
                )
            )


def _check_references(levels: list, path: Path_, source: Source, chk: _Checker) -> None:
    """What each entry of a phase's stack checks against the entries above it (its type's
    ``check`` hook: a plane_alignment names a plane task above it, ...)."""
    above: list[tuple[EntryType, dict[str, Any], str | None]] = []
    for i, level in enumerate(levels):
        for j, (entry, params, item_name) in enumerate(level):
            where = (*path, "stack", i) if len(level) == 1 else (*path, "stack", i, j)
            if entry.check is not None:
                for key, message in entry.check(params, above):
                    chk.problems.append(source.problem((*where, key) if key else where, message))
            above.append((entry, params, item_name))


def _values(raw: dict[str, Any], source: Source, chk: _Checker) -> dict[str, Any]:
    """The graph's named constants in SI units (numbers, quantity strings, or lists of them);
    each use of one is checked against its parameter (:meth:`_Checker.check_refs`)."""
    values: dict[str, Any] = {}
    for key, value in raw.items():
        path = ("values", key)
        if not key.isidentifier():
            chk.problems.append(
                source.problem(path, f"{show(key)} is not a name (letters, _, digits)")
            )
            continue
        try:
            items = [to_si_any(v) for v in (value if isinstance(value, list) else [value])]
        except UnitError as exc:
            chk.problems.append(source.problem(path, str(exc)))
            chk.bad_constants.add(key)
            continue
        values[key] = np.array([x for x, _ in items]) if isinstance(value, list) else items[0][0]
        chk.constants[key] = value
    return values


def _make_phase(
    name: str, levels: list, transitions: list[Transition], params: dict[str, Any]
) -> Phase:
    def stack(ctx: Context) -> list[list[Any]]:
        built = []
        ctx.building = {}
        for level in levels:
            items = []
            for entry, params, item_name in level:
                item = entry.build(ctx, params, item_name)
                ctx.building[getattr(item, "name", item_name)] = item
                items.append(item)
            built.append(items)
        return built

    return Phase(
        name=name,
        stack=stack,
        transitions=transitions,
        max_visits=params.get("max_visits"),
        solver=params.get("solver"),
        gripper=params.get("gripper"),
    )


class _LazyCondition(Condition):
    """A condition whose parameters may refer to stored values: built when its phase starts."""

    def __init__(self, entry: EntryType, params: dict[str, Any]) -> None:
        super().__init__(0.0)
        self.entry, self.params = entry, params
        self.condition: Condition | None = None

    def start(self, ctx: Context) -> None:
        self.condition = self.entry.build(ctx, self.params)

    def holds(self, ctx: Context) -> bool:
        return self.condition is not None and self.condition.holds(ctx)

    def check(self, ctx: Context) -> bool:
        return self.condition is not None and self.condition.check(ctx)

    def reset(self) -> None:
        if self.condition is not None:
            self.condition.reset()

    def describe(self) -> str:
        if self.condition is not None:  # built: what it checks, the stored values read
            return self.condition.describe()
        values = ", ".join(f"{k}={_show(v)}" for k, v in self.params.items())
        return f"{self.entry.name}({values})"


def _show(value: Any) -> str:
    if isinstance(value, Ref):
        return value.written
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def robot_names(robot: str, tool: str | None) -> tuple[list[str], list[str]]:
    """Frames and joints of a robot (+ tool), for checking a file against them."""
    info = robot_info(robot, tool)
    return list(info.frames), list(info.joints)


def load_graph(
    path: str | Path | None = None,
    text: str | None = None,
    sets: Sequence[str] | None = None,
    include: Sequence[str | Path] = (),
) -> TaskGraph:
    """Read, check and build a task graph from a file (or a string); raises TaskGraphError.

    Args:
        path: the file (or ``text``, named ``path`` in messages if given).
        sets: ``key.path=value`` overrides (see :func:`apply_sets`).
        include: folders ``!include`` may read from besides the file's folder tree (and
            those of WBCF_INCLUDE_PATH).
    """
    if text is None and path is None:
        raise WbcfError("load_graph needs a path or a text")
    if text is not None:
        source = loads(text, str(path or "<string>"), include=include)
    else:
        source = load(path, include=include)  # type: ignore[arg-type]
    if sets:
        source.data = copy.deepcopy(source.data)
        apply_sets(source, sets)
    robot = None
    data = source.data if isinstance(source.data, dict) else {}
    name, tool = data.get("robot"), data.get("tool")
    if _model_given(name, "robot") and (tool is None or _model_given(tool, "tool")):
        known = _shipped(name, tool)
        try:
            robot = robot_info(name, tool) if known else robot_info.__wrapped__(name, tool)
        except (WbcfError, ValueError) as exc:  # a robot or tool file MuJoCo cannot read
            key = "robot" if tool is None or name not in models.available("robot") else "tool"
            raise TaskGraphError(
                [source.problem((key,), f"cannot load it: {str(exc)[:300]}")]
            ) from None
    return build(source, robot)


def _model_given(value: Any, kind: str) -> bool:
    """A model name, or an MJCF file that exists."""
    if not isinstance(value, str) or value.lstrip().startswith("<"):
        return False
    return value in models.available(kind) or (bool(Path(value).suffix) and is_file(value))


__all__ = ["RobotInfo", "apply_sets", "build", "load_graph", "robot_info", "robot_names"]
