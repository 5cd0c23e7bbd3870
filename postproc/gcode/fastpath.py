"""Fast path for the plain numeric blocks of CAM output.

``G1 X12.345 Y-6.789 Z-1.000 F1200`` and ``X12.35 Y-6.79`` make up almost every line of a
CAM file. Lark needs tens of microseconds for such a line; here one regular expression
over the whole text classifies every line at once (``re.findall`` with one alternative
for a plain line and one for anything else), and the numbers of each letter column are
converted in one pass. Python does no work per word.

The fast path is an optimisation, not a second definition of G-code: a line is taken
only when the grammar (after LinuxCNC's normalisation) would parse it into exactly these
words, and every other line is left to the grammar. Taken lines have: an optional line
number N (first), an optional motion G0..G3 (written G0, G00, g1 ...), then any of
X Y Z A B C U V W I J K R E F in this order, each once, with a plain number (sign, digits, at
most one point; no blanks inside), blanks between words, nothing else (no comment).
``tests/gcode/test_fastpath.py`` proves the equivalence on the corpus and on generated
lines.
"""

from __future__ import annotations

import gc
import re
from functools import lru_cache
from operator import itemgetter

import numpy as np

from postproc.gcode import fastscan
from postproc.gcode.ir import LINE_ORDER, TABLE_LETTERS, WordTable

_NUM = r"([+-]?+(?:[0-9]++\.?+[0-9]*+|\.[0-9]++))"
_BLANK = r"[ \t]*+"


def _word(letter: str) -> str:
    return r"(?:[" + letter.upper() + letter + r"]" + _BLANK + _NUM + _BLANK + r")?+"


def _plain(letters: str) -> str:
    """The regex of a plain line whose words are among ``letters`` (in LINE_ORDER)."""
    return (
        _BLANK
        + r"(?:[Nn]" + _BLANK + r"([0-9]++)" + _BLANK + r")?+"
        + r"(?:[Gg]" + _BLANK + r"0*([0-3])(?![0-9.])" + _BLANK + r")?+"
        + "".join(_word(c) for c in letters)
        + r"\r?+"
    )


@lru_cache(maxsize=64)
def line_regex(letters: str) -> re.Pattern[str]:
    """Groups: 1 N, 2 G, then one per letter, last: the first character of a line that is
    not plain (empty for plain lines). Lines with words outside ``letters`` are not plain."""
    return re.compile(r"(?m)^(?:" + _plain(letters) + r"$|(.)[^\n]*+$)")


PLAIN_RE = re.compile(_plain("".join(LINE_ORDER)))  # for tests: fullmatch of one line
_G_CODE = {"": -1, "0": 0, "1": 1, "2": 2, "3": 3}
_VALUE_START = r"[ \t]*[-+.0-9]"


def _letters_used(text: str) -> str:
    """The LINE_ORDER letters that occur as a word (a letter before a number) in the text.

    Only speed depends on this: a letter left out makes its lines go to the grammar."""
    out = []
    for c in LINE_ORDER:
        for ch in (c.upper(), c):
            if ch in text and re.search(re.escape(ch) + _VALUE_START, text):
                out.append(c)
                break
    return "".join(out)


def _present(col: list) -> np.ndarray:
    return np.fromiter(map(len, col), np.int32, len(col)) > 0


def scan(text: str, n_lines: int) -> tuple[WordTable, list[int]]:
    """``(table, slow)``: the WordTable of the plain non-blank lines and the 0-based
    indices of the lines left to the grammar, for a text of ``n_lines`` lines.

    Large texts go to the bulk scanner (``postproc.gcode.fastscan``), which gives the same."""
    if len(text) >= fastscan.MIN_CHARS:
        scanned = fastscan.scan(text, n_lines)
        if scanned is not None:
            return scanned[0], scanned[1].tolist()
    return scan_lines(text, n_lines)


def scan_lines(text: str, n_lines: int) -> tuple[WordTable, list[int]]:
    """``scan`` by one regular expression over the text, every line a match."""
    letters = _letters_used(text)
    regex = line_regex(letters)
    gc_was = gc.isenabled()
    gc.disable()  # a million small tuples: the cyclic collector would walk them again and again
    try:
        rows = regex.findall(text)
        del rows[n_lines:]  # the empty match after a final line break
        n = len(rows)
        slow_mask = _present(list(map(itemgetter(regex.groups - 1), rows)))
        columns: list[tuple[int, list, np.ndarray]] = []  # (table column, -1 G or -2 N; strings; present)
        for group, key in [(1, -1), (0, -2)] + [(2 + k, TABLE_LETTERS.index(c)) for k, c in enumerate(letters)]:
            col = list(map(itemgetter(group), rows))
            if any(col):
                columns.append((key, col, _present(col)))
        del rows
        keep = np.zeros(n, bool)
        for _, _, have in columns:
            keep |= have
        keep &= ~slow_mask
        slow = np.flatnonzero(slow_mask).tolist()
        all_kept = bool(keep.all())
        kept = None if all_kept else np.flatnonzero(keep)
        k = n if all_kept else len(kept)
        rank = None if all_kept else np.cumsum(keep) - 1
        g = np.full(k, -1, np.int8)
        nn = np.full(k, np.nan)
        values = np.full((k, len(TABLE_LETTERS)), np.nan)
        for key, col, have in columns:
            use = have & keep
            if all_kept and use.all():
                if key == -1:
                    g[:] = np.fromiter(map(_G_CODE.__getitem__, col), np.int8, n)
                    continue
                numbers = np.fromiter(map(float, col), np.float64, n)
                target = slice(None)
            else:
                pos = np.flatnonzero(use)
                if pos.size == 0:
                    continue
                picked = itemgetter(*pos.tolist())(col) if pos.size > 1 else (col[int(pos[0])],)
                target = pos if all_kept else rank[pos]
                if key == -1:
                    g[target] = np.fromiter(map(_G_CODE.__getitem__, picked), np.int8, pos.size)
                    continue
                numbers = np.fromiter(map(float, picked), np.float64, pos.size)
            if key == -2:
                nn[target] = numbers
            else:
                values[target, key] = numbers
    finally:
        if gc_was:
            gc.enable()
    line = np.arange(1, n + 1, dtype=np.int64) if all_kept else kept.astype(np.int64) + 1
    return WordTable(line=line, g=g, n=nn, values=values), slow


def is_plain(line: str) -> bool:
    """Whether the fast path takes this line (tests)."""
    return PLAIN_RE.fullmatch(line) is not None
