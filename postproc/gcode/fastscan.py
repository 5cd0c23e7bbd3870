"""The G-code fast path's bulk scanner: plain CAM blocks found and read with numpy, not per line.

A CAM G-code file is a million lines that differ only in their numbers. The text is read
as bytes; every number token (``[+-]?[0-9.]+``) is replaced by ``#`` to give each line a
*skeleton* (``G# X# Y# Z# F#``); lines are grouped by skeleton. A skeleton alone decides
whether its lines can be plain and which word each token is: its *canonical line*, every
``#`` written ``1``, is matched by the fast path's regular expression
(``fastpath.PLAIN_RE``), which fixes the letter of each token for the whole group. What
then depends on the numbers is checked per line with numpy: every token one number (at
least one digit, at most one point), N and G plain digits, G at most 3. The numbers of all
lines are read at once from their digits (``postproc.decimals``), exactly as ``float()`` reads them.

Lines this scanner is not sure of (a check failed, a skeleton longer than SKELETON_WIDTH)
go to the regular-expression scan (``fastpath.scan_lines``), so the result is by
construction that scan's; ``tests/gcode/test_fastscan.py`` proves both give the same table.
The text is scanned in chunks of whole lines: the work arrays stay a few bytes per byte of
a chunk, not of the file.
"""

from __future__ import annotations

import numpy as np

from postproc.decimals import dots_in, runs, token_values
from postproc.gcode.ir import LINE_ORDER, TABLE_LETTERS, WordTable

MIN_CHARS = 100_000  # below this the regular-expression scan is as fast
CHUNK_CHARS = 500_000
SKELETON_WIDTH = 96  # longer skeletons go to the regular-expression scan
_NUMCH = np.zeros(256, dtype=bool)
_NUMCH[ord("0") : ord("9") + 1] = True
_NUMCH[ord(".")] = True
_SIGN = np.zeros(256, dtype=bool)
_SIGN[[ord("+"), ord("-")]] = True
_HASH, _ZERO, _NL = 35, 48, 10
_N_ROLE, _G_ROLE = -2, -1  # roles of a token besides the TABLE_LETTERS columns
# fastpath.PLAIN_RE's groups: 1 N, 2 G, then the LINE_ORDER letters
_ROLE_OF_GROUP = {1: _N_ROLE, 2: _G_ROLE} | {3 + k: TABLE_LETTERS.index(c) for k, c in enumerate(LINE_ORDER)}


def scan(text: str, n_lines: int) -> tuple[WordTable, np.ndarray] | None:
    """``(table, slow)`` as ``fastpath.scan_lines`` gives them (``slow`` an int64 array), or
    None when the text is not ASCII (the caller then uses that scan). Where a second core is
    free (``postproc.forked.core_free``) a forked child scans the second half of the chunks,
    writing its rows into memory shared with this process."""
    from postproc import forked

    if not text.isascii():
        return None
    data = np.frombuffer(text.encode("ascii"), dtype=np.uint8)
    nl = np.flatnonzero(data == _NL)
    chunks = []  # (first line, line count, first char, end char)
    first_line = 0
    pos = 0
    while first_line < n_lines:
        last_line = min(int(np.searchsorted(nl, pos + CHUNK_CHARS)) + 1, n_lines)
        stop = int(nl[last_line - 1]) if last_line - 1 < nl.size else data.size
        chunks.append((first_line, last_line - first_line, pos, stop))
        first_line, pos = last_line, stop + 1
    del nl
    split = len(chunks) >= 2 and forked.core_free()
    # one row at most per line: the rows of chunk k go at or after its first line
    out = _Rows(n_lines, shared=split)
    if not split:
        filled, slow = _scan_chunks(text, data, chunks, out, 0)
        return out.table(filled), slow
    half = len(chunks) // 2
    tail_at = chunks[half][0]
    pending = forked.start(_scan_chunks, text, data, chunks[half:], out, tail_at)
    try:
        head_rows, head_slow = _scan_chunks(text, data, chunks[:half], out, 0)
    except BaseException:
        pending.cancel()
        raise
    tail_rows, tail_slow = pending.result()
    out.move(tail_at, head_rows, tail_rows)
    return out.table(head_rows + tail_rows), np.concatenate((head_slow, tail_slow))


