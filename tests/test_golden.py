"""Every golden case of every stage, with stability: running a case twice gives the same."""

from __future__ import annotations

from pathlib import Path

import pytest

import re

from tests.golden_harness import GOLDEN, cases, expected_of, run_case, write_expected

_NUMBER = re.compile(rb"-?\d+\.\d+(?:[eE][+-]?\d+)?")


def same_but_last_digit(got: bytes, want: bytes) -> bool:
    """Text equal except decimal numbers that differ by at most one unit in their last written
    digit (6-decimal floats computed on another CPU can round the other way)."""
    if _NUMBER.sub(b"#", got) != _NUMBER.sub(b"#", want):
        return False
    for a, b in zip(_NUMBER.findall(got), _NUMBER.findall(want)):
        if a == b:
            continue
        decimals = len(b.split(b".")[1].split(b"e")[0].split(b"E")[0])
        if abs(float(a) - float(b)) > 1.01 * 10.0 ** -decimals:
            return False
    return True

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
        if got.files[rel] != want.files[rel]:
            assert same_but_last_digit(got.files[rel], want.files[rel]), f"{rel} differs from the golden file"
    again = run_case(case, tmp_path / "run2")
    assert again == got, "a second run gave other output"


def test_last_digit_tolerance_is_one_unit() -> None:
    assert same_but_last_digit(b"x 1.000001 y", b"x 1.000002 y")
    assert not same_but_last_digit(b"x 1.000011 y", b"x 1.000002 y")
    assert not same_but_last_digit(b"x 1.000001 z", b"x 1.000001 y")
