"""Pictures of a run: task errors, joint positions against their limits, torques, tool path."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless: files only

import matplotlib.pyplot as plt
import numpy as np

from wbcf.loop import Log
from wbcf.outputs import atomic
from wbcf.robot import Robot


def _equal_axes(ax: object, p: np.ndarray) -> None:
    """Same scale on x, y and z (a cube around the points, at least 2 cm wide)."""
    center = (p.max(axis=0) + p.min(axis=0)) / 2
    half = max(float(np.max(p.max(axis=0) - p.min(axis=0))) / 2, 0.01) * 1.1
    ax.set_xlim(center[0] - half, center[0] + half)  # type: ignore[attr-defined]
    ax.set_ylim(center[1] - half, center[1] + half)  # type: ignore[attr-defined]
    ax.set_zlim(center[2] - half, center[2] + half)  # type: ignore[attr-defined]
    ax.set_box_aspect((1, 1, 1))  # type: ignore[attr-defined]


def _save(fig: Any, path: str | Path) -> Path:
    """Write the figure atomically (a temporary file moved into place) and close it."""
    try:
        with atomic(path) as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
    return Path(path)


def plot_run(
    log: Log, robot: Robot, path: str | Path, frame: str = "flange", title: str = ""
) -> Path:
    """Write a PNG summary of a run.

    Panels: ‖error‖ of every task (log scale) against time; each joint's position as a fraction
    of its range (0 and 1 are the limits); each joint's torque as a fraction of its limit; the
    path of ``frame`` in the world frame (3-D).
    """
    data = log.arrays()
    t, q, tau = data["t"], data["q"], data["tau"]
    limits = robot.limits
    fig = plt.figure(figsize=(13, 8.5), constrained_layout=True)
    grid = fig.add_gridspec(3, 2, width_ratios=(1.5, 1.0))
    ax_err = fig.add_subplot(grid[0, 0])
    for name, values in log.errors.items():
        ax_err.semilogy(t, np.maximum(values, 1e-9), label=name)
    ax_err.set_ylabel("‖task error‖ [m, rad]")
    ax_err.legend(fontsize=8, loc="upper right")
    ax_err.grid(True, which="both", alpha=0.3)
    ax_q = fig.add_subplot(grid[1, 0], sharex=ax_err)
    span = np.where(
        np.isfinite(limits.q_max - limits.q_min), limits.q_max - limits.q_min, 2 * np.pi
    )
    low = np.where(np.isfinite(limits.q_min), limits.q_min, -np.pi)
    for j, name in enumerate(log.joint_names):
        ax_q.plot(t, (q[:, j] - low[j]) / span[j], label=name)
    ax_q.axhline(0.0, color="k", lw=1)
    ax_q.axhline(1.0, color="k", lw=1)
    ax_q.set_ylim(-0.05, 1.05)
    ax_q.set_ylabel("q within its range")
    ax_q.legend(fontsize=8, ncol=4, loc="lower right")
    ax_t = fig.add_subplot(grid[2, 0], sharex=ax_err)
    for j, name in enumerate(log.joint_names):
        ax_t.plot(t, tau[:, j] / limits.tau_max[j], label=name)
    ax_t.axhline(1.0, color="k", lw=1)
    ax_t.axhline(-1.0, color="k", lw=1)
    ax_t.set_ylabel("τ / τ_max")
    ax_t.set_xlabel("time [s]")
    ax_path = fig.add_subplot(grid[:, 1], projection="3d")
    positions = []
    for qk in q[:: max(1, len(q) // 400)]:
        robot.update(qk, np.zeros(robot.nv))
        positions.append(robot.position(frame))
    p = np.asarray(positions)
    ax_path.plot(p[:, 0], p[:, 1], p[:, 2], lw=2)
    ax_path.scatter(*p[0], color="g", label="start")
    ax_path.scatter(*p[-1], color="r", label="end")
    _equal_axes(ax_path, p)
    ax_path.set_xlabel("x [m]")
    ax_path.set_ylabel("y [m]")
    ax_path.set_zlabel("z [m]")
    ax_path.set_title(f"path of {frame!r} (world frame)")
    ax_path.legend()
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_graph_run(result: object, robot: Robot, path: str | Path, frame: str) -> Path:
    """PNG of a task-graph run: the applied force against time with the phases marked, the
    task errors, and the path of ``frame`` in 3-D coloured by phase."""
    from wbcf.graph.runner import RunResult

    assert isinstance(result, RunResult)
    if result.vision:
        return plot_visual_run(result, path)
    log = result.log
    t = np.asarray(log.t)
    q = np.asarray(log.q)
    phases = np.asarray(result.phase_index)
    fig = plt.figure(figsize=(13, 8.5), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.5, 1.0))
    ax_f = fig.add_subplot(grid[0, 0])
    colors = plt.get_cmap("tab10")
    if log.wrench:
        applied = []
        for qk, wk in zip(log.q, log.wrench, strict=True):
            robot.update(qk, np.zeros(robot.nv))
            applied.append(-(robot.rotation(robot.sensor_frame) @ np.asarray(wk)[:3]))
        force = np.asarray(applied)
        push = -force[:, 2]
        ax_f.plot(t, push, color="k", lw=0.6, label="pushing down (−z) [N]")
        if len(t) > 1:
            window = max(1, round(0.05 / (t[1] - t[0])))
            if len(t) > window:
                mean = np.convolve(push, np.ones(window) / window, mode="same")
                ax_f.plot(t, mean, color="tab:red", lw=1.2, label="pushing down, 50 ms mean [N]")
        ax_f.plot(
            t, np.linalg.norm(force[:, :2], axis=1), color="0.5", lw=1, label="sideways |xy| [N]"
        )
    names = list(dict.fromkeys(v.name for v in result.visits))  # one colour per phase
    span = max(t[-1] - t[0], 1e-9) if len(t) else 1.0
    labelled_at = -np.inf
    for visit in result.visits:
        ax_f.axvspan(visit.start, visit.end, color=colors(names.index(visit.name) % 10), alpha=0.12)
        middle = (visit.start + visit.end) / 2
        if middle - labelled_at < 0.06 * span:  # too close to the last label: one row higher
            row = 1
        else:
            row, labelled_at = 0, middle
        ax_f.text(
            middle,
            1.0 + 0.045 * row,
            visit.name,
            transform=ax_f.get_xaxis_transform(),
            ha="center",
            va="bottom",
            fontsize=8,
        )
    ax_f.set_ylabel("force applied by the tool [N]")
    ax_f.legend(fontsize=8, loc="upper left")
    ax_f.grid(True, alpha=0.3)
    ax_e = fig.add_subplot(grid[1, 0], sharex=ax_f)
    for name, values in log.errors.items():
        ax_e.semilogy(t[: len(values)], np.maximum(values, 1e-9), label=name)  # NaN: not in stack
    ax_e.set_ylabel("‖task error‖ [m, rad]")
    ax_e.set_xlabel("time [s]")
    ax_e.legend(fontsize=8)
    ax_e.grid(True, which="both", alpha=0.3)
    ax_p = fig.add_subplot(grid[:, 1], projection="3d")
    step = max(1, len(q) // 600)
    points, owner = [], []
    for k in range(0, len(q), step):
        robot.update(q[k], np.zeros(robot.nv))
        points.append(robot.position(frame))
        owner.append(phases[k] if k < len(phases) else phases[-1])
    p = np.asarray(points)
    owner_arr = np.asarray(owner)
    labelled: set[str] = set()
    for i, visit in enumerate(result.visits):
        mask = owner_arr == i
        if mask.any():
            ax_p.plot(
                p[mask, 0],
                p[mask, 1],
                p[mask, 2],
                color=colors(names.index(visit.name) % 10),
                lw=2,
                label=None if visit.name in labelled else visit.name,
            )
            labelled.add(visit.name)
    if len(p):
        _equal_axes(ax_p, p)
    ax_p.set_title(f"path of {frame!r} (world frame) — outcome: {result.outcome}")
    ax_p.set_xlabel("x [m]")
    ax_p.set_ylabel("y [m]")
    ax_p.set_zlabel("z [m]")
    ax_p.legend(fontsize=8, loc="upper left")
    return _save(fig, path)


def _phase_bands(ax: Any, result: Any) -> None:
    """Each phase's visit as a shaded band, its name above."""
    colors = plt.get_cmap("tab10")
    names = list(dict.fromkeys(v.name for v in result.visits))
    for visit in result.visits:
        ax.axvspan(visit.start, visit.end, color=colors(names.index(visit.name) % 10), alpha=0.1)
        ax.text(
            (visit.start + visit.end) / 2,
            1.0,
            visit.name,
            transform=ax.get_xaxis_transform(),
            ha="center",
            va="bottom",
            fontsize=8,
        )


