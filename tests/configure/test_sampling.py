"""The sampling prefilter: the turn between two KUKA frames is at most |ΔA| + |ΔB| + |ΔC|."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from postproc.kinematics.frames import rotation_from_abc

angles = st.floats(-360, 360, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(a=st.tuples(angles, angles, angles), d=st.tuples(*(st.floats(-3, 3, allow_nan=False),) * 3))
def test_turn_is_bounded_by_the_sum_of_angle_changes(a, d) -> None:
    a, d = np.array(a), np.array(d)
    Ra, Rb = rotation_from_abc(np.radians(a)), rotation_from_abc(np.radians(a + d))
    turn = np.degrees(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1)))
    assert turn <= np.abs(d).sum() + 1e-5  # arccos near 1 is good to about 1e-6 deg
