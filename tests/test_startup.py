"""Start-up: what each command imports (issue 15 item 2). No timing here (bench/bench_startup.py
measures it); these tests catch an edit that brings a heavy import back into a light path."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

#: Modules ``wbcf --help`` and ``import wbcf`` must not import.
HEAVY = (
    "mujoco",
    "pinocchio",
    "trimesh",
    "fcl",
    "matplotlib",
    "cv2",
    "scipy",
    "numpy",
    "proxsuite",
    "qpsolvers",
    "wbcf.vision",
    "wbcf.robot",
    "wbcf.sim",
)
#: Modules that listing and validating (which may load a robot) must still not import.
UNUSED_BY_LIST_AND_VALIDATE = (
    "trimesh",
    "matplotlib",
    "cv2",
    "wbcf.vision",
    "wbcf.plots",
    "wbcf.loop",
    "wbcf.graph.runner",
)


def run_cli(argvs: list[list[str]], watched: tuple[str, ...]) -> tuple[list[str], str]:
    """Run ``wbcf.cli.main`` on each argv in one fresh interpreter; the watched modules it
    imported and what it printed."""
    code = f"""
import contextlib, io, json, sys
import wbcf.cli
out = io.StringIO()
for argv in {argvs!r}:
    with contextlib.redirect_stdout(out):
        try:
            status = wbcf.cli.main(argv)
        except SystemExit as done:
            status = done.code
    assert status in (0, None), (argv, status)
print(json.dumps([sorted(m for m in {watched!r} if m in sys.modules), out.getvalue()]))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    imported, printed = json.loads(done.stdout.splitlines()[-1])
    return imported, printed


def test_help_imports_nothing_heavy() -> None:
    commands = ["demo", "list", "run", "campaign", "validate", "graph"]
    imported, printed = run_cli([["--help"]] + [[c, "--help"] for c in commands], HEAVY)
    assert imported == []
    assert "vs-compare" in printed  # the top-level help lists every subcommand
    for command in commands:
        assert f"usage: wbcf {command}" in printed
    assert "--solver" in printed and "--overwrite" in printed


def test_vs_compare_options_are_added_when_it_is_used() -> None:
    imported, printed = run_cli([["vs-compare", "--help"]], ("wbcf.vision",))
    assert imported == ["wbcf.vision"]  # its choices are the vision package's tests and schemes
    assert "usage: wbcf vs-compare" in printed
    assert "--tests" in printed and "--schemes" in printed and "6dvs" in printed
    assert "Chapter 6 reproduced" in printed  # its description, set by configure_parser


def test_import_wbcf_is_light_and_its_names_still_resolve() -> None:
    code = f"""
import json, sys
import wbcf
light = sorted(m for m in {HEAVY!r} if m in sys.modules)
names = {{name: getattr(wbcf, name).__module__ for name in wbcf.__all__ if name[0].isupper()}}
print(json.dumps([light, names, sorted(set(wbcf.__all__) - set(dir(wbcf)))]))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    light, modules, undiscoverable = json.loads(done.stdout)
    assert light == []
    assert modules["Robot"] == "wbcf.robot" and modules["HQPSolver"] == "wbcf.solvers.hqp"
    assert modules["WbcfError"] == "wbcf.errors"
    assert undiscoverable == []
    import wbcf

    with pytest.raises(AttributeError, match="no attribute 'Robott'"):
        _ = wbcf.Robott  # type: ignore[attr-defined]


@pytest.mark.parametrize("argv", [["list"], ["validate", "erasing"]], ids=["list", "validate"])
def test_list_and_validate_leave_plots_vision_and_meshes_out(argv: list[str]) -> None:
    # list prints the QP backends (qpsolvers, which needs scipy); validate needs no scipy
    unused = UNUSED_BY_LIST_AND_VALIDATE + (("scipy",) if argv[0] == "validate" else ())
    imported, printed = run_cli([argv], unused)
    assert imported == []
    assert ("ok — 4 phases" in printed) if argv[0] == "validate" else ("QP backends" in printed)


def test_list_finds_the_qp_backends_qpsolvers_finds() -> None:
    """``wbcf list`` finds the installed QP backends without importing them (qpsolvers
    imports them all, and scipy): the same names as qpsolvers."""
    import qpsolvers

    from wbcf.cli import installed_qp_backends

    assert installed_qp_backends() == sorted(qpsolvers.available_solvers)
