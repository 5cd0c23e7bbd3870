"""The NX CAM rail program converted with its cell (samples/cells/nx_rail.toml).

The corpus file HugoDanielson__Gcode2krl__sticky.dat (Siemens NX CAM -> KRL, a DEF program
stored as .dat) drives a KUKA KR 300 R2500 ultra on a rail: every target carries E1..E6 with
E2 = 850 (the rail parked), $BASE and $TOOL are set inline. The cell file is a documented guess
(we do not know the real cell): rail E2 along WORLD X, ROBROOT(850) at WORLD (50, 0, 800).

The program turns the tool about its (vertical) axis by up to 180 deg between two neighbouring
LIN targets (871 LIN steps turn it by more than 30 deg). configure allows a joint step of
``flip_deg`` per sample interval of the motion, check and verify follow the samples along it
(every 1 deg of tool rotation), so the wrist is seen to follow continuously and the default
settings convert the program.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import postproc
from postproc.cellfile import load_cell_file
from postproc.cli import main
from postproc.external import parse_external_axes
from postproc.kinematics.frames import invert_transforms, pose_from_xyzabc
from postproc.pipeline import Settings, prepare
from tests.conftest import CORPUS, ROOT

SOURCE = CORPUS / "krl" / "HugoDanielson__Gcode2krl__sticky.dat"
CELL = ROOT / "samples" / "cells" / "nx_rail.toml"
RELAXED = Settings(timing=False)  # the default checks; timing left out for the tests' time
E_RE = re.compile(r"^\s*(?:PTP|LIN)\s*\{[^}]*?(E1 [^,}]*,E2 [^,}]*,E3 [^,}]*,E4 [^,}]*,E5 [^,}]*,E6 [^,}]*)", re.MULTILINE | re.IGNORECASE)

pytestmark = pytest.mark.skipif(not SOURCE.exists(), reason="../shared/corpus is not here")


@pytest.fixture(scope="module")
def program(tmp_path_factory) -> Path:
    """The corpus file as ``sticky.src`` (its DEF is ``sticky``: the controller loads it by that name)."""
    path = tmp_path_factory.mktemp("nx") / "sticky.src"
    shutil.copyfile(SOURCE, path)
    return path


@pytest.fixture(scope="module")
def cell() -> dict:
    return load_cell_file(CELL)


def _frame(text: str, name: str) -> np.ndarray:
    m = re.search(rf"^\${name}\s*=\s*\{{([^}}]*)\}}", text, re.MULTILINE)
    values = dict(kv.split() for kv in m.group(1).split(","))
    return pose_from_xyzabc(np.array([float(values[k]) for k in "XYZABC"]))


def _robroot(axis, e: np.ndarray) -> np.ndarray:
    """ROBROOT in WORLD computed here: the zero pose moved by E along the rail."""
    out = np.repeat(pose_from_xyzabc(np.array(axis.zero))[None], len(e), axis=0)
    out[:, :3, 3] += e[:, None] * np.array(axis.direction)[None]
    return out


def test_cell_file_declares_the_rail(cell) -> None:
    assert cell["robot"] == "kuka_kr300_r2500_ultra"
    (rail,) = cell["external_axes"]
    assert (rail.kind, rail.e) == ("track", 2) and rail.limits[0] <= 850 <= rail.limits[1]


def test_program_is_reachable_and_fk_reproduces_every_target(program, cell) -> None:
    result = postproc.convert(program, cell["robot"], write=False, external_axes=cell["external_axes"], settings=RELAXED)
    assert result.status == "checked" and result.exit_code == 0, result.problems[:5]
    tp, cfg = result.toolpath, result.configuration
    cart = ~tp.is_joint
    assert int(cart.sum()) == 8037 and int((~cart).sum()) == 2
    # E1..E6 as written: E2 = 850, the others 0
    assert np.all(tp.external[cart, 1] == 850.0) and np.all(tp.external[cart][:, [0, 2, 3, 4, 5]] == 0.0)
    # FK of the chosen joints with ROBROOT placed at E2 reproduces BASE · target in WORLD
    text = program.read_text()
    base, tool = _frame(text, "BASE"), _frame(text, "TOOL")
    world = _robroot(cell["external_axes"][0], tp.external[cart, 1]) @ result.robot.fk(cfg.joints[cart]) @ tool
    want = base @ pose_from_xyzabc(tp.target[cart])
    assert np.abs(world[:, :3, 3] - want[:, :3, 3]).max() < 1e-6
    assert np.abs(world[:, :3, :3] - want[:, :3, :3]).max() < 1e-9
    assert np.all(result.robot.within_limits(cfg.joints))


def test_emitted_targets_keep_e1_to_e6(program, cell, tmp_path) -> None:
    result = postproc.convert(program, cell["robot"], outdir=tmp_path, external_axes=cell["external_axes"], settings=RELAXED)
    # the verifier's nearest-solution rule still refuses the ~180 deg tool turns (line 223 first):
    # the text is emitted all the same, and nothing else is wrong with it
    assert all(p.message.startswith("verification:") for p in result.problems if p.error), result.problems[:5]
    (out,) = [v for k, v in result.texts.items() if k.endswith("sticky.src")]
    written = E_RE.findall(program.read_text())
    emitted = E_RE.findall(out.decode())
    assert len(written) == 8039 and emitted == written


def test_wrist_turns_continuously_through_the_largest_tool_turn(program, cell) -> None:
    """Line 223 turns the tool by 179.999 deg in a 16 mm LIN: IK tracked along 0.5 deg samples
    from the chosen start joints ends at the chosen end joints, without a jump anywhere."""
    axes = cell["external_axes"]
    robot, tp, cfg = prepare(program, cell["robot"], external_axes=axes, settings=RELAXED)
    i = int(np.flatnonzero(tp.line == 223)[0])
    T0, T1 = pose_from_xyzabc(tp.target[i - 1]), pose_from_xyzabc(tp.target[i])
    s = np.linspace(0.0, 1.0, 400)
    T = np.repeat(np.eye(4)[None], s.size, axis=0)
    T[:, :3, :3] = Slerp([0, 1], Rotation.from_matrix(np.stack([T0[:3, :3], T1[:3, :3]])))(s).as_matrix()
    T[:, :3, 3] = T0[:3, 3] + s[:, None] * (T1[:3, 3] - T0[:3, 3])
    text = program.read_text()
    flange = invert_transforms(_robroot(axes[0], np.full(s.size, 850.0))) @ _frame(text, "BASE") @ T @ invert_transforms(_frame(text, "TOOL"))
    sol = robot.ik(flange)
    q, largest = cfg.joints[i - 1], 0.0
    for k in range(1, s.size):
        c = sol[k] + 2 * np.pi * np.round((q - sol[k]) / (2 * np.pi))
        d = np.nanmax(np.abs(c - q), axis=1)
        j = int(np.nanargmin(d))
        largest, q = max(largest, float(d[j])), c[j]
    assert np.degrees(largest) < 2.0
    assert np.degrees(np.abs(q - cfg.joints[i])).max() < 1e-6


def test_rail_position_moves_the_joints_consistently(program, cell, tmp_path) -> None:
    (rail,) = cell["external_axes"]
    entry = {"kind": "track", "e": 2, "direction": list(rail.direction), "zero": list(rail.zero), "limits": list(rail.limits),
             "speed": rail.speed, "accel": rail.accel}
    _, tp, cfg = prepare(program, cell["robot"], external_axes=cell["external_axes"], settings=RELAXED)
    cart = ~tp.is_joint
    # E2 = 950 in the program and the rail zero 100 mm back: ROBROOT is where it was, so are the joints
    moved = tmp_path / "sticky.src"
    moved.write_text(program.read_text().replace("E2 850.000", "E2 950.000"))
    back = parse_external_axes([dict(entry, zero=[rail.zero[0] - 100.0, *rail.zero[1:]])], "cell")
    robot, tp2, cfg2 = prepare(moved, cell["robot"], external_axes=back, settings=RELAXED)
    assert np.all(tp2.external[cart, 1] == 950.0)
    assert np.abs(cfg2.joints - cfg.joints).max() < 1e-9
    # the rail zero 60 mm further along X with the program unchanged: the robot stands 60 mm on,
    # the flange poses relative to ROBROOT(E) move 60 mm back and the joints follow
    on = parse_external_axes([dict(entry, zero=[rail.zero[0] + 60.0, *rail.zero[1:]])], "cell")
    robot, tp3, cfg3 = prepare(program, cell["robot"], external_axes=on, settings=RELAXED)
    shift = tp3.flange2robot[cart, :3, 3] - tp.flange2robot[cart, :3, 3]
    # ROBROOT is turned by A = 90 deg: WORLD -X is robot +Y
    assert np.abs(shift - [0.0, 60.0, 0.0]).max() < 1e-9
    assert np.abs(tp3.flange2robot[cart, :3, :3] - tp.flange2robot[cart, :3, :3]).max() < 1e-12
    assert np.abs(cfg3.joints - cfg.joints).max() > np.radians(0.5)
    fk3 = robot.fk(cfg3.joints[cart])
    assert np.abs(fk3[:, :3, 3] - tp3.flange2robot[cart, :3, 3]).max() < 1e-6


def test_converts_with_default_settings(program, tmp_path, capsys) -> None:
    # timing is left out here only for the test's time (the program lasts 2 h 16 min at $VEL.CP 4.2 mm/s)
    code = main(["convert", str(program), "--cell", str(CELL), "-o", str(tmp_path / "out"), "--no-timing"])
    assert code == 0, capsys.readouterr().err[-2000:]
    assert E_RE.findall((tmp_path / "out" / "sticky.src").read_text()) == E_RE.findall(program.read_text())
