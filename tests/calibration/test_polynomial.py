"""Polynomial kinematics of a small work space (seed 002): < 0.1 mm and 0.1° in a 100 mm cube."""

from __future__ import annotations

import numpy as np
import pytest

from postproc.calibration import Calibration, compensate, fit_polynomial
from postproc.calibration import simulate as sim
from postproc.calibration.compensate import REGION
from postproc.calibration.polynomial import (
    design,
    design_grad,
    monomials,
    pose_errors,
    rotmat,
    rotvec,
)
from postproc.errors import InputError
from postproc.kinematics.frames import transform

SMALL = (np.array([1500.0, 0.0, 1000.0]), 100.0)


@pytest.fixture(scope="module")
def poly_case(kr125):
    """300 measured 6D poses (8 µm, 0.01°: seed 002 table 1) in a 100 mm cube, tool axis within 5°."""
    spec = sim.preset("comet", seed=3)
    kw = {"cube": SMALL, "orientation": True, "tilt_deg": 5.0, "spin_deg": 5.0}
    meas, truth = sim.simulate_measurements(kr125, spec, 300, noise_mm=0.008, noise_deg=0.01, seed=1, **kw)
    val, _ = sim.simulate_measurements(kr125, spec, 30, noise_mm=0.0, seed=2,
                                       **{**kw, "cube": (SMALL[0], 90.0), "tilt_deg": 4.5, "spin_deg": 4.5})
    pm = fit_polynomial(kr125, meas.joints, meas.poses)
    return meas, val, truth, pm


def test_forward_and_inverse_within_a_tenth(poly_case):
    meas, val, truth, pm = poly_case
    marker = transform(None, truth.tool_point)
    dp, dr = pose_errors(pm.forward(val.joints), val.poses)
    assert dp.max() < 0.1 and dr.max() < 0.1, (dp.max(), dr.max())
    q = pm.inverse(val.poses)
    ip, ir = pose_errors(truth.world_poses(q, marker), val.poses)  # move the noiseless robot there
    assert ip.max() < 0.1 and ir.max() < 0.1, (ip.max(), ir.max())
    # seed 002's per-joint sums alone cannot: the products of joint deviations are worth millimetres
    sep = fit_polynomial(truth.robot, meas.joints, meas.poses, degree=4, separable=True)
    assert pose_errors(sep.forward(val.joints), val.poses)[0].max() > 0.2


def test_leaving_the_fitted_region_is_an_error(poly_case, kr125):
    _, val, _, pm = poly_case
    q = val.joints[:2].copy()
    q[1, 2] += np.deg2rad(5.0)
    with pytest.raises(InputError, match="outside the region"):
        pm.forward(q)
    T = val.poses[:2].copy()
    T[1, 2, 3] += 60.0
    with pytest.raises(InputError, match="outside the region"):
        pm.inverse(T)
    cal = Calibration(kr125.id, "polynomial", pm.robot2world, polynomial=pm)
    F = np.linalg.inv(pm.robot2world) @ T @ np.linalg.inv(pm.marker2flange)
    c = compensate(cal, kr125, F, kr125.ik(F)[:, 0], tool2flange=np.eye(4))
    assert c.ok.tolist() == [True, False] and c.codes[1] & REGION


def test_polynomial_compensation_reaches_the_measured_frame(poly_case, kr125):
    _, val, truth, pm = poly_case
    marker = transform(None, truth.tool_point)
    cal = Calibration(kr125.id, "polynomial", pm.robot2world, polynomial=pm)
    # targets in the world frame, given to compensate in the calibration's robot frame
    F = cal.world2robot @ val.poses @ np.linalg.inv(pm.marker2flange)
    c = compensate(cal, kr125, F, val.joints, tool2flange=marker)
    assert c.ok.all()
    ip, ir = pose_errors(truth.world_poses(c.joints_cmd, marker), val.poses)
    assert ip.max() < 0.1 and ir.max() < 0.1
    assert np.abs(kr125.fk(c.joints_cmd) - c.flange2robot_cmd).max() < 1e-9


def test_basis_and_rotation_helpers():
    assert len(monomials(6, 3, False)) == 84 and len(monomials(6, 4, True)) == 25
    u = np.random.default_rng(0).uniform(-1, 1, (5, 6))
    ex = monomials(6, 3, False)
    G = design_grad(u, ex)
    h = 1e-6
    for j in range(6):
        up, um = u.copy(), u.copy()
        up[:, j] += h
        um[:, j] -= h
        assert np.abs((design(up, ex) - design(um, ex)) / (2 * h) - G[:, :, j]).max() < 1e-8
    w = np.random.default_rng(1).normal(0, 0.5, (20, 3))
    assert np.abs(rotvec(rotmat(w)) - w).max() < 1e-12
    with pytest.raises(InputError, match="too few"):
        fit_polynomial(None, np.zeros((50, 6)), np.broadcast_to(np.eye(4), (50, 4, 4)))
