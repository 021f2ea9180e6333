"""A task graph as a picture: Mermaid or Graphviz DOT text."""

from __future__ import annotations

from wbcf.graph.model import OUTCOMES, TaskGraph


def _id(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name)


def to_mermaid(graph: TaskGraph) -> str:
    """Mermaid flowchart: phases as boxes, outcomes as rounded nodes, conditions on edges."""
    lines = ["flowchart TD", f"    start(((start))) --> {_id(graph.start)}"]
    for name in graph.phases:
        lines.append(f"    {_id(name)}[{name}]")
    lines.extend(f"    {_id(o)}([{o}])" for o in OUTCOMES)
    for source, target, label in graph.edges():
        text = label.replace('"', "'")
        lines.append(f'    {_id(source)} -->|"{text}"| {_id(target)}')
    return "\n".join(lines)


def to_dot(graph: TaskGraph) -> str:
    """Graphviz DOT digraph of the phases and transitions."""
    lines = [f'digraph "{graph.name}" {{', "    rankdir=TB;", "    node [shape=box];"]
    lines.append("    __start [shape=point];")
    lines.append(f'    __start -> "{graph.start}";')
    for outcome in OUTCOMES:
        lines.append(f'    "{outcome}" [shape=ellipse];')
    for source, target, label in graph.edges():
        text = label.replace('"', "'")
        lines.append(f'    "{source}" -> "{target}" [label="{text}"];')
    lines.append("}")
    return "\n".join(lines)


__all__ = ["to_dot", "to_mermaid"]
