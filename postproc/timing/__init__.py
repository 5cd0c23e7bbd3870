"""Timing stage: time parameterization of a configured path (toppra for CP runs, ruckig for PTP).

Public API::

    time_parameterize(robot, joints, *, tcp_positions, vel_cp, continuous, lines, ...) -> TimingResult
    TimingResult.sample(rate_hz=250) -> chunks of (t, q, qd, qdd, tcp, tcp_speed, line)
    TimingResult.write_csv(file=None, rate_hz=250) -> CSV text (or written to ``file``)
    verify(trajectory, vmax, amax, vel_cp, rate_hz=1000) -> Findings (.verification)

See ``docs/timing.md``. Nothing here imports toppra at import time (it loads matplotlib).
"""

from __future__ import annotations

from postproc.timing.result import (
    TimingResult,
    TimingStats,
    TimingStatus,
    Verification,
    Worst,
)
from postproc.timing.stage import time_parameterize
from postproc.timing.trajectory import (
    CPSegment,
    PTPSegment,
    Trajectory,
    TrajectoryChunk,
)
from postproc.timing.verify import verify

__all__ = [
    "CPSegment",
    "PTPSegment",
    "TimingResult",
    "TimingStats",
    "TimingStatus",
    "Trajectory",
    "TrajectoryChunk",
    "Verification",
    "Worst",
    "time_parameterize",
    "verify",
]