class _Rows:
    """The WordTable columns for up to ``capacity`` rows, in memory a forked child can write
    (``shared``); rows are filled in place by the chunks."""

    def __init__(self, capacity: int, shared: bool) -> None:
        from postproc import forked

        self.line = forked.empty(capacity, np.int64, shared=shared)
        self.g = forked.empty(capacity, np.int8, shared=shared)
        self.n = forked.empty(capacity, np.float64, shared=shared)
        self.values = forked.empty((capacity, len(TABLE_LETTERS)), np.float64, shared=shared)

    def move(self, src: int, dst: int, count: int) -> None:
        """Rows [src, src + count) to [dst, dst + count) (dst <= src)."""
        if src != dst:
            for col in (self.line, self.g, self.n, self.values):
                col[dst : dst + count] = col[src : src + count].copy()

    def table(self, count: int) -> WordTable:
        return WordTable(self.line[:count], self.g[:count], self.n[:count], self.values[:count])


def _scan_chunks(text: str, data: np.ndarray, chunks, out: _Rows, at: int) -> tuple[int, np.ndarray]:
    """Scan chunks of whole lines one after the other, their rows written into ``out`` from
    row ``at`` on: (rows written, the slow lines (0-based, absolute))."""
    slow_parts = []
    start = at
    for first_line, count, a, b in chunks:
        table, slow = _scan_chunk(text, data[a:b], a, count)
        k = len(table)
        out.line[at : at + k] = table.line + first_line
        out.g[at : at + k] = table.g
        out.n[at : at + k] = table.n
        out.values[at : at + k] = table.values
        at += k
        slow_parts.append(slow + first_line)
    return at - start, np.concatenate(slow_parts) if slow_parts else np.zeros(0, np.int64)


