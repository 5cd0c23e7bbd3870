"""Torques in a cell with external axes: the robot's Jacobian at the joints configured with
ROBROOT(E) placed; the log's base / workpiece frames turned into robot coordinates per sample."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from postproc.cli import main
from postproc.dynamics import read_force_log, torque_series
from postproc.external import parse_external_axes, robroot, tables
from postproc.kinematics.frames import invert_transforms, xyzabc_from_pose
from postproc.pipeline import prepare
from postproc.timing import time_parameterize
from postproc.timing.inputs import timing_inputs

ROBOT = "kuka_kr210_2"
E1 = 500.0
# the robot rides along WORLD X and faces +Y: ROBROOT(E1) = (200 + E1, -100, 0), A = 90°
TRACK = {"kind": "track", "e": 1, "direction": [1, 0, 0], "zero": [200, -100, 0, 90, 0, 0], "limits": [0, 4000],
         "speed": 1500, "accel": 2000}
TABLE = {"kind": "turntable", "e": 2, "point": [700, 1900, 0], "axis": [0, 0, 1], "limits": [-360, 360], "speed": 90, "accel": 180}
# targets in WORLD, about 2 m in front of the robot on its carriage
TARGETS = [(700, 1900, 900), (700, 2000, 900), (800, 2000, 850), (800, 1900, 900), (750, 1850, 950)]


def program(base: str, e: str) -> str:
    lines = ["DEF run( )", f"$BASE = {base}", "$TOOL = {X 0, Y 0, Z 300, A 0, B -90, C 0}", "$VEL.CP = 0.2"]
    for k, (x, y, z) in enumerate(TARGETS):
        lines.append(f"{'PTP' if k == 0 else 'LIN'} {{X {x}, Y {y}, Z {z}, A 0, B 90, C 0{e}}}")
    return "\n".join(lines + ["END", ""])


def frame_text(T: np.ndarray) -> str:
    return "{" + ", ".join(f"{k} {v:.12f}" for k, v in zip("XYZABC", xyzabc_from_pose(T))) + "}"


def write_log(path: Path, w: np.ndarray) -> Path:
    t = np.linspace(0.0, 1.0, w.shape[0])
    rows = ["t,fx,fy,fz,mx,my,mz"] + [",".join(f"{v:.12f}" for v in (ti, *wi)) for ti, wi in zip(t, w)]
    path.write_text("\n".join(rows) + "\n")
    return path


def series(path: Path, log: Path, frame: str, axes=()):
    robot, tp, cfg = prepare(path, ROBOT, external_axes=axes)
    assert not [p for p in cfg.problems if p.error], cfg.problems
    timing = time_parameterize(robot, cfg.joints, **timing_inputs(robot, tp, cfg))
    return torque_series(robot, tp, timing, read_force_log(log, frame=frame), mode="fraction")


@pytest.fixture
def log_world(tmp_path) -> tuple[Path, np.ndarray]:
    rng = np.random.default_rng(7)
    w = np.column_stack([rng.uniform(-400, 400, (60, 3)), rng.uniform(-30, 30, (60, 3))])
    return write_log(tmp_path / "forces.csv", w), w


def test_track_torques_equal_the_shifted_program(tmp_path, log_world) -> None:
    """On the track at E1 = 500 the torques are those of the robot standing at ROBROOT(500)
    without a track, with the same WORLD targets given in its base frame."""
    axes = parse_external_axes([TRACK], "cell")
    on_track = tmp_path / "track.src"
    on_track.write_text(program("$NULLFRAME", f", E1 {E1:g}"))
    world2robot = invert_transforms(robroot(axes, np.array([[E1, 0, 0, 0, 0, 0]])))[0]
    fixed = tmp_path / "fixed.src"
    fixed.write_text(program(frame_text(world2robot), ""))
    log, w = log_world
    # the same log in robot coordinates, for the robot without a track
    R = world2robot[:3, :3]
    robot_log = write_log(tmp_path / "forces_robot.csv", np.column_stack([w[:, :3] @ R.T, w[:, 3:] @ R.T]))
    for frame, other_log in (("tool", log), ("workpiece", log), ("base", robot_log)):
        a = series(on_track, log, frame, axes)
        b = series(fixed, other_log, frame)
        assert len(a) == len(b) > 0
        assert np.abs(a.q - b.q).max() < 1e-9  # the robot's own joints: ROBROOT(E) placed
        assert np.abs(a.wrench - b.wrench).max() < 1e-6, frame
        assert np.abs(a.tau - b.tau).max() < 1e-6, frame
    # a WORLD force along +Y pushes the robot along its own +X (it faces +Y)
    push = write_log(tmp_path / "push.csv", np.tile([0.0, 100.0, 0, 0, 0, 0], (10, 1)))
    s = series(on_track, push, "base", axes)
    assert np.abs(s.wrench - [100.0, 0, 0, 0, 0, 0]).max() < 1e-9


def test_turntable_turns_the_workpiece_frame(tmp_path, log_world) -> None:
    """A workpiece-frame log on a turntable at E2 = 30°: the same torques as the program whose BASE
    is turned by the table's 30° (TABLES(E) · BASE) without a table."""
    axes = parse_external_axes([TRACK, TABLE], "cell")
    e = np.array([[E1, 30.0, 0, 0, 0, 0]])
    on_table = tmp_path / "table.src"
    # targets given on the table at E2 = 0: turned back by 30° so that they land where TARGETS are
    back = invert_transforms(tables(axes, e))[0]
    on_table.write_text(program(frame_text(back), f", E1 {E1:g}, E2 30"))
    fixed = tmp_path / "fixed.src"
    fixed.write_text(program(frame_text(invert_transforms(robroot(axes, e))[0] @ tables(axes, e)[0] @ back), ""))
    log, _ = log_world
    a = series(on_table, log, "workpiece", axes)
    b = series(fixed, log, "workpiece")
    assert np.abs(a.q - b.q).max() < 1e-9
    assert np.abs(a.tau - b.tau).max() < 1e-6
    # a workpiece-frame force along its X ends up along the table-turned X in WORLD
    unit = write_log(tmp_path / "unit.csv", np.tile([100.0, 0, 0, 0, 0, 0], (10, 1)))
    u = series(on_table, unit, "workpiece", axes)
    world = robroot(axes, e)[0][:3, :3] @ u.wrench[:, :3].T  # back to WORLD
    want = tables(axes, e)[0][:3, :3] @ back[:3, :3] @ [100.0, 0, 0]
    assert np.abs(world.T - want).max() < 1e-9


