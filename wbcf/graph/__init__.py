"""Task graphs: phases with their stacks, joined by transitions on conditions (YAML or Python)."""

from wbcf.graph.loader import load_graph
from wbcf.graph.model import (
    Condition,
    Context,
    DropBelow,
    ErrorBelow,
    ForceAbove,
    ForceBelow,
    PathDone,
    Phase,
    TaskGraph,
    Timeout,
    Transition,
)
from wbcf.graph.runner import GraphRunner, RunResult
from wbcf.graph.source import TaskGraphError

__all__ = [
    "Condition",
    "Context",
    "DropBelow",
    "ErrorBelow",
    "ForceAbove",
    "ForceBelow",
    "GraphRunner",
    "PathDone",
    "Phase",
    "RunResult",
    "TaskGraph",
    "TaskGraphError",
    "Timeout",
    "Transition",
    "load_graph",
]
