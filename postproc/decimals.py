"""Decimal number tokens of a text's bytes read all at once, exactly as ``float()`` reads them.

Both bulk scanners (``postproc.krl.fastscan``, ``postproc.gcode.fastscan``) find millions of
tokens ``[+-]digits[.digits]`` with numpy and need their values. A token of at most
MAX_DIGITS digits is its integer mantissa m (below 2**53: exact in a double) divided by
10**d, d its decimals (exact as a double up to 10**22): IEEE division rounds correctly, so
m / 10**d is the double nearest the decimal, which is what ``float()`` (a correctly rounded
strtod) gives. The mantissas come from the digits' places with one running sum, about ten
times faster than parsing the tokens as text.
"""

from __future__ import annotations

import numpy as np

MAX_DIGITS = 15
_POW10 = 10 ** np.arange(MAX_DIGITS, dtype=np.int64)
_POW10_F = 10.0 ** np.arange(MAX_DIGITS + 1)
_ZERO, _DOT, _MINUS = 48, 46, 45


def token_values(b: np.ndarray, digit_at: np.ndarray, tok_start: np.ndarray, tok_end: np.ndarray, n_dig: np.ndarray,
                 dot_at: np.ndarray, skip: np.ndarray) -> np.ndarray:
    """Values of the tokens ``b[tok_start:tok_end]`` (a sign, digits and at most one point),
    NaN where ``skip``.

    ``digit_at``: positions of every digit of the tokens, in order (no other digits);
    ``n_dig`` (T,): digits per token; ``dot_at`` (T,): position of its point, -1 for none.
    Tokens of more than MAX_DIGITS digits (rare) are read by ``float()``."""
    if tok_start.size == 0:
        return np.zeros(0)
    last = np.cumsum(n_dig) - 1  # index in digit_at of each token's last digit
    # each digit's power of ten: its place counted from its token's last digit
    place = np.repeat(last, n_dig) - np.arange(digit_at.size)
    np.minimum(place, MAX_DIGITS - 1, out=place)  # long tokens: wrong here, read again below
    contribution = (b[digit_at] - np.uint8(_ZERO)).astype(np.int64)
    contribution *= _POW10[place]
    # tokens cover the digits in order: the mantissas are the differences of one running sum at
    # the tokens' last digits (int64 wraps; the differences, each below 10**15, are exact)
    running = np.cumsum(contribution)
    mantissa = np.diff(running[np.maximum(last, 0)], prepend=0)
    mantissa[last < 0] = 0  # tokens before the first digit (skipped ones)
    decimals = np.where(dot_at >= 0, tok_end - 1 - dot_at, 0)
    np.clip(decimals, 0, MAX_DIGITS, out=decimals)
    values = mantissa / _POW10_F[decimals]
    np.negative(values, out=values, where=b[tok_start] == _MINUS)
    values[skip] = np.nan
    for k in np.flatnonzero(~skip & (n_dig > MAX_DIGITS)).tolist():
        values[k] = float(b[tok_start[k] : tok_end[k]].tobytes())
    return values


def runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and ends (exclusive) of the runs of True in ``mask`` (n,) bool, in order."""
    edge = mask[1:] != mask[:-1]
    starts = np.flatnonzero(edge & mask[1:]) + 1
    ends = np.flatnonzero(edge & mask[:-1]) + 1
    if mask.size and mask[0]:
        starts = np.concatenate(([0], starts))
    if mask.size and mask[-1]:
        ends = np.concatenate((ends, [mask.size]))
    return starts, ends


def dots_in(b: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points in each run ``b[starts:ends]``: their number, and where the first is (-1: none)."""
    is_dot = b == _DOT
    dot_pos = np.flatnonzero(is_dot)
    dots_before = np.cumsum(is_dot, dtype=np.int32)  # points in b[:p + 1]
    first = np.where(starts > 0, dots_before[np.maximum(starts - 1, 0)], 0)
    n_dot = dots_before[np.maximum(ends - 1, 0)] - first
    dot_at = np.where(n_dot > 0, dot_pos[np.minimum(first, max(dot_pos.size - 1, 0))] if dot_pos.size else -1, -1)
    return n_dot, dot_at.astype(np.int64)
