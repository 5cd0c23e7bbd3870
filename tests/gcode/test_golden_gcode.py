"""G-code in, KRL out: every golden case (tests/gcode/golden), and a second run gives the same."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.gcode.golden import cases, expected, run, write_expected


@pytest.mark.parametrize("case", cases(), ids=lambda c: c.name)
def test_golden_gcode(case: Path, tmp_path: Path, update_golden: bool) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    got = run(case, tmp_path / "a")
    if update_golden:
        write_expected(case, got)
        pytest.fail(f"golden files of {case} rewritten: review the diff (git diff {case}) and commit it")
    want = expected(case)
    assert sorted(got) == sorted(want)
    for rel in want:
        assert got[rel].decode(errors="replace") == want[rel].decode(errors="replace"), f"{case.name}/{rel}"
    assert run(case, tmp_path / "b") == got, "a second run gave other output"
