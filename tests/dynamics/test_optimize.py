"""--optimize: a placement no worse than the given one, every point valid (checked independently)."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from postproc.check import check
from postproc.configure import configure
from postproc.dynamics import (
    Bounds,
    objective,
    optimize_placement,
    parse_bounds,
    parse_weights,
    shifted_toolpath,
)
from postproc.errors import InputError
from postproc.toolpath import FLAG_ELBOW, FLAG_SHOULDER, FLAG_WRIST
from tests.dynamics.helpers import cone, cone_series


@cache
def _search():
    robot, toolpath, configuration, _ = cone()
    return optimize_placement(robot, toolpath, configuration, cone_series(), parse_bounds("x=-700:200,y=-300:300,rz=-30:30"),
                              maxiter=3, popsize=5)


def test_parse_bounds_and_weights():
    assert parse_bounds("x=-625:625, rz=-30:30") == Bounds((-625.0, 625.0), (0.0, 0.0), (-30.0, 30.0))
    assert parse_bounds("y=50").y == (50.0, 50.0)
    for bad in ("x=5:1", "z=0:1", "x=1:2,x=3:4", "x=a:b", "", "x"):
        with pytest.raises(InputError):
            parse_bounds(bad)
    np.testing.assert_allclose(parse_weights(None, 6), [1, 1, 1, 0, 0, 0])
    np.testing.assert_allclose(parse_weights("1,2,0,0,0,0.5", 6), [1, 2, 0, 0, 0, 0.5])
    for bad in ("1,2", "-1,1,1,0,0,0", "0,0,0,0,0,0", "a,1,1,1,1,1"):
        with pytest.raises(InputError):
            parse_weights(bad, 6)


def test_optimum_is_no_worse_than_the_given_placement_and_valid():
    robot, toolpath, _, _ = cone()
    opt = _search()
    assert opt.given.valid and opt.given_value == pytest.approx(np.abs(cone_series().tau[:, :3]).max())
    assert opt.best_value <= opt.given_value
    # on the cone the torques of A1-A3 fall towards the robot: the search finds a better placement
    assert opt.improved and opt.best_value < 0.9 * opt.given_value
    assert opt.bounds.contains((opt.best.placement.dx, opt.best.placement.dy, opt.best.placement.rz_deg))
    assert opt.best.placement.dz == 0.0
    # the value is what the best placement's torques say
    assert opt.best_value == pytest.approx(np.abs(opt.best.tau[:, :3]).max())
    # independently: move the program, configure and check it again: no error, no singularity
    tp = shifted_toolpath(toolpath, opt.best.transform)
    cfg = configure(robot, tp)
    chk = check(robot, tp, cfg)
    assert not [p for p in chk.problems if p.error]
    cart = ~tp.is_joint
    assert not (chk.flags[cart] & (FLAG_WRIST | FLAG_SHOULDER | FLAG_ELBOW)).any()
    assert np.isfinite(cfg.joints).all()
    np.testing.assert_allclose(cfg.joints, opt.best.configuration.joints)


def test_given_placement_wins_when_nothing_in_the_bounds_is_better():
    robot, toolpath, configuration, _ = cone()
    s = cone_series()
    # only farther away: every candidate is worse than the given placement
    opt = optimize_placement(robot, toolpath, configuration, s, parse_bounds("x=100:250"), maxiter=1, popsize=4)
    assert not opt.improved and opt.best.placement.is_identity and opt.best_value == opt.given_value
    # out of reach everywhere: no valid placement, the given one is kept and the message says so
    opt = optimize_placement(robot, toolpath, configuration, s, parse_bounds("x=700:900"), maxiter=1, popsize=3)
    assert opt.best.placement.is_identity and "no valid placement" in opt.message


def test_objective_kinds():
    opt = _search()
    peak = opt.best.stats["peak"]
    w = np.array([1.0, 0.5, 2.0, 0.0, 0.0, 0.0])
    assert objective(opt.best, w, "max") == pytest.approx(max(peak[0], 0.5 * peak[1], 2.0 * peak[2]))
    assert objective(opt.best, w, "sum") == pytest.approx(peak[0] + 0.5 * peak[1] + 2.0 * peak[2])
    robot, toolpath, configuration, _ = cone()
    with pytest.raises(InputError):
        optimize_placement(robot, toolpath, configuration, cone_series(), parse_bounds("x=0:1"), kind="median")
    assert math.isinf(objective(type("R", (), {"valid": False, "singular": False})(), w))
