"""Pictures of a run: task errors, joint positions against their limits, torques, tool path."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: files only

import matplotlib.pyplot as plt
import numpy as np

from wbcf.loop import Log
from wbcf.robot import Robot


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
    center = (p.max(axis=0) + p.min(axis=0)) / 2
    half = max(float(np.max(p.max(axis=0) - p.min(axis=0))) / 2, 0.01) * 1.1
    ax_path.set_xlim(center[0] - half, center[0] + half)
    ax_path.set_ylim(center[1] - half, center[1] + half)
    ax_path.set_zlim(center[2] - half, center[2] + half)
    ax_path.set_box_aspect((1, 1, 1))
    ax_path.set_xlabel("x [m]")
    ax_path.set_ylabel("y [m]")
    ax_path.set_zlabel("z [m]")
    ax_path.set_title(f"path of {frame!r} (world frame)")
    ax_path.legend()
    if title:
        fig.suptitle(title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["plot_run"]
