"""Where each sample of a force log lies on the timed path.

A *window* is the part of the program the log covers: the whole program by default, or
the motions of source lines A to B (the motion of a line ends at its point, so the window
starts where the robot leaves the point before the first of them).

Two alignments (``docs/torques.md``):

- ``time``: the log's first sample is at the start of the window, plus ``offset_s``; a
  sample at log time t is at program time ``t0 + (t − t_first) + offset``. Samples outside
  the window are dropped (counted). Right when the log was recorded on the timed program
  (same speeds, the logger started with the window).
- ``fraction``: the log's span is stretched onto the window by *path fraction*: the sample
  at fraction φ = (t − t_first) / (t_last − t_first) of the log is where the TCP has
  travelled φ of the window's path length. Right when the log and the program differ in
  duration (another override, the controller's blending, a log that starts and stops with
  the contact) while the tool moves at a nearly constant speed, as in forming and milling.
  Where the TCP stands still (a stop between segments) the path length does not grow:
  such a sample lands at the first moment of the stop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from postproc.errors import InputError

ALIGNMENTS = ("time", "fraction")

#: Samples per second of the trajectory when the path length is integrated (at most
#: ``_MAX_SAMPLES`` samples over the window).
_LENGTH_RATE_HZ = 1000.0
_MAX_SAMPLES = 400_000


@dataclass(frozen=True)
class Window:
    """Program times ``t0`` … ``t1`` (s) and the points ``first`` … ``last`` whose motions
    the log covers (the motion into ``first`` starts at ``t0``)."""

    t0: float
    t1: float
    first: int
    last: int
    lines: tuple[int, int] | None = None


@dataclass(frozen=True, eq=False)
class Alignment:
    """``t`` (K,) program times of the kept samples, ``kept`` (M,) bool over the log's
    samples, ``mode``, the ``window`` and ``dropped_before`` / ``dropped_after`` counts."""

    t: np.ndarray
    kept: np.ndarray
    mode: str
    window: Window
    offset_s: float = 0.0
    dropped_before: int = 0
    dropped_after: int = 0


def parse_lines(text: str) -> tuple[int, int]:
    """``"A-B"`` (or a single line ``"A"``) → (A, B)."""
    parts = [p.strip() for p in str(text).split("-")]
    try:
        vals = [int(p) for p in parts]
    except ValueError:
        raise InputError(f"--lines needs FIRST-LAST (source lines), got {text!r}") from None
    if len(vals) == 1:
        vals = vals * 2
    if len(vals) != 2 or vals[0] < 1 or vals[1] < vals[0]:
        raise InputError(f"--lines needs FIRST-LAST with 1 <= FIRST <= LAST, got {text!r}")
    return vals[0], vals[1]


def window_of(lines: np.ndarray, time_s: np.ndarray, cycle_time_s: float, span: tuple[int, int] | None = None) -> Window:
    """The window of source lines ``span`` = (A, B) over points with source ``lines`` (N,)
    reached at ``time_s`` (N,); the whole program when ``span`` is None."""
    n = len(lines)
    if span is None:
        return Window(0.0, float(cycle_time_s), 0, n - 1, None)
    a, b = span
    idx = np.flatnonzero((lines >= a) & (lines <= b))
    if idx.size == 0:
        raise InputError(f"--lines {a}-{b}: no motion of the program is on these lines "
                         f"(motions are on lines {int(lines.min())} to {int(lines.max())})")
    first, last = int(idx[0]), int(idx[-1])
    t0 = float(time_s[first - 1]) if first > 0 else 0.0
    return Window(t0, float(time_s[last]), first, last, (a, b))


def path_length(trajectory, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
    """(times (S,), cumulative TCP path length (S,) mm) over [t0, t1], sampled finely."""
    span = max(t1 - t0, 0.0)
    count = int(min(_MAX_SAMPLES, max(2, math.ceil(span * _LENGTH_RATE_HZ) + 1)))
    ts = np.linspace(t0, t1, count)
    tcp = trajectory.evaluate(ts, xyz=True, speed=False).tcp
    steps = np.linalg.norm(np.diff(tcp, axis=0), axis=1)
    return ts, np.concatenate([[0.0], np.cumsum(steps)])


def align(log_t: np.ndarray, trajectory, window: Window, mode: str = "time", offset_s: float = 0.0) -> Alignment:
    """Program times of the log's samples ``log_t`` (M,) on ``trajectory`` (a
    :class:`postproc.timing.trajectory.Trajectory`) within ``window``; see the module docstring."""
    if mode not in ALIGNMENTS:
        raise InputError(f"alignment must be one of {', '.join(ALIGNMENTS)}, got {mode!r}")
    if not math.isfinite(offset_s):
        raise InputError(f"--time-offset must be a finite number of seconds, got {offset_s!r}")
    log_t = np.asarray(log_t, dtype=np.float64)
    rel = log_t - log_t[0]
    if mode == "time":
        t = window.t0 + rel + offset_s
        eps = 1e-9
        before = t < window.t0 - eps
        after = t > window.t1 + eps
        kept = ~(before | after)
        return Alignment(np.clip(t[kept], window.t0, window.t1), kept, mode, window, offset_s,
                         int(before.sum()), int(after.sum()))
    if offset_s != 0.0:
        raise InputError("--time-offset applies to --align time only")
    phi = rel / rel[-1]
    ts, length = path_length(trajectory, window.t0, window.t1)
    total = float(length[-1])
    if total <= 1e-9:  # the TCP does not move: fall back to the time fraction
        t = window.t0 + phi * (window.t1 - window.t0)
    else:
        # strictly increasing, so that a standstill maps to its first moment
        grow = length + 1e-9 * total * (ts - ts[0]) / max(ts[-1] - ts[0], 1e-12)
        t = np.interp(phi * grow[-1], grow, ts)
    return Alignment(t, np.ones(len(log_t), dtype=bool), mode, window, 0.0, 0, 0)
