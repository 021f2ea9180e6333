"""The priority hierarchy: ordered levels of tasks and constraints."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from wbcf.checks import shown
from wbcf.constraints.constraint import Constraint, Inequalities, Locks, Potentials
from wbcf.errors import ConfigurationError, NotFoundError, ParameterTypeError
from wbcf.robot import Robot
from wbcf.tasks.task import Task, TaskTerms

Entry = Task | Constraint


class TaskNotFound(NotFoundError):
    kind = "task"


#: The container of one form (a constraint's terms as one solver reads them).
C = TypeVar("C", Inequalities, Locks, Potentials)


@dataclass(frozen=True, init=False)
class LevelTerms(Generic[C]):
    """The terms of one level for one tick: its tasks', and its constraints' in one form."""

    tasks: tuple[TaskTerms, ...]
    constraints: tuple[C, ...]

    def __init__(self, tasks: tuple[TaskTerms, ...], constraints: tuple[C, ...]) -> None:
        # a frozen dataclass's own __init__ sets each field by object.__setattr__; one update
        # of the instance's dict is the same, for less (every level, every tick)
        self.__dict__.update(tasks=tasks, constraints=constraints)


class Level:
    """One priority level: tasks combined by their weights, and constraints."""

    def __init__(self, entries: Sequence[Entry], name: str = "") -> None:
        self.entries = list(entries)
        place = f"level {name}" if name else "a level"
        if not self.entries:
            raise ConfigurationError(
                f"{place} is empty: a level holds at least one task or constraint"
            )
        for entry in self.entries:
            if not isinstance(entry, Task | Constraint):
                raise ParameterTypeError(
                    f"{place} holds tasks (wbcf.tasks) and constraints (wbcf.constraints), "
                    f"got {type(entry).__name__}: {shown(entry)}"
                )
        self.tasks = [e for e in self.entries if isinstance(e, Task)]
        self.constraints = [e for e in self.entries if isinstance(e, Constraint)]
        self.name = name

    def __iter__(self) -> Iterator[Entry]:
        return iter(self.entries)


def _entries(level: Any, number: int) -> list[Entry]:
    """The entries of one argument of Stack: a task or constraint, or a sequence of them."""
    if isinstance(level, Task | Constraint):
        return [level]
    if isinstance(level, str) or not isinstance(level, Sequence | tuple | list):
        raise ParameterTypeError(
            f"level {number} must be a task, a constraint or a sequence of them, got "
            f"{type(level).__name__}: {shown(level)}"
        )
    return list(level)


class Stack:
    """Ordered priority levels, highest first (Table 8.1: safety, operational, posture).

    Each argument is one level: a task or constraint, or a sequence of them. Tasks sharing a
    level are combined by their weights; every level is strictly above the next. A
    constraint's null-space locks are placed just above the tasks of its own level.

    Example::

        Stack([JointLimits(), TorqueLimits()], PoseTask("flange", target), PostureTask())
    """

    def __init__(self, *levels: Entry | Sequence[Entry]) -> None:
        if not levels:
            raise ConfigurationError("a stack needs at least one level")
        self.levels = [Level(_entries(lv, i), str(i)) for i, lv in enumerate(levels, 1)]
        names = [e.name for lv in self.levels for e in lv]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ConfigurationError(
                f"names in a stack must be unique; repeated: {duplicates} "
                "(pass name=... to tell them apart)"
            )
        self._robot: Robot | None = None
        self._dt: float | None = None
        #: each form's bound methods, per level (see :meth:`evaluate`)
        self._methods: dict[str, list[list[Callable[[Robot, float], Any]]]] = {}

    @property
    def tasks(self) -> list[Task]:
        return [t for lv in self.levels for t in lv.tasks]

    @property
    def constraints(self) -> list[Constraint]:
        return [c for lv in self.levels for c in lv.constraints]

    def __getitem__(self, name: str) -> Entry:
        """A task or constraint by name; raises TaskNotFound listing the names."""
        for level in self.levels:
            for entry in level:
                if entry.name == name:
                    return entry
        raise TaskNotFound(name, [e.name for lv in self.levels for e in lv], where="stack")

    def bind(self, robot: Robot, dt: float | None = None) -> None:
        """Resolve every frame and joint name against the robot (raises on unknown names) and
        give each task the controller's period ``dt`` [s] (``Task.bind(robot, dt)``; None:
        the tasks keep theirs)."""
        if self._robot is robot and (dt is None or dt == self._dt):
            return
        for level in self.levels:
            for entry in level:
                if isinstance(entry, Task):
                    entry.bind(robot, dt)
                else:
                    entry.bind(robot)
        constraints = self.constraints
        for constraint in constraints:
            constraint.bind_stack(constraints)
        self._robot = robot
        self._dt = dt if dt is not None else self._dt

    def evaluate(self, robot: Robot, dt: float, form: type[C]) -> list[LevelTerms[C]]:
        """Every level's terms at the robot's current state.

        Args:
            robot: the robot, updated for this tick.
            dt: control period [s].
            form: the container the solver reads of the constraints (Inequalities, Locks or
                Potentials); a constraint without that form raises a ConfigurationError.
        """
        self.bind(robot)
        methods = self._methods.get(form.method)
        if methods is None:
            methods = self._methods[form.method] = [
                [self._method(c, form.method) for c in level.constraints] for level in self.levels
            ]
        return [
            LevelTerms(
                tasks=tuple([t.compute(robot) for t in level.tasks]),
                constraints=tuple([m(robot, dt) for m in level_methods]),
            )
            for level, level_methods in zip(self.levels, methods, strict=True)
        ]

    @staticmethod
    def _method(constraint: Constraint, method: str) -> Callable[[Robot, float], Any]:
        """The constraint's method of a form; raises naming the forms it has."""
        found = getattr(constraint, method, None)
        if not callable(found):
            raise ConfigurationError(
                f"constraint {constraint.name!r} ({type(constraint).__name__}) has no "
                f"{method} form, which this solver reads; its forms: "
                + (", ".join(constraint.forms()) or "none")
            )
        return found  # type: ignore[no-any-return]

    def __repr__(self) -> str:
        lines = [f"Stack({len(self.levels)} levels, highest first)"]
        for i, level in enumerate(self.levels, 1):
            parts = [
                e.describe() + (f" w={e.weight}" if isinstance(e, Task) and e.weight != 1.0 else "")
                for e in level
            ]
            lines.append(f"  {i}. " + ", ".join(parts))
        return "\n".join(lines)


__all__ = ["Level", "LevelTerms", "Stack", "TaskNotFound"]
