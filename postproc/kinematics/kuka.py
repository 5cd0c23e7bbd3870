"""KUKA Status and Turn, and the equivalent turns of wide-range axes.

Turn (T): bit i (value 2**i) is set when axis A(i+1) < 0 (controller value).
Status (S), 6-axis arms (KUKA rules, see ``docs/conventions.md``):

* bit 0 (1): the wrist centre has x < 0 in the frame that turns with A1 ("overhead");
* bit 1 (2): A3 ≥ φ, the A3 value with the arm stretched (θ3 = −ψ3 in OPW terms,
  φ = −atan2(a2, c3) for KUKA's joint map);
* bit 2 (4): by the robot's ``status.bit2`` setting: ``"A5<0"`` (default; so A5 = 0
  exactly gives 0), ``"A5>0"`` or ``"A5<=0"`` — vendor documents disagree.

Bits above 2 (real .dat files carry S = 18, 22) are not defined by these rules; the
functions here compare bits 0..2 only and callers keep the others.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

BIT2_RULES = ("A5<0", "A5>0", "A5<=0")

#: Joint values within this of 0 (rad) count as 0 for S and T: the floating-point noise of an exact
#: 0 (an IK at A4 = 0) must not set a sign bit. 1e-8 rad (5.7e-7 deg, 2.5e-5 mm at 2.5 m) is just
#: above what the report's 6 decimals of a degree show as 0.0, so a T bit is set only for a value
#: the report shows as negative.
SIGN_EPS_RAD = 1e-8


def turn_bits(q: NDArray[np.float64], axis_numbers: tuple[int, ...]) -> NDArray[np.int64]:
    """T ``(...)`` from joints ``q`` ``(..., n)``: bit ``axis_numbers[j] − 1`` set when q[j] < 0
    (below −:data:`SIGN_EPS_RAD`). NaN gives 0."""
    T = np.zeros(q.shape[:-1], dtype=np.int64)
    for j, a in enumerate(axis_numbers):
        T |= (q[..., j] < -SIGN_EPS_RAD).astype(np.int64) << (a - 1)
    return T


def bit2(q5: NDArray[np.float64], rule: str) -> NDArray[np.int64]:
    """Status bit 2 (value 4) from A5 (rad) under ``rule`` (one of :data:`BIT2_RULES`)."""
    if rule == "A5<0":
        m = q5 < -SIGN_EPS_RAD
    elif rule == "A5>0":
        m = q5 > SIGN_EPS_RAD
    elif rule == "A5<=0":
        m = q5 <= SIGN_EPS_RAD
    else:
        raise ValueError(f"unknown status bit-2 rule {rule!r}; use one of {BIT2_RULES}")
    return m.astype(np.int64) << 2


def format_status_turn(S: int, T: int) -> str:
    """``"S 'B010' (2) T 'B100011' (35)"``: KUKA binary literals and decimal."""
    return f"S 'B{S:03b}' ({S}) T 'B{T:06b}' ({T})"


def turn_alternatives(q: NDArray[np.float64], limits: NDArray[np.float64]) -> NDArray[np.float64]:
    """Equivalent values ``(..., n, 3)``: ``q − 2π``, ``q``, ``q + 2π`` per axis, NaN where outside
    ``limits`` (n, 2) rad. Axes with ±350° ranges (A4, A6) typically have two; ranges
    under 720° never need more than these three."""
    q = np.asarray(q, dtype=np.float64)
    alt = q[..., None] + np.array([-2.0 * math.pi, 0.0, 2.0 * math.pi])
    lo = limits[:, 0][:, None]
    hi = limits[:, 1][:, None]
    inside = (alt >= lo - 1e-12) & (alt <= hi + 1e-12)
    return np.where(inside, alt, np.nan)


def apply_turn(
    q: NDArray[np.float64], T: NDArray[np.int64] | int, limits: NDArray[np.float64], axis_numbers: tuple[int, ...]
) -> NDArray[np.float64]:
    """Joints ``(..., n)`` whose signs follow the Turn bits ``T``, choosing among the equivalent
    turns inside the limits; axes with no such turn are NaN (the whole row is then
    unusable under that T)."""
    alt = turn_alternatives(q, limits)  # (..., n, 3)
    T = np.asarray(T, dtype=np.int64)
    out = np.full(np.shape(q), np.nan)
    for j, a in enumerate(axis_numbers):
        want_neg = ((T >> (a - 1)) & 1).astype(bool)[..., None]
        # within SIGN_EPS_RAD of 0 an axis meets either bit (turn_bits counts it as 0)
        ok = np.where(want_neg, alt[..., j, :] < SIGN_EPS_RAD, alt[..., j, :] >= -SIGN_EPS_RAD)
        cand = np.where(ok, alt[..., j, :], np.nan)
        # prefer the value nearest the principal one (middle column), then lower
        order = (1, 0, 2)
        pick = np.full(np.shape(q)[:-1], np.nan)
        for k in order[::-1]:
            pick = np.where(np.isnan(cand[..., k]), pick, cand[..., k])
        out[..., j] = pick
    return out
