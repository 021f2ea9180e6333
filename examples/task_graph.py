"""A task graph from Python: find a table by touch at 5 N, then press it with 10 N.

The graph is written inline in the YAML format of docs/task-graphs.md (a file works the same
with ``load_graph("my_graph.yaml")``, and so do the applications' ``apps/*.yaml``). Each phase
is a stack; a transition fires on a condition (a force held 50 ms, a timeout) and can store
values (here the tip's height at contact, where the table top is). ``wbcf run`` does the same
from the command line.

Run: ``python examples/task_graph.py``
"""

from __future__ import annotations

import mujoco
import numpy as np

from wbcf.graph import GraphRunner, load_graph

GRAPH = """
name: find_and_press
robot: tx90
tool: probe
scene: table
solver: hqp
q0: [0, 0.5, 1.5, 0, 1.1415927, 0]  # probe pointing down, 4 mm above the table
start: approach
max_duration: 4 s
defaults:
  safety: &safety [{type: joint_limits}, {type: torque_limits}]
phases:
  approach:
    stack:
      - *safety
      - {type: contact_force, frame: tool/tip, force: [-5 N], name: press}
      - {type: posture}
    transitions:
      - when: {force_above: {value: 4 N, dwell: 50 ms}}
        to: hold
        store: {surface_z: tool/tip.z}
      - when: {timeout: {after: 2 s}}
        to: failure
  hold:
    stack:
      - *safety
      - {type: contact_force, frame: tool/tip, force: [-10 N], name: press}
    transitions:
      - when: {timeout: {after: 1 s}}
        to: success
"""


def main() -> dict[str, float]:
    graph = load_graph(text=GRAPH)  # checked before anything runs (file, line, field)
    result = GraphRunner(graph).run()
    plant = result.plant
    assert plant is not None
    top = plant.data.site("table_surface").xpos[2]  # the truth the graph does not know
    table = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, "table_top")
    force, wrench = 0.0, np.zeros(6)
    for i, contact in enumerate(plant.data.contact[: plant.data.ncon]):
        if table in (contact.geom1, contact.geom2):
            mujoco.mj_contactForce(plant.model, plant.data, i, wrench)
            force += wrench[0]
    for visit in result.visits:
        print(f"  {visit.name:>8}: {visit.start:.3f} s -> {visit.end:.3f} s ({visit.exit})")
    figures = {
        "success": float(result.outcome == "success"),
        "contact_found_s": result.time_in("approach"),
        "surface_z_error_mm": 1e3 * abs(result.store["surface_z"] - top),
        "final_contact_force_N": force,
        "duration_s": result.duration,
    }
    for name, value in figures.items():
        print(f"{name:>22}: {value:.4g}")
    return figures


if __name__ == "__main__":
    main()