def plot_visual_run(result: Any, path: str | Path) -> Path:
    """PNG of a task-graph run with cameras (``result.vision``), one column per visual task:
    the position error [mm] and the rotation error [°] of the task's marker, each as the rig
    measures it (the 6-D visual error) and as it truly is (the Cartesian error), on log
    scales, and the visibility (marker seen, target seen, holding, rig moved) against time,
    the phases marked. (The errors' components, in the left camera's and the world's axes,
    are in ``result.vision``: noise flipping their signs hides what a reader looks for.)"""
    t = np.asarray(result.log.t)
    vision = result.vision
    tasks = sorted({key.split("/", 1)[0] for key in vision})
    fig, axes = plt.subplots(
        3, len(tasks), figsize=(13, 9), sharex=True, squeeze=False, constrained_layout=True
    )
    for column, task in enumerate(tasks):
        ax_p, ax_r, ax_s = axes[:, column]
        for key, label, style in (
            ("visual_error", "measured (visual error)", "-"),
            ("cartesian_error", "true (Cartesian error)", "--"),
        ):
            error = np.asarray(vision[f"{task}/{key}"])
            n = min(len(t), len(error))
            position = 1e3 * np.linalg.norm(error[:n, :3], axis=1)
            rotation = np.degrees(np.linalg.norm(error[:n, 3:6], axis=1))
            ax_p.plot(t[:n], position, lw=1, ls=style, label=label)
            ax_r.plot(t[:n], rotation, lw=1, ls=style, label=label)
        for ax, name in ((ax_p, "position error [mm]"), (ax_r, "rotation error [°]")):
            ax.set_ylabel(name)
            ax.set_yscale("log")
            ax.grid(True, which="both", alpha=0.3)
            _phase_bands(ax, result)
        ax_p.legend(fontsize=8, loc="upper right")
        ax_p.set_title(task, pad=14)
        for offset, key in enumerate(("marker_seen", "target_seen", "holding", "rig_stale")):
            values = vision.get(f"{task}/{key}")
            if values is None:
                continue
            n = min(len(t), len(values))
            ax_s.step(t[:n], values[:n] * 0.8 + 1.1 * offset, where="post", label=key)
        ax_s.set_yticks([0.4 + 1.1 * k for k in range(4)])
        ax_s.set_yticklabels(["marker seen", "target seen", "holding", "rig moved"], fontsize=8)
        ax_s.set_xlabel("time [s]")
        ax_s.grid(True, alpha=0.3)
        _phase_bands(ax_s, result)
    fig.suptitle(f"{result.outcome}: {result.reason}", fontsize=9)
    return _save(fig, path)


__all__ = ["plot_graph_run", "plot_run", "plot_visual_run"]
