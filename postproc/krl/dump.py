"""A deterministic text dump of a Program's IR, for golden files and debugging.

One line per statement (a line per MotionTable row), numbers with fixed decimals.
"""

from __future__ import annotations

import math

from postproc.krl.ir import (
    APPROX_KINDS,
    AXIS_FIELDS,
    CART_FIELDS,
    EXT_FIELDS,
    MASK_AXIS,
    MASK_S,
    MASK_T,
    MOTION_KINDS,
    Aggregate,
    Assignment,
    BitString,
    Declaration,
    EnumValue,
    Expr,
    Motion,
    MotionRows,
    Program,
    Verbatim,
)


def _num(x: float) -> str:
    if isinstance(x, bool):
        return "TRUE" if x else "FALSE"
    if isinstance(x, int):
        return str(x)
    if math.isnan(x):
        return "nan"
    return f"{x:.6f}"


def value_text(v) -> str:
    if isinstance(v, Aggregate):
        prefix = f"{v.type_name}: " if v.type_name else ""
        return "{" + prefix + ", ".join(f"{f.name}{'[]' if f.brackets else ''} {value_text(f.value)}" for f in v.fields) + "}"
    if isinstance(v, BitString):
        return f"{v.text}={v.value}"
    if isinstance(v, EnumValue):
        return f"#{v.name}"
    if isinstance(v, Expr):
        return f"<{v.text}>"
    if isinstance(v, str):
        return f'"{v}"'
    if v is None:
        return "-"
    return _num(v)


def dump(program: Program) -> str:
    out = [f"program {program.path.rsplit('/', 1)[-1]} encoding={program.encoding} motions={program.motion_count()}"]
    t = program.motions
    for st in program.statements:
        if isinstance(st, MotionRows):
            for r in range(st.first, st.stop):
                mask = int(t.mask[r])
                names = (AXIS_FIELDS if mask & MASK_AXIS else CART_FIELDS) + EXT_FIELDS
                fields = [f"{names[i]} {_num(float(t.values[r, i]))}" for i in range(12) if mask & (1 << i)]
                if mask & MASK_S:
                    fields.append(f"S {int(t.status[r])}{'b' if t.st_format[r] & 1 else ''}")
                if mask & MASK_T:
                    fields.append(f"T {int(t.turn[r])}{'b' if t.st_format[r] & 2 else ''}")
                approx = APPROX_KINDS[int(t.approx[r])]
                out.append(
                    f"{int(t.line[r])}: row {r} {MOTION_KINDS[int(t.kind[r])]} {{{', '.join(fields)}}}"
                    + (f" {approx}" if approx else "")
                )
            continue
        head = f"{st.span.line}:{st.span.column}:"
        if isinstance(st, Verbatim):
            out.append(f"{head} {st.kind}" + (f" {st.name}" if st.name else ""))
        elif isinstance(st, Assignment):
            out.append(f"{head} assign {st.target} = {value_text(st.value)}")
        elif isinstance(st, Declaration):
            mods = ("GLOBAL " if st.is_global else "") + ("CONST " if st.is_const else "")
            items = ", ".join(f"{i.name}{i.dims}" + (f" = {value_text(i.value)}" if i.value is not None else "") for i in st.items)
            out.append(f"{head} decl {mods}{st.type_name} {items}")
        elif isinstance(st, Motion):
            extra = []
            if st.circ_angle is not None:
                extra.append(f"CA {value_text(st.circ_angle)}")
            extra += list(st.approx)
            if st.rel_frame:
                extra.append(f"#{st.rel_frame}")
            if st.with_params:
                extra.append("WITH " + ", ".join(f"{k} = <{v.text}>" for k, v in st.with_params))
            out.append(f"{head} motion {st.kind} " + ", ".join(value_text(v) for v in st.targets) + (" " + " ".join(extra) if extra else ""))
    return "\n".join(out) + "\n"
