"""Frames on the command line and the small things a KUKA user trips over (fk, ik, convert)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from postproc.cell import parse_frame_arg
from postproc.cli import main
from postproc.errors import InputError
from postproc.kinematics import kuka, load_robot

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"
KR6_HOME = ["kuka_kr6_r700_sixx", "0", "-90", "90", "0", "0", "0"]


@pytest.mark.parametrize("tool", [["0", "0", "250", "0", "-90", "0"], ["0,0,250,0,-90,0"], ["0,", "0,", "250,", "0,", "-90,", "0"]])
def test_fk_tool_as_six_words_or_a_list(capsys, tool) -> None:
    assert main(["fk", *KR6_HOME, "--tool", *tool]) == 0
    out = capsys.readouterr().out
    assert "TCP     {X 720.0000, Y 0.0000, Z 750.0000, A 0.0000, B 0.0000, C 0.0000}" in out
    assert "-0.0000" not in out


def test_fk_tool_with_an_equals_sign_and_a_leading_minus(capsys) -> None:
    assert main(["fk", *KR6_HOME, "--tool=-5,0,200,0,90,0"]) == 0
    assert "TCP     {X 670.0000, Y 0.0000, Z 755.0000" in capsys.readouterr().out


@pytest.mark.parametrize("text, why", [
    ("0,,250,0,0,0", "field 2 is empty"),
    ("0,0,200,0,0", "5 values"),
    ("1800,0,600", "3 values"),
    ("0,0,200,0,0,0,0", "7 values"),
    ("0,0,nan,0,0,0", "'nan' (value 3) is not a finite number"),
    ("0,0,x,0,0,0", "'x' (value 3) is not a number"),
    ("", "0 values"),
])
def test_a_frame_is_exactly_six_finite_numbers(text, why) -> None:
    with pytest.raises(InputError, match="needs six numbers") as e:
        parse_frame_arg(text, "tool")
    assert why in e.value.message and repr(text) in e.value.message


def test_bad_frames_exit_2_on_every_command(capsys, tmp_path) -> None:
    assert main(["fk", *KR6_HOME, "--tool", "0,,250,0,0,0"]) == 2
    assert "field 2 is empty" in capsys.readouterr().err
    assert main(["ik", "kuka_kr6_r700_sixx", "720", "0", "750", "0", "0", "0", "--tool", ""]) == 2  # never "no tool"
    assert "got '': 0 values" in capsys.readouterr().err
    src = str(SAMPLES / "gcode" / "demo_part.ngc")
    assert main(["convert", src, "--robot", "kuka_kr210_2", "--base", "1800,0,600", "--tool", "0,0,200,0,-90,0",
                 "-o", str(tmp_path)]) == 2
    assert "--base needs six numbers X,Y,Z,A,B,C (mm, degrees), got '1800,0,600': 3 values" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_convert_takes_frames_as_six_words(tmp_path, capsys) -> None:
    src = str(SAMPLES / "gcode" / "demo_part.ngc")
    words = main(["convert", src, "--robot", "kuka_kr210_2", "--base", "1800", "0", "600", "0", "0", "0",
                  "--tool", "0", "0", "200", "0", "-90", "0", "-o", str(tmp_path / "a"), "--no-timing"])
    listed = main(["convert", src, "--robot", "kuka_kr210_2", "--base", "1800,0,600,0,0,0", "--tool", "0,0,200,0,-90,0",
                   "-o", str(tmp_path / "b"), "--no-timing"])
    assert words == listed == 0
    assert "$TOOL = {X 0, Y 0, Z 200, A 0, B -90, C 0}" in (tmp_path / "a" / "demo_part.src").read_text()
    assert "$BASE = {X 1800, Y 0, Z 600, A 0, B 0, C 0}" in (tmp_path / "a" / "demo_part.src").read_text()
    assert (tmp_path / "a" / "demo_part.src").read_bytes() == (tmp_path / "b" / "demo_part.src").read_bytes()


def test_ik_says_which_branches_are_inside_the_limits(capsys) -> None:
    assert main(["ik", "kuka_kr6_r700_sixx", "470", "0", "750", "0", "90", "0"]) == 0
    out = capsys.readouterr().out
    assert "8 of 8 branches reachable, 4 inside the joint limits: [0], [1], [4], [5]" in out
    assert "-0.0000" not in out
    assert main(["ik", "kuka_kr6_r700_sixx", "470", "0", "750", "0", "90", "0", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["reachable"] == 8 and doc["within_limits"] == [0, 1, 4, 5]


def test_sign_bits_ignore_the_noise_of_an_exact_zero() -> None:
    q = np.array([[0.0, -np.pi / 2, np.pi / 2, -1e-15, -1e-15, -1e-15]])
    assert int(kuka.turn_bits(q, (1, 2, 3, 4, 5, 6))[0]) == 2  # only A2 < 0
    assert int(kuka.bit2(q[:, 4], "A5<0")[0]) == 0
    lim = np.deg2rad([[-185, 185]] * 6)
    for T in (2, 2 | 8):  # an axis at 0 meets either bit
        assert np.isfinite(kuka.apply_turn(q, T, lim, (1, 2, 3, 4, 5, 6))).all()
    assert int(kuka.turn_bits(np.array([[-1e-6, 0, 0, 0, 0, 0]]), (1, 2, 3, 4, 5, 6))[0]) == 1  # a real sign


def test_palletizer_programs_use_its_own_axis_names(tmp_path, capsys) -> None:
    src = str(SAMPLES / "gcode" / "demo_part.ngc")
    assert main(["convert", src, "--robot", "kuka_kr180_r3200_pa", "--base", "1800,0,600,0,0,0", "--tool", "0,0,200,0,-90,0",
                 "-o", str(tmp_path), "--no-timing"]) == 0, capsys.readouterr().err
    text = (tmp_path / "demo_part.src").read_text()
    assert "PTP {A1 0, A2 -90, A3 90, A6 0}" in text and "A4" not in text
    bad = tmp_path / "pa.src"
    bad.write_text("DEF pa( )\n$BASE = $NULLFRAME\n$TOOL = $NULLFRAME\nPTP {A1 0, A2 -90, A3 90, A4 0, A6 0}\nEND\n")
    assert main(["check", str(bad), "--robot", "kuka_kr180_r3200_pa"]) == 2
    assert "KUKA KR 180 R3200 PA has no axis A4 (its axes: A1, A2, A3, A6)" in capsys.readouterr().err
    good = tmp_path / "pa2.src"
    good.write_text("DEF pa2( )\n$BASE = $NULLFRAME\n$TOOL = $NULLFRAME\nPTP {A1 0, A2 -90, A3 90, A6 0}\nPTP {A1 10, A2 -80, A3 80, A6 5}\nEND\n")
    assert main(["check", str(good), "--robot", "kuka_kr180_r3200_pa"]) == 0
    capsys.readouterr()
    # a long program (the bulk scanner's motion rows): the same rule, the same line
    rows = [f"PTP {{A1 {i % 90}, A2 -90, A3 90, A6 0}}" for i in range(2500)]
    long_ = tmp_path / "pa3.src"
    long_.write_text("\n".join(["DEF pa3( )", "$BASE = $NULLFRAME", "$TOOL = $NULLFRAME", *rows, "END"]) + "\n")
    assert main(["check", str(long_), "--robot", "kuka_kr180_r3200_pa"]) == 0
    rows[1500] = "PTP {A1 0, A2 -90, A3 90, A5 3, A6 0}"
    long_.write_text("\n".join(["DEF pa3( )", "$BASE = $NULLFRAME", "$TOOL = $NULLFRAME", *rows, "END"]) + "\n")
    assert main(["check", str(long_), "--robot", "kuka_kr180_r3200_pa"]) == 2
    assert "pa3.src:1504:1: error: KUKA KR 180 R3200 PA has no axis A5" in capsys.readouterr().err


@pytest.mark.parametrize("rid, base, tool", [("abb_irb4600_60_205", "1800,0,600,0,0,0", "0,0,200,0,0,0"),
                                             ("abb_irb140", "600,0,300,0,0,0", "0,0,100,0,0,0")])
def test_an_axis_target_inside_the_limits_is_taken_as_written(tmp_path, capsys, rid, base, tool) -> None:
    """ABB A4/A6 of ±400°: the home PTP {... A6 0} stays at 0 (it was moved to -360° and refused)."""
    report = tmp_path / "r.json"
    assert main(["convert", str(SAMPLES / "gcode" / "demo_part.ngc"), "--robot", rid, "--base", base, "--tool", tool,
                 "-o", str(tmp_path), "--no-timing", "--report", str(report)]) == 0, capsys.readouterr().err
    first = json.loads(report.read_text())["motions"][0]
    home = np.degrees(load_robot(rid).home_rad)
    np.testing.assert_allclose(first["joints_deg"], home, atol=1e-9)
