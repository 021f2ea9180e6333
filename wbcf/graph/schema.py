"""Typed parameters of task-graph entries: units, defaults, ranges, and checking them.

Every task, constraint, condition and path type of a task-graph file is declared beside the
constructor it calls (:func:`declare`, in ``tasks/*.py``, ``constraints/*.py``,
``wbcf/graph/paths.py``, ``wbcf/graph/model.py``; the applications' in ``apps/*_types.py``) by
its parameters (:class:`Param`): the one source of the loader, ``wbcf list``, the tables of
docs/task-graphs.md and the ranges the constructors check. :func:`parse` checks a mapping from
the file against them and reports each problem with its location; :meth:`EntryType.build`
resolves the parsed values when the entry's phase starts and calls the constructor.

The values come out in SI units. A value may also be a reference ``"${name}"`` to a value
stored by an earlier phase (or a constant of the graph's ``values:``), resolved when its phase
starts; a reference may take the value's magnitude and scale and shift it (:class:`Ref`):
``"0.9 * |${push}|"``, ``"-${insert_depth} - 1 mm"``.
"""

from __future__ import annotations

import importlib
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wbcf import checks
from wbcf.errors import ConfigurationError
from wbcf.graph.source import Path_, Problem, Source, field_name, show
from wbcf.graph.units import MAX_QUANTITY_CHARS, NUMBER, SI, UnitError, describe, to_si

REQUIRED = object()
#: [number *] or [-], then ${name} or |${name}|, then [* number], then [+|- quantity]
_REF = re.compile(
    rf"^\s*(?:(?P<pre>{NUMBER})\s*\*\s*|(?P<minus>-)\s*)?"
    r"(?P<bar>\|?)\$\{(?P<name>[A-Za-z_][A-Za-z0-9_]*)\}(?P=bar)"
    rf"(?:\s*\*\s*(?P<post>{NUMBER}))?"
    r"(?:\s*(?P<sign>[-+])\s*(?P<shift>[^-+\s](?:.*\S)?))?\s*$"
)
#: Longer texts are not read as references (the shift is a quantity, MAX_QUANTITY_CHARS).
MAX_REF_CHARS = MAX_QUANTITY_CHARS + 64
#: The kinds of parameter a reference may give.
_REF_KINDS = ("quantity", "vector", "direction")
_REF_FORMS = '"${name}", "|${name}|" (its magnitude), "0.9 * |${push}|", "-${depth} - 1 mm"'


@dataclass(frozen=True)
class Ref:
    """A reference to a stored value, ``${name}``, resolved when its phase starts.

    It may read the value's magnitude (``|${name}|``: the norm of a vector, the absolute value
    of a number), scale it by a number and shift it by a quantity of the parameter's dimension:
    ``scale · value + shift``, written ``"0.9 * |${push}|"`` or ``"-${insert_depth} - 1 mm"``.
    What it reads (:meth:`value`) is what is checked against the parameter it gives: every
    value it can take by the loader, the one it takes by :meth:`read` when its phase starts.

    Attributes:
        name: the value's name.
        path: where the reference was written.
        param: the parameter it gives (the loader checks every value it can take against it,
            and :func:`checked` the one it takes when its phase starts).
        item: whether it gives one item (or a run of items) of a vector, not the whole of it.
        scale, shift: it reads ``scale · value + shift`` (shift in SI units).
        magnitude: it reads the value's magnitude first.
        text: the reference as written, for messages and descriptions.
    """

    name: str
    path: Path_ = ()
    param: Param | None = None
    item: bool = False
    scale: float = 1.0
    shift: float = 0.0
    magnitude: bool = False
    text: str = ""

    @property
    def plain(self) -> bool:
        """It reads the value as stored (no magnitude, scale or shift)."""
        return self.scale == 1.0 and self.shift == 0.0 and not self.magnitude

    @property
    def number(self) -> bool:
        """It gives one number: the whole of a quantity parameter."""
        return self.param is not None and self.param.kind == "quantity" and not self.item

    @property
    def written(self) -> str:
        return self.text or f"${{{self.name}}}"

    def value(self, stored: Any) -> Any:
        """What the reference reads of the value stored under its name, unchecked: the value
        itself (a plain reference), or ``scale · value + shift`` (of its magnitude); one float
        where it gives one number and reads one."""
        if self.plain and not self.number:
            return stored
        x = np.asarray(stored, dtype=float)
        if self.magnitude:
            x = np.asarray(np.linalg.norm(x))
        x = self.scale * x + self.shift
        if self.number and x.size == 1:
            return float(x.reshape(-1)[0])
        return x

    def read(self, stored: Any) -> Any:
        """What the reference reads of a value stored during the run, when its phase starts,
        checked against its parameter (:func:`checked`); raises ConfigurationError."""
        return checked(
            self.param,
            self.value(stored),
            f"{self.written} at {field_name(self.path)}",
            one=self.number,
        )


