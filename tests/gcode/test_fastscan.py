"""The bulk scanner gives exactly the regular-expression scan's table and slow lines: on
the corpus, on generated near-plain lines (chunked small so that chunk edges and the
forked half are crossed), and on the lines that look plain to a skeleton but are not."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from postproc.gcode import fastpath, fastscan
from postproc.gcode.parser import line_count, parse_text
from postproc.gcode.source import split_lines
from tests.conftest import corpus_params
from tests.gcode.test_fastpath import near_plain_lines



def assert_same(text: str) -> None:
    n = line_count(text)
    assert n == len(split_lines(text))
    want_table, want_slow = fastpath.scan_lines(text, n)
    got = fastscan.scan(text, n)
    assert got is not None
    table, slow = got
    assert slow.tolist() == want_slow
    assert np.array_equal(table.line, want_table.line)
    assert np.array_equal(table.g, want_table.g)
    assert np.array_equal(table.n, want_table.n, equal_nan=True)
    # bit for bit: -0.0 and 0.0 differ, NaN where absent
    assert table.values.shape == want_table.values.shape
    assert np.array_equal(table.values.view(np.int64), want_table.values.view(np.int64))
    assert np.array_equal(table.n.view(np.int64), want_table.n.view(np.int64))


@pytest.fixture
def small_chunks(monkeypatch):
    monkeypatch.setattr(fastscan, "CHUNK_CHARS", 64)


@pytest.mark.parametrize("path", corpus_params("gcode", lambda p: p.read_bytes().isascii()))
def test_corpus_scans_the_same(path: Path) -> None:
    assert_same(path.read_text(encoding="ascii"))


TRICKY = [
    "G1 X1 Y2\nG4 X1 Y2\nG01 X1 Y2\nG0001 X1 Y2\nG1.0 X1 Y2\nG-1 X1 Y2\nG+1 X1 Y2\n",  # G by value
    "N10 G1 X1\nN-10 G1 X1\nN1.5 G1 X1\nN+3 G1 X1\n",  # N plain digits only
    "X1.2.3\nX.\nX-.\nX1-2\nX1+2\nX--1\nX+-1\nX - 1\nX1 2\n",  # not one number
    "#1=5\nX#1\nX#\nG1 X[#1+1]\n#<a> = 2\n",  # parameters: '#' of the text
    "X1234567890123456.5\nX0.1234567890123456789\nX99999999999999999999\nX123456789012345\n",  # long mantissas
    "X-0\nX-0.000\nX+0\nX.5\nX-.5\nX5.\nX007\nX0.1\nX-2.675\n",  # signs, points, rounding
    "g1 x1 y2\nG1X1Y2\nG1  X1\tY2\r\nG1 X1 Y2 \r\n\n\n   \n\r\n",  # case, blanks, CR
    "G1 X1 (comment 5.5)\nG1 X1 ; 2\nG1 X1 *12\n/G1 X1\n%\nO100 sub\nM3 S1000\nT1 M6\n",  # not plain
    "G1 X1 Y2 Z3 A4 B5 C6 U7 V8 W9 I1 J2 K3 R4 E5 F6\nG1 F6 X1\nG2 X1 Y1 I0.5 J0.5\nX1 X2\n",  # order, repeats
    "G1 X1",  # no final line break
    "",
    "\n",
]


@pytest.mark.parametrize("text", TRICKY)
def test_tricky_lines_scan_the_same(text: str, small_chunks) -> None:
    assert_same(text)
    assert_same(text * 50)  # several chunks and both halves


@settings(max_examples=300, deadline=None)
@given(lines=st.lists(near_plain_lines(), min_size=1, max_size=40), tail=st.booleans())
def test_generated_lines_scan_the_same(lines: list[str], tail: bool) -> None:
    fastscan_chunk = fastscan.CHUNK_CHARS
    fastscan.CHUNK_CHARS = 80
    try:
        assert_same("\n".join(lines) + ("\n" if tail else ""))
    finally:
        fastscan.CHUNK_CHARS = fastscan_chunk


_decimal = st.builds(
    lambda sign, whole, frac, point: sign + whole + (("." + frac) if point else ""),
    st.sampled_from(["", "-", "+"]),
    st.text("0123456789", min_size=1, max_size=18),
    st.text("0123456789", min_size=0, max_size=18),
    st.booleans(),
)


@settings(max_examples=300, deadline=None)
@given(numbers=st.lists(_decimal, min_size=1, max_size=30))
def test_numbers_read_as_float_reads_them(numbers: list[str]) -> None:
    """The mantissa / power-of-ten reading is float()'s, bit for bit, long tokens included."""
    text = "".join(f"G1 X{v}\n" for v in numbers)
    table, slow = fastscan.scan(text, len(numbers))
    assert slow.size == 0
    want = np.array([float(v) for v in numbers])
    assert np.array_equal(table.values[:, 0].view(np.int64), want.view(np.int64))


def test_large_program_parses_the_same_as_line_by_line() -> None:
    """Above MIN_CHARS parse_text takes the bulk scanner; the program is the one the regular
    expression scan gives, slow lines cut out of the text included."""
    rng = np.random.default_rng(3)
    body = [f"G1 X{x:.3f} Y{y:.4f} Z{z:.2f} F{f}" for x, y, z, f in zip(*rng.normal(0, 50, (3, 20000)), rng.integers(1, 9000, 20000))]
    body[5000:5000] = ["(a comment)", "G4 P0.5", "M3 S1000", "#1 = 2.5", "G1 X#1"]
    text = "G21 G90\n" + "\n".join(body) + "\nM2\n"
    assert len(text) >= fastscan.MIN_CHARS
    fast = parse_text(text, "big.ngc")
    table, slow = fastpath.scan_lines(text, line_count(text))
    assert np.array_equal(fast.table.values, table.values, equal_nan=True)
    assert np.array_equal(fast.table.line, table.line)
    assert [getattr(it, "line", None) for it in fast.items if not hasattr(it, "first")] == [i + 1 for i in slow]
