"""The README's example runs as written and does what it says."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_example_runs_and_reaches_the_target() -> None:
    blocks = python_blocks()
    assert len(blocks) == 1
    assert 15 <= len(blocks[0].strip().splitlines()) <= 40
    namespace: dict[str, object] = {}
    output = io.StringIO()
    with contextlib.redirect_stdout(output):
        exec(compile(blocks[0], str(README), "exec"), namespace)
    assert namespace["error"] < 1e-3  # type: ignore[operator]
    assert "position error after 2 s" in output.getvalue()
    assert all(namespace["log"].ok)  # type: ignore[attr-defined]


def test_readme_commands_exist() -> None:
    text = README.read_text()
    assert "bash .ci/install && .venv/bin/wbcf run peg_in_hole --out out/peg --video" in text
    assert "wbcf demo --out out/demo" in text
    assert "bash .ci/run" in text
    assert (README.parent / ".ci" / "run").is_file()
    assert (README.parent / ".ci" / "install").is_file()