@dataclass(frozen=True)
class Param:
    """One parameter of a task-graph entry.

    Attributes:
        name: the key in the file.
        kind: "quantity" (a number with a dimension), "vector" (``size`` numbers of a
            dimension), "direction" (a unit 3-vector, normalized when within UNIT_TOLERANCE
            of norm 1), "text", "names" (a list of texts), "bool", "int", "list", "mapping",
            or "target" (a pose target, see :func:`parse_target`).
        dimension: for quantities and vectors: "length", "angle", "force", "time", ...
        default: the value when absent (REQUIRED: must be given).
        low, high: inclusive range in SI units (of each item, for a vector).
        size: number of entries of a vector.
        choices: allowed texts (for "text" and "names").
        doc: one line for ``wbcf list``.
        bounds: the range as the Python constructor checks it (a :class:`wbcf.checks.Range`,
            shared with the constructor), which sets ``low``, ``high`` and ``low_open``.
        low_open: the low bound itself is out of range.
        argument: whether the constructor takes it (a path's ``resume``, a task's ``path``
            are read by the loader).
    """

    name: str
    kind: str = "quantity"
    dimension: str = "none"
    default: Any = REQUIRED
    low: float | None = None
    high: float | None = None
    size: int | None = None
    choices: tuple[str, ...] | None = None
    doc: str = ""
    bounds: checks.Range | None = None
    low_open: bool = False
    argument: bool = True

    def __post_init__(self) -> None:
        if self.bounds is not None:
            object.__setattr__(self, "low", self.bounds.low)
            object.__setattr__(self, "high", self.bounds.high)
            object.__setattr__(self, "low_open", self.bounds.low_open)

    @property
    def range(self) -> checks.Range:
        """The parameter's range as :mod:`wbcf.checks` states it (with its SI unit)."""
        if self.bounds is not None:
            return self.bounds
        unit = SI.get(self.dimension, "").replace("^2", "²")
        return checks.Range(self.low, self.high, unit, low_open=self.low_open)

    def check(self, owner: str, value: Any) -> float:
        """A number given to the Python constructor, checked as a file's is (its range);
        ``owner`` names the object in messages (raises a WbcfError)."""
        return checks.number(f"{owner} {self.name}", value, self.range)

    def check_optional(self, owner: str, value: Any) -> float | None:
        """None, or a number checked as by :meth:`check`."""
        return checks.optional_number(f"{owner} {self.name}", value, self.range)

    def describe(self) -> str:
        what = {
            "quantity": describe(self.dimension),
            "vector": f"{self.size or 'n'}-vector of {describe(self.dimension)}",
            "direction": "unit 3-vector",
        }.get(self.kind, self.kind)
        rng = ""
        if self.low is not None or self.high is not None:
            low = "-inf" if self.low is None else self.low
            high = "inf" if self.high is None else self.high
            rng = f" in {'(' if self.low_open else '['}{low}, {high}]"
        default = "" if self.default is REQUIRED else f" = {self.default!r}"
        choices = f" one of {list(self.choices)}" if self.choices else ""
        return f"{self.name}: {what}{rng}{choices}{default}"