def _scan_chunk(text: str, b: np.ndarray, offset: int, n_lines: int) -> tuple[WordTable, np.ndarray]:
    """One chunk of whole lines (bytes ``b``, at char ``offset`` of ``text``, ``n_lines``
    lines): its table (lines 1-based within the chunk) and slow lines (0-based)."""
    from postproc.gcode import fastpath

    n = b.size
    nl = np.flatnonzero(b == _NL)[: n_lines - 1]
    line_start = np.concatenate(([0], nl + 1))
    line_end = np.concatenate((nl, [n]))
    if n == 0:  # one empty line: neither a row nor the grammar's
        return WordTable.empty(), np.zeros(0, np.int64)

    # tokens: maximal runs of [0-9.], with a sign directly before them
    numch = _NUMCH[b]
    starts, ends = runs(numch)
    has_sign = (starts > 0) & _SIGN[b[np.maximum(starts - 1, 0)]]
    tok_start = starts - has_sign
    n_dot, dot_at = dots_in(b, starts, ends)
    n_dig = ends - starts - n_dot
    line_of = np.cumsum(b == _NL, dtype=np.int32)  # line of every byte (newlines before it and itself)
    tok_line = line_of[tok_start]
    # a token that one number does not make, or that touches the next one ("1-2"), is read by
    # the regular expression: its line is declined
    odd = (n_dig == 0) | (n_dot > 1)
    touching = tok_start[1:] == ends[:-1]
    odd[1:] |= touching
    odd[:-1] |= touching
    declined = np.zeros(n_lines, dtype=bool)
    declined[tok_line[odd]] = True
    # a '#' of the text (a LinuxCNC parameter) would read as a token in the skeleton
    declined[line_of[b == _HASH]] = True
    del line_of

    # skeletons: every token one '#'
    in_tok = numch
    in_tok[tok_start[has_sign]] = True
    keep = ~in_tok
    keep[tok_start] = True
    skel = b.copy()
    skel[tok_start] = _HASH
    skel = skel[keep]
    s_nl = np.flatnonzero(skel == _NL)[: n_lines - 1]
    s_start = np.concatenate(([0], s_nl + 1))
    s_len = np.concatenate((s_nl, [skel.size])) - s_start
    declined |= s_len > SKELETON_WIDTH
    cand = np.flatnonzero(~declined)

    tok_count = np.bincount(tok_line, minlength=n_lines)
    tok_first = np.cumsum(tok_count) - tok_count
    digit_at = np.flatnonzero((b - np.uint8(_ZERO)) < 10)  # every digit of a G-code text is in a token
    values = token_values(b, digit_at, tok_start, ends, n_dig, dot_at, odd)
    plain_digits = (n_dot == 0) & ~has_sign

    row_parts: list[tuple[np.ndarray, dict[int, int]]] = []  # (member lines, {token: role})
    slow_parts: list[np.ndarray] = []
    if cand.size:
        width = int(s_len[cand].max()) + 1
        padded = np.concatenate((skel, np.zeros(width, dtype=np.uint8)))
        windows = np.lib.stride_tricks.as_strided(padded, shape=(skel.size + 1, width), strides=(1, 1), writeable=False)
        rows = windows[s_start[cand]]
        rows[np.arange(width)[None, :] >= s_len[cand][:, None]] = 0
        keys = rows.view(np.dtype((np.void, width))).ravel()
        del rows
        _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
        inverse = inverse.ravel()
        order = np.argsort(inverse, kind="stable")
        bounds = np.searchsorted(inverse[order], np.arange(first.size + 1))
        for g, rep in enumerate(first.tolist()):
            line = int(cand[rep])
            a = int(s_start[line])
            roles = _roles(bytes(skel[a : a + int(s_len[line])]), fastpath.PLAIN_RE)
            members = cand[order[bounds[g] : bounds[g + 1]]]
            if roles is None:  # not a plain line whatever its numbers: the grammar's
                slow_parts.append(members)
                continue
            if not roles:  # a blank line
                continue
            same_count = tok_count[members] == len(roles)  # always, with no '#' of the text
            declined[members[~same_count]] = True
            members = members[same_count]
            ok = np.ones(members.size, dtype=bool)
            base = tok_first[members]
            for k, role in roles.items():
                if role == _G_ROLE:
                    ok &= plain_digits[base + k] & (values[base + k] <= 3)
                elif role == _N_ROLE:
                    ok &= plain_digits[base + k]
            declined[members[~ok]] = True
            row_parts.append((members[ok], roles))

    # the declined lines: the regular-expression scan on them alone, rows mapped back
    back = np.flatnonzero(declined)
    if back.size:
        sub_text = "\n".join(text[offset + int(line_start[i]) : offset + int(line_end[i])] for i in back.tolist())
        sub_table, sub_slow = fastpath.scan_lines(sub_text, back.size)
        slow_parts.append(back[np.asarray(sub_slow, dtype=np.int64)])
    else:
        sub_table = WordTable.empty()

    kept = np.zeros(n_lines, dtype=bool)
    for members, _ in row_parts:
        kept[members] = True
    sub_lines = back[sub_table.line - 1] if len(sub_table) else np.zeros(0, np.int64)
    kept[sub_lines] = True
    lines = np.flatnonzero(kept)
    rank = np.cumsum(kept) - 1
    g_col = np.full(lines.size, -1, np.int8)
    n_col = np.full(lines.size, np.nan)
    table = np.full((lines.size, len(TABLE_LETTERS)), np.nan)
    for members, roles in row_parts:
        at = rank[members]
        base = tok_first[members]
        for k, role in roles.items():
            v = values[base + k]
            if role == _G_ROLE:
                g_col[at] = v.astype(np.int8)
            elif role == _N_ROLE:
                n_col[at] = v
            else:
                table[at, role] = v
    if sub_lines.size:
        at = rank[sub_lines]
        g_col[at], n_col[at], table[at] = sub_table.g, sub_table.n, sub_table.values
    slow = np.sort(np.concatenate(slow_parts)) if slow_parts else np.zeros(0, np.int64)
    return WordTable(lines.astype(np.int64) + 1, g_col, n_col, table), slow


def _roles(skeleton: bytes, plain_re) -> dict[int, int] | None:
    """{token index: role} of a skeleton's canonical line (every ``#`` a ``1``): the
    TABLE_LETTERS column, _G_ROLE or _N_ROLE; None when that line is not plain, {} when it
    has no words."""
    line = skeleton.replace(b"#", b"1").decode("ascii")
    m = plain_re.fullmatch(line)
    if m is None:
        return None
    at = [i for i, ch in enumerate(skeleton) if ch == _HASH]  # every token is one character here
    roles: dict[int, int] = {}
    for group in range(1, (plain_re.groups or 0) + 1):
        pos = m.start(group)
        if pos < 0:
            continue
        if pos not in at:
            return None
        roles[at.index(pos)] = _ROLE_OF_GROUP[group]
    if len(roles) != len(at):
        return None
    return roles
