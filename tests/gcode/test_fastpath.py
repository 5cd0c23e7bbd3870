"""The fast path is an optimisation, not a second definition: every line it takes parses
to the same words with the grammar, and a program interprets to the same toolpath with
and without it (the vectorized runs against the block-by-block interpreter)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from postproc.errors import InputError
from postproc.gcode import Options, fastpath, interpret, parse_file, parse_text
from postproc.gcode.ir import BadLine, Block, Rows, block_words
from postproc.gcode.parser import parse_line
from tests.conftest import corpus_params

FIELDS = ("line", "motion", "end", "centre", "turns", "plane", "feed", "tool_length")


def fast_lines(program) -> dict[int, tuple]:
    out = {}
    for item in program.items:
        if isinstance(item, Rows):
            for row in range(item.first, item.stop):
                out[int(program.table.line[row])] = program.table.row_words(row)
    return out


def same_toolpath(a, b) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True) for k in FIELDS) and a.events == b.events


def interpret_or_error(program, options: Options = Options()):
    try:
        return interpret(program, options)
    except InputError as exc:
        return exc.render()


@pytest.mark.parametrize("path", corpus_params("gcode"))
def test_corpus_lines_equal_grammar(path: Path) -> None:
    program = parse_file(path)
    lines = program.text.split("\n")
    taken = fast_lines(program)
    step = max(1, len(taken) // 4000)  # large files: every step-th taken line
    for k, (line, words) in enumerate(sorted(taken.items())):
        if k % step:
            continue
        block = parse_line(lines[line - 1], line, str(path))
        assert isinstance(block, Block), f"{path.name}:{line}: the grammar refuses a fast line"
        assert block_words(block) == words, f"{path.name}:{line}: {lines[line - 1]!r}"


SMALL = corpus_params("gcode", lambda p: p.stat().st_size < 60_000)


@pytest.mark.parametrize("path", SMALL)
def test_corpus_interprets_the_same_without_fast_path(path: Path) -> None:
    fast = interpret_or_error(parse_file(path))
    slow = interpret_or_error(parse_file(path, use_fast_path=False))
    if isinstance(fast, str) or isinstance(slow, str):
        assert fast == slow
    else:
        assert same_toolpath(fast, slow)


PROGRAMS = [
    "G21 G90 G0 X0 Y0\nG1 X10 Y5 F300\nX20\nY10 Z-1\nG2 X30 Y10 I5 J0\nG3 X20 Y10 R5\nG0 Z5\nM2\n",
    "G20 G91 G0 X1\nG1 X1 Y1 F10\nX-1\nG2 X1 Y0 I0.5\nI-0.5 J0\nG90\nG1 X0 Y0\nM2\n",
    "G21 G18 G1 X5 Z5 F100\nG2 X10 Z5 I2.5 K0\nG19 G3 Y5 Z10 J2.5 K2.5\nM2\n",
    "G21 G10 L2 P1 X100 Y50\nG0 X0 Y0\nG1 X1 F100\nG55 X2\nG92 X0\nX1\nM2\n",
    "G21 G93 G1 X10 F2\nG1 X20 Y5 F4\nG2 X30 Y5 I5 J0 F1\nG94 G1 X0 F500\nM2\n",
    "G21 F100\nG81 X1 Y1 Z-1 R1\nX2\nX3 Y3\nG80\nG1 X0\nM2\n",
    "G21 G1 X1 F100\nG2 X1 Y0 I1 J0 P3\nG2 X3 Y0 R1\nG2 X1 Y0 R-1\nM2\n",
    "G21 G90.1 G0 X10 Y0\nG3 X0 Y10 I0 J0 F100\nX10 Y0 I0 J0\nM2\n",
]


@pytest.mark.parametrize("text", PROGRAMS)
def test_programs_interpret_the_same_without_fast_path(text: str) -> None:
    fast = interpret_or_error(parse_text(text, "p.ngc"))
    slow = interpret_or_error(parse_text(text, "p.ngc", use_fast_path=False))
    assert not isinstance(fast, str), fast
    assert same_toolpath(fast, slow)


ERRORS = [
    "G21 X1\n",  # axis words without a motion mode
    "G21 G1 X1\n",  # zero feed
    "G21 G2 X1 Y1 F100\n",  # no centre
    "G21 G2 X10 Y0 I1 J0 F100\n",  # radius mismatch
    "G21 G1 X1 F100\nG2 X1 Y1 R0.1\n",  # R too small
    "G21 G17 G2 X1 Y0 I0.5 K0 F100\n",  # K in the XY plane
    "G21 G1 X1 I1 F100\n",  # I on a line
    "G21 G1 X1 F100\nG93\nG1 X2\n",  # inverse time without F
]


UVW_PROGRAMS = [  # U V W words: axes of a machine that maps them to external axes
    "G21 G90 G0 X0 Y0 U0\nG1 X10 U100 F300\nX20 U200\nU250\nG91 U-10\nX1 V2 W3\nG90\nG2 X30 Y0 I4.5 J0 U300\nM2\n",
    "G20 G91 G0 X1 U1\nG1 U1 F10\nG21 U10\nG90 G1 X0 U0\nG92 U5\nG1 U6\nG92.1\nG1 U1\nM2\n",
    "G21 G10 L2 P1 X100 U50\nG0 X0 U0\nG1 U1 F100\nG55 U2\nG53 G0 U7\nM2\n",
]


@pytest.mark.parametrize("text", UVW_PROGRAMS)
def test_uvw_programs_interpret_the_same_without_fast_path(text: str) -> None:
    options = Options(linear_axes="uvw")
    fast = interpret_or_error(parse_text(text, "p.ngc"), options)
    slow = interpret_or_error(parse_text(text, "p.ngc", use_fast_path=False), options)
    assert not isinstance(fast, str), fast
    assert same_toolpath(fast, slow) and np.array_equal(fast.uvw, slow.uvw)
    assert any(isinstance(it, Rows) for it in parse_text(text, "p.ngc").items)  # the U lines are fast rows


UVW_ERRORS = [
    "G21 G1 X1 U1 F100\n",  # U not mapped
    "G21 G1 X1 F100\nX2\nG1 X3 W1\n",  # W not mapped, later in a run
    "G21 G1 X1 F-1\nX2 U1\n",  # an earlier row's error comes first
    "G21 U1\n",  # U without a motion mode: refused as an axis nobody maps
]


@pytest.mark.parametrize("text", UVW_ERRORS)
def test_uvw_errors_are_the_same_without_fast_path(text: str) -> None:
    fast = interpret_or_error(parse_text(text, "e.ngc"))
    slow = interpret_or_error(parse_text(text, "e.ngc", use_fast_path=False))
    assert isinstance(fast, str) and fast == slow


@pytest.mark.parametrize("text", ERRORS)
def test_errors_are_the_same_without_fast_path(text: str) -> None:
    fast = interpret_or_error(parse_text(text, "e.ngc"))
    slow = interpret_or_error(parse_text(text, "e.ngc", use_fast_path=False))
    assert isinstance(fast, str) and fast == slow


# ---------------------------------------------------------------- generated lines

_num = st.one_of(
    st.integers(-99999, 99999).map(str),
    st.floats(-9999, 9999, allow_nan=False).map(lambda v: f"{v:.4f}"),
    st.sampled_from(["0", "-0", ".5", "-.5", "5.", "+3", "007", "1.2.3", "-", "1e3", " 1", "1 .5"]),
)
_letter = st.sampled_from(list("XYZABCUVWIJKREFxyzuvwijkrfGgMSTPQNn@"))
_blank = st.sampled_from(["", " ", "  ", "\t"])


@st.composite
def near_plain_lines(draw) -> str:
    parts = [draw(_blank)]
    if draw(st.booleans()):
        parts.append(draw(st.sampled_from(["N", "n"])) + draw(_blank) + str(draw(st.integers(0, 9999))) + draw(_blank))
    if draw(st.booleans()):
        parts.append(draw(st.sampled_from(["G", "g"])) + draw(_blank)
                     + draw(st.sampled_from(["0", "1", "2", "3", "00", "01", "02", "03", "000", "1.0", "4", "17", "0 1"])) + draw(_blank))
    for _ in range(draw(st.integers(0, 6))):
        parts.append(draw(_letter) + draw(_blank) + draw(_num) + draw(_blank))
    parts.append(draw(st.sampled_from(["", "", "\r", " (c)", " ;x", "*12"])))
    return "".join(parts)


@settings(max_examples=400, deadline=None)
@given(lines=st.lists(near_plain_lines(), min_size=1, max_size=8))
def test_generated_lines_equal_grammar(lines: list[str]) -> None:
    """For lines that are plain or nearly so: what the fast path takes is what the grammar
    gives; what it leaves goes to the grammar (and parses or fails there)."""
    text = "\n".join(lines) + "\n"
    table, slow = fastpath.scan(text, len(lines))
    taken = {int(table.line[r]): table.row_words(r) for r in range(len(table))}
    for k, line in enumerate(lines, 1):
        if k in taken:
            block = parse_line(line, k)
            assert isinstance(block, Block), repr(line)
            assert block_words(block) == taken[k], repr(line)
        elif k - 1 not in slow:
            assert parse_line(line, k) is None, repr(line)  # a blank line
        else:
            assert isinstance(parse_line(line, k), (Block, BadLine, type(None))), repr(line)
