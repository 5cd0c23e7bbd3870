"""Pose planning: more observability than random poses, and better calibrations from few poses."""

from __future__ import annotations

import numpy as np
import pytest

from postproc.calibration import identify, plan_poses
from postproc.calibration import simulate as sim
from postproc.calibration.plan import joints_frame, krl_program
from postproc.errors import InputError
from postproc.krl import parse_text

from .conftest import CUBE, TOOL_POINT, tool_transform


def test_planned_poses_beat_random_ones_in_observability(kr125):
    plan = plan_poses(kr125, 30, cube=CUBE, candidates=1500, tool_point=TOOL_POINT, seed=2)
    assert plan.joints.shape == (30, 6) and len(plan.parameters) == 27
    assert plan.measures["O1"] > 1.2 * plan.random["O1"]
    assert plan.measures["condition"] < plan.random["condition"]
    assert kr125.within_limits(plan.joints).all()
    # the chosen TCP points lie in the cube
    p = (kr125.fk(plan.joints) @ tool_transform())[:, :3, 3]
    assert np.all(np.abs(p - CUBE[0]) <= CUBE[1] / 2 + 1e-6)


def test_nine_planned_poses_against_nine_random(comet):
    """9 poses for 27 parameters: the validation error of a random choice is several times that of a plan."""
    robot, truth = comet.robot, comet.truth
    tool = tool_transform(truth.tool_point)
    qv = sim.sample_joints(robot, 30, cube=CUBE, tool2flange=tool, seed=99)
    pv = truth.world_positions(qv)  # the noiseless robot
    rng = np.random.default_rng(5)

    def validation_rms(q):
        p, _ = sim.measure(truth, q, 0.02, rng)
        g = identify(robot, q, p, tool_point=TOOL_POINT).result
        return float(np.sqrt(np.mean(np.sum((g.world_positions(qv) - pv) ** 2, axis=1))))

    plan = plan_poses(robot, 9, cube=CUBE, candidates=2000, tool_point=TOOL_POINT, seed=1)
    planned = np.median([validation_rms(plan.joints) for _ in range(3)])
    randoms = [validation_rms(sim.sample_joints(robot, 9, cube=CUBE, tool2flange=tool, seed=s)) for s in range(10, 18)]
    ratio = np.median(randoms) / planned
    assert planned < 0.05 and ratio > 2.5, (planned, randoms, ratio)


def test_krl_program_and_joints_table(kr125):
    plan = plan_poses(kr125, 5, cube=CUBE, candidates=300, tool_point=TOOL_POINT)
    text = krl_program(plan, "calib_poses", wait_sec=1.5)
    prog = parse_text(text, "calib_poses.src")
    mt = prog.motions
    assert len(mt.line) == 5 and (mt.kind == 0).all()  # PTP
    assert np.allclose(mt.values[:, :6], np.rad2deg(plan.joints), atol=1e-4)
    assert text.startswith("DEF calib_poses()") and text.count("WAIT SEC 1.5") == 5 and text.rstrip().endswith("END")
    assert krl_program(plan, "p", wait_input=7).count("WAIT FOR $IN[7]") == 5
    df = joints_frame(plan)
    assert list(df.columns) == ["id", "a1", "a2", "a3", "a4", "a5", "a6"]
    assert np.allclose(df[["a1", "a2", "a3", "a4", "a5", "a6"]].to_numpy(), mt.values[:, :6])
    with pytest.raises(InputError, match="KRL program name"):
        krl_program(plan, "9 bad")
    with pytest.raises(InputError, match="off the flange axis"):
        plan_poses(kr125, 5, cube=CUBE, candidates=100, tool_point=(0.0, 0.0, 200.0))
