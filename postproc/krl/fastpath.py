"""Fast path for the regular motion lines of CAM output.

``LIN {X 24.095, Y -12.733, Z 13.77, A 90, B -89.644, C 90} C_DIS`` makes up almost
every line of a CAM program. Lark needs ~100 µs for such a line; here a line costs a
regular-expression match or two and becomes a row of the MotionTable directly.

The fast path is an optimisation, not a second definition of KRL: it takes a line
only when it is certain that the grammar would parse it into exactly that row, and
leaves every other line to the grammar. ``tests/krl/test_fastpath.py`` proves the
equivalence on the corpus and on generated variants.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass

import numpy as np

from postproc.krl.ir import (
    APPROX_KINDS,
    AXIS_FIELDS,
    CART_FIELDS,
    EXT_FIELDS,
    MASK_AXIS,
    MASK_S,
    MASK_T,
    MOTION_KINDS,
    N_SLOTS,
    ST_BINARY,
    ST_MAX,
)

# Motion kinds whose regular form is a single target (CIRC needs an auxiliary point).
ROW_KINDS = ("PTP", "LIN", "PTP_REL", "LIN_REL", "SPTP", "SLIN", "SPTP_REL", "SLIN_REL", "SPL")

_KIND_CODE = {name: MOTION_KINDS.index(name) for name in ROW_KINDS}
_APPROX_CODE = {name: i for i, name in enumerate(APPROX_KINDS) if name}

# Field name -> (slot, is_axis_field); S and T are handled apart.
SLOT_OF: dict[str, tuple[int, bool]] = {}
for _i, _n in enumerate(CART_FIELDS):
    SLOT_OF[_n] = (_i, False)
for _i, _n in enumerate(AXIS_FIELDS):
    SLOT_OF[_n] = (_i, True)
for _i, _n in enumerate(EXT_FIELDS):
    SLOT_OF[_n] = (6 + _i, None)  # type: ignore[assignment]  # E1..E6 fit both kinds

_KIND_ALT = "|".join(sorted(ROW_KINDS, key=len, reverse=True))
_APPROX_ALT = "|".join(name for name in APPROX_KINDS if name)

# One whole line: keyword, a brace body free of nested braces, strings, colons and
# comments, an optional approximation, an optional comment. Group spans give the
# statement's span exactly as the grammar's tokens do.
LINE_RE = re.compile(
    r"^[ \t]*(?P<kind>" + _KIND_ALT + r")(?![A-Za-z0-9_$])[ \t]*\{(?P<body>[^{}:;\"\r\n]*)\}"
    r"(?:[ \t]*(?P<approx>" + _APPROX_ALT + r")(?![A-Za-z0-9_$]))?"
    r"[ \t]*(?:;[^\r\n]*)?\r?$",
    re.MULTILINE | re.IGNORECASE,
)

_NUM = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_ST = r"'[Bb][01]+'|\d+"
_FIELD_RE = re.compile(r"[ \t]*([A-Za-z][A-Za-z0-9]*)[ \t]+(" + _NUM + r"|" + _ST + r")[ \t]*")


@dataclass(frozen=True)
class _Layout:
    """The field order of a body; ``regex`` matches bodies of that order and captures values."""

    names: tuple[str, ...]
    regex: re.Pattern[str]
    slots: tuple[int, ...]  # value slot per numeric field, -1 for S / T
    mask: int


def _layout_for(names: tuple[str, ...]) -> _Layout | None:
    """The layout of a field sequence, or None when the grammar would not make it a row."""
    if len(set(names)) != len(names):
        return None
    slots: list[int] = []
    mask = 0
    axis_kind: bool | None = None
    for name in names:
        if name in ("S", "T"):
            slots.append(-1)
            mask |= MASK_S if name == "S" else MASK_T
            if axis_kind is True:
                return None
            axis_kind = False if axis_kind is None else axis_kind
            continue
        entry = SLOT_OF.get(name)
        if entry is None:
            return None
        slot, is_axis = entry
        if is_axis is not None:
            if axis_kind is not None and axis_kind != is_axis:
                return None
            axis_kind = is_axis
        slots.append(slot)
        mask |= 1 << slot
    if axis_kind:
        mask |= MASK_AXIS
        if mask & (MASK_S | MASK_T):
            return None
    parts = []
    for name in names:
        value = "(" + (_ST if name in ("S", "T") else _NUM) + ")"
        parts.append(r"[ \t]*" + re.escape(name) + r"[ \t]+" + value + r"[ \t]*")
    regex = re.compile(",".join(parts), re.IGNORECASE)
    return _Layout(names, regex, tuple(slots), mask)


def _parse_st(text: str) -> tuple[int, int]:
    """(value, format) of an S or T literal."""
    if text.startswith("'"):
        return int(text[2:-1], 2), ST_BINARY
    return int(text), 0


@dataclass
class FastLines:
    """What the fast path took, in source order.

    ``line_starts``/``line_ends``: char offsets of each taken line (end before its newline),
    lists or int64 arrays; ``items``: per taken line, the MotionTable row index (int) or the
    finished statement (a ``range`` when every line is a table row; None at a row's place
    when ``rows`` is given); ``columns``: the MotionTable columns of the motion rows.
    """

    line_starts: list[int] | np.ndarray
    line_ends: list[int] | np.ndarray
    items: list | range | np.ndarray
    columns: dict[str, np.ndarray]
    rows: np.ndarray | None = None  # per taken line: its table row, -1 for a statement


def scan(text: str, motions: FastLines | None = None) -> FastLines:
    """Find every line the fast path can take: motion rows and point assignments.

    ``motions``: the motion rows of ``text`` where the caller wrote the text and knows them
    (``postproc.gcode.krlgen``); they are then not searched for."""
    if motions is None and (text.count("\n", 0, 400_000) >= _bulk_min_lines() or len(text) > 400_000):
        from postproc.krl import fastscan

        motions = fastscan.scan(text, _scan_motions)
    if motions is None:
        motions = _scan_motions(text)
    eq_lines = _lines_with(text, "=")
    assigned = _scan_point_assignments(text, eq_lines) + _scan_scalar_assignments(text, eq_lines)
    if _may_have_circ(text):
        assigned += _scan_circ(text)
    if not assigned:
        return motions
    # the scans take disjoint lines: merge them in source order; a long program's lines stay
    # arrays (no Python int per line), its statements an object array, None at each row's place
    starts = np.concatenate((np.asarray(motions.line_starts, dtype=np.int64), np.asarray([a[0] for a in assigned], dtype=np.int64)))
    ends = np.concatenate((np.asarray(motions.line_ends, dtype=np.int64), np.asarray([a[1] for a in assigned], dtype=np.int64)))
    n_rows = len(motions.items)
    rows = np.concatenate((np.arange(n_rows, dtype=np.int64), np.full(len(assigned), -1, dtype=np.int64)))
    order = np.argsort(starts, kind="stable")
    rows = rows[order]
    items = np.empty(rows.size, dtype=object)
    statement_at = np.flatnonzero(rows < 0)
    items[statement_at] = [assigned[k][2] for k in (order[statement_at] - n_rows).tolist()]
    return FastLines(starts[order], ends[order], items, motions.columns, rows)


def _body_layout(body: str, cache: dict[tuple[str, ...], _Layout | None]) -> _Layout | None:
    """The layout of one body (field names in order), or None when the line is not regular."""
    names = []
    for piece in body.split(","):
        fm = _FIELD_RE.fullmatch(piece)
        if fm is None:
            return None
        names.append(fm.group(1).upper())
    key = tuple(names)
    if key not in cache:
        cache[key] = _layout_for(key)
    return cache[key]


_MAX_BATCH_LAYOUTS = 16


def _bulk_min_lines() -> int:
    from postproc.krl import fastscan

    return fastscan.MIN_LINES


def _scan_motions(text: str) -> FastLines:
    """Every regular motion line, with its MotionTable columns.

    Works in batches rather than line by line: the candidate lines are matched once,
    then each field layout (X..C, X..C+E1..E6, A1..A6, ...) is tried on all remaining
    bodies in one comprehension. CAM programs use a handful of layouts.
    """
    ms = list(LINE_RE.finditer(text))
    bodies = [m.group("body") for m in ms]
    cache: dict[tuple[str, ...], _Layout | None] = {}
    layout_of: list[_Layout | None] = [None] * len(ms)
    groups_of: list[tuple[str, ...] | None] = [None] * len(ms)
    pending = list(range(len(ms)))
    rounds = 0
    while pending:
        rounds += 1
        if rounds > _MAX_BATCH_LAYOUTS:  # many layouts or odd lines: line by line for the rest
            for i in pending:
                lay = _body_layout(bodies[i], cache)
                r = lay.regex.fullmatch(bodies[i]) if lay is not None else None
                if r is not None:
                    layout_of[i], groups_of[i] = lay, r.groups()
            break
        # try the most common layout of a sample first, so that most lines match once
        step = max(1, len(pending) // 64)
        sample = [_body_layout(bodies[i], cache) for i in pending[::step]]
        counts: dict[int, tuple[int, _Layout]] = {}
        for lay in sample:
            if lay is not None:
                counts[id(lay)] = (counts.get(id(lay), (0, lay))[0] + 1, lay)
        if counts:
            probe = max(counts.values(), key=lambda c: c[0])[1]
        else:
            probe = _body_layout(bodies[pending[0]], cache)
            if probe is None:  # not a regular line: the grammar takes it
                pending = pending[1:]
                continue
        fullmatch = probe.regex.fullmatch
        results = [fullmatch(bodies[i]) for i in pending]
        still = []
        for i, r in zip(pending, results):
            if r is None:
                still.append(i)
            else:
                layout_of[i] = probe
                groups_of[i] = r.groups()
        pending = still

    # S and T: only layouts that have them, and values the table can hold
    for i, lay in enumerate(layout_of):
        if lay is not None and lay.mask & (MASK_S | MASK_T):
            for name, value in zip(lay.names, groups_of[i]):
                if name in ("S", "T") and _parse_st(value)[0] > ST_MAX:
                    layout_of[i] = None
                    break
    taken = [i for i, lay in enumerate(layout_of) if lay is not None]
    n = len(taken)
    tm = [ms[i] for i in taken]
    line_starts = [m.start() for m in tm]
    line_ends = [m.end() for m in tm]
    starts = [m.start("kind") for m in tm]
    approx_names = [m.group("approx") for m in tm]
    ends = [m.end("approx") if a is not None else m.end("body") + 1 for m, a in zip(tm, approx_names)]
    approx = [_APPROX_CODE[a.upper()] if a is not None else 0 for a in approx_names]
    kinds = [_KIND_CODE[m.group("kind").upper()] for m in tm]
    lays = [layout_of[i] for i in taken]
    masks = [lay.mask for lay in lays]

    value_table = np.full((n, N_SLOTS), np.nan)
    status = np.full(n, -1, dtype=np.int16)
    turn = np.full(n, -1, dtype=np.int16)
    st_format = np.zeros(n, dtype=np.int8)
    by_layout: dict[int, list[int]] = {}
    for row, lay in enumerate(lays):
        by_layout.setdefault(id(lay), []).append(row)
    for rows in by_layout.values():
        lay = lays[rows[0]]
        numeric = [k for k, slot in enumerate(lay.slots) if slot >= 0]
        groups = [groups_of[taken[r]] for r in rows]
        if numeric:
            if len(numeric) == len(lay.slots):
                flat = itertools.chain.from_iterable(groups)
            else:
                flat = (g[k] for g in groups for k in numeric)
            vals = np.fromiter(map(float, flat), dtype=np.float64, count=len(rows) * len(numeric))
            value_table[np.asarray(rows)[:, None], np.asarray([lay.slots[k] for k in numeric])[None, :]] = vals.reshape(
                len(rows), len(numeric)
            )
        for k, name in enumerate(lay.names):
            if name not in ("S", "T"):
                continue
            parsed = [_parse_st(g[k]) for g in groups]
            target = status if name == "S" else turn
            target[rows] = [v for v, _ in parsed]
            bit = 1 if name == "S" else 2
            st_format[rows] |= np.asarray([bit if f else 0 for _, f in parsed], dtype=np.int8)
    columns = {
        "start": np.asarray(starts, dtype=np.int64),
        "end": np.asarray(ends, dtype=np.int64),
        "kind": np.asarray(kinds, dtype=np.int8),
        "approx": np.asarray(approx, dtype=np.int8),
        "mask": np.asarray(masks, dtype=np.uint16),
        "values": value_table,
        "status": status,
        "turn": turn,
        "st_format": st_format,
    }
    return FastLines(line_starts, line_ends, list(range(n)), columns)


# ``NAME[123] = {X 1.5, Y -2, ...}``: the point arrays of CAM .dat files (30,000 lines).
ASSIGN_RE = re.compile(
    r"^[ \t]*(?P<lv>(?P<name>[A-Za-z_][A-Za-z0-9_]*)[ \t]*\[[ \t]*(?P<idx>\d+)[ \t]*\])[ \t]*=[ \t]*"
    r"(?P<agg>\{(?P<body>[^{}:;\"'\r\n]*)\})[ \t]*(?:;[^\r\n]*)?\r?$",
    re.MULTILINE,
)
_AGG_FIELD_RE = re.compile(r"[ \t]*([A-Za-z_][A-Za-z0-9_]*)[ \t]+((?:([+-])[ \t]*)?(\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?))[ \t]*")
_DIGITS_RE = re.compile(r"\d+")


def _lines_with(text: str, char: str) -> list[tuple[int, int, int]]:
    """(1-based line, start, end) of every line holding ``char``; numpy for ASCII text."""
    from postproc.krl.textindex import ascii_index

    index = ascii_index(text)
    if index is not None:
        b, nl = index
        starts = np.concatenate(([0], nl + 1))
        ends = np.concatenate((nl, [b.size]))
        hit = np.unique(np.searchsorted(starts, np.flatnonzero(b == ord(char)), side="right") - 1)
        return list(zip((hit + 1).tolist(), starts[hit].tolist(), ends[hit].tolist()))
    out = []
    pos = 0
    for k, line in enumerate(text.split("\n")):
        if char in line:
            out.append((k + 1, pos, pos + len(line)))
        pos += len(line) + 1
    return out


def _scan_point_assignments(text: str, lines=None) -> list[tuple[int, int, object]]:
    """``(line_start, line_end, Assignment)`` for each ``NAME[i] = {numeric fields}`` line."""
    from postproc.krl.ir import Aggregate, Assignment, Field, Span
    from postproc.krl.keywords import KEYWORDS

    out: list[tuple[int, int, object]] = []
    for line_no, ls, le in (lines if lines is not None else _lines_with(text, "=")):
        m = ASSIGN_RE.match(text, ls, le)
        if m is None:
            continue
        if m.group("name").upper() in KEYWORDS:
            continue
        body = m.group("body")
        body_start = m.start("body")
        fields = []
        pos = 0
        ok = bool(body.strip())
        for piece in body.split(","):
            fm = _AGG_FIELD_RE.fullmatch(piece)
            if fm is None or fm.group(1).upper() in KEYWORDS:
                ok = False
                break
            number_text = fm.group(4)
            number = int(number_text) if _DIGITS_RE.fullmatch(number_text) else float(number_text)
            if fm.group(3) == "-":
                number = -number
            a = body_start + pos + fm.start(2)
            b = body_start + pos + fm.end(2)
            fields.append(Field(fm.group(1).upper(), number, a, b))
            pos += len(piece) + 1
        if not ok:
            continue
        start = m.start("lv")
        column = start - ls + 1
        target = "".join(m.group("lv").split()).upper()
        span = Span(line_no, column, start, m.end("agg"))
        out.append((m.start(), m.end(), Assignment(target, Aggregate(None, tuple(fields)), span, m.start("agg"), m.end("agg"))))
    return out


# ``$VEL.CP = 0.2``, ``$APO.CDIS = 2.5``, ``$ORI_TYPE = #VAR``: settings between CAM motions.
SCALAR_RE = re.compile(
    r"^[ \t]*(?P<lv>(?P<name>\$?[A-Za-z_][A-Za-z0-9_]*)(?:\.[A-Za-z_][A-Za-z0-9_]*)?)[ \t]*=[ \t]*"
    r"(?P<val>(?P<sign>[+-])?(?P<num>\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?)|#(?P<enum>[A-Za-z_][A-Za-z0-9_]*))"
    r"[ \t]*(?:;[^\r\n]*)?\r?$",
    re.MULTILINE,
)


def _scan_scalar_assignments(text: str, lines=None) -> list[tuple[int, int, object]]:
    """``(line_start, line_end, Assignment)`` for each ``NAME = number`` or ``NAME = #ENUM`` line."""
    from postproc.krl.ir import Assignment, EnumValue, Span
    from postproc.krl.keywords import KEYWORDS

    out: list[tuple[int, int, object]] = []
    for line_no, ls, le in (lines if lines is not None else _lines_with(text, "=")):
        m = SCALAR_RE.match(text, ls, le)
        if m is None:
            continue
        if m.group("name").upper() in KEYWORDS:
            continue
        enum = m.group("enum")
        if enum is not None:
            value = EnumValue(enum.upper())
        else:
            num = m.group("num")
            value = int(num) if _DIGITS_RE.fullmatch(num) else float(num)
            if m.group("sign") == "-":
                value = -value
        start = m.start("lv")
        column = start - ls + 1
        target = "".join(m.group("lv").split()).upper()
        span = Span(line_no, column, start, m.end("val"))
        out.append((m.start(), m.end(), Assignment(target, value, span, m.start("val"), m.end("val"))))
    return out


