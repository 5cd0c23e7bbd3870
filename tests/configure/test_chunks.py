"""configure works on whole toolpaths in chunks of points: the result must not depend on
where the chunks end (the wrist tracking, the unwrapping and the per-chain reductions
carry their state across chunk edges)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from postproc import configure as cfg_mod
from postproc.extract import extract
from postproc.kinematics import load_robot
from postproc.krl import parse_text
from postproc.pipeline import make_cell, prepare

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ["cone_spiral.src", "wrist_pass.src", "turn_change.src", "unreachable.src", "dat_points.src"]


def _same(a, b) -> None:
    np.testing.assert_array_equal(np.isnan(a.joints), np.isnan(b.joints))
    np.testing.assert_allclose(np.nan_to_num(a.joints), np.nan_to_num(b.joints), rtol=0, atol=1e-12)
    for name in ("branch", "status", "turn", "chain", "flags"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert [(p.line, p.flag, p.message) for p in a.problems] == [(p.line, p.flag, p.message) for p in b.problems]


@pytest.mark.parametrize("sample", SAMPLES)
@pytest.mark.parametrize("chunk", [1, 2, 7, 64])
def test_samples_configure_the_same_in_any_chunk_size(sample: str, chunk: int, monkeypatch) -> None:
    robot, toolpath, whole = prepare(ROOT / "samples" / sample, "kuka_kr210_2")
    monkeypatch.setattr(cfg_mod, "CHUNK_POINTS", chunk)
    _same(cfg_mod.configure(robot, toolpath), whole)


def _program(points: list[tuple[str, tuple[float, ...]]]) -> str:
    body = "\n".join(f"{kind} {{X {x:.4f}, Y {y:.4f}, Z {z:.4f}, A {a:.4f}, B {b:.4f}, C {c:.4f}}}" for kind, (x, y, z, a, b, c) in points)
    return "DEF p( )\n$BASE = {X 0, Y 0, Z 0, A 0, B 0, C 0}\n$TOOL = {X 0, Y 0, Z 200, A 0, B 0, C 0}\n" + body + "\nEND\n"


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    n=st.integers(2, 60),
    chunk=st.integers(1, 17),
)
def test_random_paths_through_the_wrist_singularity(seed: int, n: int, chunk: int) -> None:
    """Paths that pass near A5 = 0 (the wrist pair swaps) with PTP chain breaks anywhere."""
    rng = np.random.default_rng(seed)
    robot = load_robot("kuka_kr210_2")
    t = np.linspace(0, 1, n)
    x = 1500 + 300 * t
    y = -400 + 800 * t + rng.normal(0, 2, n)
    z = 1200 + rng.normal(0, 2, n)
    # the tool turns through pointing along the forearm: A5 crosses 0
    b = 80 + 20 * np.sin(6 * t + rng.uniform(0, 6))
    kinds = np.where(rng.random(n) < 0.15, "PTP", "LIN")
    kinds[0] = "PTP"
    text = _program([(k, (xx, yy, zz, 0.0, bb, 0.0)) for k, xx, yy, zz, bb in zip(kinds, x, y, z, b)])
    toolpath = extract([parse_text(text, "p.src")], make_cell(), robot)
    whole = cfg_mod.configure(robot, toolpath)
    old = cfg_mod.CHUNK_POINTS
    try:
        cfg_mod.CHUNK_POINTS = chunk
        chunked = cfg_mod.configure(robot, toolpath)
    finally:
        cfg_mod.CHUNK_POINTS = old
    _same(chunked, whole)


def test_chosen_joints_reach_the_targets_and_stay_continuous() -> None:
    """Independent of chunking: FK of the result is the target, and no joint jumps inside a chain."""
    robot, toolpath, whole = prepare(ROOT / "samples" / "wrist_pass.src", "kuka_kr210_2")
    ok = np.isfinite(whole.joints).all(axis=1)
    np.testing.assert_allclose(robot.fk(whole.joints[ok]), toolpath.flange2robot[ok], atol=1e-9)
    same_chain = whole.chain[1:] == whole.chain[:-1]
    step = np.abs(np.diff(whole.joints, axis=0)).max(axis=1)
    assert np.nanmax(step[same_chain]) < np.radians(30)


@pytest.mark.parametrize("sample", SAMPLES)
def test_dropping_branches_outside_the_arm_limits_changes_nothing(sample: str, monkeypatch) -> None:
    robot, toolpath, pruned = prepare(ROOT / "samples" / sample, "kuka_kr210_2")
    monkeypatch.setattr(cfg_mod, "PRUNE_BY_ARM_LIMITS", False)
    _same(cfg_mod.configure(robot, toolpath), pruned)
