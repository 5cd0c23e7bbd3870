"""Every golden case of every stage, with stability: running a case twice gives the same."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.golden_harness import GOLDEN, cases, expected_of, run_case, write_expected

ALL_CASES = [c for stage in sorted(p.name for p in GOLDEN.iterdir() if p.is_dir()) for c in cases(stage)]


@pytest.mark.parametrize("case", ALL_CASES, ids=lambda c: f"{c.parent.name}/{c.name}")
def test_golden(case: Path, tmp_path: Path, update_golden: bool) -> None:
    (tmp_path / "run1").mkdir()
    (tmp_path / "run2").mkdir()
    got = run_case(case, tmp_path / "run1")
    if update_golden:
        write_expected(case, got)
        pytest.fail(f"golden files of {case} rewritten: review the diff (git diff {case}) and commit it")
    want = expected_of(case)
    assert got.exit_code == want.exit_code
    assert got.stdout.decode(errors="replace") == want.stdout.decode(errors="replace")
    assert got.stderr.decode(errors="replace") == want.stderr.decode(errors="replace")
    assert sorted(got.files) == sorted(want.files)
    for rel in want.files:
        assert got.files[rel] == want.files[rel], f"{rel} differs from the golden file"
    again = run_case(case, tmp_path / "run2")
    assert again == got, "a second run gave other output"