#: Where a problem of an entry is (a parameter's name, or "" for the entry) and what it is.
Finding = tuple[str, str]
#: An entry of a phase's stack as the loader holds it: its type, parameters, given name.
Entry = tuple["EntryType", dict[str, Any], "str | None"]


@dataclass(frozen=True)
class EntryType:
    """A type of task-graph entry (task, constraint, condition, path, scene or metrics): its
    parameters and the constructor it calls.

    Attributes:
        name: the ``type:`` of the file's entry.
        kind: "task", "constraint", "condition", "path", "scene" or "metrics".
        params: its parameters; those with ``argument`` are the constructor's keywords.
        target: the class or function it calls, or ``"module:name"`` (imported when first
            built: an application's builders bring the simulation).
        doc: one line for ``wbcf list``.
        context: hook, arguments only the phase knows when it starts (the robot's
            configuration, a collision world, another entry of the stack): a function of the
            Context and the resolved arguments, returning the arguments to replace or add.
        check: hook, what the loader checks before the run against the entries above it
            in its phase (a plane task a plane_alignment names): a function of the parsed
            parameters and those entries, returning findings (parameter, message).
        naming: the name an unnamed entry runs under (its constructor's default): a format of
            its parameters (``"point:{frame}"``; default ``"{type}:{frame}"`` for a task with a
            frame, else ``"{type}"``), or a function of the parameters and the frames of the
            entries above it by name.
    """

    name: str
    kind: str
    params: tuple[Param, ...]
    target: Callable[..., Any] | str
    doc: str = ""
    context: Callable[[Any, dict[str, Any]], dict[str, Any]] | None = None
    check: Callable[[dict[str, Any], Sequence[Entry]], list[Finding]] | None = None
    naming: str | Callable[[dict[str, Any], dict[str, Any]], str] = ""

    def param(self, name: str) -> Param:
        return next(p for p in self.params if p.name == name)

    @property
    def constructor(self) -> Callable[..., Any]:
        """The class or function the entry calls (imported now if given by name)."""
        if isinstance(self.target, str):
            module, _, name = self.target.partition(":")
            return getattr(importlib.import_module(module), name)  # type: ignore[no-any-return]
        return self.target

    def check_numbers(self, obj: Any, owner: str | None = None) -> None:
        """Check (and set as floats) an object's numbers that this entry declares, as a file's
        are: the Python constructor of a path or condition calls it, so that both refuse the
        same values. ``owner`` names the object in messages (default: the entry's name)."""
        owner = owner or self.name
        for param in self.params:
            if not param.argument or param.kind not in ("quantity", "int"):
                continue
            value = getattr(obj, param.name)
            if param.kind == "int":
                bounds = checks.Range(param.low, param.high)
                checks.integer(f"{owner} {param.name}", value, bounds)
            elif value is not None or param.default is not None:
                setattr(obj, param.name, param.check(owner, value))

    def default_name(self, params: dict[str, Any], frames: dict[str, Any]) -> str:
        """The name an unnamed entry runs under; ``frames``: those of the entries above it."""
        if callable(self.naming):
            return self.naming(params, frames)
        naming = self.naming or (
            "{type}:{frame}" if self.kind == "task" and "frame" in params else "{type}"
        )
        return naming.format_map(_Given({**params, "type": self.name}))

    def build(self, ctx: Any, params: dict[str, Any], name: str | None = None) -> Any:
        """The entry's object: each parameter resolved (``${name}`` read from ``ctx``, a
        Context or a mapping of values; a target placed at the frame's pose when the phase
        starts), the :attr:`context` hook's arguments added, the constructor called; a task
        with a ``path`` follows it."""
        kwargs: dict[str, Any] = {}
        for param in self.params:
            if not param.argument or param.name not in params:
                continue
            value = params[param.name]
            if param.kind == "target":
                value = target_pose(value, params["frame"], ctx)
            elif param.kind in _REF_KINDS:
                value = resolve(value, ctx)
                if param.kind != "quantity" and value is not None:
                    value = np.atleast_1d(np.asarray(value, dtype=float))
            kwargs[param.name] = value
        if self.context is not None:
            kwargs.update(self.context(ctx, kwargs))
        if name is not None:
            kwargs["name"] = name
        item = self.constructor(**kwargs)
        path = params.get("path")
        if path is not None:
            ctx.follow(item, path.build(ctx), resume=bool(path.params.get("resume")))
        return item


