"""The placement study: moved workpiece, configured and checked again, torques at the same path positions."""

from __future__ import annotations

import math
import shutil
from functools import cache

import numpy as np
import pytest

from postproc.dynamics import (
    Placement,
    closer_trend,
    evaluate_placement,
    parse_placements,
    study,
    workpiece_origin,
)
from postproc.dynamics.series import tcp_jacobians, tool_transforms
from postproc.dynamics.wrench import joint_torques
from postproc.errors import InputError
from tests.dynamics.helpers import PLACEMENTS, SAMPLE, cone, cone_series


@cache
def _study():
    robot, toolpath, configuration, _ = cone()
    return study(robot, toolpath, configuration, cone_series(), parse_placements(PLACEMENTS))


def test_parse_placements():
    assert parse_placements("-625,0,0; 0,0,0;625,0,0,15") == [Placement(-625.0), Placement(), Placement(625.0, 0.0, 0.0, 15.0)]
    for bad in ("1,2", "a,b,c", "1,2,3,4,5", ";", "nan,0,0"):
        with pytest.raises(InputError):
            parse_placements(bad)
    assert Placement(-625.0).label == "X-625" and Placement().label == "given"
    assert Placement(0, 10, 0, -5).label == "Y+10 RZ-5deg"


def test_rotation_is_about_the_vertical_through_the_workpiece_origin():
    o = np.array([2432.5, 0.0, 300.0])
    P = Placement(10.0, 20.0, 30.0, 90.0).transform(o)
    np.testing.assert_allclose(P @ np.r_[o, 1], np.r_[o + [10, 20, 30], 1], atol=1e-9)
    np.testing.assert_allclose(P @ np.r_[o + [1, 0, 0], 1], np.r_[o + [10, 21, 30], 1], atol=1e-9)
    _, toolpath, _, _ = cone()
    np.testing.assert_allclose(workpiece_origin(toolpath), o)


def test_a_shifted_placement_is_the_program_with_its_base_written_shifted(tmp_path):
    """Independent of the study's mechanics: the sample with $BASE X 1807.5 written in the
    program gives the joints the study finds for X-625 (configure), and the same check."""
    from postproc.check import check
    from postproc.pipeline import prepare

    robot = cone()[0]
    text = SAMPLE.read_bytes().replace(b"$BASE = {X 2432.5,", b"$BASE = {X 1807.5,")
    assert text != SAMPLE.read_bytes()
    (tmp_path / "cone_spiral.src").write_bytes(text)
    shutil.copy(SAMPLE.with_suffix(".dat"), tmp_path / "cone_spiral.dat")
    _, tp2, cfg2 = prepare(str(tmp_path / "cone_spiral.src"), robot)
    res = _study()[0]
    assert res.placement == Placement(-625.0) and res.ok
    np.testing.assert_allclose(res.configuration.joints, cfg2.joints, atol=1e-9)
    chk2 = check(robot, tp2, cfg2)  # the samples along every motion are in the moved BASE too
    assert res.check.samples == chk2.samples > 0
    np.testing.assert_array_equal(res.check.flags, chk2.flags)
    np.testing.assert_allclose(res.check.wrist_deg, chk2.wrist_deg, atol=1e-9, equal_nan=True)
    np.testing.assert_allclose(res.check.limit_margin_deg, chk2.limit_margin_deg, atol=1e-9, equal_nan=True)
    np.testing.assert_allclose(np.asarray(res.base_origin), [1807.5, 0.0, 300.0])


def test_identity_through_ik_gives_the_given_torques():
    """A shift of 1 nm goes through the IK of every sample: the given torques come back."""
    robot, toolpath, configuration, _ = cone()
    s = cone_series()
    res = evaluate_placement(robot, toolpath, configuration, s, Placement(1e-6, 0.0, 0.0))
    assert res.valid
    np.testing.assert_allclose(res.q, s.q, atol=1e-6)
    np.testing.assert_allclose(res.tau, s.tau, atol=1e-3)


