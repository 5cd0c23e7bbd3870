"""Dynamics stage: joint torques from process forces, and the workpiece placement study.

    log = read_force_log("forces.csv", frame="tool")            # t, fx, fy, fz[, mx, my, mz]
    series = torque_series(robot, toolpath, timing, log, mode="fraction", lines=(24, 2523))
    series.tau                                                    # (K, 6) N·m, τ = Jᵀ·w at the TCP
    results = study(robot, toolpath, configuration, series, parse_placements("-625,0,0;0,0,0"))
    best = optimize_placement(robot, toolpath, configuration, series, parse_bounds("x=-625:0,y=-200:200"))

Modules: ``forces`` (reading the log), ``align`` (where each sample lies on the timed path),
``wrench`` (frames, reference points, τ = Jᵀw), ``series`` (the torques along the path),
``placement`` (moved workpiece, configure and check again, torques), ``optimize``
(scipy.optimize over x, y, rz). See docs/torques.md.
"""

from __future__ import annotations

from postproc.dynamics.align import (
    ALIGNMENTS,
    Alignment,
    Window,
    align,
    parse_lines,
    window_of,
)
from postproc.dynamics.forces import FRAMES, MOMENT_POINTS, ForceLog, read_force_log
from postproc.dynamics.optimize import (
    Bounds,
    OptimizeResult,
    objective,
    optimize_placement,
    parse_bounds,
    parse_weights,
)
from postproc.dynamics.placement import (
    Placement,
    PlacementResult,
    Trend,
    closer_trend,
    evaluate_placement,
    parse_placements,
    shifted_toolpath,
    study,
    workpiece_origin,
)
from postproc.dynamics.series import TorqueSeries, torque_series
from postproc.dynamics.wrench import (
    joint_torques,
    move_wrench,
    rotate_wrench,
    torque_stats,
)

__all__ = [
    "ALIGNMENTS",
    "FRAMES",
    "MOMENT_POINTS",
    "Alignment",
    "Bounds",
    "ForceLog",
    "OptimizeResult",
    "Placement",
    "PlacementResult",
    "TorqueSeries",
    "Trend",
    "Window",
    "align",
    "closer_trend",
    "evaluate_placement",
    "joint_torques",
    "move_wrench",
    "objective",
    "optimize_placement",
    "parse_bounds",
    "parse_lines",
    "parse_placements",
    "parse_weights",
    "read_force_log",
    "rotate_wrench",
    "shifted_toolpath",
    "study",
    "torque_series",
    "torque_stats",
    "window_of",
    "workpiece_origin",
]
