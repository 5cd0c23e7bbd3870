"""extract's constant columns: one row broadcast, bit for bit the column it replaces."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from postproc import pipeline
from postproc.extract import _join, extract
from postproc.kinematics import load_robot


def _reference(parts: list[np.ndarray]) -> np.ndarray:
    return np.concatenate([np.ascontiguousarray(p) for p in parts])


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes()


ROW_VALUES = st.sampled_from([0.0, -0.0, 1.5, np.nan, -np.inf, 1e300])


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 5), st.lists(ROW_VALUES, min_size=3, max_size=3), st.booleans()), min_size=1, max_size=4))
def test_join_equals_concatenation_bit_for_bit(spec) -> None:
    parts = []
    for n, row, broadcast in spec:
        r = np.array(row)
        parts.append(np.broadcast_to(r, (n, 3)) if broadcast else np.tile(r, (n, 1)))
    joined = _join(parts)
    assert _same_bits(joined, _reference(parts))
    rows = {p[0].tobytes() for p in parts}
    # compacted exactly when every row has the same bits (-0.0 is not 0.0, NaN is NaN)
    assert (joined.strides[0] == 0) == (len(rows) == 1)
    assert joined.strides[0] == 0 or joined.flags.writeable


def test_join_keeps_a_varying_column() -> None:
    a = np.arange(12.0).reshape(4, 3)
    joined = _join([a[:2], a[2:]])
    assert joined.strides[0] != 0 and np.array_equal(joined, a)
    ints = np.array([3, 3, 4], dtype=np.int64)
    assert np.array_equal(_join([ints]), ints) and _join([ints]).strides[0] != 0


def test_a_cam_program_leaves_its_constant_columns_broadcast() -> None:
    """A plain CAM path (no CIRC, no external axes, one TOOL and BASE): those columns cost no
    memory, and the values read are those of the full columns."""
    lines = ["DEF cam()", "$VEL.CP = 0.2", "PTP {A1 0, A2 -90, A3 90, A4 0, A5 45, A6 0}"]
    lines += [f"LIN {{X {1500 + k * 0.5:.3f}, Y {k * 0.25:.3f}, Z 1200, A 0, B 90, C 0}} C_DIS" for k in range(50)]
    lines.append("END")
    from postproc.krl import parse_text

    program = parse_text("\n".join(lines) + "\n", "cam.src")
    cell = pipeline.make_cell(tool="0,0,200,0,0,0", base="0,0,0,0,0,0")
    tp = extract([program], cell, load_robot("kuka_kr210_2"))
    n = len(tp)
    assert n == 51
    for name in ("aux", "arc", "external", "tool_id", "base_id", "vel_cp", "ori_type", "ref_kind"):
        column = getattr(tp, name)
        assert column.strides[0] == 0, name
        assert not column.flags.writeable, name
    assert np.isnan(tp.aux).all() and np.isnan(tp.arc).all() and np.isnan(tp.external).all()
    assert (tp.vel_cp == 0.2).all() and (tp.tool_id == 0).all()
    # the varying columns are ordinary arrays
    for name in ("target", "joint_target", "line", "ref", "kind"):
        assert getattr(tp, name).strides[0] != 0, name
    assert np.isnan(tp.target[0]).all() and np.isfinite(tp.target[1:]).all()
    assert np.isfinite(tp.joint_target[0]).all() and np.isnan(tp.joint_target[1:]).all()
