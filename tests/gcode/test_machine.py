"""Machine definitions: rotary axes -> tool tip and tool direction in the workpiece frame."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from postproc.errors import InputError
from postproc.gcode.machine import load_machine, machine_from_dict, tool_in_workpiece
from tests.conftest import ROOT

SAMPLES = ROOT / "samples" / "gcode"


def pose(x, y, z, a=0.0, b=0.0, c=0.0) -> np.ndarray:
    return np.array([[x, y, z, a, b, c]], dtype=float)


def test_table_table_xyzac() -> None:
    m = load_machine(SAMPLES / "xyzac_trt.toml")
    assert m.words == "ac" and not m.tcp
    # A +90 turns the workpiece's +Y up to machine +Z: a tip 10 above the table is at +Y 10 of
    # the part, and the tool (tip -> spindle) points along the part's +Y
    pos, d, R = tool_in_workpiece(m, pose(0, 0, 10, a=90))
    assert np.allclose(pos, [[0, 10, 0]]) and np.allclose(d, [[0, 1, 0]])
    # C +90 turns the part about Z: machine +X is the part's -Y
    pos, d, R = tool_in_workpiece(m, pose(10, 0, 0, c=90))
    assert np.allclose(pos, [[0, -10, 0]]) and np.allclose(d, [[0, 0, 1]])
    assert np.allclose(R[0] @ [0, 0, 1], d[0])


def test_pivots_off_the_origin() -> None:
    m = machine_from_dict({"table": [{"word": "A", "axis": [1, 0, 0], "pivot": [0, 0, -100]}]})
    pos, _, _ = tool_in_workpiece(m, pose(0, 0, 0, a=90))
    # the part point at the machine origin: 100 above the pivot, turned back by -90 about X
    assert np.allclose(pos, [[0, 100, -100]])


def test_head_head_swings_the_tip_about_the_pivot() -> None:
    m = load_machine(SAMPLES / "head_bc.toml")
    pos, d, _ = tool_in_workpiece(m, pose(0, 0, 0, b=90))
    # B +90 about Y with the axis 150 above the tip: the tool lies along +X, the tip swings
    assert np.allclose(d, [[1, 0, 0]]) and np.allclose(pos, [[-150, 0, 150]])
    pos, d, _ = tool_in_workpiece(m, pose(0, 0, 0, b=90, c=90))
    assert np.allclose(d, [[0, 1, 0]]) and np.allclose(pos, [[0, -150, 150]])


def test_tcp_keeps_the_programmed_tip() -> None:
    m = machine_from_dict({"tcp": True, "table": [{"word": "B", "axis": [0, 1, 0]}]})
    pos, d, _ = tool_in_workpiece(m, pose(5, 6, 7, b=30))
    assert np.allclose(pos, [[5, 6, 7]])
    assert np.allclose(d, [[-math.sin(math.radians(30)), 0, math.cos(math.radians(30))]])


def test_orientation_minimal_ignores_the_spin() -> None:
    spec = {"table": [{"word": "C", "axis": [0, 0, 1]}]}
    _, _, R = tool_in_workpiece(machine_from_dict(spec), pose(0, 0, 0, c=45))
    assert np.allclose(R[0], np.eye(3))
    _, _, R = tool_in_workpiece(machine_from_dict({**spec, "orientation": "machine"}), pose(0, 0, 0, c=45))
    assert np.allclose(R[0] @ [1, 0, 0], [math.cos(math.radians(-45)), math.sin(math.radians(-45)), 0])


def test_tool_vectors() -> None:
    m = machine_from_dict({"tool_vector": True, "tcp": True})
    _, d, R = tool_in_workpiece(m, pose(1, 2, 3), np.array([[0, 3, 4]], dtype=float))
    assert np.allclose(d, [[0, 0.6, 0.8]]) and np.allclose(R[0] @ [0, 0, 1], d[0])


@pytest.mark.parametrize("spec,message", [
    ({"tabel": []}, "unknown key 'tabel'"),
    ({"table": [{"word": "D", "axis": [1, 0, 0]}]}, "word must be A, B or C"),
    ({"table": [{"word": "A", "axis": [1, 0, 0]}, {"word": "A", "axis": [0, 1, 0]}]}, "given twice"),
    ({"head": [{"word": "B", "axis": [0, 0, 0]}]}, "zero vector"),
    ({"head": [{"word": "B", "axis": [0, 1]}]}, "three numbers"),
    ({"orientation": "free"}, "orientation must be"),
])
def test_bad_definitions_name_the_key(spec, message) -> None:
    with pytest.raises(InputError) as info:
        machine_from_dict(spec, "m.toml")
    assert message in info.value.message and info.value.message.startswith("m.toml: ")


def test_bad_toml(tmp_path: Path) -> None:
    path = tmp_path / "m.toml"
    path.write_text("name = \n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_machine(path)
