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

    ``line_starts``/``line_ends``: char offsets of each taken line (end before its newline);
    ``items``: per taken line, the MotionTable row index (int) or the finished statement;
    ``columns``: the MotionTable columns of the motion rows.
    """

    line_starts: list[int]
    line_ends: list[int]
    items: list
    columns: dict[str, np.ndarray]


def scan(text: str) -> FastLines:
    """Find every line the fast path can take: motion rows and point assignments."""
    motions = _scan_motions(text)
    assigned = _scan_point_assignments(text)
    if not assigned:
        return motions
    merged = sorted(
        [(s, e, i) for s, e, i in zip(motions.line_starts, motions.line_ends, motions.items)]
        + assigned,
        key=lambda entry: entry[0],
    )
    return FastLines([m[0] for m in merged], [m[1] for m in merged], [m[2] for m in merged], motions.columns)


def _scan_motions(text: str) -> FastLines:
    """Every regular motion line, with its MotionTable columns."""
    layouts: dict[tuple[str, ...], _Layout] = {}
    current: _Layout | None = None
    line_starts: list[int] = []
    line_ends: list[int] = []
    starts: list[int] = []
    ends: list[int] = []
    kinds: list[int] = []
    approx: list[int] = []
    masks: list[int] = []
    st_rows: list[tuple[int, int, int, int]] = []  # (row, S, T, format)
    groups_by_layout: dict[_Layout, tuple[list[int], list[tuple[str, ...]]]] = {}

    for m in LINE_RE.finditer(text):
        body = m.group("body")
        match = current.regex.fullmatch(body) if current is not None else None
        if match is None:
            names = []
            ok = True
            for piece in body.split(","):
                fm = _FIELD_RE.fullmatch(piece)
                if fm is None:
                    ok = False
                    break
                names.append(fm.group(1).upper())
            if not ok or not names:
                continue
            key = tuple(names)
            layout = layouts.get(key)
            if layout is None:
                layout = _layout_for(key)
                if layout is None:
                    continue
                layouts[key] = layout
            match = layout.regex.fullmatch(body)
            if match is None:  # pragma: no cover - the field regex and the layout regex agree
                continue
            current = layout
        layout = current
        values = match.groups()
        s = t = -1
        fmt = 0
        if layout.mask & (MASK_S | MASK_T):
            for name, text_value in zip(layout.names, values):
                if name == "S":
                    s, f = _parse_st(text_value)
                    fmt |= f
                elif name == "T":
                    t, f = _parse_st(text_value)
                    fmt |= f << 1
            if s > ST_MAX or t > ST_MAX:
                continue
        row = len(starts)
        line_starts.append(m.start())
        line_ends.append(m.end())
        starts.append(m.start("kind"))
        approx_name = m.group("approx")
        if approx_name is not None:
            ends.append(m.end("approx"))
            approx.append(_APPROX_CODE[approx_name.upper()])
        else:
            ends.append(m.end("body") + 1)
            approx.append(0)
        kinds.append(_KIND_CODE[m.group("kind").upper()])
        masks.append(layout.mask)
        bucket = groups_by_layout.get(layout)
        if bucket is None:
            bucket = groups_by_layout[layout] = ([], [])
        bucket[0].append(row)
        bucket[1].append(values)
        if layout.mask & (MASK_S | MASK_T):
            st_rows.append((row, s, t, fmt))

    n = len(starts)
    value_table = np.full((n, N_SLOTS), np.nan)
    for layout, (rows, groups) in groups_by_layout.items():
        numeric = [i for i, slot in enumerate(layout.slots) if slot >= 0]
        if not numeric:
            continue
        strings = np.array(groups, dtype=str)[:, numeric]
        value_table[np.asarray(rows)[:, None], np.asarray([layout.slots[i] for i in numeric])[None, :]] = strings.astype(
            np.float64
        )
    status = np.full(n, -1, dtype=np.int16)
    turn = np.full(n, -1, dtype=np.int16)
    st_format = np.zeros(n, dtype=np.int8)
    if st_rows:
        arr = np.asarray(st_rows, dtype=np.int64)
        status[arr[:, 0]] = arr[:, 1]
        turn[arr[:, 0]] = arr[:, 2]
        st_format[arr[:, 0]] = arr[:, 3]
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


def _scan_point_assignments(text: str) -> list[tuple[int, int, object]]:
    """``(line_start, line_end, Assignment)`` for each ``NAME[i] = {numeric fields}`` line."""
    from postproc.krl.ir import Aggregate, Assignment, Field, Span
    from postproc.krl.keywords import KEYWORDS

    out: list[tuple[int, int, object]] = []
    line_no = 1
    counted_to = 0
    for m in ASSIGN_RE.finditer(text):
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
        line_no += text.count("\n", counted_to, start)
        counted_to = start
        column = start - (text.rfind("\n", 0, start) + 1) + 1
        target = "".join(m.group("lv").split()).upper()
        span = Span(line_no, column, start, m.end("agg"))
        out.append((m.start(), m.end(), Assignment(target, Aggregate(None, tuple(fields)), span, m.start("agg"), m.end("agg"))))
    return out