class _Given(dict[str, Any]):
    """Parameters for a name's format: one missing (a problem already) reads None."""

    def __missing__(self, key: str) -> None:
        return None


@dataclass(frozen=True)
class PathSpec:
    """A path of a task-graph file, built anew each time its phase starts."""

    entry: EntryType
    params: dict[str, Any]

    def build(self, ctx: Any) -> Any:
        return self.entry.build(ctx, self.params)


#: The entry types declared so far (by :func:`declare`), in the order their modules load.
DECLARED: list[EntryType] = []


def declare(
    kind: str, name: str, target: Callable[..., Any] | str, doc: str, *params: Param, **hooks: Any
) -> EntryType:
    """Declare a task-graph entry type beside the constructor it calls: its kind and name,
    the constructor, a line of doc, its parameters and hooks (see :class:`EntryType`)."""
    entry = EntryType(name, kind, params, target, doc, **hooks)
    DECLARED.append(entry)
    return entry


@dataclass
class Registry:
    """The entry types known to task-graph files, by kind and name."""

    types: dict[str, dict[str, EntryType]] = field(default_factory=dict)

    def add(self, entry: EntryType) -> EntryType:
        self.types.setdefault(entry.kind, {})[entry.name] = entry
        return entry

    def names(self, kind: str) -> list[str]:
        return sorted(self.types.get(kind, {}))

    def get(self, kind: str, name: str) -> EntryType | None:
        return self.types.get(kind, {}).get(name)

    def entries(self) -> list[EntryType]:
        """Every entry type, by kind then name."""
        return [e for kind in self.types for e in sorted(self.types[kind].values(), key=_name)]


def _name(entry: EntryType) -> str:
    return entry.name


def _range(low: float | None, high: float | None, low_open: bool = False) -> str:
    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{low:g}, {high:g}]"
    return f"{'>' if low_open else '≥'} {low:g}" if low is not None else f"≤ {high:g}"


def _ref(
    value: Any, path: Path_, param: Param, item: bool = False, strict: bool = True
) -> Ref | None:
    """The reference a value is (see :class:`Ref`), or None for a value that is none.

    Raises:
        UnitError: (``strict``) a text with ``${`` that is not a reference, or a shift of
            another dimension than the parameter's.
    """
    if not isinstance(value, str) or "${" not in value:
        return None
    match = _REF.match(value) if len(value) <= MAX_REF_CHARS else None
    if not strict:
        return None if match is None else Ref(match.group("name"), path, param, item)
    if not match:
        longer = f"; at most {MAX_REF_CHARS} characters" if len(value) > MAX_REF_CHARS else ""
        raise UnitError(
            f"cannot read {show(value)} as a reference; references: {_REF_FORMS}{longer}"
        )
    pre, post, shift = match.group("pre", "post", "shift")
    scale = (float(pre) if pre else 1.0) * (float(post) if post else 1.0)
    if match.group("minus"):
        scale = -scale
    offset = 0.0
    if shift is not None:
        offset = to_si(shift, param.dimension) * (-1.0 if match.group("sign") == "-" else 1.0)
    if not (math.isfinite(scale) and math.isfinite(offset)):
        raise UnitError(f"{show(value)}: its scale and shift must be finite")
    return Ref(
        match.group("name"),
        path,
        param,
        item,
        scale=scale,
        shift=offset,
        magnitude=bool(match.group("bar")),
        text=value.strip(),
    )


