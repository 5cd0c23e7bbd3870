"""frames.framed: grouped products equal the per-pose products of indexed frame tables."""

from __future__ import annotations

import numpy as np

from postproc.kinematics.frames import framed, pose_from_xyzabc


def _frames(rng, n):
    return pose_from_xyzabc(np.c_[rng.uniform(-500, 500, (n, 3)), rng.uniform(-180, 180, (n, 3))])


def test_framed_equals_indexed_products() -> None:
    rng = np.random.default_rng(3)
    left, right, poses = _frames(rng, 3), _frames(rng, 2), _frames(rng, 50)
    for lid, rid in ((rng.integers(0, 3, 50), rng.integers(0, 2, 50)), (np.full(50, 2), np.full(50, 1))):
        np.testing.assert_allclose(framed(left, lid, poses, right, rid), left[lid] @ poses @ right[rid], atol=1e-9)
    assert framed(left, np.zeros(0, int), np.zeros((0, 4, 4)), right, np.zeros(0, int)).shape == (0, 4, 4)