# ``CIRC {X .., Y ..}, {X .., Y .., ...}[, CA 90][ C_DIS]``: the arcs of G-code made KRL.
_CIRC_NUM = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
CIRC_RE = re.compile(
    r"^[ \t]*(?P<kind>SCIRC|CIRC)(?![A-Za-z0-9_$])[ \t]*(?P<aux>\{(?P<auxbody>[^{}:;\"'\r\n]*)\})[ \t]*,[ \t]*"
    r"(?P<end>\{(?P<endbody>[^{}:;\"'\r\n]*)\})"
    r"(?:[ \t]*,[ \t]*(?P<ca_kw>CA)(?![A-Za-z0-9_$])[ \t]*(?P<ca>" + _CIRC_NUM + r"))?"
    r"(?:[ \t]*(?P<approx>" + _APPROX_ALT + r")(?![A-Za-z0-9_$]))?"
    r"[ \t]*(?:;[^\r\n]*)?\r?$",
    re.MULTILINE | re.IGNORECASE,
)


def _aggregate_at(body: str, body_start: int):
    """The Aggregate of a brace body of plain numeric fields (positions in the text), or None."""
    from postproc.krl.ir import Aggregate, Field

    fields = []
    pos = 0
    if not body.strip():
        return None
    for piece in body.split(","):
        fm = _AGG_FIELD_RE.fullmatch(piece)
        if fm is None:
            return None
        number_text = fm.group(4)
        number = int(number_text) if _DIGITS_RE.fullmatch(number_text) else float(number_text)
        if fm.group(3) == "-":
            number = -number
        fields.append(Field(fm.group(1).upper(), number, body_start + pos + fm.start(2), body_start + pos + fm.end(2)))
        pos += len(piece) + 1
    return Aggregate(None, tuple(fields))


