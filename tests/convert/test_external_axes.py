"""External axes: a linear track under the robot, a turntable under the workpiece."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import postproc
from postproc.cli import main
from postproc.errors import InputError
from postproc.external import parse_external_axes
from postproc.pipeline import prepare

ROBOT = "kuka_kr210_2"
TRACK = [{"kind": "track", "e": 1, "direction": [1, 0, 0], "limits": [0, 4000], "speed": 1500, "accel": 2000}]
TABLE = [{"kind": "turntable", "e": 2, "point": [2300, 0, 0], "axis": [0, 0, 1], "limits": [-360, 360], "speed": 90, "accel": 180}]

PROGRAM = """DEF {name}( )
$BASE = $NULLFRAME
$TOOL = {{X 0, Y 0, Z 300, A 0, B -90, C 0}}
PTP {{A1 0, A2 -90, A3 90, A4 0, A5 0, A6 0, E1 {e1}, E2 0}}
PTP {{X {x}, Y 0, Z 900, A 0, B 90, C 0, E1 {e1}, E2 {e2}}}
LIN {{X {x}, Y 100, Z 900, A 0, B 90, C 0, E1 {e1}, E2 {e2}}}
END
"""


def write(tmp_path: Path, name: str, **values) -> Path:
    path = tmp_path / f"{name}.src"
    path.write_text(PROGRAM.format(name=name, **values))
    return path


def test_target_reachable_only_with_the_right_track_position(tmp_path: Path) -> None:
    axes = parse_external_axes(TRACK, "cell")
    far = write(tmp_path, "far", x=4000, e1=2000, e2=0)
    result = postproc.convert(far, ROBOT, write=False, external_axes=axes)
    assert not result.errors, result.problems
    # 4000 mm in WORLD is 2000 mm in front of the robot on its carriage
    robot, tp, cfg = prepare(far, ROBOT, external_axes=axes)
    tcp = robot.fk(cfg.joints[1]) @ np.array([0, 0, 300.0, 1])
    assert tcp[:3] == pytest.approx([2000.0, 0.0, 900.0], abs=1e-6)
    near = write(tmp_path, "near", x=4000, e1=0, e2=0)
    result = postproc.convert(near, ROBOT, write=False, external_axes=axes)
    assert any(p.flag == 1 for p in result.errors)  # unreachable without moving the track


def test_turntable_moves_the_targets(tmp_path: Path) -> None:
    axes = parse_external_axes(TABLE, "cell")
    a = write(tmp_path, "a", x=2000, e1=0, e2=0)
    b = write(tmp_path, "b", x=2000, e1=0, e2=30)
    _, tpa, _ = prepare(a, ROBOT, external_axes=axes)
    _, tpb, _ = prepare(b, ROBOT, external_axes=axes)
    # the target point (300 mm before the axis at x = 2300) turned by 30° about the table's z axis
    pa = (tpa.flange2robot[1] @ np.array([0, 0, 300.0, 1]))[:3]
    pb = (tpb.flange2robot[1] @ np.array([0, 0, 300.0, 1]))[:3]
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    rel = pa - [2300, 0, 0]
    assert pb == pytest.approx([2300 + c * rel[0] - s * rel[1], s * rel[0] + c * rel[1], rel[2]], abs=1e-6)


def test_targets_without_e_values_are_an_error(tmp_path: Path) -> None:
    axes = parse_external_axes(TRACK, "cell")
    path = tmp_path / "noe.src"
    path.write_text("DEF noe( )\n$BASE = $NULLFRAME\n$TOOL = {X 0, Y 0, Z 300, A 0, B -90, C 0}\nPTP {X 2000, Y 0, Z 900, A 0, B 90, C 0}\nEND\n")
    with pytest.raises(InputError) as exc:
        postproc.convert(path, ROBOT, write=False, external_axes=axes)
    assert exc.value.span.line == 4 and "gives no E1" in exc.value.message
    over = write(tmp_path, "over", x=2000, e1=5000, e2=0)
    with pytest.raises(InputError) as exc:
        postproc.convert(over, ROBOT, write=False, external_axes=axes)
    assert "outside the track's limits" in exc.value.message


@pytest.mark.parametrize(
    "entry,message",
    [
        ({"kind": "rail", "e": 1}, "kind: expected 'track' or 'turntable'"),
        ({**TRACK[0], "colour": "red"}, "colour: unknown key"),
        ({**TRACK[0], "e": 7}, "e: expected an integer 1..6"),
        ({k: v for k, v in TRACK[0].items() if k != "speed"}, "speed: missing"),
        ({**TRACK[0], "limits": [100, 0]}, "lower limit must be below"),
        ({**TABLE[0], "axis": [0, 0, 0]}, "axis: must not be zero"),
    ],
)
def test_cell_file_validation(entry, message) -> None:
    with pytest.raises(InputError) as exc:
        parse_external_axes([entry], "postproc.toml")
    assert message in exc.value.message


def test_track_from_the_cell_file(tmp_path: Path, capsys) -> None:
    write(tmp_path, "far", x=4000, e1=2000, e2=0)
    (tmp_path / "postproc.toml").write_text(
        'robot = "kuka_kr210_2"\n[[external_axes]]\nkind = "track"\ne = 1\ndirection = [1, 0, 0]\nlimits = [0, 4000]\nspeed = 1500\naccel = 2000\n'
    )
    code = main(["convert", str(tmp_path / "far.src"), "--cell", str(tmp_path / "postproc.toml"), "-o", str(tmp_path / "out")])
    assert code == 0, capsys.readouterr().err
    out = (tmp_path / "out" / "far.src").read_text()
    assert "E1 2000" in out and "$VEL_AXIS" not in out  # E values kept as written


def test_timed_path_respects_the_external_axis_speed(tmp_path: Path) -> None:
    """A LIN that moves the track 200 mm at 5 mm/s at most takes 40 s at least: the plan slows
    down for the track (no warning left for it to raise), and E1 never exceeds its speed."""
    slow_track = [dict(TRACK[0], speed=5)]
    axes = parse_external_axes(slow_track, "cell")
    path = tmp_path / "run.src"
    path.write_text(
        "DEF run( )\n$BASE = $NULLFRAME\n$TOOL = {X 0, Y 0, Z 300, A 0, B -90, C 0}\n$VEL.CP = 0.2\n"
        "PTP {X 3500, Y 0, Z 900, A 0, B 90, C 0, E1 1500, E2 0}\n"
        "LIN {X 3700, Y 0, Z 900, A 0, B 90, C 0, E1 1700, E2 0}\nEND\n"
    )
    result = postproc.convert(path, ROBOT, write=False, external_axes=axes)
    assert not result.errors, result.problems
    assert not any("would move at" in p.message for p in result.warnings), result.warnings
    t = np.asarray(result.timing.time_s)
    assert t[-1] - t[-2] >= 200.0 / 5.0 * 0.999
    assert 200.0 / (t[-1] - t[-2]) <= 5.0 * 1.005


EK_PROGRAM = """DEF {name}( )
$BASE = EK(MACHINE_DEF[2].ROOT, MACHINE_DEF[2].MECH_TYPE, {frame})
$TOOL = {{X 0, Y 0, Z 300, A 0, B -90, C 0}}
PTP {{A1 0, A2 -90, A3 90, A4 0, A5 0, A6 0, E2 0}}
PTP {{X 100, Y 0, Z 300, A 0, B 90, C 0, E2 {e2}}}
LIN {{X 100, Y 50, Z 300, A 0, B 90, C 0, E2 {e2}}}
END
"""


def test_coupled_base_ek_is_the_frame_on_the_table_flange(tmp_path: Path) -> None:
    """``$BASE = EK(root, mech_type, BASE_DATA[1])``: BASE_DATA[1] is on the turntable's flange;
    the targets equal those of a program whose BASE is flange · BASE_DATA[1], and turn with E2."""
    flange = [2300.0, 0.0, 600.0, 90.0, 0.0, 0.0]
    table = parse_external_axes([dict(TABLE[0], flange=flange)], "cell")
    config = tmp_path / "config.dat"
    config.write_text("DEFDAT $CONFIG\nDECL FRAME BASE_DATA[1]={X 10,Y -20,Z 5,A 30,B 0,C 0}\nENDDAT\n")
    from postproc.kinematics.frames import pose_from_xyzabc, xyzabc_from_pose

    world = xyzabc_from_pose(pose_from_xyzabc(np.array(flange)) @ pose_from_xyzabc(np.array([10, -20, 5, 30, 0, 0.0])))
    for e2 in (0, 40):
        ek = tmp_path / f"ek{e2}.src"
        ek.write_text(EK_PROGRAM.format(name=f"ek{e2}", frame="BASE_DATA[1]", e2=e2))
        plain = tmp_path / f"plain{e2}.src"
        plain.write_text(EK_PROGRAM.replace("EK(MACHINE_DEF[2].ROOT, MACHINE_DEF[2].MECH_TYPE, {frame})", "{frame}").format(
            name=f"plain{e2}", frame="{" + ", ".join(f"{k} {v:.12f}" for k, v in zip("XYZABC", world)) + "}", e2=e2))
        _, tp_ek, _ = prepare(ek, ROBOT, config=config, external_axes=table)
        _, tp_plain, _ = prepare(plain, ROBOT, external_axes=table)
        np.testing.assert_allclose(tp_ek.flange2robot, tp_plain.flange2robot, atol=1e-8)
        if e2 == 0:
            at_zero = tp_ek.flange2robot
    # E2 = 40 turns the coupled targets about the table axis (through x = 2300, y = 0)
    p0, p40 = at_zero[1, :3, 3] + at_zero[1, :3, 0] * 300, tp_ek.flange2robot[1, :3, 3] + tp_ek.flange2robot[1, :3, 0] * 300
    r0, r40 = p0[:2] - [2300, 0], p40[:2] - [2300, 0]
    assert math.degrees(math.atan2(r40[1], r40[0]) - math.atan2(r0[1], r0[0])) == pytest.approx(40.0, abs=1e-6)


def test_coupled_base_without_a_turntable_is_an_error(tmp_path: Path) -> None:
    ek = tmp_path / "ek.src"
    ek.write_text(EK_PROGRAM.format(name="ek", frame="$NULLFRAME", e2=0))
    with pytest.raises(InputError, match="declares none"):
        prepare(ek, ROBOT, external_axes=parse_external_axes(TRACK, "cell"))


def test_vel_extax_slows_the_track(tmp_path: Path) -> None:
    """``$VEL_EXTAX[1] = 50``: the track moves at half its speed, the motion takes twice as long."""
    axes = parse_external_axes([dict(TRACK[0], speed=5)], "cell")
    durations = {}
    for percent in (None, 50):
        path = tmp_path / f"run{percent}.src"
        head = "" if percent is None else f"$vel_extax[1] = {percent}\n"
        path.write_text(
            f"DEF run{percent}( )\n$BASE = $NULLFRAME\n$TOOL = {{X 300}}\n$VEL.CP = 0.2\n{head}"
            "PTP {X 3500, Y 0, Z 900, A 0, B 90, C 0, E1 1500, E2 0}\n"
            "LIN {X 3700, Y 0, Z 900, A 0, B 90, C 0, E1 1700, E2 0}\nEND\n"
        )
        result = postproc.convert(path, ROBOT, write=False, external_axes=axes)
        assert not result.errors, result.problems
        t = np.asarray(result.timing.time_s)
        durations[percent] = t[-1] - t[-2]
    assert result.toolpath.vel_extax[0] == 50.0
    assert durations[50] >= 200.0 / 2.5 * 0.999
    assert durations[50] == pytest.approx(2 * durations[None], rel=0.02)


def test_vel_extax_must_be_a_percentage(tmp_path: Path) -> None:
    path = tmp_path / "bad.src"
    path.write_text("DEF bad( )\n$BASE = $NULLFRAME\n$TOOL = {X 0, Y 0, Z 300, A 0, B -90, C 0}\n$VEL_EXTAX[1] = 150\n"
                    "PTP {X 3500, Y 0, Z 900, A 0, B 90, C 0, E1 1500, E2 0}\nEND\n")
    with pytest.raises(InputError, match="percentage"):
        prepare(path, ROBOT, external_axes=parse_external_axes(TRACK, "cell"))
