"""reconfigure: a path moved a little keeps the states configure chose, and agrees with configure."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from postproc.configure import configure, reconfigure
from postproc.kinematics.frames import pose_from_xyzabc
from postproc.pipeline import prepare

ROOT = Path(__file__).resolve().parents[2]


def _same(a, b, atol=1e-9) -> None:
    np.testing.assert_allclose(a.joints, b.joints, atol=atol)
    for name in ("branch", "status", "turn", "chain"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_moved_path_agrees_with_a_fresh_configuration() -> None:
    robot, tp, cfg = prepare(ROOT / "samples" / "cone_spiral.src", "kuka_kr210_2")
    _same(reconfigure(robot, tp, cfg), cfg)
    # every Cartesian target moved 2 mm and turned 0.2 deg, as a compensation does
    shift = pose_from_xyzabc(np.array([2.0, -1.0, 1.5, 0.2, 0.0, 0.0]))
    moved = tp.flange2robot.copy()
    cart = ~tp.is_joint
    moved[cart] = shift @ moved[cart]
    tp2 = tp.with_(flange2robot=moved)
    fresh = configure(robot, tp2)
    again = reconfigure(robot, tp2, cfg)
    assert again is not None and fresh.ok
    _same(again, fresh)
    np.testing.assert_allclose(robot.fk(again.joints[cart]), moved[cart], atol=1e-9)


def test_a_path_that_no_longer_fits_is_configured_afresh() -> None:
    robot, tp, cfg = prepare(ROOT / "samples" / "cone_spiral.src", "kuka_kr210_2")
    cart = np.flatnonzero(~tp.is_joint)
    far = tp.flange2robot.copy()
    far[cart[len(cart) // 2], :3, 3] += [5000.0, 0.0, 0.0]  # one point out of reach
    assert reconfigure(robot, tp.with_(flange2robot=far), cfg) is None
    turned = tp.flange2robot.copy()
    turned[cart[10:], :3, :3] = turned[cart[10:], :3, :3] @ pose_from_xyzabc(np.array([0, 0, 0, 0, 0, 60.0]))[:3, :3]
    assert reconfigure(robot, tp.with_(flange2robot=turned), cfg) is None  # A6 jumps by 60 deg
