"""Fuzzing: mutated corpus files through the parser and the CLI. No unhandled exception;
every error names file, line and column. (A short run here; a long one: bench/fuzz.py.)"""

from __future__ import annotations

from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from postproc.cli import main
from postproc.errors import PostprocError
from postproc.krl import parse_bytes
from tests.conftest import CORPUS

ROOT = Path(__file__).resolve().parent.parent
SEEDS = sorted(p for p in (CORPUS / "krl").glob("*") if p.stat().st_size < 20_000) if (CORPUS / "krl").is_dir() else []
SEEDS += sorted((ROOT / "tests" / "krl" / "data").glob("*")) + [ROOT / "samples" / "wrist_pass.src", ROOT / "samples" / "dat_points.src"]
TOKENS = [b"{", b"}", b"(", b")", b",", b"\n", b"\r\n", b"IF ", b"ENDIF", b"DEF x()", b"END", b"LIN ", b"PTP ", b";FOLD", b"'B01", b'"', b"\x00", b"\xff", b"1e999", b"nan", b"-", b":", b"=", b"#", b"$"]


@st.composite
def mutated(draw) -> bytes:
    data = bytearray(draw(st.sampled_from(SEEDS)).read_bytes())
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.integers(0, 4))
        pos = draw(st.integers(0, max(len(data) - 1, 0)))
        if op == 0 and data:  # bit flip
            data[pos] ^= 1 << draw(st.integers(0, 7))
        elif op == 1:  # truncation
            data = data[:pos]
        elif op == 2:  # inserted token
            data[pos:pos] = draw(st.sampled_from(TOKENS))
        elif op == 3:  # huge numbers
            data[pos:pos] = draw(st.sampled_from([b"9" * 400, b"1e308", b"-0.0000000000001"]))
        else:  # deep nesting
            depth = draw(st.integers(1, 300))
            data[pos:pos] = b"IF TRUE THEN\n" * depth + b"HALT\n" + b"ENDIF\n" * draw(st.integers(0, depth))
    return bytes(data)


def _check_error(exc: PostprocError, text_lines: int) -> None:
    assert exc.span is not None, exc.message
    assert exc.span.line >= 1 and exc.span.column >= 1
    assert exc.span.line <= text_lines + 1


@given(mutated())
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
def test_parser_never_crashes(data: bytes) -> None:
    try:
        parse_bytes(data, "fuzz.src")
    except PostprocError as exc:
        _check_error(exc, data.count(b"\n"))


@given(mutated())
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
def test_cli_never_crashes(tmp_path_factory, data: bytes) -> None:
    tmp = tmp_path_factory.mktemp("fuzz")
    src = tmp / "fuzz.src"
    src.write_bytes(data)
    code = main(["convert", str(src), "--robot", "kuka_kr210_2", "-o", str(tmp / "out"), "--tool", "0,0,300,0,-90,0", "--base", "0,0,0,0,0,0"])
    assert code in (0, 1, 2), code  # 3 would be an internal error
    assert src.read_bytes() == data
    if code != 0:
        assert not (tmp / "out").exists()


def test_long_line_and_deep_nesting() -> None:
    long_line = b"DEF a()\n;" + b"x" * 10_000_000 + b"\nLIN {X 1, Y 2, Z 3, A 0, B 0, C 0}\nEND\n"
    program = parse_bytes(long_line, "long.src")
    assert program.motion_count() == 1
    deep = b"DEF a()\n" + b"IF TRUE THEN\n" * 2000 + b"HALT\n" + b"ENDIF\n" * 2000 + b"END\n"
    assert parse_bytes(deep, "deep.src").statements
    try:
        parse_bytes(b"DEF a()\n" + b"IF TRUE THEN\n" * 2000 + b"END\n", "open.src")
    except PostprocError as exc:
        assert exc.span.line == 2002
    else:  # pragma: no cover
        raise AssertionError("unclosed IFs must be an error")
