"""Error maps: interpolation, inverse, volume and orientation rules, compensation accuracy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from postproc.calibration import Calibration, compensate, fit_errormap
from postproc.calibration import simulate as sim
from postproc.calibration.compensate import CONFIGURATION, ORIENTATION, OUTSIDE
from postproc.calibration.errormap import ErrorMap, is_regular_grid
from postproc.errors import InputError
from postproc.kinematics.frames import rotation_from_abc, transform

from .conftest import tool_transform

MAP_CUBE = (np.array([1500.0, 0.0, 1000.0]), 500.0)
DOWN = (180.0, 0.0, 180.0)  # KUKA A, B, C: flange Z pointing down


@pytest.fixture(scope="module")
def grid_case(kr125):
    spec = sim.preset("comet", seed=3)
    tool = tool_transform()
    pts, err, truth = sim.simulate_errormap(kr125, spec, grid=5, cube=MAP_CUBE, abc_deg=DOWN, tool2flange=tool)
    return pts, err, truth, tool


def _targets(robot, tool, points, abc=DOWN):
    R = rotation_from_abc(np.deg2rad(np.asarray(abc, dtype=np.float64)))
    T = transform(np.broadcast_to(R, (len(points), 3, 3)), points)
    return T @ np.linalg.inv(tool), sim.errormap_joints(robot, points, abc, tool)


@pytest.mark.parametrize("method", ["linear", "cubic"])
def test_map_compensation_within_five_hundredths_inside_the_grid(kr125, grid_case, method):
    pts, err, truth, tool = grid_case
    em = fit_errormap(pts, err, DOWN, method=method)
    assert em.method == method and em.values.shape == (5, 5, 5, 3)
    cal = Calibration(kr125.id, "errormap", np.eye(4), errormap=em)
    rng = np.random.default_rng(0)
    tg = MAP_CUBE[0] + rng.uniform(-0.5, 0.5, (400, 3)) * MAP_CUBE[1]
    F, q = _targets(kr125, tool, tg)
    c = compensate(cal, kr125, F, q, tool2flange=tool)
    assert c.ok.all() and c.residual_mm.max() < 1e-4
    attained = truth.poses(c.joints_cmd, tool)[:, :3, 3]  # the noiseless robot
    e = np.linalg.norm(attained - tg, axis=1)
    assert e.max() <= 0.05, e.max()
    before = np.linalg.norm(truth.poses(q, tool)[:, :3, 3] - tg, axis=1)
    assert before.min() > 1.0
    # the command is the target moved by the correction, orientation kept; joints are its nominal IK
    assert np.allclose(c.flange2robot_cmd[:, :3, :3], F[:, :3, :3])
    assert np.abs(kr125.fk(c.joints_cmd) - c.flange2robot_cmd).max() < 1e-4  # Newton tolerance
    assert np.allclose(c.correction_mm, np.linalg.norm(c.flange2robot_cmd[:, :3, 3] - F[:, :3, 3], axis=1))


def test_linear_is_the_regular_grid_interpolator(grid_case):
    pts, err, _, _ = grid_case
    em = fit_errormap(pts, err, DOWN)
    assert em.method == "linear"  # auto on a full grid
    rgi = RegularGridInterpolator(tuple(em.axes), em.values, method="linear")
    x = MAP_CUBE[0] + np.random.default_rng(1).uniform(-0.5, 0.5, (500, 3)) * MAP_CUBE[1]
    assert np.abs(em.error_at(x) - rgi(x)).max() < 1e-12
    assert np.abs(em.error_at(pts) - err).max() < 1e-12  # interpolating


def test_inverse_converges_to_a_tenth_of_a_micrometre(grid_case):
    pts, err, _, _ = grid_case
    em = fit_errormap(pts, err, DOWN, method="cubic")
    t = MAP_CUBE[0] + np.random.default_rng(2).uniform(-0.45, 0.45, (300, 3)) * MAP_CUBE[1]
    c, conv, ins, _ = em.inverse(t)
    assert conv.all() and ins.all()
    assert np.abs(c + em.error_at(c, extrapolate="nearest") - t).max() < 1e-4


def test_outside_the_volume_is_refused_unless_nearest(kr125, grid_case):
    pts, err, _, tool = grid_case
    em = fit_errormap(pts, err, DOWN, method="cubic")
    cal = Calibration(kr125.id, "errormap", np.eye(4), errormap=em)
    tg = np.array([[1500.0, 0.0, 1000.0], [1500.0, 0.0, 1280.0], [1780.0, 30.0, 900.0]])  # 30 mm outside
    F, q = _targets(kr125, tool, tg)
    c = compensate(cal, kr125, F, q, tool2flange=tool)
    assert c.ok.tolist() == [True, False, False]
    assert (c.codes[1:] & OUTSIDE).all() and "outside the measured volume" in c.reasons[1]
    assert np.array_equal(c.flange2robot_cmd[1:], F[1:])
    n = compensate(cal, kr125, F, q, tool2flange=tool, extrapolate="nearest")
    assert n.ok.all()
    # never a cubic extrapolation: outside, the value is the one on the boundary (the target clamped)
    b = em.bounds
    assert np.allclose(em.error_at(tg[1:], extrapolate="nearest"), em.error_at(np.clip(tg[1:], b[:, 0], b[:, 1])))
    assert np.isnan(em.error_at(tg[1:])).all()


def test_orientation_and_configuration_of_the_map(kr125, grid_case):
    pts, err, _, tool = grid_case
    em = fit_errormap(pts, err, DOWN, status=2)
    cal = Calibration(kr125.id, "errormap", np.eye(4), errormap=em)
    p = np.array([[1500.0, 0.0, 1000.0]])
    abc = [(180.0, 0.0, 180.0), (180.0, 8.0, 180.0), (180.0, 15.0, 180.0)]  # 0°, 8° and 15° from the map's
    F = np.concatenate([_targets(kr125, tool, p, a)[0] for a in abc])
    q = np.concatenate([_targets(kr125, tool, p, a)[1] for a in abc])
    c = compensate(cal, kr125, F, q, tool2flange=tool)
    assert np.allclose(c.angle_deg, [0, 8, 15], atol=1e-9)
    assert c.ok.tolist() == [True, True, False] and c.codes[2] & ORIENTATION
    w = compensate(cal, kr125, F, q, tool2flange=tool, orientation="warn")
    assert w.ok.all() and w.warnings[2] & ORIENTATION and "orientation" in w.warning_texts[2]
    # another configuration (A3 beyond the stretched arm: S bit 1 clear) is refused
    sol = kr125.ik(F[0])
    other = sol[1]  # elbow branch 'B000'
    c2 = compensate(cal, kr125, F[:1], other[None], tool2flange=tool)
    assert not c2.ok[0] and c2.codes[0] & CONFIGURATION


def test_scattered_map_with_rbf(kr125):
    spec = sim.preset("comet", seed=3)
    truth = sim.true_robot(kr125, spec)
    tool = tool_transform()
    rng = np.random.default_rng(3)
    pts = MAP_CUBE[0] + rng.uniform(-0.5, 0.5, (150, 3)) * MAP_CUBE[1]
    q = sim.errormap_joints(kr125, pts, DOWN, tool)
    err = truth.poses(q, tool)[:, :3, 3] - pts
    em = fit_errormap(pts, err, DOWN)
    assert em.method == "rbf" and is_regular_grid(pts) is None
    cal = Calibration(kr125.id, "errormap", np.eye(4), errormap=em)
    inner = MAP_CUBE[0] + rng.uniform(-0.3, 0.3, (100, 3)) * MAP_CUBE[1]
    F, q0 = _targets(kr125, tool, inner)
    c = compensate(cal, kr125, F, q0, tool2flange=tool)
    inside = em.inside(inner)
    assert np.array_equal(c.ok, inside) and inside.mean() > 0.9
    e = np.linalg.norm(truth.poses(c.joints_cmd[c.ok], tool)[:, :3, 3] - inner[c.ok], axis=1)
    assert e.max() < 0.05
    far = np.array([[2000.0, 0.0, 1000.0]])
    assert not em.inside(far)[0]
    assert np.allclose(em.error_at(far, extrapolate="nearest")[0], err[np.argmin(np.linalg.norm(pts - far, axis=1))])


def test_map_construction_errors(grid_case):
    pts, err, _, _ = grid_case
    with pytest.raises(InputError, match="regular grid"):
        fit_errormap(pts[:-1], err[:-1], DOWN, method="linear")
    small = is_regular_grid(pts)
    assert small is not None and small[2] == (5, 5, 5)
    ax = [np.array([0.0, 1.0, 2.0])] * 3
    with pytest.raises(InputError, match="at least 4"):
        ErrorMap("cubic", DOWN, axes=ax, values=np.zeros((3, 3, 3, 3)))
    with pytest.raises(InputError, match="method"):
        fit_errormap(pts, err, DOWN, method="spline")
    with pytest.raises(InputError, match="extrapolate"):
        fit_errormap(pts, err, DOWN).error_at(pts, extrapolate="linear")