def test_shifted_samples_are_at_the_moved_tcp_and_their_torques_are_jt_w():
    robot, toolpath, _, _ = cone()
    s = cone_series()
    res = _study()[0]
    P = res.transform
    tools = tool_transforms(toolpath)
    tcp = robot.fk(res.q) @ tools[toolpath.tool_id[s.point]]
    want = P @ s.tcp
    assert s.cp.all()
    np.testing.assert_allclose(tcp[:, :3, 3], want[:, :3, 3], atol=1e-6)
    np.testing.assert_allclose(tcp[:, :3, :3], want[:, :3, :3], atol=1e-9)
    J = tcp_jacobians(robot, res.q, toolpath.tool_id[s.point], tools)
    np.testing.assert_allclose(res.tau, joint_torques(J, s.wrench), atol=1e-9)  # no rotation: same wrench
    # the joints follow the placement's own configuration (no flip between samples)
    assert np.abs(np.diff(res.q, axis=0)).max() < math.radians(2.0)


def test_a_rotated_placement_turns_the_forces_with_the_workpiece():
    robot, toolpath, configuration, _ = cone()
    s = cone_series()
    res = evaluate_placement(robot, toolpath, configuration, s, Placement(-300.0, 100.0, 0.0, 30.0))
    assert res.valid
    R = res.transform[:3, :3]
    np.testing.assert_allclose(res.wrench[:, :3], s.wrench[:, :3] @ R.T, atol=1e-9)
    # the axial force stays vertical, the tangential ones turn
    np.testing.assert_allclose(res.wrench[:, 2], s.wrench[:, 2], atol=1e-9)


def test_study_table_reach_and_trend():
    results = _study()
    status = [r.status for r in results]
    assert status == ["ok", "ok", "ok", "ok", "refused"]
    far = results[-1]
    # X+625: 3057.5 mm in front, 300 mm up: beyond the KR 210-2's reach with a 300 mm punch
    assert far.errors and all("unreachable" in p.message for p in far.errors[:5])
    assert all(math.isnan(v) for v in far.stats["range"])
    given = results[2]
    np.testing.assert_allclose(given.tau, cone_series().tau)
    # the closer placements: torque ranges of A1 and A2 fall, as seed 001 found
    dist = [r.work_distance_mm for r in results[:4]]
    assert dist == sorted(dist)
    trends = {t.joint: t for t in closer_trend(results, ("A1", "A2", "A3", "A4", "A5", "A6"))}
    assert trends["A1"].verdict == "falls" and trends["A2"].verdict == "falls"
    # A3 barely moves (a vertical force; its lever, the elbow-TCP distance, changes little): not monotonic
    r3 = np.array(trends["A3"].ranges)
    assert trends["A3"].verdict == "mixed" and (r3.max() - r3.min()) < 0.1 * r3.mean()
    # A5 sees the same torques at every placement, A6 none (the force acts on its axis): as in the paper
    r5 = np.array([r.stats["range"][4] for r in results[:4]])
    assert np.ptp(r5) < 0.01 * r5.mean()
    assert max(abs(r.stats["peak"][5]) for r in results[:4]) < 1e-6
    # travel and margins are there for every reachable placement
    for r in results[:4]:
        assert np.isfinite(r.travel_deg).all() and (r.travel_deg > 0).any()
        assert r.margins["limit_deg"] > 1.0 and r.margins["wrist_deg"] > 2.0


def test_closer_trend_verdicts():
    from types import SimpleNamespace as NS

    def res(d, r):
        return NS(valid=True, work_distance_mm=d, stats={"range": np.array([r, -r, 1.0])})

    names = ("A1", "A2", "A3")
    out = closer_trend([res(3000, 5.0), res(2000, 3.0), res(2500, 4.0)], names)
    assert [t.verdict for t in out] == ["falls", "rises", "flat"]
    zigzag = closer_trend([res(2000, 3.0), res(2500, 4.0), res(3000, 3.5)], names)
    assert zigzag[0].verdict == "mixed" and zigzag[1].verdict == "mixed"
    assert out[0].distances_mm == (2000, 2500, 3000)
    assert [t.verdict for t in closer_trend([res(2000, 1.0)], names)] == ["n/a"] * 3
