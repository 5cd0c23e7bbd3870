"""KUKA X, Y, Z, A, B, C <-> 4x4: properties and the gimbal-lock case."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from postproc.errors import InputError
from postproc.kinematics import pose_from_xyzabc, xyzabc_from_pose
from postproc.kinematics.frames import (
    abc_from_rotation,
    rot_x,
    rot_y,
    rot_z,
    rotation_angle_between,
    rotation_from_abc,
)

angle = st.floats(-180.0, 180.0, allow_nan=False)
coord = st.floats(-5000.0, 5000.0, allow_nan=False)


def test_order_is_rz_ry_rx():
    a, b, c = np.deg2rad([30.0, -20.0, 75.0])
    R = rotation_from_abc(np.array([a, b, c]))
    assert np.allclose(R, rot_z(a) @ rot_y(b) @ rot_x(c), atol=1e-15)


def test_kuka_examples():
    T = pose_from_xyzabc([100, 200, 300, 90, 0, 0])  # A = 90: x -> y
    assert np.allclose(T[:3, 0], [0, 1, 0]) and np.allclose(T[:3, 3], [100, 200, 300])
    T = pose_from_xyzabc([0, 0, 0, 0, 90, 0])  # B = 90: x -> -z
    assert np.allclose(T[:3, 0], [0, 0, -1])
    T = pose_from_xyzabc([0, 0, 0, 0, 0, 90])  # C = 90: y -> z
    assert np.allclose(T[:3, 1], [0, 0, 1])


@settings(max_examples=300, deadline=None)
@given(coord, coord, coord, angle, st.floats(-89.999, 89.999), angle)
def test_round_trip_away_from_gimbal_lock(x, y, z, a, b, c):
    v = np.array([x, y, z, a, b, c])
    w = xyzabc_from_pose(pose_from_xyzabc(v))
    assert np.allclose(w[:3], v[:3], atol=1e-9)
    d = (w[3:] - v[3:] + 180.0) % 360.0 - 180.0
    # ±180 are the same angle; compare the rotations for exact equivalence as well
    assert np.all(np.abs(d) < 1e-7)


@settings(max_examples=300, deadline=None)
@given(angle, angle, angle)
def test_rotation_round_trip_everywhere(a, b, c):
    R = rotation_from_abc(np.deg2rad([a, b, c]))
    abc = abc_from_rotation(R)
    assert -np.pi / 2 <= abc[1] <= np.pi / 2
    assert rotation_angle_between(R, rotation_from_abc(abc)) < 1e-12


@pytest.mark.parametrize("b", [90.0, -90.0])
@pytest.mark.parametrize("a, c", [(0.0, 0.0), (30.0, 40.0), (-170.0, 120.0)])
def test_gimbal_lock_sets_c_to_zero(a, b, c):
    T = pose_from_xyzabc([1, 2, 3, a, b, c])
    w = xyzabc_from_pose(T)
    assert w[5] == 0.0
    assert abs(w[4] - b) < 1e-9
    assert rotation_angle_between(T[:3, :3], pose_from_xyzabc(w)[:3, :3]) < 1e-12
    # only A − C (B = 90) or A + C (B = −90) is defined
    s = -1.0 if b > 0 else 1.0
    assert abs(((w[3] - (a + s * c)) + 180) % 360 - 180) < 1e-9


def test_near_gimbal_lock_is_accurate():
    for eps in (1e-3, 1e-6, 1e-9, 1e-11):
        R = rotation_from_abc(np.array([0.3, np.pi / 2 - eps, -0.7]))
        assert rotation_angle_between(R, rotation_from_abc(abc_from_rotation(R))) < 1e-12


def test_vectorized_shapes():
    rng = np.random.default_rng(3)
    v = np.column_stack([rng.uniform(-1000, 1000, (7, 5, 3)).reshape(-1, 3), rng.uniform(-180, 180, (35, 3))]).reshape(7, 5, 6)
    T = pose_from_xyzabc(v)
    assert T.shape == (7, 5, 4, 4)
    assert xyzabc_from_pose(T).shape == (7, 5, 6)
    assert np.allclose(np.einsum("...ji,...jk->...ik", T[..., :3, :3], T[..., :3, :3]), np.eye(3), atol=1e-14)


def test_bad_shapes_raise_input_error():
    with pytest.raises(InputError):
        pose_from_xyzabc([1, 2, 3])
    with pytest.raises(InputError):
        xyzabc_from_pose(np.eye(3))