#: A unit vector's norm may be off 1 by this much (it is normalized); more is an error.
UNIT_TOLERANCE = 1e-3


def unit_vector(value: Any) -> np.ndarray:
    """A 3-vector of norm 1 within UNIT_TOLERANCE, normalized; raises UnitError."""
    if not isinstance(value, list | tuple | np.ndarray) or len(value) != 3:
        raise UnitError(f"expected a unit vector of 3 numbers, got {show(value)}")
    vector = np.array([to_si(v, "none") for v in value])
    norm = float(np.linalg.norm(vector))
    if not abs(norm - 1.0) <= UNIT_TOLERANCE:
        raise UnitError(
            f"{show(value)} is not a unit vector: its norm is {norm:.6g} (1 within "
            f"{UNIT_TOLERANCE:g} is normalized)"
        )
    return vector / norm


def out_of_range(param: Param, number: float, written: Any = None) -> str | None:
    """Why a number (``written`` so in the file) is out of a parameter's range, or None."""
    low = param.low
    if (low is not None and (number < low or (param.low_open and number == low))) or (
        param.high is not None and number > param.high
    ):
        shown = show(written) if written is not None else f"{number:g}"
        return (
            f"{shown} is out of range: expected a {describe(param.dimension)} "
            f"{_range(low, param.high, param.low_open)}"
        )
    return None


def checked(param: Param | None, value: Any, what: str, one: bool = False) -> Any:
    """A referenced value, when its phase starts, checked against the parameter it gives
    (range, unit norm; ``one``: it gives the whole of a quantity, one number, returned as a
    float); raises ConfigurationError naming ``what``."""
    if param is None:
        return value
    try:
        if param.kind == "direction":
            return unit_vector(list(np.atleast_1d(value)))
        numbers = np.atleast_1d(np.asarray(value, dtype=float)).reshape(-1)
        if one and numbers.size != 1:
            raise UnitError(
                f"a {numbers.size}-vector where {param.name} is one {describe(param.dimension)} "
                "(|${...}| reads a vector's magnitude)"
            )
        for number in numbers:
            why = out_of_range(param, float(number))
            if why is not None:
                raise UnitError(why)
    except (UnitError, ValueError, TypeError) as exc:
        raise ConfigurationError(f"{what} = {show(value)}: {exc}") from None
    return float(numbers[0]) if one else value