def _may_have_circ(text: str) -> bool:
    """Whether a line may start with CIRC or SCIRC (as written: CIRC, circ, Circ): the CIRC
    scan reads the whole text, and ``$CIRC_TYPE = #BASE`` alone must not make it run. Lines it
    does not see go to the grammar, which gives the same statement."""
    for word in ("CIRC", "circ", "Circ"):
        at = text.find(word)
        while at >= 0:
            head = text[text.rfind("\n", 0, at) + 1 : at].strip(" \t")
            if head in ("", "S", "s"):
                return True
            at = text.find(word, at + 4)
    return False


def _scan_circ(text: str) -> list[tuple[int, int, object]]:
    """``(line_start, line_end, Motion)`` for each CIRC / SCIRC line of two numeric aggregates."""
    from postproc.krl.ir import Motion, Span

    out: list[tuple[int, int, object]] = []
    line_no = 1
    counted_to = 0
    for m in CIRC_RE.finditer(text):
        aux = _aggregate_at(m.group("auxbody"), m.start("auxbody"))
        end = _aggregate_at(m.group("endbody"), m.start("endbody")) if aux is not None else None
        if end is None:
            continue
        ca = None
        last = m.end("end")
        if m.group("ca") is not None:
            t = m.group("ca")
            sign = -1 if t.startswith("-") else 1
            body = t.lstrip("+-")
            value = int(body) if _DIGITS_RE.fullmatch(body) else float(body)
            ca = sign * value if t[0] in "+-" else value
            last = m.end("ca")
        approx = ()
        if m.group("approx") is not None:
            approx = (m.group("approx").upper(),)
            last = m.end("approx")
        start = m.start("kind")
        line_no += text.count("\n", counted_to, start)
        counted_to = start
        column = start - (text.rfind("\n", 0, start) + 1) + 1
        motion = Motion(m.group("kind").upper(), (aux, end), Span(line_no, column, start, last), ca, approx)
        out.append((m.start(), m.end(), motion))
    return out
