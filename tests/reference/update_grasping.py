"""Re-measure the reference metrics of tests/test_app_rim_grasping.py's application runs: run
the same subset and write tests/reference/grasping.json with the tolerances below."""

from __future__ import annotations

from pathlib import Path

from update_apps import measure  # run as a script: its folder is on the path

FILE = Path(__file__).parent / "grasping.json"
#: the metrics compared against their reference and how far each may move
TOLERANCE = {
    "rim_grasping": {
        "rim_angle_deg": 1e-3,
        "grasp_position_mm": 0.01,
        "closed_position_mm": 0.05,
        "closed_rotation_deg": 0.05,
        "cup_pushed_mm": 0.05,
        "height_gain_mm": 0.2,
        "slip_mm": 0.05,
        "width_held_mm": 0.05,
    },
}
#: the subset CI runs: one seed per solver
SUBSET = {"rim_grasping": {"nullspace": [0], "hqp": [1]}}


def main() -> None:
    measure(FILE, TOLERANCE, SUBSET, digits=6)


if __name__ == "__main__":
    main()
