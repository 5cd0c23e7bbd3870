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
X Y Z A B C I J K R E F in this order, each once, with a plain number (sign, digits, at
most one point; no blanks inside), blanks between words, nothing else (no comment).
``tests/gcode/test_fastpath.py`` proves the equivalence on the corpus and on generated
lines.
"""

from __future__ import annotations

import re
from operator import itemgetter

import numpy as np

from postproc.gcode.ir import TABLE_LETTERS, WordTable

_NUM = r"([+-]?+(?:[0-9]++\.?+[0-9]*+|\.[0-9]++))"
_BLANK = r"[ \t]*+"


def _word(letter: str) -> str:
    return r"(?:[" + letter.upper() + letter + r"]" + _BLANK + _NUM + _BLANK + r")?+"


# Groups: 1 N, 2 G, 3.. the TABLE_LETTERS, last: the first character of a line that is
# not plain (empty for plain lines).
_PLAIN = (
    _BLANK
    + r"(?:[Nn]" + _BLANK + r"([0-9]++)" + _BLANK + r")?+"
    + r"(?:[Gg]" + _BLANK + r"0*([0-3])(?![0-9.])" + _BLANK + r")?+"
    + "".join(_word(c) for c in TABLE_LETTERS)
    + r"\r?+"
)
LINE_RE = re.compile(r"(?m)^(?:" + _PLAIN + r"$|(.)[^\n]*+$)")
PLAIN_RE = re.compile(_PLAIN)  # for tests: fullmatch of one line
_G_CODE = {"": -1, "0": 0, "1": 1, "2": 2, "3": 3}
_N_GROUPS = LINE_RE.groups


def scan(text: str, n_lines: int) -> tuple[WordTable, list[int]]:
    """``(table, slow)``: the WordTable of the plain non-blank lines and the 0-based
    indices of the lines left to the grammar, for a text of ``n_lines`` lines."""
    rows = LINE_RE.findall(text)
    del rows[n_lines:]  # the empty match after a final line break
    n = len(rows)
    slow_col = list(map(itemgetter(_N_GROUPS - 1), rows))
    slow = [i for i, s in enumerate(slow_col) if s]
    lower = text.lower() if len(text) < 1 << 16 else None

    def present(letter: str) -> bool:
        if lower is not None:
            return letter in lower
        return letter in text or letter.upper() in text

    g_col = list(map(itemgetter(1), rows)) if present("g") else None
    n_col = list(map(itemgetter(0), rows)) if present("n") else None
    values = np.full((n, len(TABLE_LETTERS)), np.nan)
    for k, letter in enumerate(TABLE_LETTERS):
        if not present(letter):
            continue
        col = list(map(itemgetter(2 + k), rows))
        if not any(col):
            continue
        values[:, k] = np.fromiter(map(float, [s or "nan" for s in col]), np.float64, n)
    g = np.fromiter(map(_G_CODE.__getitem__, g_col), np.int8, n) if g_col is not None else np.full(n, -1, np.int8)
    nn = np.fromiter(map(float, [s or "nan" for s in n_col]), np.float64, n) if n_col is not None else np.full(n, np.nan)
    keep = (g >= 0) | ~np.isnan(nn) | ~np.isnan(values).all(axis=1)
    if slow:
        keep[np.asarray(slow)] = False
    idx = np.flatnonzero(keep)
    table = WordTable(line=idx.astype(np.int64) + 1, g=g[idx], n=nn[idx], values=values[idx])
    return table, slow


def is_plain(line: str) -> bool:
    """Whether the fast path takes this line (tests)."""
    return PLAIN_RE.fullmatch(line) is not None
