"""What ``wbcf`` writes, tried by subprocess: Ctrl-C, outputs that cannot be written, an
existing output folder, a closed pipe, progress bars on and off a terminal."""

from __future__ import annotations

import fcntl
import json
import os
import pty
import select
import signal
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import numpy as np
import pytest

from .helpers import ctrl_c_as_at_a_terminal

PRESS = Path(__file__).parent / "graphs" / "press.yaml"
WBCF = [sys.executable, "-m", "wbcf.cli"]
#: A short run of the press graph: 0.3 s simulated, no outcome before (exit status 1).
SHORT = ["--set", "max_duration=0.3 s"]
#: A run that lasts far longer than any test waits (Ctrl-C ends it).
LONG = [
    "--set",
    "max_duration=600 s",
    "--set",
    "phases.hold.transitions[0].when.timeout.after=600 s",
]
#: Generous bound against a hang, not a speed claim.
HANG = 300


def wbcf(*args: str, **kwargs: object) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    return subprocess.run(  # type: ignore[call-overload, no-any-return]
        [*WBCF, *args], capture_output=True, text=True, timeout=HANG, env=env, **kwargs
    )


def assert_clean_error(result: subprocess.CompletedProcess[str], *words: str) -> None:
    """Exit status 2, one 'wbcf: error:' line, no traceback, nothing simulated."""
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("wbcf: error: "), result.stderr
    assert "running" not in result.stderr  # refused before the simulation started
    for word in words:
        assert word in lines[0], (word, lines[0])


