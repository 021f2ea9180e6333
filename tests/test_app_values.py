"""Applications read their thresholds from their values: references that take a value's
magnitude, scale and shift it (``"0.9 * |${push}|"``, ``"-${insert_depth} - 1 mm"``), checked
when the file loads, and an audit of every application that no threshold or metric stays a
constant when the values it depends on change (no simulation here: each test takes
milliseconds to a second; tests/test_app_graphs.py runs the applications at other values).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from wbcf import apps
from wbcf.errors import ConfigurationError, WbcfError
from wbcf.graph import load_graph
from wbcf.graph.model import Not
from wbcf.graph.schema import Param, Ref, parse
from wbcf.graph.source import TaskGraphError, load, loads
from wbcf.graph.types import REGISTRY, resolve
from wbcf.graph.units import to_si_any

_GRAPH = """
name: press
robot: tx90
tool: probe
scene: table
q0: [0, 0.5, 1.5, 0, 1.1415927, 0]
start: approach
max_duration: 5 s
values: {push: [-5 N], speed: 20 mm/s, drop: 0.4 mm}
metrics: METRICS
phases:
  approach:
    stack:
      - {type: contact_force, frame: tool/tip, force: "${push}", name: press}
      - {type: posture}
    transitions:
      - when: {force_above: {value: ABOVE, dwell: 50 ms}}
        to: hold
        store: {surface_z: tool/tip.z}
      - when: {timeout: {after: 2 s}}
        to: failure
  hold:
    stack:
      - {type: contact_force, frame: tool/tip, force: "${push}", name: press}
    transitions:
      - when: {drop_below: {frame: tool/tip, reference: "${surface_z}", depth: DEPTH}}
        to: success
