"""The KUKA KR 300 R2500 ultra (robots/kuka_kr300_r2500_ultra.toml): the lengths of its sources."""

from __future__ import annotations

import math

import numpy as np

from postproc.kinematics import load_robot
from postproc.kinematics.frames import pose_from_xyzabc

from .conftest_helpers import pose_errors, random_joints


def test_geometry_of_the_sources() -> None:
    r = load_robot("kuka_kr300_r2500_ultra")
    p = r.opw
    # raccoon-ncku/kuka_kr300_support kr300r2500ultra_macro.xacro and the independent MDH table
    assert (p.a1, p.a2, p.b, p.c1, p.c2, p.c3, p.c4) == (350, 41, 0, 675, 1150, 1000, 240)
    # home: upper arm vertical, forearm horizontal, flange 240 mm beyond the wrist centre
    T = r.fk(r.home_rad)
    assert np.allclose(T[:3, 3], [350 + 1000 + 240, 0, 675 + 1150 - 41], atol=1e-9)
    assert np.allclose(T[:3, :3], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-12)  # KUKA shows A 0, B 90, C 0 at home
    # reach to the wrist centre with the arm stretched forward: within 5 mm of KUKA's 2,496 mm
    reach = p.a1 + p.c2 + math.hypot(p.c3, p.a2)
    assert abs(reach - 2496.0) < 5.0


def test_same_arm_as_the_kr120_r2500_pro_but_the_wrist() -> None:
    """The QUANTEC arm of the KR 120 R2500 pro with a 25 mm longer wrist: same wrist centres."""
    kr300 = load_robot("kuka_kr300_r2500_ultra")
    kr120 = load_robot("kuka_kr120_r2500_pro")
    q = random_joints(kr300, 200, seed=3)
    T300, T120 = kr300.fk(q), kr120.fk(q)
    c300 = T300[:, :3, 3] - 240.0 * T300[:, :3, 2]  # flange Z out of the flange
    c120 = T120[:, :3, 3] - 215.0 * T120[:, :3, 2]
    assert np.abs(c300 - c120).max() < 1e-9
    assert np.allclose(T300[:, :3, :3], T120[:, :3, :3], atol=1e-12)


def test_ik_round_trip_of_a_milling_pose() -> None:
    r = load_robot("kuka_kr300_r2500_ultra")
    T = pose_from_xyzabc(np.array([1800.0, 200.0, 900.0, 30.0, 80.0, -20.0]))
    sol = r.ik(T[None])[0]
    ok = ~np.isnan(sol).any(axis=1)
    assert ok.sum() >= 4
    dp, dr = pose_errors(r.fk(sol[ok]), np.repeat(T[None], ok.sum(), axis=0))
    assert dp.max() < 1e-9 and dr.max() < 1e-9
