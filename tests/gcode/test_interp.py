"""The interpreter on programs whose results are derived by hand (they need no rs274)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from postproc.errors import InputError
from postproc.gcode import (
    Options,
    ToolEntry,
    interpret,
    interpret_file,
    parse_text,
    points_csv,
    write_points_csv,
)
from postproc.gcode.dialects import detect_dialect
from postproc.gcode.files import load_tool_table, load_var_file, parse_offsets
from tests.conftest import CORPUS, ROOT, corpus_dir

SAMPLES = ROOT / "samples" / "gcode"
EXPECTED = Path(__file__).parent / "expected"


def run(text: str, **options):
    return interpret(parse_text(text, "t.ngc"), Options(**options))


def refuse(text: str, **options) -> InputError:
    with pytest.raises(InputError) as info:
        run(text, **options)
    return info.value


def test_demo_part_matches_the_hand_derived_points(tmp_path: Path) -> None:
    out = tmp_path / "p.csv"
    tp = write_points_csv(SAMPLES / "demo_part.ngc", out)
    assert out.read_text() == (EXPECTED / "demo_part.points.csv").read_text()
    dwell = [e for e in tp.events if e.kind == "dwell"]
    assert [(e.line, e.value) for e in dwell] == [(23, 0.5)]
    kinds = [e.kind for e in tp.events]
    assert kinds.count("spindle") == 2 and kinds.count("coolant") == 2 and kinds[-1] == "end"


def test_points_csv_columns_and_precision() -> None:
    tp = run("G21 G0 X1.23456789 Y-0.0000001\nG1 X2 F123.4567891\nM2\n")
    lines = points_csv(tp).splitlines()
    assert lines[0] == "line,motion,x,y,z,rot_a,rot_b,rot_c,feed,cx,cy,cz,dir"
    assert lines[1] == "1,G0,1.234568,0.000000,0.000000,0.000000,0.000000,0.000000,,,,,"
    assert lines[2] == "2,G1,2.000000,0.000000,0.000000,0.000000,0.000000,0.000000,123.456789,,,,"


def test_inch_program_gives_millimetres() -> None:
    tp = run("G20 G0 X1 Y2\nG1 X2 F10\nG2 X3 Y2 I0.5 J0\nM2\n")
    assert np.allclose(tp.end[:, :3], [[25.4, 50.8, 0], [50.8, 50.8, 0], [76.2, 50.8, 0]])
    assert np.allclose(tp.feed[1:], 254.0)  # 10 inch/min
    assert np.allclose(tp.centre[2], [63.5, 50.8, 0])
    prog, inch = tp.program_xyz()
    assert inch.all() and np.allclose(prog[2, :3], [3, 2, 0])


def test_feed_number_survives_a_unit_change() -> None:
    """LinuxCNC keeps the F number when G20/G21 change: F100 then G20 is 100 inch/min."""
    tp = run("G21 F100\nG20\nG1 X1\nM2\n")
    assert tp.feed[0] == pytest.approx(2540.0)


def test_arc_r_forms_and_turns() -> None:
    tp = run("G21 G0 X0 Y0\nG2 X10 Y0 R5 F100\nG2 X0 Y0 R-5\nG3 X0 Y0 I5 J0 P3 Z-6\nM2\n")
    assert np.allclose(tp.centre[1], [5, 0, 0]) and tp.turns[1] == -1
    # R-5 (more than 180 degrees) from (10, 0) to (0, 0): centre (5, 0), the same circle
    assert np.allclose(tp.centre[2], [5, 0, 0]) and tp.turns[2] == -1
    assert tp.turns[3] == 3 and np.allclose(tp.end[3, :3], [0, 0, -6])
    assert tp.feed[3] == 100.0


def test_planes_and_absolute_centres() -> None:
    tp = run("G21 G90.1 G0 X10 Y0\nG3 X0 Y10 I0 J0 F60\nG19 G0 X0 Y0 Z0\nG2 Y0 Z10 J0 K5\nM2\n")
    assert np.allclose(tp.centre[1], [0, 0, 0]) and tp.turns[1] == 1
    assert tp.plane[3] == 2 and np.allclose(tp.centre[3], [0, 0, 5])


def test_inverse_time_feed_is_converted_per_block() -> None:
    tp = run("G21 G0 X0 Y0\nG93 G1 X30 Y40 F2\nG2 X50 Y40 I10 J0 F1\nM2\n")
    assert tp.feed[1] == pytest.approx(100.0)  # 50 mm in 1/2 min
    assert tp.feed[2] == pytest.approx(10 * math.pi)  # half a circle of radius 10 in 1 min


def test_feed_per_revolution() -> None:
    tp = run("G21 G95 S1000 M3\nG1 X10 F0.1\nM2\n")
    assert tp.feed[0] == pytest.approx(100.0)


def test_work_offsets_from_options_and_g92() -> None:
    offsets = parse_offsets("G54=10,20,0;G55=100,0,5")
    tp = run("G21 G54 G0 X0 Y0\nG55 G0 X0 Y0 Z0\nG92 X5\nG0 X0\nG53 G0 X1 Y1 Z1\nM2\n", offsets=offsets)
    assert np.allclose(tp.end[:, :3], [[10, 20, 0], [100, 0, 5], [95, 0, 5], [1, 1, 1]])
    prog, _ = tp.program_xyz()
    assert np.allclose(prog[2, :3], [0, 0, 0])


def test_work_offsets_from_a_var_file(tmp_path: Path) -> None:
    var = tmp_path / "p.var"
    var.write_text("5221 10.0\n5222 -5.0\n5241 1.0\n")
    tp = run("G21 G0 X0 Y0\nG55 G0 X0\n#1=#5221\nG0 Y#1\nM2\n", parameters=load_var_file(var))
    assert np.allclose(tp.end[:, :2], [[10, -5], [1, -5], [1, 10]])


def test_tool_length_offset_from_a_tool_table() -> None:
    table = load_tool_table(SAMPLES / "tools.tbl")
    assert table[2] == ToolEntry(z=75.5, diameter=10.0)
    tp = run("G21 G0 Z100\nT2 M6\nG43 H2\nG0 X1\nG49\nG0 X2\nM2\n", tool_table=table)
    # G43 moves the tip frame down by the length: the same machine position is Z 24.5 of the tip
    assert np.allclose(tp.end[1, :3], [1, 0, 24.5]) and np.allclose(tp.tool_length[1], [0, 0, 75.5])
    assert np.allclose(tp.end[2, :3], [2, 0, 100.0]) and not tp.tool_length[2].any()
    assert [e.value for e in tp.events if e.kind == "tool_change"] == [2.0]


def test_g43_without_a_tool_table_warns() -> None:
    tp = run("G21 T5 M6 G43\nG0 Z1\nM2\n")
    assert tp.warnings and "no tool table" in tp.warnings[0][1]
    err = refuse("G21 T5 M6 G43\nM2\n", tool_table={1: ToolEntry(1.0)})
    assert "tool 5 is not in the tool table" in err.message


def test_dwell_by_dialect() -> None:
    for dialect, text, seconds in [("linuxcnc", "G4 P1.5", 1.5), ("fanuc", "G4 P1500", 1.5), ("fanuc", "G4 X2", 2.0),
                                   ("marlin", "G4 P250", 0.25), ("marlin", "G4 S3", 3.0), ("grbl", "G4 P0.2", 0.2)]:
        tp = run(f"G21\n{text}\nM2\n", dialect=dialect)
        assert [e.value for e in tp.events if e.kind == "dwell"] == [seconds], (dialect, text)


def test_dialect_detection() -> None:
    assert detect_dialect(";FLAVOR:Marlin\nG1 X1 E0.1\n") == "marlin"
    assert detect_dialect("%\nO1234 (PART)\nG0 X1\n") == "fanuc"
    assert detect_dialect("G21\nG0 X1\n") == "linuxcnc"
    cura = CORPUS / "gcode" / "lhalb__cura_g-code_converter__data__EVT_v4.gcode"
    if cura.is_file():
        tp = interpret_file(cura)  # auto: marlin, E words and M104 & co. are not motion
        assert tp.dialect == "marlin" and len(tp) > 100


def test_m_codes_become_events() -> None:
    tp = run("G21 M3 S2000\nM8\nM62 P3\nM100 P1 Q2\nM0\nM5 M9\nM30\nG0 X5\n")
    kinds = [(e.kind, e.text) for e in tp.events]
    assert ("spindle", "M3") in kinds and ("coolant", "M8") in kinds and ("output", "M62") in kinds
    assert ("mcode", "M100") in kinds and ("stop", "M0") in kinds and kinds[-1] == ("end", "M30")
    assert len(tp) == 0  # nothing after M30 runs


def test_lines_after_the_end_are_not_read() -> None:
    tp = run("G21 G0 X1\nM2\nDEF REAL this is never read\n")
    assert len(tp) == 1


def test_percent_delimits_the_program() -> None:
    tp = run("%\nG21 G0 X1\n%\nG0 X99\n")
    assert len(tp) == 1 and tp.events[-1].kind == "end"


def test_block_delete_switch() -> None:
    text = "G21\n/G0 X5\nG0 X1\nM2\n"
    assert len(run(text)) == 2
    assert len(run(text, block_delete=True)) == 1


def test_polar_coordinates() -> None:
    tp = run("G21 G0 @10 ^90\nG1 ^180 F100\nG91 G1 @5\nM2\n")
    assert np.allclose(tp.end[:, :2], [[0, 10], [-10, 0], [-15, 0]], atol=1e-12)


def test_canned_drilling_cycle() -> None:
    tp = run("G21 G0 X0 Y0 Z10\nG98 G81 X5 Y5 Z-2 R1 F100\nG80\nM2\n")
    assert np.allclose(tp.end[:, :3], [[0, 0, 10], [5, 5, 10], [5, 5, 1], [5, 5, -2], [5, 5, 10]])
    assert list(tp.motion) == [0, 0, 0, 1, 0]


def test_parameters_and_expressions() -> None:
    tp = run("G21 #1=3 #<w>=[#1*2]\nG0 X#1 Y[#<w>+1] Z[SQRT[16]]\n#<_g>=[ATAN[1]/[1]]\nG0 A#<_g>\nM2\n")
    assert np.allclose(tp.end[0, :3], [3, 1, 4])  # #<w> was set from the old #1 (0) on the same line
    assert tp.end[1, 3] == pytest.approx(45.0)


def test_subroutine_in_another_file(tmp_path: Path) -> None:
    (tmp_path / "square.ngc").write_text("o<square> sub\nG1 X#1 F100\nG1 Y#1\no<square> endsub\nM2\n")
    main = tmp_path / "main.ngc"
    main.write_text("G21 G0 X0 Y0\no<square> call [7]\nG0 Z5\nM2\n")
    tp = interpret_file(main)
    assert np.allclose(tp.end[:, :3], [[0, 0, 0], [7, 0, 0], [7, 7, 0], [7, 7, 5]])


def test_endless_loops_are_refused() -> None:
    err = refuse("G21\no1 while [1]\nG0 X1\no1 endwhile\nM2\n", max_blocks=10000)
    assert "endless loop" in err.message


REFUSALS = [
    ("G21 G41 D1\n", "1:5", "cutter radius compensation"),
    ("G21\nG38.2 Z-5 F10\n", "2:1", "probing"),
    ("G21\nG1 X1\n", "2:1", "zero feed rate"),
    ("G21 X1\n", "1:5", "without a G-code that uses them"),
    ("G21\nG2 X10 Y0 I1 J0 F10\n", "2:1", "radius to end of arc differs"),
    ("G21 G1 F10\nG17 G2 X1 Y0 I0.5 K0\n", "2:19", "K word given for an arc in the XY plane"),
    ("G21\nG1 X1 E2 F10\n", "2:7", "E word"),
    ("G21\nIF[#1EQ0]GOTO10\n", "2:1", "Fanuc macro-B"),
    ("G21\nDEF REAL _X\n", "2:1", "Sinumerik"),
    ("G21\n0 BEGIN PGM TEST MM\n", "2:1", "Heidenhain"),
    ("G21\nG0 X#<_hal[a.b]>\n", "2:4", "HAL pins"),
    ("G21\nG0 X[1/0]\n", "2:4", "divide by zero"),
    ("G21\no1 if [1]\nG0 X1\n", "2:1", "is not closed"),
    ("G21\nG0 X1 X2\n", "2:7", "more than one X word"),
    ("G21\nG0 G1 X1\n", "2:4", "same modal group"),
    ("G21\nM98 P100\n", "2:1", "Fanuc subprogram"),
    ("G21\nO1234\n", "2:1", "Fanuc program number"),
    ("G21 G0 X1 (open\n", "1:11", "comment not closed"),
    ("G21\nG1 X1 F10 N5\n", "2:11", "line number N must be the first"),
    ("G21\nG1 X1 *12\n", "2:1", "checksum"),
]


@pytest.mark.parametrize("text,where,message", REFUSALS, ids=[r[2] for r in REFUSALS])
def test_refusals_name_the_place(text: str, where: str, message: str) -> None:
    err = refuse(text)
    rendered = err.render()
    assert rendered.startswith(f"t.ngc:{where}: error: "), rendered
    assert message in err.message, err.message
    assert rendered.rstrip().endswith("^")


def test_corpus_parses_without_unhandled_errors() -> None:
    """Every corpus file is interpreted or refused with file:line:col; nothing else escapes."""
    files = sorted(corpus_dir("gcode").iterdir())
    refused = {}
    for path in files:
        try:
            tp = interpret_file(path)
            assert len(tp) >= 0
        except InputError as exc:
            assert exc.span is not None and exc.span.line >= 1 and exc.span.column >= 1, path.name
            assert exc.render().startswith(f"{path}:{exc.span.line}:{exc.span.column}: error: ")
            refused[path.name] = exc.message
    assert len(refused) < len(files) / 3, refused