"""


def graph_text(
    above: str = '"0.9 * |${push}|"',
    depth: str = '"${drop}"',
    metrics: str = '{type: wiping, force: "|${push}|"}',
) -> str:
    return _GRAPH.replace("ABOVE", above).replace("DEPTH", depth).replace("METRICS", metrics)


def problems(text: str) -> list[str]:
    with pytest.raises(TaskGraphError) as info:
        load_graph(text=text)
    return [str(p) for p in info.value.problems]


def parsed(value: Any, param: Param) -> Any:
    out: list[Any] = []
    result = parse(
        REGISTRY.get("condition", "force_above") or pytest.fail("no force_above"),
        {"value": value},
        (),
        loads("{}"),
        out,
    )
    assert not out, out
    return result["value"] if param.name == "value" else result


@pytest.mark.parametrize(
    ("text", "scale", "shift", "magnitude"),
    [
        ("${push}", 1.0, 0.0, False),
        ("|${push}|", 1.0, 0.0, True),
        ("0.9 * |${push}|", 0.9, 0.0, True),
        ("|${push}| * 0.9", 0.9, 0.0, True),
        ("-${push}", -1.0, 0.0, False),
        ("-2 * ${push} * 0.25", -0.5, 0.0, False),
        ("2e-1*|${push}|", 0.2, 0.0, True),
        ("${push} + 1 N", 1.0, 1.0, False),
        ("-${push} - 0.5 kN", -1.0, -500.0, False),
        ("  0.5 * ${push} + 2 N  ", 0.5, 2.0, False),
    ],
)
def test_a_reference_reads_scale_times_the_value_or_its_magnitude_plus_a_shift(
    text: str, scale: float, shift: float, magnitude: bool
) -> None:
    ref = parsed(text, Param("value", dimension="force"))
    assert isinstance(ref, Ref)
    assert (ref.name, ref.scale, ref.shift, ref.magnitude, ref.number) == (
        "push",
        pytest.approx(scale),
        pytest.approx(shift),
        magnitude,
        True,
    )
    # what it reads, against the same arithmetic by hand, over random values (1-vectors and
    # numbers, the sign included)
    rng = np.random.default_rng(len(text))
    for _ in range(50):
        x = rng.normal(0.0, 20.0)
        stored = [x] if rng.uniform() < 0.5 else x
        expected = scale * (abs(x) if magnitude else x) + shift
        assert ref.value(stored) == pytest.approx(expected, rel=1e-12, abs=1e-12)
        assert isinstance(ref.value(stored), float)


def test_magnitude_is_the_norm_of_a_vector_and_a_vector_keeps_its_shape() -> None:
    magnitude = Ref("v", magnitude=True, scale=0.5)
    assert magnitude.value(np.array([3.0, -4.0])) == pytest.approx(2.5)
    scaled = Ref("v", scale=-2.0, shift=1.0)
    assert scaled.value(np.array([3.0, -4.0])).tolist() == [-5.0, 9.0]
    plain = Ref("v")
    stored = np.array([1.0, 2.0])
    assert plain.value(stored) is stored  # a plain reference reads the value as stored


@pytest.mark.parametrize(
    ("above", "message"),
    [
        ('"0.9 * ${push"', "cannot read '0.9 * ${push' as a reference; references:"),
        ('"0.9 * ${push} + 1 mm"', "unit 'mm' is not a force unit"),
        ('"${push} * |2|"', "as a reference"),
        ('"0.9 * ${push} + 1"', "'1' has no unit"),
        ('"${push} ${push}"', "as a reference"),
        (
            '"0.9 * ${speed}"',
            "0.9 * ${speed} (values.speed = '20 mm/s'): unit 'mm/s' is not a force unit ('mm/s' "
            "is a speed unit)",
        ),
        ('"${nothing}"', "${nothing} is never stored"),
    ],
)
def test_a_bad_reference_is_reported_with_its_place_before_anything_runs(
    above: str, message: str
) -> None:
    found = problems(graph_text(above=above))
    assert any("phases.approach.transitions[0].when.force_above.value" in p for p in found)
    assert any(message in p for p in found), found
    assert all(p.startswith("<string>:") for p in found), found  # file:line:col


def test_a_vector_where_one_number_is_expected_and_a_value_out_of_range_fail_at_load() -> None:
    # a 2-vector push read as a threshold: one number is expected, |${push}| is its magnitude
    two = graph_text(above='"${push}"').replace("push: [-5 N]", "push: [-5 N, 1 N]")
    (found,) = [p for p in problems(two) if "force_above" in p]
    assert (
        "${push} (values.push = ['-5 N', '1 N']): 2 values where value is one force [N] "
        "(|${push}| reads their magnitude)"
    ) in found
    # drop_below's depth is ≥ 0: -0.4 mm is out of its range
    (found,) = problems(graph_text(depth='"-${drop}"'))
    assert (
        "depth: -${drop} (values.drop = '0.4 mm'): -0.0004 is out of range: expected a length "
        "[m] ≥ 0"
    ) in found
    # 0.9 × the magnitude of a 1-vector of -5 N is one number, 4.5 N, within range: valid
    graph = load_graph(text=graph_text())
    condition = graph.phases["approach"].transitions[0].condition
    assert resolve(condition.params["value"], graph.values) == pytest.approx(4.5)  # type: ignore[attr-defined]
    # the same checks when the value is stored during the run (resolved as the phase starts)
    depth = Param("depth", dimension="length", low=0.0)
    ref = Ref("xy", ("depth",), depth, text="${xy}")
    assert ref.number
    with pytest.raises(ConfigurationError, match=r"a 2-vector where depth is one length"):
        resolve(ref, {"xy": np.array([0.1, 0.2])})
    with pytest.raises(WbcfError, match="out of range"):
        resolve(Ref("z", ("depth",), depth, scale=-1.0), {"z": 0.3})
    assert resolve(Ref("z", ("depth",), depth, scale=-1.0, shift=0.5), {"z": 0.3}) == 0.2


def test_what_a_reference_reads_is_checked_where_it_is_read() -> None:
    """One check of what a reference reads (its magnitude, scaled and shifted) against the
    parameter it gives: constants at load, a stored value's unit and size at load."""
    # a metric's force scaled beyond MAX_PUSH (1000 N), a negative bound: located errors
    (found,) = problems(graph_text(metrics='{type: wiping, force: "300 * |${push}|"}'))
    assert found.startswith("<string>:10:") and "metrics.force: 300 * |${push}|" in found
    assert "1500.0 is out of range: expected a force [N] in [0, 1000]" in found
    bound = '{type: wiping, force: "|${push}|", max_force_rms: "-0.03 * |${push}|"}'
    (found,) = problems(graph_text(metrics=bound))
    assert "metrics.max_force_rms" in found and "-0.15 is out of range" in found
    # a stored length's magnitude is still a length, not a force
    (found,) = problems(graph_text(above='"|${surface_z}|"'))
    assert "is stored as 1 length [m] value(s) (tool/tip.z" in found
    # shifted out of range
    (found,) = problems(graph_text(depth='"0.5 * ${drop} - 1 mm"'))
    assert "drop_below.depth" in found and "-0.0008 is out of range" in found
    # the top level reads what a reference reads of a constant
    text = graph_text().replace("drop: 0.4 mm}", "drop: 0.4 mm, t: 3 s}")
    graph = load_graph(text=text.replace("max_duration: 5 s", 'max_duration: "2 * ${t}"'))
    assert graph.max_duration == pytest.approx(6.0)
    (found,) = problems(text.replace("max_duration: 5 s", 'max_duration: "2 * ${drop}"'))
    assert "max_duration: 2 * ${drop} (values.drop = '0.4 mm'): unit 'mm' is not a time" in found
    # a long text is no reference (read in bounded time), an infinite scale is none either
    (found,) = problems(graph_text(above='"0.9 * ${push} + 1 N' + " " * 200 + '"'))
    assert "as a reference" in found and "at most 128 characters" in found
    (found,) = problems(graph_text(above='"1e999 * ${push}"'))
    assert "its scale and shift must be finite" in found


