"""Shared data of the dynamics tests: the cone spiral sample, configured and timed once."""

from __future__ import annotations

import importlib.util
from functools import cache
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "samples" / "cone_spiral.src"
FORCES = ROOT / "samples" / "cone_spiral_forces.csv"
SPIRAL_LINES = (24, 2524)  # the motions of the spiral (line 23 is the plunge onto the sheet)
PLACEMENTS = "-625,0,0;-312.5,0,0;0,0,0;200,0,0;625,0,0"


@cache
def cone():
    """(robot, toolpath, configuration, timing) of samples/cone_spiral.src."""
    from postproc.pipeline import prepare
    from postproc.timing import time_parameterize
    from postproc.timing.inputs import timing_inputs

    robot, toolpath, configuration = prepare(str(SAMPLE), "kuka_kr210_2")
    timing = time_parameterize(robot, configuration.joints, **timing_inputs(robot, toolpath, configuration))
    return robot, toolpath, configuration, timing


@cache
def cone_series():
    """The sample force log on the spiral, aligned by path fraction."""
    from postproc.dynamics import read_force_log, torque_series

    robot, toolpath, _, timing = cone()
    return torque_series(robot, toolpath, timing, read_force_log(FORCES), mode="fraction", lines=SPIRAL_LINES)


@cache
def generator():
    spec = importlib.util.spec_from_file_location("generate_forces", ROOT / "samples" / "generate_forces.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def skew_vec(S: np.ndarray) -> np.ndarray:
    """(…, 3) axial vector of the skew part of (…, 3, 3)."""
    A = 0.5 * (S - np.swapaxes(S, -1, -2))
    return np.stack([A[..., 2, 1], A[..., 0, 2], A[..., 1, 0]], axis=-1)
