"""Fault campaign: every scenario of tests/fault_scenarios.py over many seeds and both solvers.

    python bench/fault_campaign.py --seeds 10 --json out/faults.json

Prints one line per (scenario, solver): runs, exceptions, runs with a non-finite torque, the
largest applied torque / limit, the worst position-limit excursion [rad] and speed / limit,
the closest approach to a position limit [rad] (negative: past it), the commanded-torque
reversals of more than 50 N·m (a step reversing the step before: chatter), the
position-limit violations not explained by saturated torques or a push, and outcomes.
The suite runs each scenario once per solver (tests/test_faults.py); this is its larger run.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

import wbcf
from tests.fault_scenarios import SCENARIOS, Measured

#: A commanded-torque step larger than this [N·m] that reverses the step before is counted.
REVERSAL = 50.0


def reversals(m: Measured) -> int:
    """Commanded-torque steps of more than ``REVERSAL`` that reverse the step before."""
    if m.log is None or len(m.log.t) < 3:
        return 0
    step = np.diff(np.asarray(m.log.tau), axis=0)
    return int(((step[1:] * step[:-1] < 0) & (np.abs(step[1:]) > REVERSAL)).sum())


def closest(m: Measured, q_min: np.ndarray, q_max: np.ndarray) -> float:
    """The closest approach to a position limit over the run [rad] (negative: past it)."""
    if m.log is None or not len(m.log.t):
        return float("nan")
    q = np.asarray(m.log.q)
    return float(np.minimum(q_max - q, q - q_min).min())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--scenario", nargs="+", choices=list(SCENARIOS), default=list(SCENARIOS))
    parser.add_argument("--solver", nargs="+", default=["nullspace", "hqp"])
    parser.add_argument("--json", default=None, help="write every run's figures here")
    args = parser.parse_args()
    rows, runs = [], []
    limits = wbcf.Robot("tx90").limits  # the scenarios' robot
    start = time.perf_counter()
    for name in args.scenario:
        for solver in args.solver:
            ms = [SCENARIOS[name](solver, seed) for seed in range(args.seeds)]
            outcomes = collections.Counter(m.outcome for m in ms)
            revs = [reversals(m) for m in ms]
            near = [closest(m, limits.q_min, limits.q_max) for m in ms]
            row = {
                "scenario": name,
                "solver": solver,
                "runs": len(ms),
                "exceptions": sum(bool(m.error) for m in ms),
                "nonfinite_tau_runs": sum(m.nonfinite_tau > 0 for m in ms),
                "max_tau_ratio": max(m.tau_ratio for m in ms),
                "max_q_excess_rad": max(m.q_excess for m in ms),
                "max_v_ratio": max(m.v_ratio for m in ms),
                "closest_rad": min(near),
                "torque_reversals": sum(revs),
                "runs_with_violation": sum(m.q_excess > 0 for m in ms),
                "unexplained": sum(len(m.unexplained) for m in ms),
                "faults": sum(len(m.faults) for m in ms),
                "outcomes": dict(outcomes),
            }
            rows.append(row)
            runs += [
                {
                    "scenario": m.scenario,
                    "solver": m.solver,
                    "seed": m.seed,
                    "outcome": m.outcome,
                    "error": m.error,
                    "q_excess": m.q_excess,
                    "v_ratio": m.v_ratio,
                    "tau_ratio": m.tau_ratio,
                    "closest": c,
                    "torque_reversals": r,
                    "faults": m.faults,
                    "unexplained": m.unexplained,
                }
                for m, c, r in zip(ms, near, revs, strict=True)
            ]
            print(
                f"{name:<14} {solver:<9} runs {row['runs']:3d}  exc {row['exceptions']}  "
                f"nonfinite {row['nonfinite_tau_runs']}  tau/lim {row['max_tau_ratio']:.3f}  "
                f"q past {row['max_q_excess_rad']:.4f} rad ({row['runs_with_violation']} runs)  "
                f"v/lim {row['max_v_ratio']:.2f}  closest {row['closest_rad']:.4f} rad  "
                f"reversals {row['torque_reversals']}  unexplained {row['unexplained']}  "
                f"{row['outcomes']}  [{time.perf_counter() - start:.0f} s]",
                flush=True,
            )
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"summary": rows, "runs": runs}, indent=1))
    return 0 if all(r["exceptions"] == 0 and r["unexplained"] == 0 for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