def test_metrics_read_the_graphs_values_and_not_a_value_stored_during_the_run() -> None:
    graph = load_graph(text=graph_text())
    metrics = graph.metrics()  # type: ignore[misc]
    assert metrics.force == 5.0
    assert metrics.bounds[:2] == pytest.approx((0.15, 0.75))  # 3 % and 15 % of the push
    stored = graph_text(metrics='{type: wiping, force: "${surface_z}"}')
    (found,) = problems(stored)
    assert "metrics.force: metrics read the graph's values" in found
    assert "not ${surface_z}, stored during a run" in found
    # a metric must say what it scores against: there is no default push
    (found,) = problems(graph_text(metrics="{type: wiping}"))
    assert "missing parameter 'force' of metrics 'wiping'" in found


def test_set_values_reaches_every_reference() -> None:
    graph = load_graph(text=graph_text(), sets=["values.push=[-15 N]"])
    assert graph.metrics().force == 15.0  # type: ignore[misc]
    condition = graph.phases["approach"].transitions[0].condition
    assert resolve(condition.params["value"], graph.values) == pytest.approx(13.5)  # type: ignore[attr-defined]


# ----------------------------------------------------------------- the applications' audit
#: Criteria set by no value of their file, each a requirement in its own right: how far from
#: the hole axis a peg counts as inserted and its tilt, the wipe's path error and tilt, and the
#: parts of the wipe left out of the force statistics (the path's rounding is 10 mm); a weld's
#: tip-to-seam or tip-to-point tolerance (0.2 mm, issue 12's requirement) and the stretch before
#: the seam's end left out of the travel speed (the stop); a rim grasp's pose tolerance, the
#: cup's rise's tolerance and the slip allowed in the jaws (1 mm, 5 mm, 2 mm: issue 12's).
_OWN_CRITERIA = {
    "lateral",
    "tilt",
    "max_path_error",
    "max_tilt",
    "corner_margin",
    "settle",
    "max_distance",
    "end_margin",
    "max_grasp_error",
    "lift_tolerance",
    "max_slip",
    "max_median_position",  # teach_and_replay: the 2 mm / 5 mm (and 1° / 3°)
    "max_position",
    "tolerance",  # hri_tracking: the 1 cm tracking error (median while seen, recovery)
}


#: Applications whose values of a dimension feed no threshold of that dimension: the welds'
#: lengths are the torch's standoff (a task's) and point welding's `reached`, read straight into
#: an error_below (whose value, in m or rad, is of no one dimension).
_TASK_VALUES_ONLY = {"length": {"seam_welding", "point_welding"}}


def _thresholds(
    app: str, path: Path | None = None
) -> tuple[dict[str, Any], dict[str, tuple[str, Any]]]:
    """An application's values, and every threshold of its conditions and metrics as parsed
    (a number, or a reference to resolve), with its dimension, by place (the application's
    file, or the file at ``path``)."""
    path = apps.path(app) if path is None else path
    graph = load_graph(path)
    out: dict[str, tuple[str, Any]] = {}
    for phase in graph.phases.values():
        for k, transition in enumerate(phase.transitions):
            condition = transition.condition
            while isinstance(condition, Not):
                condition = condition.condition
            entry, params = condition.entry, condition.params  # type: ignore[attr-defined]
            for param in entry.params:
                if param.kind == "quantity":
                    key = f"{phase.name}.transitions[{k}].{entry.name}.{param.name}"
                    out[key] = (param.dimension, params[param.name])
    source = load(path)
    entry = REGISTRY.get("metrics", source.data["metrics"]["type"])
    assert entry is not None
    found: list[Any] = []
    params = parse(entry, source.data["metrics"], ("metrics",), source, found)
    assert not found
    for param in entry.params:
        if param.kind == "quantity" and param.name not in _OWN_CRITERIA:
            out[f"metrics.{param.name}"] = (param.dimension, params[param.name])
    return graph.values, out