def parse_value(
    param: Param, value: Any, path: Path_, source: Source, problems: list[Problem]
) -> Any:
    """The SI value of one parameter, or None after recording a problem."""
    kind = param.kind
    try:
        ref = _ref(value, path, param, strict=kind in _REF_KINDS)
        if ref is not None:
            if kind not in _REF_KINDS:
                hint = " (a stored position goes in {position: ...})" if kind == "target" else ""
                problems.append(
                    source.problem(path, f"{param.name} cannot refer to a stored value{hint}")
                )
                return None
            return ref
        if kind == "quantity":
            number = to_si(value, param.dimension)
            why = out_of_range(param, number, value)
            if why is not None:
                problems.append(source.problem(path, why))
                return None
            return number
        if kind == "direction":
            return unit_vector(value)
        if kind == "vector":
            has_ref = isinstance(value, list) and any(_ref(v, path, param) for v in value)
            if not isinstance(value, list) or (
                param.size is not None and len(value) != param.size and not has_ref
            ):
                size = f"{param.size} " if param.size else ""
                problems.append(
                    source.problem(
                        path,
                        f"expected a list of {size}{describe(param.dimension)} values, "
                        f"got {show(value)}",
                    )
                )
                return None
            items: list[Ref | float] = []
            for i, item in enumerate(value):
                item_ref = _ref(item, (*path, i), param, item=True)
                if item_ref is not None:
                    items.append(item_ref)
                    continue
                number = to_si(item, param.dimension)
                why = out_of_range(param, number, item)
                if why is not None:
                    problems.append(source.problem(path, f"item {i}: {why}"))
                    return None
                items.append(number)
            return (
                items if any(isinstance(i, Ref) for i in items) else np.asarray(items, dtype=float)
            )
        if kind == "text":
            if not isinstance(value, str):
                problems.append(source.problem(path, f"expected a text, got {show(value)}"))
                return None
            if param.choices and value not in param.choices:
                problems.append(
                    source.problem(path, f"{show(value)} is not one of {list(param.choices)}")
                )
                return None
            return value
        if kind == "names":
            items = value if isinstance(value, list) else [value]
            bad = [
                v
                for v in items
                if not isinstance(v, str) or (param.choices and v not in param.choices)
            ]
            if bad:
                valid = f"; valid: {list(param.choices)}" if param.choices else ""
                problems.append(source.problem(path, f"unexpected {show(bad)}{valid}"))
                return None
            return list(items)
        if kind == "bool":
            if not isinstance(value, bool):
                problems.append(source.problem(path, f"expected true or false, got {show(value)}"))
                return None
            return value
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                problems.append(source.problem(path, f"expected a whole number, got {show(value)}"))
                return None
            if (param.low is not None and value < param.low) or (
                param.high is not None and value > param.high
            ):
                problems.append(
                    source.problem(
                        path, f"{show(value)} is out of range [{param.low}, {param.high}]"
                    )
                )
                return None
            return value
        if kind == "target":
            return parse_target(value, path, source, problems)
        if kind == "list":
            if not isinstance(value, list):
                problems.append(source.problem(path, f"expected a list, got {show(value)}"))
                return None
            return value
        if kind == "mapping":
            if not isinstance(value, dict):
                problems.append(source.problem(path, f"expected a mapping, got {show(value)}"))
                return None
            return value
    except UnitError as exc:
        problems.append(source.problem(path, str(exc)))
        return None
    raise AssertionError(f"unknown parameter kind {kind!r}")


def parse(
    entry: EntryType,
    mapping: dict[str, Any],
    path: Path_,
    source: Source,
    problems: list[Problem],
    skip: Sequence[str] = ("type", "name"),
) -> dict[str, Any]:
    """Check a mapping against an entry type; the parsed values by name (SI units)."""
    known = {p.name for p in entry.params}
    out: dict[str, Any] = {}
    for key in mapping:
        if key in skip:
            continue
        if (
            key.endswith("_deg")
            and key[:-4] in known
            and entry.param(key[:-4]).dimension == "angle"
        ):
            continue
        if key not in known:
            problems.append(
                source.problem(
                    (*path, key),
                    f"unknown parameter of {entry.kind} {entry.name!r}; "
                    f"its parameters are: {sorted(known)}",
                )
            )
    for param in entry.params:
        key = param.name
        degrees = f"{key}_deg"
        if degrees in mapping and param.dimension == "angle":
            if key in mapping:
                problems.append(
                    source.problem((*path, degrees), f"give {key} or {degrees}, not both")
                )
                continue
            raw = mapping[degrees]
            if isinstance(raw, list):
                raw = [f"deg({x})" if isinstance(x, int | float) else x for x in raw]
            elif isinstance(raw, int | float):
                raw = f"deg({raw})"
            out[key] = parse_value(param, raw, (*path, degrees), source, problems)
        elif key in mapping:
            out[key] = parse_value(param, mapping[key], (*path, key), source, problems)
        elif param.default is REQUIRED:
            problems.append(
                source.problem(
                    path,
                    f"missing parameter {key!r} of {entry.kind} {entry.name!r} "
                    f"({param.describe()})",
                )
            )
        elif param.kind == "target":
            out[key] = TargetSpec()  # the default target: where the frame is at phase start
        else:
            out[key] = param.default
    return out


