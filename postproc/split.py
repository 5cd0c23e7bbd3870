"""Splitting a large program into a main program that calls numbered parts.

Controllers limit what they load (RoboDK splits at 2,500 lines for KRC2 and 1,400 for
KRC4; KSS 8.3 holds about 4 MB of loaded programs). ``split_program`` cuts the motion
section of the main DEF — from its first to its last top-level motion — into parts of
at most ``max_lines`` lines and ``max_bytes`` bytes, cutting only between top-level
statements (never inside IF, FOR, SPLINE ... blocks). Each part is a module of its
own, ``NAME_1.src`` with ``NAME_1.dat``; the part's .dat holds copies of the point
declarations its motions use (a module's .dat is not visible from another module).
System variables ($VEL.CP, $APO, $TOOL, $BASE) are global, so the parts run as the
lines did in the main program. The main program keeps everything before and after the
motion section and calls the parts in order.
"""

from __future__ import annotations

from dataclasses import dataclass

from postproc.errors import InputError
from postproc.krl import parse_text
from postproc.krl.ir import Assignment, Declaration, Expr, Motion, MotionRows, Program, Verbatim
from postproc.krl.source import encode
from postproc.write_krl import KRL_NAME_MAX

_OPEN = {"if", "for", "while", "loop", "repeat", "switch", "spline", "ptp_spline"}
_CLOSE = {"endif", "endfor", "endwhile", "endloop", "until", "endswitch", "endspline"}


@dataclass(frozen=True)
class SplitFile:
    name: str  # file name, e.g. NAME_1.src
    data: bytes


def part_name(name: str, k: int) -> str:
    suffix = f"_{k}"
    return name[: KRL_NAME_MAX - len(suffix)] + suffix


def _line_of(text: str, pos: int) -> int:
    return text.count("\n", 0, pos)  # 0-based