def test_cli_cell_option(tmp_path, log_world, capsys) -> None:
    on_track = tmp_path / "track.src"
    on_track.write_text(program("$NULLFRAME", f", E1 {E1:g}"))
    world2robot = invert_transforms(robroot(parse_external_axes([TRACK], "cell"), np.array([[E1, 0, 0, 0, 0, 0]])))[0]
    fixed = tmp_path / "fixed.src"
    fixed.write_text(program(frame_text(world2robot), ""))
    cell = tmp_path / "cell.toml"
    cell.write_text(f'robot = "{ROBOT}"\n[[external_axes]]\nkind = "track"\ne = 1\ndirection = [1, 0, 0]\n'
                    'zero = [200, -100, 0, 90, 0, 0]\nlimits = [0, 4000]\nspeed = 1500\naccel = 2000\n')
    log, _ = log_world
    args = ["--forces", str(log), "--forces-frame", "workpiece", "--align", "fraction"]
    assert main(["torques", str(on_track), "--cell", str(cell), *args, "-o", str(tmp_path / "a.csv")]) == 0
    assert main(["torques", str(fixed), "--robot", ROBOT, *args, "-o", str(tmp_path / "b.csv")]) == 0
    a = np.loadtxt(tmp_path / "a.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(tmp_path / "b.csv", delimiter=",", skiprows=1)
    assert a.shape == b.shape and np.abs(a - b).max() < 2e-6
    capsys.readouterr()


def test_no_robot_is_a_usage_error(tmp_path, log_world, capsys) -> None:
    p = tmp_path / "run.src"
    p.write_text(program("$NULLFRAME", ""))
    code = main(["torques", str(p), "--forces", str(log_world[0]), "-o", str(tmp_path / "t.csv")])
    assert code == 2 and "no robot" in capsys.readouterr().err
