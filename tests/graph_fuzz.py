"""A seeded mutation fuzzer of task-graph files, through the entry ``wbcf validate`` uses.

Each case takes one of the shipped files (apps/*.yaml, tests/graphs/**.yaml), mutates it at the
YAML text level (lines dropped, doubled or swapped, bytes, control characters, numbers made
huge, NaN or negative, units swapped, tags, anchors and aliases, alias bombs, deep nesting,
includes, long strings) or at the structure level (keys dropped, doubled or retyped, values
replaced, references), writes it into a folder of its own and calls
:func:`wbcf.graph.loader.load_graph` on it, as ``wbcf validate`` does (load and check, no
simulation), sometimes with ``--set`` overrides. A case's outcome is "valid", "located" (a
TaskGraphError whose every problem names file:line:column and a field, with a short message),
or a finding: "traceback" (any other exception), "unlocated", "long message", "slow" (over
the time bound), "memory" (the process's peak memory grew by more than the bound), or
"unbuildable" (a valid file whose phases raise when built at q0, see :func:`dry_build`).

``tests/test_graph_fuzz.py`` runs 1,000 cases; ``bench/fuzz_graphs.py`` any number.
"""

from __future__ import annotations

import copy
import functools
import random
import resource
import shutil
import signal
import time
import traceback
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from wbcf.errors import WbcfError
from wbcf.graph.loader import load_graph
from wbcf.graph.source import TaskGraphError

ROOT = Path(__file__).resolve().parent.parent
#: The longest message one problem may have, and the time and memory one case may take.
MAX_MESSAGE = 1200
TIME_LIMIT_S = 10.0
MEMORY_LIMIT_MB = 500.0


def seed_files() -> list[Path]:
    """The shipped files the cases start from."""
    files = sorted((ROOT / "apps").glob("*.yaml")) + sorted(
        (ROOT / "tests" / "graphs").rglob("*.yaml")
    )
    return [f for f in files if f.is_file()]


UNITS = [
    "m",
    "mm",
    "cm",
    "um",
    "rad",
    "deg",
    "mrad",
    "N",
    "kN",
    "N*m",
    "s",
    "ms",
    "m/s",
    "mm/s",
    "rad/s",
    "deg/s",
    "Hz",
    "1/s",
    "1/s^2",
    "",
    "furlong",
    "mm/s/s",
    "N/m",
]
NUMBERS = [
    "0",
    "-0",
    "-1",
    "-1e9",
    "1e9",
    "1e308",
    "1e999",
    "-1e999",
    ".nan",
    ".inf",
    "-.inf",
    "1" * 2000,
    "0." + "0" * 500 + "1",
    "1e-320",
    "0x1F",
    "1_000",
    "1:30",
    "nan",
    "~",
    "5000 N",
    "5 kN",
    "5e6 N",
    "-1 m/s",
    "1e999 N",
    "0 s",
    "-0.001",
    "3.0e+400 mm",
]
TAGS = [
    "!!python/object/apply:os.system ['echo hi']",
    "!!python/name:os.system",
    "!foo",
    "!!float x",
    "!!timestamp later",
    "!!int x",
    "!!bool maybe",
    "!!binary AAAA",
    "!!set",
    "!!str",
    "!!null",
    "!!omap",
    "!include",
    "!<tag:yaml.org,2002:int> 7",
    "!!map",
    "!!seq",
]
JUNK = [
    "\x00",
    "\x07",
    "\x1b[31m",
    "\ufeff",
    "\t",
    "\r",
    "\x85",
    "\udcff"[:0] + "\u2028",
    "{",
    "}",
    "[",
    "]",
    ":",
    "- ",
    "? ",
    "&",
    "*",
    "!",
    "|",
    ">",
    "%YAML 1.1",
    "---",
    "...",
    "'",
    '"',
    "#",
    "@",
    "`",
    ",",
    "\\",
]
BYTES = [b"\xff", b"\xfe\xff", b"\xc3", b"\x80", b"\xed\xa0\x80", b"\x00", b"\xef\xbb\xbf"]
REFS = [
    "${x}",
    "${push}",
    "${speed}",
    "${surface_z}",
    "${hole_xy}",
    "${clearance}",
    "${}",
    "${a.b}",
    "$ {push}",
    "${push}${push}",
    "${" + "a" * 300 + "}",
]


@dataclass
class Case:
    """One fuzz case: the files written and what was done to them."""

    index: int
    seed_file: str
    mutations: list[str]
    sets: list[str] = field(default_factory=list)