@pytest.mark.parametrize("app", apps.available())
@pytest.mark.parametrize("dimension", ["force", "length"])
def test_no_application_scores_itself_against_a_constant_its_values_set(
    app: str, dimension: str
) -> None:
    """Scale every force (or length) value of an application by 1.7: every force (length)
    threshold of its conditions and metrics moves by the same factor (a constant, e.g. the
    9 N that once started erasing at a 10 N push, stays), but for references to what the run
    measures (``${surface_z}``) and criteria that are requirements of their own
    (_OWN_CRITERIA). A metric's None is a default that follows its force (wiping's bounds)."""
    values, thresholds = _thresholds(app)
    raw = load(apps.path(app)).data["values"]
    of_dimension = {
        name
        for name, value in raw.items()
        if {to_si_any(v)[1] for v in (value if isinstance(value, list) else [value])} == {dimension}
    }
    scaled = {k: 1.7 * np.asarray(v) if k in of_dimension else v for k, v in values.items()}
    checked, fixed = [], {}
    for key, (dim, value) in thresholds.items():
        if dim != dimension or value is None:
            continue
        if isinstance(value, Ref) and value.name not in values:
            continue  # measured during the run
        before, after = float(resolve(value, values)), float(resolve(value, scaled))
        checked.append(key)
        if not math.isclose(after, 1.7 * before, rel_tol=1e-9):
            fixed[key] = before
    assert not fixed, f"{app}: thresholds that stay where the values moved: {fixed}"
    # an application with values of this dimension has thresholds that follow them (but for
    # the few whose values of it shape tasks only); one without has no such threshold at all
    # (erasing's lengths: its own criteria only)
    follows = bool(of_dimension) and app not in _TASK_VALUES_ONLY.get(dimension, ())
    assert bool(checked) == follows, (app, dimension, checked)


def _constants_that_copy_a_value(app: str, path: Path | None = None) -> dict[str, str]:
    """The thresholds, dwells and timeouts of an application's conditions and metrics written
    as constants that are the number of one of its values of their dimension, with its name."""
    values, thresholds = _thresholds(app, path)
    raw = load(apps.path(app) if path is None else path).data["values"]
    dimension = {}
    for name, value in raw.items():
        found = {to_si_any(v)[1] for v in (value if isinstance(value, list) else [value])}
        if len(found) == 1:
            dimension[name] = found.pop()

    def magnitudes(value: Any) -> Any:
        return np.abs(np.atleast_1d(np.asarray(value, dtype=float)))

    return {
        key: name
        for key, (dim, value) in thresholds.items()
        if value is not None and not isinstance(value, Ref)
        for name, held in values.items()
        if dimension.get(name) == dim
        and np.isclose(magnitudes(value)[:, None], magnitudes(held)[None, :], rtol=1e-9).any()
    }


@pytest.mark.parametrize("app", apps.available())
def test_no_constant_threshold_is_the_number_of_a_value(app: str) -> None:
    """A threshold, dwell or timeout of a condition or metric written as a constant is never
    the number one of the file's values of its dimension holds (``after: 2 s`` beside
    ``hold: 2 s``): either it is that value and reads ``${hold}``, or it is another quantity
    with a value of its own. Every dimension (times, speeds, angles too), where the scaling
    audit above takes forces and lengths."""
    clashes = _constants_that_copy_a_value(app)
    assert not clashes, f"{app}: constants that are the numbers of values: {clashes}"


def test_the_constant_audit_finds_a_copied_number(tmp_path: Path) -> None:
    """The audit above fails where it should: rim grasping with the jaws' time to close
    written as 2 s (the number of its lift_time and hold) and the grasp's stillness as 50 mm/s
    (its descend_speed)."""
    text = apps.path("rim_grasping").read_text()
    assert 'after: "${close_time}"' in text and "speed: 5 mm/s" in text
    copied = tmp_path / "rim_grasping.yaml"
    copied.write_text(
        text.replace('after: "${close_time}"', "after: 2 s").replace(
            "speed: 5 mm/s", "speed: 50 mm/s"
        )
    )
    clashes = _constants_that_copy_a_value("rim_grasping", copied)
    assert clashes == {
        "close.transitions[1].timeout.after": "hold",
        "close.transitions[0].grasped.speed": "descend_speed",
    }, clashes
