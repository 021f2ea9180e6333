"""``wbcf vs-compare``'s output folder is checked before minutes of runs, as ``wbcf run``'s is."""

from __future__ import annotations

from pathlib import Path

from tests.test_cli_outputs import assert_clean_error, wbcf

#: One test, one scheme, a fraction of a second: enough to write every output.
TINY = ["--tests", "1", "--schemes", "6dvs", "--duration", "0.2", "--no-plots", "--quiet"]


def test_an_out_that_is_a_file_or_cannot_be_written_is_refused_before_the_runs(
    tmp_path: Path,
) -> None:
    file = tmp_path / "results"
    file.write_text("not a folder")
    assert_clean_error(wbcf("vs-compare", *TINY, "--out", str(file)), "is a file")
    assert file.read_text() == "not a folder"
    assert_clean_error(wbcf("vs-compare", *TINY, "--out", "/proc/wbcf-vs"), "cannot create")


def test_an_earlier_comparison_is_kept_unless_overwrite(tmp_path: Path) -> None:
    out = tmp_path / "vs"
    first = wbcf("vs-compare", *TINY, "--out", str(out))
    assert first.returncode == 0, first.stderr
    assert sorted(p.name for p in out.iterdir()) == ["table.md", "vs_compare.json"]
    table = (out / "table.md").read_text()
    assert_clean_error(wbcf("vs-compare", *TINY, "--out", str(out)), "--overwrite")
    again = wbcf("vs-compare", *TINY, "--out", str(out), "--overwrite")
    assert again.returncode == 0, again.stderr
    assert (out / "table.md").read_text() == table  # the same runs, the same table
