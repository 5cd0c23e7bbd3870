"""Interpreted end points agree with LinuxCNC's own interpreter (rs274) to its printed
precision, 4 decimals of the program's unit: the corpus, the samples, programs written
for one feature each, and random programs. Skipped where rs274 is not installed
(Debian: apt-get install linuxcnc-uspace)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from postproc.errors import InputError
from postproc.gcode import Options, interpret, parse_file
from postproc.gcode.files import load_tool_table
from tests.conftest import CORPUS, ROOT
from tests.gcode.oracle import RS274, run_rs274

pytestmark = pytest.mark.skipif(RS274 is None, reason="LinuxCNC's rs274 is not installed (apt-get install linuxcnc-uspace)")

GCODE = CORPUS / "gcode"
FILES = sorted(GCODE.iterdir()) if GCODE.is_dir() else []
# rs274 (standalone) reads X Y Z A B C only: samples that move U V W (external axes) are left out
SAMPLES = sorted(p for p in (ROOT / "samples" / "gcode").glob("*.ngc") if not re.search(r"(?im)^[^(;]*[uvw]\s*[-+.0-9]", p.read_text()))
TOLERANCE = 1.01e-4  # rs274 prints 4 decimals: ours rounded to 4 must equal it
# What LinuxCNC executes and postproc refuses (docs/gcode.md): refusals with these messages
NOT_EXECUTED = ("cutter radius compensation",)


@pytest.fixture(scope="module")
def tool_table(tmp_path_factory) -> Path:
    """Tools 1..99 with length 0 (rs274 refuses M6 T for tools it does not know), and
    tools 1..3 with lengths (inch, as rs274 reads them) for G43."""
    path = tmp_path_factory.mktemp("tbl") / "tools.tbl"
    rows = ["T1 P1 Z1.5 D0.25", "T2 P2 Z2.25 D0.5", "T3 P3 Z0.125 D0.1"] + [f"T{i} P{i} Z0 D0.1" for i in range(4, 100)]
    path.write_text("\n".join(rows) + "\n")
    return path


def compare(path: Path, tool_table: Path, options: Options | None = None) -> tuple[int, object]:
    """Run both; assert agreement; return (motions compared, our toolpath or our error)."""
    canon = run_rs274(path, tool_table)
    opts = options or Options(tool_table=load_tool_table(tool_table, "inch"))
    try:
        ours = interpret(parse_file(path), opts)
    except InputError as exc:
        # we refuse: rs274 refuses too, and everything before its refusal we also refuse on
        if canon.accepted:
            assert any(what in exc.message for what in NOT_EXECUTED), f"{path.name}: rs274 accepts it, postproc refuses: {exc.render()}"
        return 0, exc
    if canon.accepted:
        assert len(ours) == len(canon.motions), f"{path.name}: {len(ours)} motions, rs274 {len(canon.motions)}"
    else:
        assert len(ours) >= len(canon.motions), f"{path.name}: rs274 refused after {len(canon.motions)} motions ({canon.error})"
    n = len(canon.motions)
    prog, inch = ours.program_xyz()
    for i in range(n):
        kind, end, centre, rotation, plane, feed, canon_inch = canon.motions[i]
        where = f"{path.name} line {ours.line[i]} (motion {i})"
        assert inch[i] == canon_inch, where
        got = np.round(prog[i], 4)
        assert np.abs(got - np.asarray(end)).max() <= TOLERANCE, f"{where}: {got} != rs274 {end}"
        if kind == 2:
            assert ours.motion[i] in (2, 3), where
            assert int(ours.turns[i]) == rotation, f"{where}: turns {ours.turns[i]} != {rotation}"
            a, b, _ = plane
            origin = _origin(ours, i)
            c = (ours.centre[i] - origin[:3]) / (25.4 if inch[i] else 1.0)
            assert abs(round(c[a], 4) - centre[0]) <= TOLERANCE and abs(round(c[b], 4) - centre[1]) <= TOLERANCE, \
                f"{where}: centre {c} != rs274 {centre}"
        else:
            assert ours.motion[i] == kind, f"{where}: G{ours.motion[i]} != rs274 {'traverse' if kind == 0 else 'feed'}"
        if kind != 0 and feed is not None and ours.motion[i] != 0:
            want = feed * (25.4 if canon_inch else 1.0)
            # rs274 prints the rate with 4 decimals (inverse time converted to units / min)
            assert abs(ours.feed[i] - want) <= 0.51e-4 * (25.4 if canon_inch else 1.0) + 1e-9 * want, \
                f"{where}: feed {ours.feed[i]} != {want} mm/min"
    if canon.accepted:
        dwells = [e.value for e in ours.events if e.kind == "dwell"]
        assert np.allclose(dwells, canon.dwells, atol=1e-4), f"{path.name}: dwells {dwells} != {canon.dwells}"
    return n, ours


def _origin(tp, i: int) -> np.ndarray:
    origin = np.zeros(6)
    for index, o, _ in tp.origins:
        if index <= i:
            origin = o
    return origin


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name[-50:])
def test_corpus_agrees_with_rs274(path: Path, tool_table: Path) -> None:
    compare(path, tool_table)


@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.name)
def test_samples_agree_with_rs274(path: Path, tool_table: Path) -> None:
    n, _ = compare(path, tool_table)
    assert n > 0


FEATURES = {
    "incremental": "G21 G91 G0 X1 Y2 Z3\nG1 X1 F100\nX-2.5 Y1\nG2 X2 Y0 I1 J0\nG90 G1 X0 Y0 Z0\nM2\n",
    "arcs_ijk_absolute": "G21 G90 G90.1 G0 X10 Y0\nG3 X0 Y10 I0 J0 F200\nG2 X10 Y0 I0 J0\nG91.1 G3 X0 Y10 I-10 J0\nM2\n",
    "arcs_r": "G21 G0 X0 Y0\nG2 X10 Y0 R5 F100\nG2 X0 Y0 R-5\nG3 X5 Y5 R5\nG3 X0 Y0 R-5.0001\nM2\n",
    "full_circles_turns": "G21 G0 X5 Y0\nG3 I-5 J0 F100\nG2 X5 Y0 I-5 J0 P3\nG3 X5 Y0 Z-10 I-5 P2\nI-5\nM2\n",
    "planes": "G21 G0 X0 Y0 Z0\nG18 G2 X10 Z0 K0 I5 F100\nG19 G3 Y10 Z0 J5 K0\nG19 G2 Y0 Z0 R5\nG18 G3 X0 Z0 R-5 Y3\nG17 G2 X0 Y13 J5 I0 Z1\nM2\n",
    "inch": "G20 G0 X1 Y1\nG1 X2 F10\nG21 G1 X10\nG20 G2 X1 Y1 I0.30315 J0\nG21 G0 X0\nG1 X5 F100\nG20 X1\nM2\n",
    "offsets": ("G21 G10 L2 P1 X10 Y5 Z1\nG10 L2 P2 X-20\nG0 X0 Y0\nG55 G0 X0\nG92 X3 Y4\nG0 X0 Y0\nG92.1\nG0 X1\n"
                "G10 L20 P1 X7\nG54 G0 X0\nG53 G0 X0 Y0\nG56 G0 X1 Y1\nG59.3 G0 X2\nG54\nG92 Z2\nG92.2\nG0 Z0\nG92.3\nG0 Z1\nM2\n"),
    "home_g28_g30": "G21 G0 X5 Y5 Z5\nG28.1\nG0 X20 Y20\nG28 Z10\nG28\nG30.1\nG0 X1\nG30\nM2\n",
    "tool_length": "G21 G0 Z10\nT1 M6\nG43 H1\nG0 X1\nG43 H2 G0 Z2\nG43.1 Z3\nG0 Y1\nG49 G0 X2\nT3 M6 G43\nG0 Z0\nG53 G0 Z0\nM2\n",
    "inverse_time": "G21 G0 X0 Y0\nG93 G1 X10 F2\nG2 X20 Y0 I5 J0 F1\nG94 G1 X0 F300\nM2\n",
    "dwell_and_m": "G21 G0 X1\nM3 S1000\nG4 P1.5\nM8\nG4 P0.25\nM9 M5\nM2\n",
    "polar": "G21 G0 X0 Y0\nG0 @10 ^30\nG1 ^90 F100\nG1 @5\nG91 G1 ^45\nG1 @2\nG90 G0 X1 Y1\nM2\n",
    "canned_g81_g82": ("G21 G0 X0 Y0 Z10\nG98 G81 X1 Y1 Z-2 R1 F100\nX2\nY3 Z-3\nG99 X4\nG80\nG0 Z5\n"
                       "G82 X5 Y5 Z-1 R2 P0.5\nG91 X1 L3\nG90 G80\nM2\n"),
    "canned_peck": "G21 G0 X0 Y0 Z5\nG83 X1 Y1 Z-10 R1 Q3 F100\nG73 X2 Z-7 R0.5 Q2\nG85 X3 Z-2 R1\nG89 X4 Z-2 R1 P0.2\nG80\nM2\n",
    "canned_g91_g99": "G21 G0 X0 Y0 Z5\nG91 G99 G81 X2 Y0 Z-4 R-2 L4 F100\nG90 G80\nG20 G0 Z1\nG81 X1 Y1 Z-0.1 R0.1\nG80\nM2\n",
    "canned_planes": "G21 G0 X5 Y5 Z5\nG18 G81 X0 Z1 Y-3 R2 F100\nG80\nG19 G0 X5\nG81 Y1 Z1 X-2 R3\nG80 G17\nM2\n",
    "parameters": ("G21 #1=2 #2=[#1*3]\n#<depth> = -1.5\n#<_global> = 4\nG0 X#1 Y#2\nG1 Z#<depth> F[#<_global>*25]\n"
                   "G1 X[SIN[30]*10] Y[COS[60]*10] Z[SQRT[16]]\nG1 X[ATAN[1]/[1]] Y[ABS[-3]] Z[FIX[2.7]+FUP[0.2]]\n"
                   "G1 X[ROUND[2.5]] Y[7 MOD 3] Z[2**3]\nG1 X[1 LT 2] Y[[1 EQ 1] AND [2 GT 3]] Z[EXP[0]+LN[1]]\n"
                   "#3=1 G1 X#3 #3=5\nG1 Y#3\nG1 X#<_x> Y[#<_y>+1] Z[#5420+1]\nG1 X[EXISTS[#<depth>]] Y[EXISTS[#<nope>]]\nM2\n"),
    "owords_sub_while": ("G21 F100\no<sq> sub\n  G1 X#1 Y0\n  G1 X#1 Y#1\n  G1 X0 Y#1\n  G1 X0 Y0\no<sq> endsub\n"
                         "#<i> = 1\no10 while [#<i> LE 3]\n  o<sq> call [#<i>*2]\n  #<i> = [#<i> + 1]\no10 endwhile\n"
                         "o<r> sub\n  o<r> return [#1*2]\no<r> endsub\no<r> call [21]\nG1 X#<_value>\nM2\n"),
    "owords_while_break": ("G21 F100\n#<j> = 0\no20 while [#<j> LT 10]\n  #<j> = [#<j>+1]\n  o21 if [#<j> EQ 2]\n"
                           "    o20 continue\n  o21 endif\n  G1 Z[-#<j>]\n  o22 if [#<j> GE 4]\n    o20 break\n  o22 endif\n"
                           "o20 endwhile\nG1 Y1\nM2\n"),
    "owords_do": ("G21 F100\n#<k> = 0\no50 do\n  #<k> = [#<k>+1]\n  G1 X#<k>\n  o51 if [#<k> GE 3]\n  o50 break\n"
                  "  o51 endif\no50 while [#<k> LT 10]\no52 do\n  G1 Y#<k>\n  #<k> = [#<k>-1]\no52 while [#<k> GT 0]\nM2\n"),
    "owords_repeat_if": ("G21 F100\n#<j> = 4\no30 repeat [3]\n  G91 G1 X1\no30 endrepeat\nG90\n"
                         "o40 if [#<j> EQ 1]\n  G1 Y1\no40 elseif [#<j> EQ 4]\n  G1 Y4\no40 else\n  G1 Y9\no40 endif\n"
                         "o41 if [#<j> LT 0]\n  G1 Z1\no41 else\n  G1 Z-1\no41 endif\no42 repeat [0]\n  G1 Z9\no42 endrepeat\nM2\n"),
    "g64_g61_modes": "G21 G64 P0.05 G0 X1\nG61 G1 X2 F100\nG61.1 G1 X3\nG64 G1 X4\nM2\n",
    "block_delete_and_comments": "G21 (hello)\n/G0 X5\nG0 X1 ; trailing\n(MSG, a message)\nG0 (mid) Y2 (end)\nM2\n",
    "packed_lower": "g21g90g0x1.5y-.5z+2\ng1x1.y2.0f1.0\nG1 X 1 .5 Y 2\nN100 G01 X0 Y0\ng1x-0.000y0000.5\nM2\n",
    "g92_rotary": "G21 G0 A10 B20 C30\nG92 A0\nG1 A5 F100\nG91 G1 B-5 C5\nG90 G53 G0 A0\nM2\n",
    "percent_tape": "%\nG21 G0 X1\nG1 X2 F100\n%\nG0 X99\n",
}


@pytest.mark.parametrize("name", sorted(FEATURES))
def test_feature_programs_agree_with_rs274(name: str, tmp_path: Path, tool_table: Path) -> None:
    path = tmp_path / f"{name}.ngc"
    path.write_text(FEATURES[name])
    n, ours = compare(path, tool_table)
    assert not isinstance(ours, Exception), f"{name}: {ours.render()}"
    assert n > 0


def _num(x: float) -> str:
    return f"{x:.3f}"


@st.composite
def programs(draw) -> str:
    lines = [draw(st.sampled_from(["G21", "G20"])) + " " + draw(st.sampled_from(["G90", "G91"])) + " F100"]
    lines.append(draw(st.sampled_from(["G17", "G18", "G19"])))
    coord = st.floats(-50, 50, allow_nan=False).map(lambda v: round(v, 3))
    for _ in range(draw(st.integers(1, 12))):
        kind = draw(st.sampled_from(["G0", "G1", "G2", "G3"]))
        words = [kind]
        for letter in "XYZA":
            if draw(st.booleans()):
                words.append(f"{letter}{_num(draw(coord))}")
        if kind in ("G2", "G3"):
            if draw(st.booleans()):
                words.append(f"R{_num(draw(st.floats(20, 200)))}")
            else:
                for letter in "IJK":
                    if draw(st.booleans()):
                        words.append(f"{letter}{_num(draw(coord))}")
        lines.append(" ".join(words))
    lines.append("M2")
    return "\n".join(lines) + "\n"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=programs())
def test_random_programs_agree_with_rs274(text: str, tmp_path_factory) -> None:
    """Random lines and arcs in every plane, unit and distance mode: where rs274 accepts a
    program, the end points agree; where it refuses, postproc refuses too (same reasons:
    radius mismatch, missing words, out-of-plane offsets)."""
    tmp = tmp_path_factory.mktemp("rand")
    path = tmp / "r.ngc"
    path.write_text(text)
    canon = run_rs274(path)
    try:
        ours = interpret(parse_file(path))
    except InputError:
        assert not canon.accepted, f"rs274 accepts, postproc refuses:\n{text}"
        return
    assert canon.accepted, f"rs274 refuses ({canon.error}), postproc accepts:\n{text}"
    assert len(ours) == len(canon.motions)
    prog, _ = ours.program_xyz()
    for i, (_, end, _, rotation, _, _, _) in enumerate(canon.motions):
        assert np.abs(np.round(prog[i], 4) - np.asarray(end)).max() <= TOLERANCE, text
        if rotation:
            assert int(ours.turns[i]) == rotation
