"""Program -> KRL text, changing only what must change.

An unmodified Program emits its source unchanged. Changes are ``Edit``s: a char
range of the source and its new text. Numbers are formatted deterministically:
millimetres and degrees with 4 decimals (KRL's REAL is 32-bit: more digits mean
nothing to the controller), S and T in the form the file used (``'B010'`` or 2).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from postproc.krl.fastpath import SLOT_OF
from postproc.krl.ir import (
    MASK_AXIS,
    MASK_S,
    MASK_T,
    Aggregate,
    BitString,
    Program,
)
from postproc.krl.source import encode

DECIMALS = 4
BULK_MIN_ROWS = 1000  # rows with new numbers above which they are rewritten with numpy


@dataclass(frozen=True, order=True)
class Edit:
    """Replace source chars [start, end) by ``text``."""

    start: int
    end: int
    text: str


def format_number(value: float, decimals: int = DECIMALS) -> str:
    """``24.095`` -> ``'24.0950'``; never ``-0.0000``."""
    text = f"{value:.{decimals}f}"
    if text.startswith("-") and float(text) == 0.0:
        text = text[1:]
    return text


def format_numbers(values: np.ndarray, decimals: int = DECIMALS) -> list[str]:
    """Vectorised ``format_number`` over an array (any shape, flattened in C order)."""
    flat = np.round(np.asarray(values, dtype=np.float64).ravel(), decimals)
    flat = np.where(flat == 0.0, 0.0, flat)  # -0.0 -> 0.0
    fmt = f"{{:.{decimals}f}}"
    return [fmt.format(v) for v in flat.tolist()]


def format_status(value: int, binary: bool, width: int = 3) -> str:
    """S or T as the file wrote it: ``'B010'`` (at least ``width`` bits) or ``2``."""
    if binary:
        return "'B" + format(int(value), "b").zfill(width) + "'"
    return str(int(value))


def apply_edits(text: str, edits: list) -> str:
    """The text with every edit applied (``Edit``s and ``BulkEdit``s); edits must not overlap."""
    if not edits:
        return text
    from postproc.krl.bulkedit import BulkEdit

    if any(isinstance(e, BulkEdit) for e in edits):
        expanded = [e for e in edits if not isinstance(e, BulkEdit)]
        for b in (e for e in edits if isinstance(e, BulkEdit)):
            expanded += [Edit(int(s), int(t), x) for s, t, x in zip(b.starts.tolist(), b.ends.tolist(), b.texts())]
        edits = expanded
    ordered = sorted(edits, key=lambda e: (e.start, e.end))
    out: list[str] = []
    pos = 0
    for e in ordered:
        if e.start < pos:
            raise ValueError(f"overlapping edits at char {e.start}")
        out.append(text[pos : e.start])
        out.append(e.text)
        pos = e.end
    out.append(text[pos:])
    return "".join(out)


def emit_text(program: Program, edits: list[Edit] | None = None) -> str:
    return apply_edits(program.text, edits or [])


def emit_bytes(program: Program, edits: list | None = None) -> bytes:
    """The file's bytes: the source's encoding, line endings and every untouched byte kept."""
    from postproc.krl.bulkedit import BulkEdit, apply_bulk

    if edits and any(isinstance(e, BulkEdit) for e in edits) and program.encoding.lower().replace("-", "") in ASCII_SUPERSETS:
        out = apply_bulk(program.text, edits)  # ASCII text: assembled as bytes, no str per edit
        if out is not None:
            return out
    return encode(emit_text(program, edits), program.encoding)


ASCII_SUPERSETS = {"utf8", "cp1252", "latin1", "ascii", "iso88591", "utf8sig"}


_BODY_FIELD = re.compile(r"([A-Za-z][A-Za-z0-9]*)[ \t]+([+-]?[0-9.]+(?:[eE][+-]?\d+)?|'[Bb][01]+')")


def row_target_edits(
    program: Program,
    rows: np.ndarray,
    values: np.ndarray,
    status: np.ndarray | None = None,
    turn: np.ndarray | None = None,
) -> list[Edit]:
    """Edits that write new target values into MotionTable rows.

    ``values`` (len(rows), 12) in the table's slot order (mm, degrees); NaN keeps a
    field as written, and so does a value equal to the parsed one. Only the numbers
    change; names, blanks, commas stay. S/T are rewritten where given (>= 0) and the
    row already had them.
    """
    table = program.motions
    text = program.text
    rows = np.asarray(rows, dtype=np.int64)
    width = values.shape[1]
    old_values = table.values[rows]
    changed = ~np.isnan(values) & (values != old_values)
    st_changed = np.zeros(len(rows), dtype=bool)
    if status is not None:
        st_changed |= (status >= 0) & (status != table.status[rows]) & ((table.mask[rows] & MASK_S) != 0)
    if turn is not None:
        st_changed |= (turn >= 0) & (turn != table.turn[rows]) & ((table.mask[rows] & MASK_T) != 0)
    edits: list = []
    if int(changed.any(axis=1).sum()) >= BULK_MIN_ROWS:
        # many rows whose numbers change (a calibrated program): numpy over all of them; the
        # rows it cannot take, and rows whose S/T change, go through the loop below
        from postproc.krl.bulkedit import row_number_edits

        take = ~st_changed
        bulk, left = row_number_edits(program, rows[take], values[take], changed[take])
        if bulk is not None:
            edits.append(bulk)
        loop = st_changed.copy()
        loop[np.flatnonzero(take)[left]] = True
        todo = np.flatnonzero(loop & (changed.any(axis=1) | st_changed))
    else:
        todo = np.flatnonzero(changed.any(axis=1) | st_changed)
    # only the numbers of the rows the loop writes are formatted here
    flat_changed = (todo[:, None] * width + np.arange(width)[None, :])[changed[todo]]
    formatted = dict(zip(flat_changed.tolist(), format_numbers(values.ravel()[flat_changed])))
    slot_of = SLOT_OF
    for k in todo.tolist():
        row = int(rows[k])
        start, end = int(table.start[row]), int(table.end[row])
        axis = bool(table.mask[row] & MASK_AXIS)
        body_start = text.index("{", start, end) + 1
        body_end = text.index("}", body_start, end)
        # one edit per row: the body with its changed numbers, every other char kept
        pieces: list[str] = []
        pos = body_start
        for m in _BODY_FIELD.finditer(text, body_start, body_end):
            name = m.group(1).upper()
            new_text = None
            if name in ("S", "T"):
                new = status if name == "S" else turn
                old = int(table.status[row] if name == "S" else table.turn[row])
                if new is not None and new[k] >= 0 and int(new[k]) != old:
                    binary = bool(table.st_format[row] & (1 if name == "S" else 2))
                    new_text = format_status(int(new[k]), binary, max(len(m.group(2)) - 3, 1))
            else:
                entry = slot_of.get(name)
                if entry is not None and (entry[1] is None or entry[1] == axis) and changed[k, entry[0]]:
                    new_text = formatted[k * width + entry[0]]
            if new_text is not None:
                pieces.append(text[pos : m.start(2)])
                pieces.append(new_text)
                pos = m.end(2)
        if pieces:
            pieces.append(text[pos:body_end])
            edits.append(Edit(body_start, body_end, "".join(pieces)))
    return edits


def aggregate_edits(aggregate: Aggregate, new_values: dict[str, float | int]) -> list[Edit]:
    """Edits that rewrite named numeric fields of a structured aggregate (``DECL E6POS XP1 = {...}``)."""
    edits: list[Edit] = []
    for f in aggregate.fields:
        if f.name not in new_values:
            continue
        new = new_values[f.name]
        if f.name in ("S", "T"):
            binary = isinstance(f.value, BitString)
            width = max(len(f.value.text) - 3, 1) if binary else 0
            edits.append(Edit(f.start, f.end, format_status(int(new), binary, width)))
        else:
            edits.append(Edit(f.start, f.end, format_number(float(new))))
    return edits


__all__ = [
    "DECIMALS",
    "Edit",
    "MASK_S",
    "MASK_T",
    "aggregate_edits",
    "apply_edits",
    "emit_bytes",
    "emit_text",
    "format_number",
    "format_numbers",
    "format_status",
    "row_target_edits",
]
