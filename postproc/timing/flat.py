"""Per-run operations of many CP runs at once, on their arrays laid end to end ("flat").

The timing stage plans thousands of CP runs (4,553 at a million points); a NumPy call per
run costs microseconds, so the per-point results of the stage (the time of every point,
the profile's TCP speed there, the speed the joints allow) are computed for all runs in a
few passes. Every function gives what the per-run form gives, bit for bit: the same
elementwise operations on the same operands, and interval searches that are exact
(:func:`search_runs`), not approximations by keys.

Conventions: run r's values are ``x[xst[r]:xst[r + 1]]`` (``xst`` (R+1,) int64 starts), sorted
within the run; path parameters s ∈ [0, 1].
"""

from __future__ import annotations

import numpy as np


def starts(sizes) -> np.ndarray:
    """Block starts (R+1,) of blocks of ``sizes`` (R,) laid end to end."""
    return np.r_[np.int64(0), np.cumsum(np.asarray(sizes, dtype=np.int64))]


def run_ids(st: np.ndarray) -> np.ndarray:
    """The block of every element (st[-1],) for block starts ``st``."""
    return np.repeat(np.arange(st.size - 1), np.diff(st))


def search_runs(x: np.ndarray, xst: np.ndarray, q: np.ndarray, qst: np.ndarray, side: str = "right") -> np.ndarray:
    """Per run r: ``np.searchsorted(x[xst[r]:xst[r+1]], q[qst[r]:qst[r+1]], side)`` (local indices).

    One global search on keys value + 2·run (exact only while no two values of a run are
    closer than the keys' rounding) gives a first guess; each guess is then moved until the
    values themselves bracket its query, so the result is exact for any values."""
    qrun = run_ids(qst)
    key_x = x + 2.0 * run_ids(xst)
    j = np.searchsorted(key_x, q + 2.0 * qrun, side=side)
    lo = xst[qrun]
    hi = xst[qrun + 1]
    np.clip(j, lo, hi, out=j)
    last = max(x.size - 1, 0)
    idx = np.arange(q.size)
    while idx.size:  # one pass in practice; a guess off by k positions takes k
        jj, qq = j[idx], q[idx]
        before = x[np.maximum(jj - 1, 0)]
        at = x[np.minimum(jj, last)]
        if side == "right":  # x[j−1] ≤ q < x[j]
            down = (jj > lo[idx]) & (before > qq)
            up = (jj < hi[idx]) & (at <= qq)
        else:  # x[j−1] < q ≤ x[j]
            down = (jj > lo[idx]) & (before >= qq)
            up = (jj < hi[idx]) & (at < qq)
        j[idx[down]] -= 1
        j[idx[up]] += 1
        idx = idx[down | up]
    return j - lo


def interval_runs(x: np.ndarray, xst: np.ndarray, q: np.ndarray, qst: np.ndarray) -> np.ndarray:
    """Global index of the interval of every query, as ``clip(searchsorted(x_r, q, "right") − 1, 0, size_r − 2)``
    in every run (each run at least 2 values)."""
    k = search_runs(x, xst, q, qst, "right") - 1
    np.clip(k, 0, (np.diff(xst) - 2)[run_ids(qst)], out=k)
    k += xst[run_ids(qst)]
    return k


def last_wins(idx: np.ndarray) -> np.ndarray:
    """Mask of the entries of ``idx`` (nondecreasing) that no later entry repeats: assigning
    only those is the sequential assignment of all (the later one wins at a repeated index)."""
    keep = np.ones(idx.size, bool)
    if idx.size > 1:
        keep[:-1] = idx[1:] != idx[:-1]
    return keep


def interp_runs(q: np.ndarray, qst: np.ndarray, xp: np.ndarray, xst: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """Per run r: ``np.interp(q_r, xp_r, fp_r)`` (xp strictly increasing within every run),
    with np.interp's own arithmetic (its slope, its exact-hit and NaN rules), bit for bit."""
    qrun = run_ids(qst)
    lo = xst[qrun]
    hi = xst[qrun + 1] - 1  # the run's last value
    j = search_runs(xp, xst, q, qst, "right") - 1 + lo  # global; lo − 1: before the first value
    below = j < lo
    np.clip(j, lo, hi, out=j)
    jj = np.minimum(j, np.maximum(hi - 1, lo))
    nxt = np.minimum(jj + 1, hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (fp[nxt] - fp[jj]) / (xp[nxt] - xp[jj])
        out = slope * (q - xp[jj]) + fp[jj]
        nan = np.isnan(out)
        if nan.any():  # "if we get nan in one direction, try the other"
            alt = slope * (q - xp[nxt]) + fp[nxt]
            alt = np.where(np.isnan(alt) & (fp[jj] == fp[nxt]), fp[jj], alt)
            out = np.where(nan, alt, out)
    hit = (j == hi) | (xp[j] == q)  # at (or past) the last value, or exactly on one: its value
    out = np.where(hit, fp[j], out)
    return np.where(below, fp[lo], out)