def test_ctrl_c_saves_what_was_simulated_with_outcome_interrupted(tmp_path: Path) -> None:
    out = tmp_path / "run"
    process = subprocess.Popen(
        [*WBCF, "run", str(PRESS), *LONG, "--out", str(out), "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=ctrl_c_as_at_a_terminal,
    )
    assert process.stderr is not None
    started = process.stderr.readline()  # printed just before the simulation starts
    assert "running" in started, started
    time.sleep(3.0)  # let it simulate a while
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=HANG)
    assert process.returncode == 130, (process.returncode, stderr)
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "interrupted"
    assert "interrupted" in summary["reason"]
    log = np.load(out / "log.npz")
    ticks = len(log["t"])
    assert ticks > 10  # it had simulated something, and all of it is saved
    assert summary["duration_s"] == pytest.approx(log["t"][-1])
    assert log["q"].shape == (ticks, 6) and np.isfinite(log["tau"]).all()
    assert (out / "run.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "interrupted" in stdout
    # nothing half-written is left beside the results
    assert sorted(p.name for p in out.iterdir()) == ["log.npz", "run.png", "summary.json"]


def test_out_that_is_a_file_is_refused_before_the_run(tmp_path: Path) -> None:
    file = tmp_path / "results"
    file.write_text("not a folder")
    assert_clean_error(wbcf("run", str(PRESS), *SHORT, "--out", str(file)), "is a file")
    assert file.read_text() == "not a folder"


def test_out_that_cannot_be_written_is_refused_before_the_run(tmp_path: Path) -> None:
    # /proc takes no new folders, even for root (a chmod would not stop root)
    assert_clean_error(
        wbcf("run", str(PRESS), *SHORT, "--out", "/proc/wbcf-results"), "cannot create"
    )
    # a campaign's --json is checked before its runs
    assert_clean_error(
        wbcf("campaign", str(PRESS), "--seeds", "1", "--json", "/proc/wbcf/runs.json", *SHORT),
        "--json",
    )


def test_other_unusable_outputs_are_refused_in_process(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from wbcf.cli import main

    file = tmp_path / "results"
    file.write_text("not a folder")
    video = tmp_path / "a-folder.mp4"
    video.mkdir()
    cases = [
        (["run", str(PRESS), "--out", str(file / "sub")], "cannot create"),
        (["run", str(PRESS), "--out", str(tmp_path / "r"), "--video", str(video)], "is a folder"),
        (["demo", "--out", str(file), "--quiet"], "is a file"),
    ]
    for argv, words in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("wbcf: error: ") and words in err and "running" not in err, err
    assert not (tmp_path / "r").exists()


def test_existing_out_folder_is_refused_unless_overwrite(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text('{"outcome": "from an older run"}')
    (out / "run.png").write_text("an older plot")
    (out / "notes.txt").write_text("mine")
    assert_clean_error(wbcf("run", str(PRESS), *SHORT, "--out", str(out)), "--overwrite")
    assert json.loads((out / "summary.json").read_text())["outcome"] == "from an older run"
    result = wbcf("run", str(PRESS), *SHORT, "--out", str(out), "--overwrite", "--quiet")
    assert result.returncode == 1, result.stderr  # no outcome within 0.3 s: a failure
    assert "Traceback" not in result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "failure" and summary["duration_s"] == pytest.approx(0.298)
    assert (out / "run.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "notes.txt").read_text() == "mine"  # not a run's file: kept
    assert sorted(p.name for p in out.iterdir()) == [
        "log.npz",
        "notes.txt",
        "run.png",
        "summary.json",
    ]


def test_closed_pipe_exits_quietly() -> None:
    read, write = os.pipe()
    os.close(read)  # the reader is gone before anything is written (wbcf list | head -0)
    try:
        result = subprocess.run(
            [*WBCF, "list"], stdout=write, stderr=subprocess.PIPE, text=True, timeout=HANG
        )
    finally:
        os.close(write)
    assert result.returncode == 141, result.stderr
    assert result.stderr == "", result.stderr


def _stderr_bytes_of_a_run(out: Path, terminal: bool) -> bytes:
    """Everything a short run writes on stderr, to a pipe or to a pseudo-terminal."""
    args = [*WBCF, "run", str(PRESS), *SHORT, "--out", str(out)]
    if not terminal:
        return subprocess.run(args, capture_output=True, timeout=HANG).stderr
    leader, follower = pty.openpty()
    # a terminal of 24 × 120 characters (a new pty has none: tqdm would draw nothing)
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))
    process = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=follower)
    os.close(follower)
    data = b""
    deadline = time.monotonic() + HANG
    while time.monotonic() < deadline:
        ready, _, _ = select.select([leader], [], [], 1.0)
        if ready:
            try:
                chunk = os.read(leader, 65536)
            except OSError:  # the follower closed: the process is done
                break
            if not chunk:
                break
            data += chunk
        elif process.poll() is not None:
            break
    process.wait(timeout=HANG)
    os.close(leader)
    return data


def test_progress_is_drawn_only_on_a_terminal(tmp_path: Path) -> None:
    piped = _stderr_bytes_of_a_run(tmp_path / "piped", terminal=False)
    assert b"\r" not in piped and b"tick/s" not in piped and b"tick]" not in piped, piped
    assert len(piped) < 300, piped  # the one line saying the run started
    on_terminal = _stderr_bytes_of_a_run(tmp_path / "tty", terminal=True)
    assert b"\r" in on_terminal and b"150/150" in on_terminal, on_terminal[-400:]


def test_a_run_with_video_writes_it_from_a_worker_and_says_where_the_time_went(
    tmp_path: Path,
) -> None:
    """0.3 s simulated: 1 + 9 frames (30 fps), drawn by the render worker, and the time
    breakdown (simulate, render, plot) as the last line."""
    import imageio.v2 as imageio

    video = tmp_path / "press.mp4"
    result = wbcf("run", str(PRESS), *SHORT, "--out", str(tmp_path / "r"), "--video", str(video))
    assert result.returncode == 1, result.stderr  # no outcome within 0.3 s
    reader = imageio.get_reader(video, format="FFMPEG")
    try:
        assert reader.count_frames() == 10
    finally:
        reader.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["press.mp4", "r"]  # no temporary
    last = result.stdout.strip().splitlines()[-1]
    assert last.startswith("time: simulate ") and ", render " in last and ", plot " in last, last
    seconds = [float(word) for word in last.replace(",", " ").split() if word[0].isdigit()]
    assert len(seconds) == 4 and all(s >= 0 for s in seconds), last
