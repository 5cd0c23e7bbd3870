"""G-code words that drive external axes (a machine definition's [[external]]): a linear
track moved by U, a turntable turned by A; E1..E6 on every KRL target, checked by FK."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from postproc.cellfile import load_cell_file
from postproc.cli import main
from postproc.errors import InputError
from postproc.external import parse_external_axes, robroot, tables
from postproc.gcode import convert_gcode, interpret_file
from postproc.gcode.machine import load_machine, machine_from_dict
from postproc.gcode.points import COLUMNS
from postproc.kinematics import load_robot
from postproc.kinematics.frames import pose_from_xyzabc
from tests.conftest import ROOT

SAMPLES = ROOT / "samples" / "gcode"
SEAM = SAMPLES / "track_seam.ngc"
TRACK_MACHINE = SAMPLES / "track_u.toml"
CELL = SAMPLES / "track_cell.toml"
ROBOT = "kuka_kr210_2"
TOOL = "0,0,300,0,-90,0"
BASE = "1800,0,600,0,0,0"
TRACK = [{"kind": "track", "e": 1, "direction": [1, 0, 0], "limits": [0, 4000], "speed": 1500, "accel": 2000}]
# a turntable turning about WORLD X through the program's zero (TABLE_BASE): the A axis of a 4-axis machine
TABLE = [{"kind": "turntable", "e": 1, "point": [1700, 0, 1000], "axis": [1, 0, 0], "limits": [-360, 360], "speed": 90, "accel": 180}]
TABLE_BASE = "1700,0,1000,0,0,0"
TARGET = re.compile(r"^(?:PTP|LIN|CIRC) (\{X[^}]*\})(?:, (\{X[^}]*\}))?", re.MULTILINE)


def _fields(aggregate: str) -> dict[str, float]:
    return {k: float(v) for k, v in re.findall(r"([A-Z]+\d?) (-?[0-9.]+)", aggregate)}


def targets(text: str) -> list[dict[str, float]]:
    """The end point of every Cartesian motion of a KRL text, in order."""
    out = []
    for m in TARGET.finditer(text):
        out.append(_fields(m.group(2) or m.group(1)))
    return out


def check_fk(result, base: str = BASE):
    """FK of the chosen joints, placed by the external axes, reproduces BASE · target · TOOL."""
    robot = load_robot(ROBOT)
    tp, cfg = result.toolpath, result.configuration
    cart = np.isnan(tp.joint_target[:, 0])
    assert cart.sum() >= 3
    tool_T = pose_from_xyzabc(np.array([float(v) for v in TOOL.split(",")]))
    base_T = pose_from_xyzabc(np.array([float(v) for v in base.split(",")]))
    e = tp.external[cart]
    tip_world = robroot(tp.external_axes, e) @ robot.fk(cfg.joints[cart]) @ tool_T  # the robot, carried by the track
    want = tables(tp.external_axes, e) @ base_T[None] @ pose_from_xyzabc(tp.target[cart])  # the workpiece, turned by the tables
    assert np.abs(tip_world[:, :3, 3] - want[:, :3, 3]).max() < 1e-6
    assert np.abs(tip_world[:, :3, :3] - want[:, :3, :3]).max() < 1e-9
    return tip_world


# ---------------------------------------------------------------- a track driven by U


def test_track_sample_converts_with_e1_equal_to_u(tmp_path: Path) -> None:
    axes = load_cell_file(CELL)["external_axes"]
    result = convert_gcode(SEAM, ROBOT, tool=TOOL, base=BASE, outdir=tmp_path, machine=TRACK_MACHINE, external_axes=axes)
    assert result.status == "written" and result.exit_code == 0, result.problems
    text = (tmp_path / "track_seam.src").read_text()
    pts = targets(text)
    u = interpret_file(SEAM, machine=TRACK_MACHINE).uvw[:, 0]
    # every target carries E1 with 4 decimals, E1 = U (the zero-length G0 Z50 at the end is dropped)
    assert all(re.search(r"E1 -?\d+\.\d{4}[,}]", m.group(0)) for m in TARGET.finditer(text))
    assert [p["E1"] for p in pts] == [0, 0, 1000, 2000, 2500, 3000, 2900, 2900]
    assert set(p["E1"] for p in pts) <= set(u.tolist())
    # the arc: E interpolated linearly, the auxiliary point at the middle of the piece
    circ = re.search(r"^CIRC (\{[^}]*\}), (\{[^}]*\})", text, re.MULTILINE)
    assert _fields(circ.group(1))["E1"] == 2750 and _fields(circ.group(2))["E1"] == 3000
    # the robot rides the track: FK at ROBROOT(E1) reproduces the targets; the TCP stays near the robot
    tip = check_fk(result)
    rel = tip[:, 0, 3] - result.toolpath.external[np.isnan(result.toolpath.joint_target[:, 0]), 0]
    assert np.ptp(rel) < 600  # without the track the seam would be 3 m long in front of the robot
    assert result.toolpath.external_axes[0].kind == "track"


def test_track_sample_through_the_cli(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    code = main(["convert", str(SEAM), "--cell", str(CELL), "--machine", str(TRACK_MACHINE), "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    assert "E1 2500.0000" in (out / "track_seam.src").read_text()


def test_points_dat_declares_e6pos_with_the_e_values(tmp_path: Path) -> None:
    axes = parse_external_axes(TRACK, "cell")
    result = convert_gcode(SEAM, ROBOT, tool=TOOL, base=BASE, outdir=tmp_path, machine=TRACK_MACHINE, external_axes=axes,
                           points="dat")
    assert result.status == "written", result.problems
    dat = (tmp_path / "track_seam.dat").read_text()
    assert re.search(r"DECL E6POS XP\d+=\{X 2500\.000, Y 100\.000, Z 0\.000, A 0\.000, B 90\.000, C 0\.000,"
                     r"E1 2500\.0000,E2 0\.0,E3 0\.0,E4 0\.0,E5 0\.0,E6 0\.0\}", dat), dat
    check_fk(result)


def write_machine(tmp_path: Path, body: str, name: str = "m.toml") -> Path:
    path = tmp_path / name
    path.write_text(body)
    return path


def program(tmp_path: Path, text: str, name: str = "p.ngc") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_incremental_u_and_scale_offset(tmp_path: Path) -> None:
    m = write_machine(tmp_path, '[[external]]\nword = "U"\ne = 1\nscale = 2.0\noffset = 5.0\n')
    p = program(tmp_path, "G21 G90 G1 X10 U100 F1000\nG91 U50\nX5 U-20\nG90 U10\nM2\n")
    tp = interpret_file(p, machine=m)
    assert tp.uvw[:, 0].tolist() == [100, 150, 130, 10]
    assert tp.end[:, 0].tolist() == [10, 10, 15, 15]
    csv = (lambda out: (main(["parse", str(p), "--machine", str(m), "--points", str(out)]), out.read_text())[1])(tmp_path / "pts.csv")
    header, *rows = csv.splitlines()
    assert header == ",".join(COLUMNS) + ",e1"  # the existing columns as they were, then the mapped E
    assert [float(r.split(",")[-1]) for r in rows] == [205, 305, 265, 25]  # E1 = 2 U + 5


def test_u_in_inches_and_a_in_degrees(tmp_path: Path) -> None:
    m = write_machine(tmp_path, '[[external]]\nword = "U"\ne = 1\n[[external]]\nword = "A"\ne = 2\n')
    p = program(tmp_path, "G20 G90 G1 X1 U2 A30 F10\nG91 U0.5 A15\nG21 G90 U10 A90\nM2\n")
    tp = interpret_file(p, machine=m)
    assert tp.uvw[:, 0] == pytest.approx([50.8, 63.5, 10.0])  # U is a length: G20 converts it
    assert tp.end[:, 3].tolist() == [30, 45, 90]  # A mapped to an axis stays in degrees
    assert tp.end[:, 0] == pytest.approx([25.4, 25.4, 25.4])


def test_u_on_fast_path_lines_and_block_by_block_agree(tmp_path: Path) -> None:
    m = load_machine(TRACK_MACHINE)
    lines = ["G21 G90 G17 G94", "G0 X0 Y0 Z10 U0", "G1 Z0 F2000"] + [f"X{10 * k} U{10 * k}" for k in range(1, 200)] + ["M2"]
    p = program(tmp_path, "\n".join(lines) + "\n")
    tp = interpret_file(p, machine=m)
    assert np.array_equal(tp.uvw[2:, 0], tp.end[2:, 0])


def test_unmapped_u_is_refused_at_its_column(tmp_path: Path, capsys) -> None:
    p = program(tmp_path, "G21 G1 X1 F100\nG1 X2 U5\nM2\n")
    with pytest.raises(InputError) as exc:
        interpret_file(p)
    text = exc.value.render()
    assert "p.ngc:2:7:" in text and "U axis is not supported" in text and "[[external]]" in text
    code = main(["parse", str(p), "--points", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err
    assert code == 2 and "p.ngc:2:7: error" in err and "Traceback" not in err


def test_u_in_a_canned_cycle_is_refused(tmp_path: Path) -> None:
    m = load_machine(TRACK_MACHINE)
    p = program(tmp_path, "G21 G0 Z5\nG81 X1 Y1 Z-1 R1 U5 F100\nM2\n")
    with pytest.raises(InputError, match="U cannot move in a canned cycle"):
        interpret_file(p, machine=m)


def test_track_limits_are_checked_at_the_gcode_line(tmp_path: Path, capsys) -> None:
    p = program(tmp_path, "G21 G90 G0 X0 Y0 Z50 U0\nG1 Z0 F3000\nG1 X100 U4100\nM2\n")
    axes = parse_external_axes(TRACK, "cell")
    with pytest.raises(InputError) as exc:
        convert_gcode(p, ROBOT, tool=TOOL, base=BASE, outdir=tmp_path / "o", machine=TRACK_MACHINE, external_axes=axes)
    assert "p.ngc:3:" in exc.value.render() and "E1 = 4100 mm" in exc.value.message and "outside the track's limits" in exc.value.message


# ---------------------------------------------------------------- a turntable driven by A (4-axis files)


FOUR_AXIS = "G21 G90 G17 G94\nG0 X0 Y0 Z80 A0\nG1 Z50 F2000\nG1 X40 A20\nG1 X80 A40\nG1 A60\nG0 Z80\nM2\n"


def _convert_four_axis(tmp_path: Path, machine_toml: str):
    """FOUR_AXIS on the turntable cell with this machine definition: (result, written targets)."""
    axes = parse_external_axes(TABLE, "cell")
    m = write_machine(tmp_path, machine_toml)
    p = program(tmp_path, FOUR_AXIS, "four.ngc")
    result = convert_gcode(p, ROBOT, tool=TOOL, base=TABLE_BASE, outdir=tmp_path / "o", machine=m, external_axes=axes)
    assert result.status == "written", result.problems
    return result, targets((tmp_path / "o" / "four.src").read_text())


def test_a_drives_a_turntable_that_moves_the_targets(tmp_path: Path) -> None:
    """tcp = true: X Y Z are on the workpiece; the KRL targets are X Y Z, the table turns them."""
    result, pts = _convert_four_axis(tmp_path, 'tcp = true\n[[external]]\nword = "A"\ne = 1\n')
    assert [(t["X"], t["Z"], t["B"], t["E1"]) for t in pts] == [
        (0, 80, 90, 0), (0, 50, 90, 0), (40, 50, 90, 20), (80, 50, 90, 40), (80, 50, 90, 60), (80, 80, 90, 60)]
    tip = check_fk(result, TABLE_BASE)
    # the point 50 mm above the table axis, turned by A about WORLD X (right-handed: +Z towards -Y)
    for k, a in ((2, 20), (4, 60)):
        c, s = math.cos(math.radians(a)), math.sin(math.radians(a))
        assert tip[k, :3, 3] == pytest.approx([1700 + pts[k]["X"], -50 * s, 1000 + 50 * c], abs=1e-6)


def test_a_turntable_with_machine_coordinates_keeps_the_tool_in_place(tmp_path: Path) -> None:
    """tcp = false: X Y Z are machine coordinates; the targets are turned back by the table."""
    result, pts = _convert_four_axis(tmp_path, '[[external]]\nword = "A"\ne = 1\n')
    c, s = math.cos(math.radians(60)), math.sin(math.radians(60))
    assert pts[4]["E1"] == 60 and pts[4]["Y"] == pytest.approx(50 * s, abs=1e-3) and pts[4]["Z"] == pytest.approx(50 * c, abs=1e-3)
    tip = check_fk(result, TABLE_BASE)
    # in WORLD the tool stays where the program says (to the targets' 3 decimals) and keeps its
    # orientation (its X axis down -Z)
    assert tip[:, :3, 3] == pytest.approx(np.array([[1700, 0, 1080], [1700, 0, 1050], [1740, 0, 1050], [1780, 0, 1050],
                                                    [1780, 0, 1050], [1780, 0, 1080]]), abs=2e-3)
    assert tip[:, :3, 0] == pytest.approx(np.tile([0, 0, -1.0], (6, 1)), abs=1e-5)


def test_an_arc_that_turns_a_machine_coordinate_table_needs_arcs_lin(tmp_path: Path) -> None:
    axes = parse_external_axes(TABLE, "cell")
    m = write_machine(tmp_path, '[[external]]\nword = "A"\ne = 1\n')
    p = program(tmp_path, "G21 G0 X0 Y0 Z50\nG1 X10 F1000\nG2 X30 Y0 I10 J0 A20\nM2\n")
    with pytest.raises(InputError, match="use --arcs lin") as exc:
        convert_gcode(p, ROBOT, tool=TOOL, base=TABLE_BASE, outdir=tmp_path / "o", machine=m, external_axes=axes)
    assert "p.ngc:3:" in exc.value.render()
    result = convert_gcode(p, ROBOT, tool=TOOL, base=TABLE_BASE, outdir=tmp_path / "o", machine=m, external_axes=axes, arcs="lin")
    assert result.status == "written", result.problems
    check_fk(result, TABLE_BASE)


# ---------------------------------------------------------------- machine and cell do not match


def test_a_mapped_axis_missing_in_the_cell_is_an_error(tmp_path: Path, capsys) -> None:
    m = write_machine(tmp_path, '[[external]]\nword = "U"\ne = 2\n', "track2.toml")
    with pytest.raises(InputError) as exc:
        convert_gcode(SEAM, ROBOT, tool=TOOL, base=BASE, outdir=tmp_path / "o", machine=m,
                      external_axes=parse_external_axes(TRACK, "cell"))
    assert "track2.toml: external[0].e: E2" in exc.value.message and "E1 (track)" in exc.value.message
    with pytest.raises(InputError, match=r"track_u.toml: external\[0\].e: E1 .* none"):
        convert_gcode(SEAM, ROBOT, tool=TOOL, base=BASE, outdir=tmp_path / "o", machine=TRACK_MACHINE)
    code = main(["convert", str(SEAM), "--robot", ROBOT, "--tool", TOOL, "--base", BASE, "--machine", str(m),
                 "--cell", str(CELL), "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "external[0].e" in err and "Traceback" not in err


def test_a_cell_axis_no_word_drives_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="maps no G-code word to it"):
        convert_gcode(SAMPLES / "demo_part.ngc", ROBOT, tool=TOOL, base=BASE, outdir=tmp_path / "o",
                      external_axes=parse_external_axes(TRACK, "cell"))


@pytest.mark.parametrize(
    "body,message",
    [
        ('[[external]]\nword = "U"\ne = 1\ncolour = 1\n', "external[0]: unknown key 'colour'"),
        ('[[external]]\nword = "U"\ne = 1\n[[external]]\nword = "u"\ne = 2\n', "external[1].word: U is given twice"),
        ('[[table]]\nword = "A"\naxis = [1, 0, 0]\n[[external]]\nword = "A"\ne = 1\n', "external[0].word: A is a rotary axis"),
        ('[[external]]\nword = "X"\ne = 1\n', "external[0].word must be U, V, W, A, B or C"),
        ('[[external]]\nword = "U"\ne = 7\n', "external[0].e must be an integer 1..6"),
        ('[[external]]\nword = "U"\ne = 0\n', "external[0].e must be an integer 1..6"),
        ('[[external]]\nword = "U"\n', "external[0].e is missing"),
        ('[[external]]\ne = 1\n', "external[0].word is missing"),
        ('[[external]]\nword = "U"\ne = 1\n[[external]]\nword = "V"\ne = 1\n', "external[1].e: E1 is driven by two words"),
        ('[[external]]\nword = "U"\ne = 1\nscale = 0\n', "external[0].scale must not be 0"),
        ('[[external]]\nword = "U"\ne = 1\noffset = "a"\n', "external[0].offset must be a finite number"),
        ('external = 1\n', "external must be an array of tables"),
    ],
)
def test_machine_file_validation(tmp_path: Path, body: str, message: str) -> None:
    path = write_machine(tmp_path, body, "bad.toml")
    with pytest.raises(InputError) as exc:
        load_machine(path)
    assert exc.value.message.startswith(f"{path}: ") and message in exc.value.message, exc.value.message


def test_machine_words() -> None:
    m = machine_from_dict({"external": [{"word": "W", "e": 3}, {"word": "B", "e": 2}]}, "m.toml")
    assert m.linear_words == "w" and m.words == "" and [x.key for x in m.external] == ["external[0]", "external[1]"]