def split_program(src: Program, dat: Program | None, max_lines: int | None, max_bytes: int | None) -> list[SplitFile] | None:
    """The files of the split program, or None when the program already fits."""
    text = src.text
    raw = encode(text, src.encoding)
    n_lines = text.count("\n") + (0 if text.endswith("\n") else 1)
    if (max_lines is None or n_lines <= max_lines) and (max_bytes is None or len(raw) <= max_bytes):
        return None
    if max_lines is not None and max_lines < 20:
        raise InputError("--max-lines must be at least 20")
    if max_bytes is not None and max_bytes < 2000:
        raise InputError("--max-bytes must be at least 2000")
    eol = "\r\n" if "\r\n" in text[:10000] else "\n"
    lines = text.split("\n")

    # top-level statements of the first DEF, as (first line, last line, is_motion, symbols)
    units: list[tuple[int, int, bool, list[str]]] = []
    depth = 0
    in_def = False
    def_name = None
    end_line = None
    table = src.motions
    for st in src.statements:
        if isinstance(st, Verbatim) and st.kind == "def" and def_name is None:
            in_def, def_name = True, st.name
            continue
        if not in_def:
            continue
        if isinstance(st, Verbatim) and st.kind == "end":
            end_line = st.span.line - 1
            break
        if isinstance(st, MotionRows):
            for r in range(st.first, st.stop):
                ln = int(table.line[r]) - 1
                units.append((ln, ln, depth == 0, []))
            continue
        first = st.span.line - 1
        last = _line_of(text, max(st.span.end - 1, st.span.start))
        kind = st.kind if isinstance(st, Verbatim) else ""
        syms: list[str] = []
        if isinstance(st, Motion):
            syms = ["".join(v.text.split()).upper() for v in st.targets if isinstance(v, Expr)]
        if kind in _CLOSE:
            depth -= 1
        units.append((first, last, isinstance(st, Motion) and depth == 0, syms))
        if kind in _OPEN:
            depth += 1
    if def_name is None or end_line is None:
        raise InputError(f"{src.path}: no DEF ... END to split")
    motion_units = [i for i, u in enumerate(units) if u[2]]
    if not motion_units:
        return None
    first_u, last_u = motion_units[0], motion_units[-1]
    section_start = units[first_u][0]
    section_end = units[last_u][1]
    # depth of each unit, to cut only between top-level statements
    cut_ok = _top_level_starts(src, units, def_name)

    parts: list[tuple[int, int, list[str]]] = []  # (first line, last line, symbols)
    start = section_start
    size_lines = 0
    size_bytes = 0
    syms: list[str] = []
    budget_lines = (max_lines - 12) if max_lines is not None else None  # room for DEF/END and the header
    budget_bytes = (max_bytes - 600) if max_bytes is not None else None
    for i in range(first_u, last_u + 1):
        a, b, _, s = units[i]
        if b < section_start or a > section_end:
            continue
        ulen = b - a + 1
        ubytes = sum(len(lines[k]) + 1 for k in range(a, b + 1))
        over = (budget_lines is not None and size_lines + ulen > budget_lines) or (
            budget_bytes is not None and size_bytes + ubytes > budget_bytes
        )
        if over and size_lines and cut_ok[i]:
            parts.append((start, a - 1, syms))
            start, size_lines, size_bytes, syms = a, 0, 0, []
        size_lines += ulen
        size_bytes += ubytes
        syms += s
    parts.append((start, section_end, syms))

    decl_lines = _declaration_lines(dat) if dat is not None else {}
    files: list[SplitFile] = []
    stem = src.path.replace("\\", "/").rsplit("/", 1)[-1].rsplit(".", 1)[0]
    main_lines = lines[:section_start]
    for k, (a, b, syms) in enumerate(parts, start=1):
        name = part_name(def_name, k)
        fname = part_name(stem, k)
        main_lines.append(f"{name}( ) ; part {k} of {len(parts)}: source lines {a + 1}-{b + 1}")
        body = [f"DEF {name}( )", f";* part {k} of {len(parts)} of {def_name}, written by postproc"] + lines[a : b + 1] + ["END", ""]
        files.append(SplitFile(f"{fname}.src", encode(eol.join(x.rstrip("\r") for x in body), src.encoding)))
        used = []
        for s in syms:
            if s in decl_lines and decl_lines[s] not in used:
                used.append(decl_lines[s])
        dat_body = [f"DEFDAT {name}"] + used + ["ENDDAT", ""]
        files.append(SplitFile(f"{fname}.dat", encode(eol.join(x.rstrip("\r") for x in dat_body), dat.encoding if dat else src.encoding)))
    main_lines += lines[section_end + 1 :]
    main_text = "\n".join(main_lines)
    files.insert(0, SplitFile(f"{stem}.src", encode(main_text, src.encoding)))
    # the parts must parse: a cut that broke a block would be a bug
    for f in files:
        if f.name.endswith(".src"):
            parse_text(f.data.decode(src.encoding if src.encoding == "utf-8" else "cp1252", errors="surrogateescape"), f.name)
    return files


def _top_level_starts(src: Program, units, def_name) -> list[bool]:
    """Whether a part may start at each unit: True for units at depth 0."""
    ok = []
    depth = 0
    idx = 0
    in_def = False
    for st in src.statements:
        if isinstance(st, Verbatim) and st.kind == "def" and not in_def:
            in_def = True
            continue
        if not in_def:
            continue
        if isinstance(st, Verbatim) and st.kind == "end":
            break
        kind = st.kind if isinstance(st, Verbatim) else ""
        if isinstance(st, MotionRows):
            ok += [depth == 0] * (st.stop - st.first)
            idx += st.stop - st.first
            continue
        if kind in _CLOSE:
            depth -= 1
        ok.append(depth == 0 and kind not in _CLOSE and kind not in ("else", "case", "default"))
        if kind in _OPEN:
            depth += 1
        idx += 1
    return ok


def _declaration_lines(dat: Program) -> dict[str, str]:
    out: dict[str, str] = {}
    lines = dat.text.split("\n")
    for st in dat.statements:
        if isinstance(st, Declaration):
            for item in st.items:
                out.setdefault(item.name.upper(), lines[st.span.line - 1].rstrip("\r"))
        elif isinstance(st, Assignment):
            out.setdefault(st.target, lines[st.span.line - 1].rstrip("\r"))
    return out
