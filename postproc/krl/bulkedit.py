"""Numbers of many MotionTable rows rewritten at once, with numpy instead of a loop per row.

A calibrated CAM program changes every coordinate of every row: a million rows, six numbers
each. ``row_number_edits`` finds the number tokens of the rows (``NAME <blanks> [+-]digits.digits``
inside the row's braces, as the regular path's field pattern), maps each to its slot and
returns one :class:`BulkEdit` holding every replaced token; ``format_numbers_ascii`` writes
the new numbers as bytes (the same digits as ``format_number``: the value rounded to 4
decimals, ``-0`` written as ``0``); ``apply_bulk`` assembles the output bytes in chunks.

Rows it is not sure of (exponents, a bit-string or changed S/T, a name it does not know, a
field given twice) are left to the regular path, which handles every form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from postproc.krl.fastpath import SLOT_OF
from postproc.krl.ir import MASK_AXIS, Program

DECIMALS = 4
OUTPUT_CHUNK = 8_000_000  # output bytes assembled at once


@dataclass(frozen=True, eq=False)
class BulkEdit:
    """Replacements of char ranges ``[starts[k], ends[k])`` by ``data[offsets[k]:offsets[k+1]]``
    (ASCII bytes), sorted, not overlapping."""

    starts: np.ndarray
    ends: np.ndarray
    data: np.ndarray  # uint8
    offsets: np.ndarray

    def __len__(self) -> int:
        return int(self.starts.shape[0])

    def texts(self) -> list[str]:
        raw = self.data.tobytes().decode("ascii")
        o = self.offsets.tolist()
        return [raw[o[k] : o[k + 1]] for k in range(len(self))]


def format_numbers_ascii(values: np.ndarray, decimals: int = DECIMALS) -> tuple[np.ndarray, np.ndarray]:
    """ASCII digits of ``values`` (M,) with ``decimals`` decimals, concatenated, and their
    lengths (M,): ``f"{round(v, decimals):.{decimals}f}"`` for |v| < 1e15, ``-0`` as ``0``."""
    v = np.asarray(values, dtype=np.float64).ravel()
    if v.size > FORMAT_CHUNK:
        parts = [_format_ascii(v[i : i + FORMAT_CHUNK], decimals) for i in range(0, v.size, FORMAT_CHUNK)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    return _format_ascii(v, decimals)


FORMAT_CHUNK = 262144


def _format_ascii(v: np.ndarray, decimals: int) -> tuple[np.ndarray, np.ndarray]:
    m = v.shape[0]
    scale = 10**decimals
    k = np.rint(np.abs(v) * scale).astype(np.int64)
    neg = (v < 0) & (k != 0)
    ip, fp = np.divmod(k, scale)
    nd = np.ones(m, dtype=np.int64)
    p = 10
    while (ip >= p).any():
        nd += ip >= p
        p *= 10
    width = 1 + int(nd.max(initial=1)) + 1 + decimals
    chars = np.zeros((m, width), dtype=np.uint8)
    col = width - 1
    for _ in range(decimals):
        fp, d = np.divmod(fp, 10)
        chars[:, col] = 48 + d
        col -= 1
    chars[:, col] = 46  # '.'
    col -= 1
    for j in range(int(nd.max(initial=1))):
        ip, d = np.divmod(ip, 10)
        chars[:, col - j] = np.where(j < nd, 48 + d, 0)
    sign_col = col - nd  # (m,) the column left of the first digit
    chars[np.arange(m)[neg], sign_col[neg]] = 45  # '-'
    lengths = nd + 1 + decimals + neg
    keep = np.arange(width)[None, :] >= (width - lengths)[:, None]
    return chars[keep], lengths


# field name -> key: first char * 256 + second char (upper case), the names the table knows
_KEYS: dict[int, tuple[int, int]] = {}  # key -> (slot, axis: 0 cart, 1 axis, 2 either)
for _name, (_slot, _axis) in SLOT_OF.items():
    _u = _name.upper()
    _KEYS[ord(_u[0]) * 256 + (ord(_u[1]) if len(_u) > 1 else 0)] = (_slot, 2 if _axis is None else int(bool(_axis)))
for _name in ("S", "T"):  # known, never rewritten here (a changed S/T takes the regular path)
    _KEYS[ord(_name) * 256] = (-1, 2)
_KEY_LIST = np.array(sorted(_KEYS), dtype=np.int64)
_KEY_SLOT = np.array([_KEYS[k][0] for k in sorted(_KEYS)], dtype=np.int64)
_KEY_AXIS = np.array([_KEYS[k][1] for k in sorted(_KEYS)], dtype=np.int64)


ROW_CHUNK = 65536  # rows scanned at once (bounded work arrays)


def row_number_edits(program: Program, rows: np.ndarray, values: np.ndarray, changed: np.ndarray) -> tuple[BulkEdit | None, np.ndarray]:
    """(one BulkEdit of the changed numbers of ``rows``, mask (len(rows),) of the rows it could
    not take). ``values`` (len(rows), width) in slot order, ``changed`` (len(rows), width) bool.
    Requires an ASCII text (else every row is left to the regular path)."""
    text = program.text
    todo = np.flatnonzero(changed.any(axis=1))
    left = np.zeros(len(rows), dtype=bool)
    if todo.size == 0:
        return None, left
    if not text.isascii():
        left[todo] = True
        return None, left
    b = np.frombuffer(text.encode("ascii"), dtype=np.uint8)
    opens = np.flatnonzero(b == 123)  # '{'
    closes = np.flatnonzero(b == 125)  # '}'
    parts_s, parts_e, parts_v = [], [], []
    for lo in range(0, todo.size, ROW_CHUNK):
        t = todo[lo : lo + ROW_CHUNK]
        got = _scan(b, opens, closes, program, rows[t], changed[t])
        if got is None:
            continue
        bad, k_rows, slot, starts, ends = got
        left[t[bad]] = True
        keep = ~bad[k_rows]
        parts_s.append(starts[keep])
        parts_e.append(ends[keep])
        parts_v.append(values[t][k_rows[keep], slot[keep]])
    if not parts_s or sum(x.size for x in parts_s) == 0:
        return None, left
    starts = np.concatenate(parts_s)
    ends = np.concatenate(parts_e)
    new_values = np.concatenate(parts_v)
    if starts.size > 1 and not (starts[1:] >= starts[:-1]).all():  # rows given out of text order
        order = np.argsort(starts, kind="stable")
        starts, ends, new_values = starts[order], ends[order], new_values[order]
    data, lengths = format_numbers_ascii(new_values)
    offsets = np.r_[0, np.cumsum(lengths)]
    return BulkEdit(starts, ends, data, offsets.astype(np.int64)), left


def _scan(b: np.ndarray, opens: np.ndarray, closes: np.ndarray, program: Program, r: np.ndarray, changed: np.ndarray):
    """Number tokens of the bodies of table rows ``r`` (M,): (bad (M,), and per token to
    replace: its row (index into r), slot, text start and end)."""
    table = program.motions
    m = r.size
    row_start = table.start[r].astype(np.int64)
    row_end = table.end[r].astype(np.int64)
    oi = np.searchsorted(opens, row_start)
    body_start = np.where(oi < opens.size, opens[np.minimum(oi, opens.size - 1)], -1) + 1
    ci = np.searchsorted(closes, body_start)
    body_end = np.where(ci < closes.size, closes[np.minimum(ci, closes.size - 1)], -1)
    bad = (body_start <= 0) | (body_start > row_end) | (body_end < body_start) | (body_end > row_end)

    # the bodies' bytes gathered (body k at [gs[k], gs[k] + len)), a 0 after each
    blen = np.where(bad, 0, body_end - body_start)
    gs = np.r_[0, np.cumsum(blen + 1)[:-1]]
    total = int(blen.sum() + m)
    src_idx = np.repeat(body_start - gs, blen + 1)
    src_idx += np.arange(total, dtype=np.int64)
    gathered = b[np.minimum(src_idx, b.size - 1)]
    del src_idx
    gathered[gs + blen] = 0
    digit = (gathered >= 48) & (gathered <= 57)
    num = digit | (gathered == 46)
    low = gathered | 32
    alpha = (low >= 97) & (low <= 122)
    alnum = alpha | digit
    blank = (gathered == 32) | (gathered == 9)
    edge = np.flatnonzero(num[1:] != num[:-1]) + 1
    run_start = edge[num[edge]]
    run_end = edge[~num[edge]]
    if num[0]:
        run_start = np.r_[0, run_start]
    if run_end.size < run_start.size:
        run_end = np.r_[run_end, total]
    prev = np.maximum(run_start - 1, 0)
    value = ~alnum[prev] | (run_start == 0)  # a run inside a name ("E1", "A1") is not a value
    run_start, run_end, prev = run_start[value], run_end[value], prev[value]
    signed = (gathered[prev] == 45) | (gathered[prev] == 43)
    tok_start = np.where(signed, prev, run_start)
    before = np.maximum(tok_start - 1, 0)
    ok = (tok_start >= 1) & blank[before]
    # the name: the alphanumeric run that ends where the blanks before the token start
    # (stepped back token by token: blanks and names are a few chars)
    name_end = before.copy()
    on = np.flatnonzero(ok)
    while on.size:
        on = on[blank[name_end[on]] & (name_end[on] > 0)]
        name_end[on] -= 1
    name_end[~ok] = -1
    name_start = name_end.copy()
    on = np.flatnonzero(ok)
    for _ in range(3):  # names of the table are 1 or 2 chars; a third one makes it unknown
        on = on[(name_start[on] > 0) & alnum[np.maximum(name_start[on] - 1, 0)]]
        name_start[on] -= 1
    name_len = name_end - name_start + 1
    ok &= (name_end >= 0) & (name_len >= 1) & (name_len <= 2) & alpha[np.maximum(name_start, 0)]
    c0 = gathered[np.maximum(name_start, 0)].astype(np.int64) & ~32
    c1 = np.where(name_len == 2, gathered[np.minimum(name_start + 1, total - 1)].astype(np.int64), 0)
    c1 = np.where((c1 >= 97) & (c1 <= 122), c1 & ~32, c1)
    key = c0 * 256 + c1
    ki = np.minimum(np.searchsorted(_KEY_LIST, key), _KEY_LIST.size - 1)
    known = ok & (_KEY_LIST[ki] == key)
    # exponents, or a value glued to more text: the regular path
    after = np.minimum(run_end, total - 1)
    odd = ok & (((gathered[after] | 32) == 101) | alnum[after])
    tok_owner = np.searchsorted(gs, run_start, side="right") - 1
    bad |= np.bincount(tok_owner[(ok & ~known) | odd], minlength=m) > 0
    slot = _KEY_SLOT[ki]
    axis_of_row = ((table.mask[r] & MASK_AXIS) != 0).astype(np.int64)
    want = _KEY_AXIS[ki]
    use = known & ~odd & ((want == 2) | (want == axis_of_row[tok_owner])) & (slot >= 0)
    owner_u, slot_u = tok_owner[use], slot[use]
    # a field given twice in a row: the regular path decides
    width = changed.shape[1]
    found = np.bincount(owner_u * width + slot_u, minlength=m * width).reshape(m, width)
    bad |= (found > 1).any(axis=1)
    bad |= (changed & (found == 0)).any(axis=1)  # every changed value needs its token
    rep = changed[owner_u, slot_u]
    owner_r, slot_r = owner_u[rep], slot_u[rep]
    starts = tok_start[use][rep] - gs[owner_r] + body_start[owner_r]
    ends = run_end[use][rep] - gs[owner_r] + body_start[owner_r]
    return bad, owner_r, slot_r, starts, ends


def apply_bulk(text: str, edits: list) -> bytes | None:
    """The ASCII text with ``Edit``s and ``BulkEdit``s applied, as bytes; None when the text or a
    replacement is not ASCII (the caller uses the regular path). Raises ValueError on overlap."""
    from postproc.krl.emit import Edit

    if not text.isascii():
        return None
    plain = [e for e in edits if isinstance(e, Edit)]
    bulk = [e for e in edits if isinstance(e, BulkEdit)]
    if any(not e.text.isascii() for e in plain):
        return None
    src = np.frombuffer(text.encode("ascii"), dtype=np.uint8)
    plain_data = "".join(e.text for e in plain).encode("ascii")
    starts = np.concatenate([np.array([e.start for e in plain], dtype=np.int64)] + [e.starts for e in bulk])
    ends = np.concatenate([np.array([e.end for e in plain], dtype=np.int64)] + [e.ends for e in bulk])
    lens = np.concatenate([np.array([len(e.text) for e in plain], dtype=np.int64)] + [np.diff(e.offsets) for e in bulk])
    # every replacement's bytes after the source: one virtual source to gather from
    base = src.size
    rep_start = []
    pos = base
    rep_start.append(pos + np.r_[0, np.cumsum([len(e.text) for e in plain])[:-1]].astype(np.int64) if plain else np.zeros(0, np.int64))
    pos += len(plain_data)
    for e in bulk:
        rep_start.append(pos + e.offsets[:-1])
        pos += int(e.offsets[-1])
    rep_start_all = np.concatenate(rep_start)
    virtual = np.concatenate([src, np.frombuffer(plain_data, dtype=np.uint8)] + [e.data for e in bulk])
    order = np.lexsort((ends, starts))
    starts, ends, lens, rep_start_all = starts[order], ends[order], lens[order], rep_start_all[order]
    if starts.size and ((starts[1:] < ends[:-1]).any() or (ends < starts).any()):
        i = int(np.argmax(starts[1:] < ends[:-1])) + 1 if (starts[1:] < ends[:-1]).any() else 0
        raise ValueError(f"overlapping edits at char {int(starts[i])}")
    # pieces: gap before each edit, the edit's text, ..., the tail
    gap_start = np.r_[0, ends]
    gap_len = np.r_[starts, src.size] - gap_start
    k = starts.size
    piece_src = np.empty(2 * k + 1, dtype=np.int64)
    piece_len = np.empty(2 * k + 1, dtype=np.int64)
    piece_src[0::2], piece_len[0::2] = gap_start, gap_len
    piece_src[1::2], piece_len[1::2] = rep_start_all, lens
    out_off = np.r_[0, np.cumsum(piece_len)]
    out = np.empty(int(out_off[-1]), dtype=np.uint8)
    index_t = np.int32 if virtual.size + out.size < 2**31 - 1 else np.int64
    # in chunks of output, so the gather index stays small
    p = 0
    n_pieces = piece_len.size
    while p < n_pieces:
        q = int(np.searchsorted(out_off, out_off[p] + OUTPUT_CHUNK, side="right"))
        q = min(max(q, p + 1), n_pieces)
        a, z = int(out_off[p]), int(out_off[q])
        if z > a:
            idx = np.repeat((piece_src[p:q] - out_off[p:q]).astype(index_t), piece_len[p:q])
            idx += np.arange(a, z, dtype=index_t)
            np.take(virtual, idx, out=out[a:z])
        p = q
    return out.tobytes()
