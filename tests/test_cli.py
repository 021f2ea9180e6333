"""The command line: the demo writes its files; errors are one clear line, not a traceback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from wbcf.cli import main


def test_demo_writes_plot_log_and_summary(tmp_path: Path) -> None:
    assert main(["demo", "--out", str(tmp_path), "--quiet"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["final_position_error_m"] < 1e-3
    assert summary["ticks"] == 3000 and summary["ticks_not_ok"] == 0
    assert summary["max_torque_ratio"] <= 1.0
    png = (tmp_path / "demo.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    log = np.load(tmp_path / "log.npz")
    assert log["q"].shape == (3000, 6) and "errors/pose:flange" in log.files


def test_list_shows_models_and_solvers(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "tx90" in out and "iiwa14" in out and "nullspace" in out and "proxqp" in out


def test_bad_robot_is_one_line_without_traceback(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "wbcf.cli", "demo", "--robot", "ur5", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert "'ur5'" in result.stderr and "'tx90'" in result.stderr
