"""Broken input: a message with file:line:col, the source line and a caret; exit code 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from postproc.cli import main

CASES = [
    # (name, file bytes, line, column, words in the message)
    ("unclosed_def", b"DEF a()\n  LIN {X 1}\n", 2, 12, "DEF ... END is not closed"),
    ("bad_aggregate", b"DEF a()\nLIN {X 1,, Y 2}\nEND\n", 2, 10, "unexpected ','"),
    ("unknown_motion_keyword", b"DEF a()\nLINX {X 1} C_DIS\nEND\n", 2, 6, "unexpected '{'"),
    ("truncated_file", b"DEF a()\nLIN {X 1, Y 2} C_DIS\nIF $IN[1] THEN\n  LIN {X", 4, 9, "end of file"),
    ("nul_bytes", b"DEF a()\nLIN {X 1}\x00\x00\x01\x02\nEND\n", 2, 10, "U+0000"),
    ("empty_file", b"", 1, 1, "empty file"),
    ("aggregate_never_closed", b"DEF a()\nLIN {X 1, Y 2 C_DIS\nEND\n", 2, 15, "unexpected 'C_DIS'"),
    ("unclosed_if", b"DEF a()\nIF $IN[1] THEN\n  HALT\nEND\n", 4, 1, "unexpected 'END'"),
    ("endif_without_if", b"DEF a()\nHALT\nENDIF\nEND\n", 3, 1, "unexpected 'ENDIF'"),
    ("motion_outside_def", b"LIN {X 1, Y 2, Z 3} C_DIS\nDEF a()\nEND\n", 1, 1, "outside DEF"),
    ("missing_then", b"DEF a()\nIF $IN[1]\n  HALT\nENDIF\nEND\n", 2, 10, "end of line"),
    ("garbage_binary", b"DEF a()\n\xff\xfe\x9d\x81junk\nEND\n", 2, 1, "unexpected character"),
    ("unbalanced_parenthesis", b"DEF a()\nBAS(#INITMOV, 0\nEND\n", 2, 16, "end of line"),
    ("bad_number", b"DEF a()\n$VEL.CP = 1.2.3\nEND\n", 2, 15, "unexpected '3'; expected a name"),
    ("unterminated_string", b'DEF a()\nMSG = "hello\nEND\n', 2, 7, "unexpected character"),
]


@pytest.mark.parametrize("name,data,line,column,words", CASES, ids=[c[0] for c in CASES])
def test_broken_input(tmp_path: Path, capsys, name, data, line, column, words) -> None:
    path = tmp_path / f"{name}.src"
    path.write_bytes(data)
    code = main(["parse", str(path)])
    err = capsys.readouterr().err
    assert code == 2
    first = err.splitlines()[0]
    assert first.startswith(f"{path}:{line}:{column}: error: "), err
    assert words in first, err
    assert "Traceback" not in err
    if data.strip():
        lines = err.splitlines()
        assert len(lines) == 3, err
        caret = lines[2]
        assert caret.strip() == "^"
        assert len(caret) - 4 == column  # four blanks of indent, caret under the column
    assert path.read_bytes() == data  # input untouched


def test_unreadable_file(tmp_path: Path, capsys) -> None:
    code = main(["parse", str(tmp_path / "missing.src")])
    err = capsys.readouterr().err
    assert code == 2
    assert "cannot read" in err and "missing.src" in err


def test_several_files_one_bad(tmp_path: Path, capsys) -> None:
    good = tmp_path / "good.src"
    good.write_text("DEF good()\nLIN {X 1} C_DIS\nEND\n")
    bad = tmp_path / "bad.src"
    bad.write_text("DEF bad()\n")
    code = main(["parse", str(good), str(bad)])
    out, err = capsys.readouterr()
    assert code == 2
    assert "good.src: 3 statements, motions: LIN 1" in out
    assert "bad.src:1:10: error" in err
