"""Emission changes only what must change."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from postproc.krl import emit_bytes, parse_bytes, parse_text
from postproc.krl.emit import aggregate_edits, apply_edits, format_number, row_target_edits
from postproc.krl.ir import Declaration

DATA = Path(__file__).parent / "data"


def test_number_format() -> None:
    assert format_number(24.095) == "24.0950"
    assert format_number(-0.00001) == "0.0000"
    assert format_number(-89.64449) == "-89.6445"
    assert format_number(1e6) == "1000000.0000"


def test_row_rewrite_keeps_every_other_byte() -> None:
    data = (DATA / "crlf_cp1252.src").read_bytes()
    program = parse_bytes(data, "crlf_cp1252.src")
    table = program.motions
    assert len(table) == 2
    values = np.full((1, 12), np.nan)
    values[0, :3] = [1.23456, -2.0, 3.00004]
    edits = row_target_edits(program, np.array([0]), values)
    out = emit_bytes(program, edits)
    expected = data.replace(b"LIN {X 1, Y 2, Z 3, A 0, B 90, C 0}", b"LIN {X 1.2346, Y -2.0000, Z 3.0000, A 0, B 90, C 0}")
    assert out == expected
    assert b"\r\n" in out and b"\xe4\xf6\xfc" in out and out.endswith(b"END")  # CRLF, cp1252, no final newline


def test_status_turn_keep_their_form() -> None:
    text = "DEF a()\nPTP {X 1, Y 2, Z 3, A 0, B 90, C 0, S 'B010', T 'B000010'} C_PTP\nPTP {X 1, Y 2, Z 3, A 0, B 90, C 0, S 6, T 27}\nEND\n"
    program = parse_text(text)
    values = np.full((2, 12), np.nan)
    edits = row_target_edits(program, np.array([0, 1]), values, status=np.array([6, 2]), turn=np.array([35, 1]))
    out = apply_edits(program.text, edits)
    assert "S 'B110', T 'B100011'} C_PTP" in out
    assert "S 2, T 1}" in out


def test_declared_point_rewrite() -> None:
    data = (DATA / "motions.dat").read_bytes()
    program = parse_bytes(data, "motions.dat")
    decl = next(s for s in program.statements if isinstance(s, Declaration) and s.items[0].name == "XP3")
    edits = aggregate_edits(decl.items[0].value, {"X": 1251.123456, "S": 6})
    out = emit_bytes(program, edits).decode()
    assert "DECL E6POS XP3={X 1251.1235,Y -50.5,Z 1450.0,A 0.0,B 90.0,C 0.0,S 'B110',T 'B011011'," in out
    # nothing else moved
    assert len(out) == len(data.decode()) + len("1251.1235") - len("1250.0")


@given(st.lists(st.tuples(st.floats(-3000, 3000), st.floats(-3000, 3000), st.floats(-3000, 3000)), min_size=1, max_size=20))
@settings(max_examples=60, deadline=None)
def test_rewrite_then_reparse_gives_rounded_values(points) -> None:
    body = "\n".join("LIN {X 0.0, Y 0.0, Z 0.0, A 90, B -89.644, C 90} C_DIS" for _ in points)
    program = parse_text(f"DEF t()\n{body}\nEND\n")
    values = np.full((len(points), 12), np.nan)
    values[:, :3] = np.array(points)
    out = apply_edits(program.text, row_target_edits(program, np.arange(len(points)), values))
    again = parse_text(out)
    assert np.allclose(again.motions.values[:, :3], np.array(points), atol=0.5e-4 + 1e-9)
    assert np.array_equal(again.motions.values[:, 3:6], program.motions.values[:, 3:6])
    # stable: writing the re-parsed values again changes nothing
    out2 = apply_edits(again.text, row_target_edits(again, np.arange(len(points)), again.motions.values))
    assert out2 == out
