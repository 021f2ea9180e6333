"""Re-measure the reference metrics of tests/test_app_graphs.py: run the same subset and
write tests/reference/apps.json (the tolerances are kept)."""

from __future__ import annotations

import json
from pathlib import Path

from wbcf import apps
from wbcf.graph import GraphRunner, load_graph

FILE = Path(__file__).parent / "apps.json"
#: the metrics compared against their reference, and how far each may move
TOLERANCE = {
    "search_time_s": 0.5,
    "depth_mm": 0.1,
    "lateral_mm": 0.15,
    "force_mean_N": 0.05,
    "force_rms_error_N": 0.25,
    "contact_rms_error_10ms_N": 0.25,
    "penetration_um": 15.0,
}
#: the subset CI runs: hole offsets 2.9 to 5.0 mm from nominal (short searches)
SUBSET = {
    "peg_in_hole": {"nullspace": [3, 11], "hqp": [3, 12]},
    "peg_in_hole_12": {"nullspace": [3], "hqp": [11]},
}


def main() -> None:
    old = json.loads(FILE.read_text()) if FILE.exists() else {}
    tolerance = {**TOLERANCE, **old.get("tolerance", {})}
    runs: dict[str, dict[str, dict[str, dict[str, float]]]] = {}
    for app, by_solver in SUBSET.items():
        graph = load_graph(apps.path(app))
        for solver, seeds in by_solver.items():
            for seed in seeds:
                metrics = GraphRunner(graph, solver=solver, seed=seed).run().metrics
                runs.setdefault(app, {}).setdefault(solver, {})[str(seed)] = {
                    key: round(float(metrics[key]), 4) for key in tolerance if key in metrics
                }
                print(app, solver, seed, runs[app][solver][str(seed)])
    FILE.write_text(json.dumps({"tolerance": tolerance, "runs": runs}, indent=1) + "\n")
    print(f"wrote {FILE}")


if __name__ == "__main__":
    main()
