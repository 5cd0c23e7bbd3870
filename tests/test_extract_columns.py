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


def _toolpath_both_ways(text: str):
    from postproc.krl import parse_text

    cell = pipeline.make_cell(tool="0,0,200,0,0,0", base="0,0,0,0,0,0")
    robot = load_robot("kuka_kr210_2")
    fast = parse_text(text, "p.src")
    slow = parse_text(text, "p.src", use_fast_path=False)
    assert any(type(s).__name__ == "MotionRows" for s in fast.statements)  # the table path is tested
    return extract([fast], cell, robot), extract([slow], cell, robot)


def test_table_rows_fill_left_out_fields_as_statement_by_statement() -> None:
    """Rows that leave fields out take them from the previous Cartesian target, also across
    axis rows and before relative rows: the table path gives the per-statement path's targets."""
    lines = ["DEF p()", "PTP {A1 0, A2 -90, A3 90, A4 0, A5 45, A6 0}",
             "LIN {X 1500, Y 0, Z 1200, A 0, B 90, C 0} C_DIS"]
    lines += [f"LIN {{X {1500 + k:.1f}, Y {k * 0.5:.1f}}} C_DIS" for k in range(1, 6)]
    lines += ["LIN {Z 1210} C_DIS", "PTP {A1 10, A2 -90, A3 90, A4 0, A5 45, A6 0}",
              "LIN {X 1490} C_DIS", "LIN_REL {X 5, C 1} C_DIS",
              "PTP {A1 5, A2 -90, A3 90, A4 0, A5 45, A6 0}", "LIN_REL {Y 2} C_DIS", "END"]
    table, statements = _toolpath_both_ways("\n".join(lines) + "\n")
    assert len(table) == len(statements) == 13
    np.testing.assert_array_equal(table.target, statements.target)
    np.testing.assert_array_equal(table.joint_target, statements.joint_target)
    np.testing.assert_array_equal(table.flange2robot, statements.flange2robot)
    assert table.target[7, 2] == 1210.0 and table.target[9, 0] == 1490.0 and table.target[9, 2] == 1210.0


def test_table_rows_that_give_every_field() -> None:
    lines = ["DEF p()", "PTP {A1 0, A2 -90, A3 90, A4 0, A5 45, A6 0}"]
    lines += [f"LIN {{X {1500 + k:.1f}, Y {k * 0.5:.1f}, Z 1200, A {k:.1f}, B 90, C 0}} C_DIS" for k in range(8)]
    lines += ["PTP {A1 10, A2 -90, A3 90, A4 0, A5 45, A6 0}", "LIN {X 1400, Y 3, Z 1100, A 0, B 90, C 0}",
              "PTP {A1 5, A2 -90, A3 90, A4 0, A5 45, A6 0}", "LIN_REL {X 5, Y 0, Z 0, A 0, B 0, C 1}", "END"]
    table, statements = _toolpath_both_ways("\n".join(lines) + "\n")
    np.testing.assert_array_equal(table.target, statements.target)
    np.testing.assert_array_equal(table.flange2robot, statements.flange2robot)
    assert np.isnan(table.target[[0, 9, 11]]).all() and np.isfinite(table.target[1:9]).all()
    assert table.target[12, 0] == 1405.0  # relative to the last Cartesian target, across the axis row


def test_flange_rows_give_extracts_poses_bit_for_bit() -> None:
    """verify computes the written targets' flange poses a chunk at a time (flange_rows on a
    toolpath extracted with flange_poses=False): the same values as extract's own, with two
    tools, two bases, joint targets, and a track and a turntable carrying the targets."""
    from postproc.external import parse_external_axes
    from postproc.extract import flange_rows
    from postproc.krl import parse_text

    lines = ["DEF p()", "$BASE = {X 0, Y 0, Z 0, A 0, B 0, C 0}", "$TOOL = {X 0, Y 0, Z 300, A 0, B -90, C 0}",
             "PTP {A1 0, A2 -90, A3 90, A4 0, A5 10, A6 0, E1 100, E2 0}"]
    for k in range(40):
        if k == 20:
            lines += ["$TOOL = {X 250, Y 10, Z 40, A 5, B 0, C 0}", "$BASE = {X 100, Y -50, Z 20, A 10, B 0, C 0}",
                      "PTP {A1 5, A2 -80, A3 85, A4 1, A5 20, A6 3, E1 150, E2 5}"]
        lines.append(f"LIN {{X {1500 + 3 * k}, Y {k * 2.5}, Z 900, A {k * 0.5}, B 90, C 0, E1 {100 + k}, E2 {k * 0.25}}} C_DIS")
    lines.append("END")
    axes = tuple(parse_external_axes(
        [{"kind": "track", "e": 1, "direction": [1, 0, 0], "limits": [0, 4000], "speed": 1500, "accel": 2000},
         {"kind": "turntable", "e": 2, "point": [2300, 0, 0], "axis": [0, 0, 1], "limits": [-360, 360], "speed": 90, "accel": 180}],
        "cell"))
    program = parse_text("\n".join(lines) + "\n", "p.src")
    robot = load_robot("kuka_kr210_2")
    cell = pipeline.make_cell(external_axes=axes)
    full = extract([program], cell, robot)
    lean = extract([program], cell, robot, flange_poses=False)
    assert lean.flange2robot.shape == (0, 4, 4) and len(lean) == len(full) == 42
    assert np.isfinite(full.flange2robot).all()
    rng = np.random.default_rng(3)
    for rows in (np.arange(len(full)), np.sort(rng.choice(len(full), 17, replace=False)), np.array([0, 21]), np.zeros(0, np.int64)):
        got = flange_rows(lean, robot, rows)
        assert got.shape == (rows.size, 4, 4)
        assert got.tobytes() == full.flange2robot[rows].tobytes()
