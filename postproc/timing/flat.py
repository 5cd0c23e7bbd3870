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

import itertools

import numpy as np


def starts(sizes) -> np.ndarray:
    """Block starts (R+1,) of blocks of ``sizes`` (R,) laid end to end."""
    return np.r_[np.int64(0), np.cumsum(np.asarray(sizes, dtype=np.int64))]


def run_ids(st: np.ndarray) -> np.ndarray:
    """The block of every element (st[-1],) for block starts ``st``."""
    return np.repeat(np.arange(st.size - 1), np.diff(st))


#: queries of the per-run searches handled together (:func:`run_blocks`): their dozen work
#: arrays stay (B,) ones whatever the number of queries (a million points: 8 MB each otherwise)
BLOCK = 65536


def run_blocks(qst: np.ndarray, block: int | None = None) -> list[tuple[int, int]]:
    """Ranges of runs [r0, r1) with about ``block`` queries together (a run's queries never
    split): the per-run functions below do one range at a time, which gives the same values
    as all at once (each run's result depends on that run only, and the searches are exact)."""
    block = BLOCK if block is None else block
    R = qst.size - 1
    if R <= 0 or qst[-1] <= block:
        return [(0, max(R, 0))]
    cut = np.searchsorted(qst, np.arange(block, int(qst[-1]), block), side="left")
    b = np.unique(np.clip(np.r_[0, cut, R], 0, R)).tolist()
    return list(itertools.pairwise(b))


def search_runs(x: np.ndarray, xst: np.ndarray, q: np.ndarray, qst: np.ndarray, side: str = "right") -> np.ndarray:
    """Per run r: ``np.searchsorted(x[xst[r]:xst[r+1]], q[qst[r]:qst[r+1]], side)`` (local indices).

    One global search on keys value + 2·run (exact only while no two values of a run are
    closer than the keys' rounding) gives a first guess; each guess is then moved until the
    values themselves bracket its query, so the result is exact for any values. In ranges of
    runs of about BLOCK queries (:func:`run_blocks`)."""
    blocks = run_blocks(qst)
    if len(blocks) == 1:
        return _search_runs(x, xst, q, qst, side)
    out = np.empty(q.size, np.int64)
    for r0, r1 in blocks:
        qa, qb, xa, xb = qst[r0], qst[r1], xst[r0], xst[r1]
        out[qa:qb] = _search_runs(x[xa:xb], xst[r0 : r1 + 1] - xa, q[qa:qb], qst[r0 : r1 + 1] - qa, side)
    return out


def _search_runs(x: np.ndarray, xst: np.ndarray, q: np.ndarray, qst: np.ndarray, side: str) -> np.ndarray:
    """:func:`search_runs` of one range of runs."""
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
    in every run (each run at least 2 values). In ranges of runs (:func:`run_blocks`)."""
    blocks = run_blocks(qst)
    if len(blocks) == 1:
        return _interval_runs(x, xst, q, qst)
    out = np.empty(q.size, np.int64)
    for r0, r1 in blocks:
        qa, qb, xa, xb = qst[r0], qst[r1], xst[r0], xst[r1]
        k = out[qa:qb]
        k[:] = _interval_runs(x[xa:xb], xst[r0 : r1 + 1] - xa, q[qa:qb], qst[r0 : r1 + 1] - qa)
        k += xa
    return out


def _interval_runs(x: np.ndarray, xst: np.ndarray, q: np.ndarray, qst: np.ndarray) -> np.ndarray:
    """:func:`interval_runs` of one range of runs."""
    k = _search_runs(x, xst, q, qst, "right") - 1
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
    with np.interp's own arithmetic (its slope, its exact-hit and NaN rules), bit for bit. In
    ranges of runs (:func:`run_blocks`)."""
    blocks = run_blocks(qst)
    if len(blocks) == 1:
        return _interp_runs(q, qst, xp, xst, fp)
    out = np.empty(q.size, np.result_type(fp.dtype, np.float64))
    for r0, r1 in blocks:
        qa, qb, xa, xb = qst[r0], qst[r1], xst[r0], xst[r1]
        out[qa:qb] = _interp_runs(q[qa:qb], qst[r0 : r1 + 1] - qa, xp[xa:xb], xst[r0 : r1 + 1] - xa, fp[xa:xb])
    return out


def _interp_runs(q: np.ndarray, qst: np.ndarray, xp: np.ndarray, xst: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """:func:`interp_runs` of one range of runs."""
    qrun = run_ids(qst)
    lo = xst[qrun]
    hi = xst[qrun + 1] - 1  # the run's last value
    j = _search_runs(xp, xst, q, qst, "right") - 1 + lo  # global; lo − 1: before the first value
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
