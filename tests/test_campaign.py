"""Campaigns: sweeps, the local and the Ray executors, streaming, resuming and Ctrl-C.

Every run here is a real task graph in the MuJoCo plant (the erasing application, cut to 3 s),
so the comparisons are between real simulations: the same run spec must give the same summary
on every executor, and the swept value must change what the plant did.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wbcf import apps
from wbcf.errors import ConfigurationError
from wbcf.graph.campaign import (
    RunStore,
    comparable,
    parse_sweep,
    plan,
    run_campaign,
    runs_csv,
    settings,
)
from wbcf.graph.source import TaskGraphError
from wbcf.outputs import OutputError

from .helpers import ctrl_c_as_at_a_terminal

ERASING = str(apps.path("erasing"))
SHORT = ["max_duration=3 s"]
PUSHES = ["values.push=[-8 N],[-12 N]"]
WBCF = [sys.executable, "-m", "wbcf.cli"]


@pytest.fixture(scope="module")
def local_runs() -> list[dict]:
    """2 seeds × 2 pushes of erasing, one after the other in this process."""
    return run_campaign(ERASING, range(2), sets=SHORT, sweeps=PUSHES, jobs=1)


def test_a_sweep_splits_at_top_level_commas_only() -> None:
    assert parse_sweep("values.push=[-8 N, 0 N],[-12 N]") == (
        "values.push",
        ["[-8 N, 0 N]", "[-12 N]"],
    )
    assert parse_sweep("values.label='a,b',c") == ("values.label", ["'a,b'", "c"])
    combos = settings(["values.a=1,2,3", "values.b=x,y"])
    assert len(combos) == 6 and combos[0] == ("values.a=1", "values.b=x")
    assert combos[-1] == ("values.a=3", "values.b=y")
    assert settings([]) == [()]
    for bad, said in [
        ("values.a", "KEY.PATH=VALUE"),
        ("=1,2", "KEY.PATH=VALUE"),
        ("values.a=1,,2", "empty value"),
        ("values.a=1,", "empty value"),
    ]:
        with pytest.raises(ConfigurationError, match=said):
            parse_sweep(bad)
    with pytest.raises(ConfigurationError, match=r"values\.a swept twice"):
        settings(["values.a=1", "values.a=2"])


def test_every_swept_value_is_checked_before_anything_runs() -> None:
    specs = plan(ERASING, range(3), ["nullspace", "hqp"], SHORT, PUSHES)
    assert len(specs) == 12 and len({s.key for s in specs}) == 12
    with pytest.raises(TaskGraphError, match=r"values\.push"):
        plan(ERASING, range(3), sets=SHORT, sweeps=["values.push=[-8 N],[fast]"])


def test_the_swept_push_is_what_the_plant_pressed(local_runs: list[dict]) -> None:
    assert [r["setting"] for r in local_runs] == [["values.push=[-8 N]"]] * 2 + [
        ["values.push=[-12 N]"]
    ] * 2
    for run in local_runs:
        push = 8.0 if "-8 N" in run["setting"][0] else 12.0
        assert run["outcome"] == "failure" and "max_duration" in run["reason"]  # cut short
        assert run["metrics"]["force_mean_N"] == pytest.approx(push, abs=0.05)


def test_a_ray_campaign_equals_the_local_one_run_for_run(local_runs: list[dict]) -> None:
    """4 runs on a local Ray instance (2 CPUs): each summary equal to the local runner's, to
    the last bit, but for the wall time."""
    pytest.importorskip("ray")
    streamed: list[str] = []
    ray_runs = run_campaign(
        ERASING,
        range(2),
        sets=SHORT,
        sweeps=PUSHES,
        jobs=2,
        ray=True,
        on_run=lambda run, done, total: streamed.append(f"{done}/{total}"),
    )
    assert streamed == ["1/4", "2/4", "3/4", "4/4"]
    assert [r["key"] for r in ray_runs] == [r["key"] for r in local_runs]
    for ray_run, local_run in zip(ray_runs, local_runs, strict=True):
        assert comparable(ray_run) == comparable(local_run)


def test_worker_processes_give_the_same_runs(local_runs: list[dict]) -> None:
    runs = run_campaign(ERASING, range(2), sets=SHORT, sweeps=PUSHES, jobs=2)
    assert [comparable(r) for r in runs] == [comparable(r) for r in local_runs]


def test_without_ray_the_error_says_how_to_get_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # what `import ray` meets when absent
    with pytest.raises(ConfigurationError, match=r"wbcf\[ray\].*--jobs"):
        run_campaign(ERASING, range(1), sets=SHORT, ray=True)


def test_a_resumed_campaign_runs_only_what_was_not_finished(
    tmp_path: Path, local_runs: list[dict]
) -> None:
    header = {"file": ERASING, "sets": SHORT}
    store = RunStore(tmp_path, header, resume=False, overwrite=False)
    for run in local_runs[:2]:
        store.add(run)
    with (tmp_path / "runs.jsonl").open("a") as stream:  # a run killed mid-write
        stream.write(json.dumps(local_runs[2])[:57])
    resumed = RunStore(tmp_path, header, resume=True, overwrite=False)
    assert sorted(resumed.runs) == sorted(r["key"] for r in local_runs[:2])
    ran: list[int] = []
    runs = run_campaign(
        ERASING,
        range(2),
        sets=SHORT,
        sweeps=PUSHES,
        store=resumed,
        on_run=lambda run, done, total: ran.append(run["seed"]),
    )
    assert len(ran) == 2  # the two -12 N runs, not the finished ones
    assert [comparable(r) for r in runs] == [comparable(r) for r in local_runs]
    lines = (tmp_path / "runs.jsonl").read_text().splitlines()
    assert len(lines) == 5 and all(json.loads(line) for line in lines)
    with pytest.raises(OutputError, match="another campaign"):
        RunStore(tmp_path, {"file": ERASING, "sets": []}, resume=True, overwrite=False)
    with pytest.raises(OutputError, match="already holds files"):
        RunStore(tmp_path, header, resume=False, overwrite=False)


def test_the_table_has_a_column_per_swept_key_and_metric(local_runs: list[dict]) -> None:
    rows = runs_csv(local_runs).splitlines()
    head = rows[0].split(",")
    assert head[:4] == ["solver", "seed", "values.push", "outcome"]
    assert "force_mean_N" in head and len(rows) == 5
    column = head.index("force_mean_N")
    assert [round(float(r.split(",")[column])) for r in rows[1:]] == [8, 8, 12, 12]


def _run_campaign_cli(*args: str) -> subprocess.Popen[str]:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.Popen(
        [*WBCF, "campaign", ERASING, "--set", SHORT[0], *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        preexec_fn=ctrl_c_as_at_a_terminal,
    )


def test_ctrl_c_keeps_the_finished_runs_and_resume_completes(tmp_path: Path) -> None:
    """SIGINT to a 2-worker campaign once a run has finished: exit 130, no traceback from the
    campaign or its workers, the finished runs on disk; --resume then completes the rest."""
    out = tmp_path / "campaign"
    runs_file = out / "runs.jsonl"
    proc = _run_campaign_cli("--seeds", "6", "--jobs", "2", "--out", str(out))
    # wait for the first finished run on disk, however loaded the machine
    deadline = time.monotonic() + 600
    finished_one = False
    while time.monotonic() < deadline and proc.poll() is None:
        if runs_file.is_file() and len(runs_file.read_text().splitlines()) >= 2:
            finished_one = True
            break
        time.sleep(0.05)
    assert finished_one, "no run finished in 600 s"
    assert proc.poll() is None, "the campaign ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    assert "--resume" in stderr
    finished = len(runs_file.read_text().splitlines()) - 1
    assert 1 <= finished < 6
    assert not (out / "campaign.json").exists()

    resumed = _run_campaign_cli("--seeds", "6", "--jobs", "2", "--out", str(out), "--resume")
    _, stderr = resumed.communicate(timeout=180)
    assert resumed.returncode == 1, stderr  # done; the cut runs do not pass their criteria
    assert f"{finished} runs finished before" in stderr
    assert stderr.count("failure after") == 6 - finished
    data = json.loads((out / "campaign.json").read_text())
    assert [r["seed"] for r in data["runs"]] == list(range(6))
    assert (out / "campaign.png").stat().st_size > 10_000
    assert len((out / "campaign.csv").read_text().splitlines()) == 7