@dataclass
class Outcome:
    case: Case
    kind: str  # valid | located | traceback | unlocated | long message | slow | memory
    seconds: float
    detail: str = ""


# ------------------------------------------------------------------------------ text mutations
def _lines(text: str) -> list[str]:
    return text.split("\n")


def _number_spots(text: str) -> list[tuple[int, int]]:
    import re

    return [m.span() for m in re.finditer(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", text)]


def t_drop_line(rng: random.Random, text: str) -> str:
    lines = _lines(text)
    del lines[rng.randrange(len(lines))]
    return "\n".join(lines)


def t_duplicate_line(rng: random.Random, text: str) -> str:
    lines = _lines(text)
    i = rng.randrange(len(lines))
    lines.insert(i, lines[i])
    return "\n".join(lines)


def t_swap_lines(rng: random.Random, text: str) -> str:
    lines = _lines(text)
    i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
    lines[i], lines[j] = lines[j], lines[i]
    return "\n".join(lines)


def t_indent(rng: random.Random, text: str) -> str:
    lines = _lines(text)
    i = rng.randrange(len(lines))
    lines[i] = rng.choice([" ", "  ", "\t", ""]) + lines[i].lstrip(rng.choice([" ", ""]))
    return "\n".join(lines)


def t_number(rng: random.Random, text: str) -> str:
    spots = _number_spots(text)
    if not spots:
        return text
    a, b = rng.choice(spots)
    return text[:a] + rng.choice(NUMBERS) + text[b:]


def t_unit(rng: random.Random, text: str) -> str:
    import re

    spots = [m.span(1) for m in re.finditer(r"\d\s?([A-Za-z][A-Za-z/*^0-9]*)", text)]
    if not spots:
        return text
    a, b = rng.choice(spots)
    return text[:a] + rng.choice(UNITS) + text[b:]


def t_junk(rng: random.Random, text: str) -> str:
    i = rng.randrange(len(text) + 1)
    return text[:i] + rng.choice(JUNK) + text[i:]


def t_tag(rng: random.Random, text: str) -> str:
    import re

    spots = [m.end() for m in re.finditer(r": ", text)] + [
        m.end() for m in re.finditer(r"- ", text)
    ]
    if not spots:
        return text
    i = rng.choice(spots)
    return text[:i] + rng.choice(TAGS) + " " + text[i:]


def t_ref(rng: random.Random, text: str) -> str:
    spots = _number_spots(text)
    if not spots:
        return text
    a, b = rng.choice(spots)
    return text[:a] + f'"{rng.choice(REFS)}"' + text[b:]


def t_self_alias(rng: random.Random, text: str) -> str:
    return text + rng.choice(
        [
            "\nloop: &loop [*loop]\n",
            "\nloop: &loop {a: *loop}\n",
            "\nloop: &loop {<<: *loop}\n",
            "\nphases: &p {x: *p}\n",
            "\nvalues: &v {a: [*v]}\n",
        ]
    )


def t_alias_bomb(rng: random.Random, text: str) -> str:
    levels = rng.choice([6, 10, 20])
    lines = ["bomb0: &b0 [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for k in range(1, levels):
        lines.append(f"bomb{k}: &b{k} [" + ", ".join([f"*b{k - 1}"] * 10) + "]")
    key = rng.choice(["defaults", "values", "zz"])
    return text + f"\n{key}x:\n" + "\n".join("  " + line for line in lines) + "\n"


def t_deep(rng: random.Random, text: str) -> str:
    depth = rng.choice([70, 500, 5000])
    kind = rng.choice(["[", "{a: "])
    close = "]" if kind == "[" else "}"
    return text + f"\ndeep: {kind * depth}1{close * depth}\n"


def t_long_string(rng: random.Random, text: str) -> str:
    size = rng.choice([10_000, 300_000, 2_000_000])
    return (
        text + f"\nname: {'x' * size}\n"
        if "name:" not in text
        else text.replace("name:", "name: " + "x" * size + " #", 1)
    )


def t_include(rng: random.Random, text: str) -> str:
    target = rng.choice(
        [
            "/etc/passwd",
            "../outside.yaml",
            "inc.yaml",
            "inc_broken.yaml",
            "inc_loop.yaml",
            "missing.yaml",
            "sub/inc.yaml",
            "/dev/zero",
            ".",
            "big.yaml",
            "inc_bytes.yaml",
        ]
    )
    import re

    spots = [m.end() for m in re.finditer(r": ", text)]
    if not spots:
        return text + f"\nx: !include {target}\n"
    i = rng.choice(spots)
    j = text.find("\n", i)
    return text[:i] + f"!include {target}" + (text[j:] if j >= 0 else "")


def t_truncate(rng: random.Random, text: str) -> str:
    return text[: rng.randrange(len(text) + 1)]


TEXT_MUTATIONS: list[Callable[[random.Random, str], str]] = [
    t_drop_line,
    t_duplicate_line,
    t_swap_lines,
    t_indent,
    t_number,
    t_number,
    t_unit,
    t_unit,
    t_junk,
    t_tag,
    t_ref,
    t_ref,
    t_self_alias,
    t_alias_bomb,
    t_deep,
    t_long_string,
    t_include,
    t_truncate,
]


# ------------------------------------------------------------------------- structure mutations
def _spots(
    data: Any, path: tuple = (), within: frozenset = frozenset()
) -> Iterator[tuple[tuple, Any]]:
    """Every (path, value) of a tree, not into a loop an earlier mutation made."""
    yield path, data
    if id(data) in within:
        return
    within = within | {id(data)}
    if isinstance(data, dict):
        for k, v in list(data.items()):
            yield from _spots(v, (*path, k), within)
    elif isinstance(data, list):
        for i, v in enumerate(list(data)):
            yield from _spots(v, (*path, i), within)


def _parent(data: Any, path: tuple) -> Any:
    for part in path[:-1]:
        data = data[part]
    return data


def _new_value(rng: random.Random, old: Any) -> Any:
    choices: list[Any] = [
        None,
        True,
        0,
        -1,
        1e9,
        -1e9,
        float("nan"),
        float("inf"),
        10**30,
        "",
        "x",
        [],
        {},
        [1, 2],
        {"type": "pose"},
        {"a": {"b": 1}},
        rng.choice(NUMBERS),
        rng.choice(REFS),
        f"{rng.uniform(-1e4, 1e4):.3g} {rng.choice(UNITS)}",
        [0.7071, 0.7071, 0],
        [0, 0, 0],
        [1e-9, 0, 0],
        "here",
        "tool/tip",
        "success",
        "x" * 5000,
        {"value": "0.5 mm"},
        "5 kN",
        "-1 m/s",
        [-5000],
        ["${push}", 1],
    ]
    if isinstance(old, int | float) and not isinstance(old, bool):
        choices += [old * 1000, -old, old * 1e-6, str(old), [old]]
    if isinstance(old, str):
        choices += [old + "x", old.upper(), [old], {old: old}, old.replace(" ", "")]
    if isinstance(old, list):
        choices += [old[:-1], old + old, old[0] if old else 0, {"0": old}]
    if isinstance(old, dict):
        choices += [list(old), {**old, "extra": 1}, {k: None for k in old}]
    return copy.deepcopy(rng.choice(choices))


def s_drop_key(rng: random.Random, data: Any) -> str:
    spots = [(p, v) for p, v in _spots(data) if p and isinstance(_parent(data, p), dict)]
    path, _ = rng.choice(spots)
    del _parent(data, path)[path[-1]]
    return f"drop {path}"


def s_retype(rng: random.Random, data: Any) -> str:
    spots = [(p, v) for p, v in _spots(data) if p]
    path, old = rng.choice(spots)
    _parent(data, path)[path[-1]] = _new_value(rng, old)
    return f"retype {path}"


def s_rename_key(rng: random.Random, data: Any) -> str:
    spots = [(p, v) for p, v in _spots(data) if p and isinstance(_parent(data, p), dict)]
    path, value = rng.choice(spots)
    parent = _parent(data, path)
    new = rng.choice(
        [
            str(path[-1]) + "x",
            str(path[-1])[:-1],
            "type",
            "name",
            "<<",
            "1",
            "success",
            "",
            "a b",
            "stack",
            "when",
            "to",
        ]
    )
    del parent[path[-1]]
    parent[new] = value
    return f"rename {path} -> {new!r}"


def s_duplicate_item(rng: random.Random, data: Any) -> str:
    spots = [(p, v) for p, v in _spots(data) if isinstance(v, list) and v]
    if not spots:
        return "no list"
    path, value = rng.choice(spots)
    value.append(copy.deepcopy(rng.choice(value)))
    return f"duplicate item of {path}"


def s_share(rng: random.Random, data: Any) -> str:
    """Make two places one object: the dump writes an anchor and an alias (or a loop)."""
    spots = [(p, v) for p, v in _spots(data) if p and isinstance(v, dict | list)]
    if len(spots) < 2:
        return "nothing to share"
    (a, va), (b, _) = rng.sample(spots, 2)
    if b[: len(a)] == a:  # b inside a: a loop
        _parent(data, b)[b[-1]] = va
        return f"loop {a} in {b}"
    _parent(data, b)[b[-1]] = va
    return f"share {a} at {b}"


def s_values(rng: random.Random, data: Any) -> str:
    """A named value of the wrong unit, out of range or a typo, read where a quantity goes."""
    if not isinstance(data, dict):
        return "not a mapping"
    values = data.get("values") if isinstance(data.get("values"), dict) else {}
    data["values"] = values
    name = rng.choice(list(values) or ["x"])
    values[name] = _new_value(rng, values.get(name, 1.0))
    return f"values.{name}"


STRUCTURE_MUTATIONS: list[Callable[[random.Random, Any], str]] = [
    s_drop_key,
    s_retype,
    s_retype,
    s_retype,
    s_rename_key,
    s_duplicate_item,
    s_share,
    s_values,
]


def _set_item(rng: random.Random, data: Any) -> str:
    spots = [p for p, _ in _spots(data) if p]
    path = list(rng.choice(spots)) if spots else ["x"]
    if rng.random() < 0.3:
        path[-1] = str(path[-1]) + "x" if isinstance(path[-1], str) else path[-1] + 7
    key = ""
    for part in path:
        key += f"[{part}]" if isinstance(part, int) else (("." if key else "") + str(part))
    value = rng.choice(NUMBERS + REFS + ["[1, 2", "{a: 1}", "!!python/name:os.system", "", "x"])
    return rng.choice([f"{key}={value}", key, f"{key}[x]=1", f"=..{value}"])


# ------------------------------------------------------------------------------------ the cases
def _folder(workdir: Path, seed: Path) -> Path:
    """The folder of a seed's cases (made once): its neighbours (includes) and files the
    includes may name."""
    folder = workdir / seed.parent.name
    if folder.exists():
        return folder
    (folder / "sub").mkdir(parents=True)
    for other in seed.parent.glob("*.yaml"):
        shutil.copy(other, folder / other.name)
    (folder / "inc.yaml").write_text("[{type: joint_limits}, {type: torque_limits}]\n")
    (folder / "sub" / "inc.yaml").write_text("{type: joint_limits}\n")
    (folder / "inc_broken.yaml").write_text("a: [1, 2\n")
    (folder / "inc_loop.yaml").write_text("a: !include inc_loop.yaml\n")
    (folder / "inc_bytes.yaml").write_bytes(b"a: \xff\xfe\n")
    (folder / "big.yaml").write_text("a: [" + "1, " * 12_000 + "1]\n")
    (workdir / "outside.yaml").write_text("secret: 1\n")
    return folder


@functools.lru_cache(maxsize=64)
def _tree(source: Path) -> Any:
    try:
        return yaml.safe_load(source.read_text())
    except yaml.YAMLError:
        return None


def make_case(index: int, seed: int, files: list[Path], workdir: Path) -> tuple[Case, Path]:
    """Write case ``index`` of a run with ``seed`` into ``workdir``; its case and file."""
    rng = random.Random(f"{seed}:{index}")
    source = rng.choice(files)
    folder = _folder(workdir, source)
    text = source.read_text()
    mutations: list[str] = []
    data = copy.deepcopy(_tree(source)) if rng.random() < 0.45 else None
    if isinstance(data, dict):
        for _ in range(rng.choice([1, 1, 2, 3])):
            mutations.append(rng.choice(STRUCTURE_MUTATIONS)(rng, data))
        try:
            text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=10**6)
        except (yaml.YAMLError, RecursionError, ValueError):
            text = source.read_text()
            mutations.append("(not dumpable: text unchanged)")
    for _ in range(rng.choice([1, 1, 1, 2, 3]) if not mutations else rng.choice([0, 0, 1])):
        mutation = rng.choice(TEXT_MUTATIONS)
        text = mutation(rng, text)
        mutations.append(mutation.__name__)
    raw = text.encode("utf-8", errors="surrogatepass")
    if rng.random() < 0.06:
        i = rng.randrange(len(raw) + 1)
        raw = raw[:i] + rng.choice(BYTES) + raw[i:]
        mutations.append("bytes")
    case = Case(index, str(source.relative_to(ROOT)), mutations)
    if rng.random() < 0.1:
        tree = _tree(source) or {}
        case.sets = [_set_item(rng, tree) for _ in range(rng.choice([1, 2]))]
    path = folder / f"fuzz_{source.name}"
    path.write_bytes(raw)
    return case, path


class _Timeout(Exception):
    pass


def _alarm(signum: int, frame: Any) -> None:
    raise _Timeout


def dry_build(graph: Any) -> None:
    """Build what a run of a validated graph builds, at q0 with each stored value read there:
    the scene, the metrics, and every phase's stack, levels, conditions and paths (no
    simulation)."""
    from wbcf.description import Description
    from wbcf.graph.model import Context
    from wbcf.robot import Robot
    from wbcf.stack import Stack

    robot = Robot(Description(graph.robot, tool=graph.tool, scene=graph.scene_for(0)))
    robot.update(graph.q0, np.zeros(robot.model.nv))
    if graph.metrics is not None:
        graph.metrics()
    ctx = Context(robot=robot, dt=graph.control_dt, store=dict(graph.values))
    if graph.vision is not None:  # the cameras and markers a visual task reads (ctx.vision)
        from wbcf.graph.runner import GraphRunner

        runner = GraphRunner(graph)
        ctx.robot = robot = runner.robot
        robot.update(graph.q0, np.zeros(robot.model.nv))
        graph.vision.runtime(runner, ctx)
    for phase in graph.phases.values():
        for transition in phase.transitions:
            for key, expression in transition.store.items():
                ctx.store[key] = ctx.value(expression)
    for phase in graph.phases.values():
        ctx.phase, ctx.phase_t, ctx.entry_poses = phase.name, 0.0, {}
        Stack(*phase.stack(ctx))
        for transition in phase.transitions:
            start = getattr(transition.condition, "start", None)
            if start is not None:
                start(ctx)
        for active in ctx.paths:
            active.drive(0.0)
        ctx.leave()


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def check(case: Case, path: Path) -> Outcome:
    """Validate one case's file, as ``wbcf validate`` does, and judge what came out."""
    peak = _peak_mb()
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, TIME_LIMIT_S * 3)  # a hang ends here (as "slow")
    start = time.perf_counter()
    kind, detail = "valid", ""
    try:
        graph = load_graph(path, sets=case.sets)
        try:
            dry_build(graph)
        except Exception:  # a file that validated must build its phases
            kind, detail = "unbuildable", traceback.format_exc(limit=-6)[-1500:]
    except _Timeout:
        kind, detail = "slow", "did not end"
    except TaskGraphError as error:
        kind, detail = "located", str(error.problems[0])[:300]
        for problem in error.problems:
            where = problem.location
            if where is None or not where.file or where.line < 1 or where.column < 1:
                kind, detail = "unlocated", str(problem)[:300]
                break
            if not problem.field:
                kind, detail = "unlocated", str(problem)[:300]
                break
            if len(problem.message) > MAX_MESSAGE:
                kind, detail = "long message", f"{len(problem.message)} chars: {str(problem)[:300]}"
                break
    except WbcfError as error:  # a WbcfError that is no TaskGraphError carries no location
        kind, detail = "unlocated", f"{type(error).__name__}: {str(error)[:300]}"
    except Exception:
        kind, detail = "traceback", traceback.format_exc(limit=-6)[-1500:]
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    seconds = time.perf_counter() - start
    if kind in ("valid", "located") and seconds > TIME_LIMIT_S:
        kind, detail = "slow", f"{seconds:.1f} s"
    if kind in ("valid", "located") and _peak_mb() - peak > MEMORY_LIMIT_MB:
        kind, detail = "memory", f"peak memory grew by {_peak_mb() - peak:.0f} MB"
    return Outcome(case, kind, seconds, detail)


def run(cases: int, seed: int, workdir: Path, progress: bool = False) -> list[Outcome]:
    """Run ``cases`` cases of a seeded run in ``workdir``."""
    files = seed_files()
    outcomes = []
    for index in range(cases):
        case, path = make_case(index, seed, files, workdir)
        outcomes.append(check(case, path))
        if progress and (index + 1) % 100 == 0:
            counts = Counter(o.kind for o in outcomes)
            print(f"{index + 1} cases: {dict(counts)}", flush=True)
    return outcomes


def findings(outcomes: list[Outcome]) -> list[Outcome]:
    """The cases that are neither valid nor a located error."""
    return [o for o in outcomes if o.kind not in ("valid", "located")]


def describe(outcome: Outcome) -> str:
    c = outcome.case
    return (
        f"case {c.index} ({c.seed_file}; {', '.join(c.mutations)}; sets {c.sets}): "
        f"{outcome.kind} in {outcome.seconds:.2f} s\n{outcome.detail}"
    )


__all__ = ["Case", "Outcome", "check", "describe", "findings", "make_case", "run", "seed_files"]
