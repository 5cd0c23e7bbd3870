"""The verifier catches faults injected into the pipeline, and passes what is right."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import postproc
import postproc.pipeline as pipeline
import postproc.write_krl as write_krl
from postproc.cell import Cell
from postproc.kinematics import load_robot
from postproc.verify import verify

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "samples"
ROBOT = "kuka_kr210_2"


def _setup(tmp_path: Path, name: str = "dat_points") -> Path:
    for ext in (".src", ".dat"):
        if (SAMPLES / f"{name}{ext}").exists():
            shutil.copy2(SAMPLES / f"{name}{ext}", tmp_path / f"{name}{ext}")
    return tmp_path / f"{name}.src"


def test_clean_programs_pass(tmp_path: Path) -> None:
    for name in ("dat_points", "turn_change", "wrist_pass", "cone_spiral"):
        result = postproc.convert(_setup(tmp_path, name), ROBOT, outdir=tmp_path / name)
        assert result.status == "written", result.problems
        assert not [p for p in result.problems if "verification" in p.message]


def _inject(monkeypatch, fault):
    """Wrap emit_edits so that the status/turn/targets it gets are corrupted by ``fault``."""
    real = write_krl.emit_edits

    def faulty(programs, toolpath, status, turn, header, new_targets=None):
        status, turn, new_targets = fault(toolpath, status.copy(), turn.copy(), new_targets)
        return real(programs, toolpath, status, turn, header, new_targets)

    monkeypatch.setattr(pipeline, "emit_edits", faulty)


def _ptp_cart(tp):
    return np.flatnonzero(~tp.continuous & ~tp.is_joint)


FAULTS = {
    # the elbow bit of a PTP's S flipped: another configuration
    "wrong_status": lambda tp, s, t, nt: (np.where(np.arange(len(s)) == _ptp_cart(tp)[0], s ^ 2, s), t, nt),
    # a turn bit of A4 flipped: A4 one turn away
    "wrong_turn": lambda tp, s, t, nt: (s, np.where(np.arange(len(t)) == _ptp_cart(tp)[0], t ^ 8, t), nt),
    # a target moved by 0.1 mm
    "moved_target": lambda tp, s, t, nt: (s, t, _moved(tp, 0, 0.1)),
    # a target's orientation turned by 0.01°
    "turned_target": lambda tp, s, t, nt: (s, t, _moved(tp, 4, 0.01)),
}


def _moved(tp, column, amount):
    new = np.full_like(tp.target, np.nan)
    rows = np.flatnonzero((tp.ref_kind == 0) & ~tp.is_joint)
    k = int(rows[len(rows) // 2]) if rows.size else None
    if k is None:
        pytest.skip("no table row")
    new[k] = tp.target[k]
    new[k, column] += amount
    return new


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_injected_fault_is_caught(tmp_path: Path, monkeypatch, fault: str) -> None:
    name = "dat_points" if fault in ("wrong_status", "wrong_turn") else "wrist_pass"
    src = _setup(tmp_path, name)
    _inject(monkeypatch, FAULTS[fault])
    result = postproc.convert(src, ROBOT, outdir=tmp_path / "out")
    assert result.status == "refused"
    assert any("verification" in p.message for p in result.errors), result.problems
    assert not (tmp_path / "out").exists()


def test_verifier_catches_limits_flips_and_lost_motions(tmp_path: Path) -> None:
    src = _setup(tmp_path, "turn_change")
    robot = load_robot(ROBOT)
    result = postproc.convert(src, ROBOT, outdir=tmp_path / "out")
    tp, cfg = result.toolpath, result.configuration
    out = [(p, Path(p).read_bytes()) for p in result.outputs]
    cell = Cell()
    assert verify(robot, out, cell, tp.flange2robot, cfg.joints, tp.line) == []
    # chosen joints past the limit: A6 one turn up at the end of the path
    joints = cfg.joints.copy()
    joints[1:-1, 5] += 2 * math.pi
    msgs = [p.message for p in verify(robot, out, cell, tp.flange2robot, joints, tp.line)]
    assert any("outside the limits" in m for m in msgs)
    # a jump inside the continuous path
    joints = cfg.joints.copy()
    joints[20:-1, 3] += math.radians(40)
    msgs = [p.message for p in verify(robot, out, cell, tp.flange2robot, joints, tp.line)]
    assert any("jumps" in m or "another configuration" in m for m in msgs)
    # a motion lost in emission
    text = out[0][1].decode().splitlines()
    dropped = "\n".join(line for i, line in enumerate(text) if i != 20) + "\n"
    msgs = [p.message for p in verify(robot, [(out[0][0], dropped.encode())], cell, tp.flange2robot, cfg.joints, tp.line)]
    assert any("has 42 motions, the input 43" in m for m in msgs)
    # a program that does not read back
    msgs = [p.message for p in verify(robot, [(out[0][0], b"DEF x(\n")], cell, tp.flange2robot, cfg.joints, tp.line)]
    assert any("does not read back" in m for m in msgs)
