"""Motions longer than one sample step: a LIN that turns the tool by 150° about its axis
(the flange X axis, KUKA's tool direction) moves A6 by about 150° in one motion. That is not a flip: configure allows ``flip_deg`` per
sample interval, and check and verify follow the samples along the motion."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import postproc
from postproc.check import check
from postproc.configure import configure
from postproc.extract import extract
from postproc.kinematics import load_robot
from postproc.krl import parse_text
from postproc.pipeline import Settings, make_cell
from postproc.toolpath import FLAG_FLIP

TURN = """DEF turn( )
$BASE = {X 2000, Y 0, Z 1200, A 0, B 0, C 0}
$TOOL = {X 0, Y 0, Z 250, A 0, B -90, C 0}
$VEL.CP = 0.05
PTP {X 0, Y 0, Z 0, A 0, B 0, C 0}
LIN {X 0, Y 10, Z 0, A 0, B 0, C 0}
LIN {X 0, Y 20, Z 0, A 0, B 0, C 150}
LIN {X 0, Y 30, Z 0, A 0, B 0, C 150}
END
"""


def _prepared():
    robot = load_robot("kuka_kr210_2")
    tp = extract([parse_text(TURN, "turn.src")], make_cell(), robot)
    return robot, tp, configure(robot, tp)


def test_a_large_tool_turn_in_one_lin_is_not_a_flip(tmp_path) -> None:
    robot, tp, cfg = _prepared()
    assert cfg.ok, cfg.problems
    step = np.degrees(np.abs(np.diff(cfg.joints, axis=0)).max(axis=1))
    assert 140 < step[1] < 160  # the turn is A6 (and A4) moving, not a change of configuration
    assert len(set(cfg.branch.tolist())) == 1
    np.testing.assert_allclose(robot.fk(cfg.joints), tp.flange2robot, atol=1e-9)
    checked = check(robot, tp, cfg)
    assert checked.samples >= 149 and not any(p.error for p in checked.problems), checked.problems
    (tmp_path / "turn.src").write_text(TURN)
    result = postproc.convert(tmp_path / "turn.src", "kuka_kr210_2", outdir=tmp_path / "out", settings=Settings(timing=False))
    assert result.exit_code == 0 and result.status == "written", result.problems


def test_a_jump_at_the_end_of_a_long_motion_is_a_flip() -> None:
    """The same motion ending on the other wrist solution (A4 + 180°, −A5, A6 + 180°): the
    samples lead to the first solution, so the last step jumps by 180°."""
    robot, tp, cfg = _prepared()
    q = cfg.joints.copy()
    q[2] = q[2] + np.array([0, 0, 0, math.pi, 0, math.pi])
    q[2, 4] = -q[2, 4]
    np.testing.assert_allclose(robot.fk(q[2:3])[0], tp.flange2robot[2], atol=1e-9)  # the same pose
    bad = dataclasses.replace(cfg, joints=q, branch=np.where(np.arange(len(q)) == 2, cfg.branch ^ 4, cfg.branch))
    checked = check(robot, tp, bad)
    assert checked.flags[2] & FLAG_FLIP
    assert any(p.flag == FLAG_FLIP and p.error and p.line == 7 for p in checked.problems)
