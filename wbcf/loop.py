"""Closing the loop: a controller driving a plant, with every signal logged."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from wbcf.controller import Controller
from wbcf.errors import ConfigurationError
from wbcf.sim import MujocoPlant
from wbcf.solvers.command import Command

Array = npt.NDArray[np.float64]

#: Called before each tick with (tick index, time [s], controller); may change targets.
TickHook = Callable[[int, float, Controller], None]


@dataclass
class Log:
    """Every signal of a run, one row per control tick.

    Attributes:
        t: time [s]; q, v: joint state [rad, rad/s]; tau: commanded torques [N·m];
        tau_applied: torques the plant applied [N·m]; wrench: wrist wrench [N; N·m] (what the
        environment applies to the tool, its weight compensated, in the sensor frame, as the
        controller read it); errors: ‖task error‖ by task name, one entry per tick (NaN at
        the ticks the task was not in the stack, e.g. in another phase of a task graph); ok:
        whether the solver's status was ok; messages: the solver's message whenever it
        changed, with the tick.
    """

    joint_names: list[str]
    t: list[float] = field(default_factory=list)
    q: list[Array] = field(default_factory=list)
    v: list[Array] = field(default_factory=list)
    tau: list[Array] = field(default_factory=list)
    tau_applied: list[Array] = field(default_factory=list)
    wrench: list[Array] = field(default_factory=list)
    errors: dict[str, list[float]] = field(default_factory=dict)
    ok: list[bool] = field(default_factory=list)
    messages: list[tuple[int, str]] = field(default_factory=list)

    def append(
        self, t: float, q: Array, v: Array, command: Command, applied: Array, wrench: Array | None
    ) -> None:
        self.t.append(t)
        self.q.append(q)
        self.v.append(v)
        self.tau.append(command.tau)
        self.tau_applied.append(applied)
        if wrench is not None:
            self.wrench.append(wrench)
        tick = len(self.t) - 1
        for name, value in command.errors.items():
            values = self.errors.setdefault(name, [])
            values.extend([math.nan] * (tick - len(values)))
            values.append(value)
        for values in self.errors.values():
            if len(values) == tick:
                values.append(math.nan)
        self.ok.append(command.status.ok)
        if not self.messages or self.messages[-1][1] != command.status.message:
            self.messages.append((len(self.t) - 1, command.status.message))

    def arrays(self) -> dict[str, Array]:
        """The log as numpy arrays (``errors/<task>`` for each task)."""
        out: dict[str, Array] = {
            "t": np.asarray(self.t),
            "q": np.asarray(self.q),
            "v": np.asarray(self.v),
            "tau": np.asarray(self.tau),
            "tau_applied": np.asarray(self.tau_applied),
            "ok": np.asarray(self.ok),
        }
        if self.wrench:
            out["wrench"] = np.asarray(self.wrench)
        for name, values in self.errors.items():
            out[f"errors/{name}"] = np.asarray(values)
        return out

    def save(self, path: str | Path) -> Path:
        """Write the log as a ``.npz`` file (``numpy.load`` reads it)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, np.ndarray] = {
            "joint_names": np.asarray(self.joint_names),
            **self.arrays(),
        }
        np.savez_compressed(path, **arrays)  # type: ignore[arg-type]
        return path


def run(
    controller: Controller,
    plant: MujocoPlant,
    duration: float,
    on_tick: TickHook | None = None,
    progress: bool = False,
) -> Log:
    """Run the closed loop for ``duration`` seconds of simulated time.

    Each control period: read the plant's state, let ``on_tick`` move targets, compute the
    command, apply it for one period.

    Args:
        controller: computes the commands; its ``dt`` must equal the plant's control period.
        plant: the simulated robot.
        duration: simulated time [s].
        on_tick: optional hook ``(tick, t, controller)`` called before each command.
        progress: show a progress bar on stderr (tqdm).
    """
    if abs(controller.dt - plant.control_dt) > 1e-12:
        raise ConfigurationError(
            f"controller dt={controller.dt} s differs from the plant's control period "
            f"{plant.control_dt} s"
        )
    ticks = round(duration / plant.control_dt)
    log = Log(joint_names=list(plant.joint_names))
    has_wrench = plant.has_wrench_sensor
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=ticks, unit="tick", file=sys.stderr, desc="simulating")
    state = plant.state()
    for k in range(ticks):
        if on_tick is not None:
            on_tick(k, state.t, controller)
        wrench = plant.wrench(gravity_compensated=True) if has_wrench else None
        command = controller.step(state.q, state.v, wrench)
        before = state
        state = plant.step(command.tau)
        log.append(before.t, before.q, before.v, command, plant.tau_applied, wrench)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return log


def jsonable(value: Any) -> Any:
    """A value ``json`` can write: numpy arrays and scalars as Python lists and numbers,
    dictionaries (keys as texts), lists and tuples converted throughout."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


__all__ = ["Log", "TickHook", "jsonable", "run"]