@dataclass(frozen=True)
class TargetSpec:
    """A pose target: where the frame is at phase start, moved by an offset, or absolute.

    Attributes:
        position: absolute position in the world frame [m], or a Ref, or None (phase start).
        rpy: absolute roll-pitch-yaw [rad] (R = Rz Ry Rx), or None (the rotation at phase start).
        offset: displacement in the world frame added to the position [m].
    """

    position: Any = None
    rpy: Any = None
    offset: Any = None


#: A target's position: 3 values, or a stored x, y (the start height kept).
TARGET_POSITION = Param("position", "vector", "length", default=None, size=3)
_TARGET_PARAMS = (
    TARGET_POSITION,
    Param("rpy", "vector", "angle", default=None, size=3),
    Param("offset", "vector", "length", default=None, size=3),
)
_TARGET_ENTRY = EntryType("target", "target", _TARGET_PARAMS, dict)


def parse_target(
    value: Any, path: Path_, source: Source, problems: list[Problem]
) -> TargetSpec | None:
    """``here`` (the frame's pose when the phase starts), or a mapping with ``position``,
    ``rpy`` (or ``rpy_deg``) and ``offset``."""
    if value == "here" or value is None:
        return TargetSpec()
    if not isinstance(value, dict):
        problems.append(
            source.problem(
                path, f"a target is 'here' or a mapping with position/rpy/offset, got {value!r}"
            )
        )
        return None
    parsed = parse(_TARGET_ENTRY, value, path, source, problems, skip=())
    return TargetSpec(**parsed)


def resolve(value: Any, ctx: Any) -> Any:
    """A value with every ``${name}`` replaced by what it reads of the stored value (of
    ``ctx.store``, or of a mapping of values), checked against the parameter it gives (its
    range; one number for a quantity; a unit vector's norm)."""
    store = ctx if isinstance(ctx, dict) else ctx.store
    if isinstance(value, Ref):
        if value.name not in store:
            raise ConfigurationError(
                f"${{{value.name}}} has not been stored yet; stored: {sorted(store)}"
            )
        return value.read(store[value.name])
    if isinstance(value, list):
        items = [resolve(v, store) for v in value]
        return np.concatenate([np.atleast_1d(np.asarray(i, dtype=float)) for i in items])
    if isinstance(value, TargetSpec):
        return TargetSpec(
            resolve(value.position, store),
            resolve(value.rpy, store),
            resolve(value.offset, store),
        )
    return value


def target_pose(spec: TargetSpec, frame: str, ctx: Any) -> Any:
    """The world placement (pin.SE3) a TargetSpec means for a frame, at the start of its
    phase (``ctx``: the phase's Context)."""
    import pinocchio as pin  # only when a phase starts: validating a file needs none

    spec = resolve(spec, ctx)
    start = ctx.pose(frame)
    position = (
        start.translation.copy()
        if spec.position is None
        else np.asarray(spec.position, dtype=float)
    )
    if position.shape == (2,):  # a stored xy keeps the start height
        position = np.array([position[0], position[1], start.translation[2]])
    if position.shape != (3,):
        raise ConfigurationError(
            f"target position of {frame!r}: expected x, y, z (or a stored x, y), "
            f"got {position.tolist()}"
        )
    rotation = (
        start.rotation.copy()
        if spec.rpy is None
        else pin.rpy.rpyToMatrix(*np.asarray(spec.rpy, dtype=float))
    )
    if spec.offset is not None:
        position = position + np.asarray(spec.offset, dtype=float)
    return pin.SE3(rotation, position)


__all__ = [
    "DECLARED",
    "REQUIRED",
    "TARGET_POSITION",
    "UNIT_TOLERANCE",
    "EntryType",
    "Param",
    "PathSpec",
    "Ref",
    "Registry",
    "TargetSpec",
    "checked",
    "declare",
    "out_of_range",
    "parse",
    "parse_target",
    "parse_value",
    "resolve",
    "target_pose",
    "unit_vector",
]
