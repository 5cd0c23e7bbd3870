"""NC languages that are not RS-274, recognised so that a refusal says what it met.

Siemens Sinumerik (``DEF REAL``, ``R1=``, ``X=IC(5)``, ``GOTOF``, ``REPEAT ... ENDLABEL``,
``_NAME = ...``) and Heidenhain conversational (``BEGIN PGM``, ``L X+10 FMAX``, ``TOOL CALL``)
are refused with the line; Fanuc macro-B parses (the grammar knows IF / GOTO / WHILE) and
the interpreter refuses what it does not execute.

``--dialect`` (``DIALECTS``) changes what some words mean: G4 P is seconds in LinuxCNC and
grbl, milliseconds in Fanuc and Marlin (docs/gcode.md).
"""

from __future__ import annotations

import re

DIALECTS = ("linuxcnc", "fanuc", "grbl", "marlin")

_SINUMERIK = [
    (re.compile(r"^\s*(?:N\d+\s+)?DEF\s+(REAL|INT|BOOL|CHAR|STRING|AXIS|FRAME)\b", re.I), "a DEF {0} variable declaration"),
    (re.compile(r"^\s*(?:N\d+\s+)?EXTERN\s+\w+", re.I), "an EXTERN subprogram declaration"),
    (re.compile(r"^\s*(?:N\d+\s+)?PROC\s+\w+", re.I), "a PROC subprogram header"),
    (re.compile(r"^\s*(?:N\d+\s+)?(GOTOF|GOTOB|GOTOC)\b", re.I), "a {0} jump"),
    (re.compile(r"^\s*(?:N\d+\s+)?REPEAT\s+\w+(\s+\w+)?\s*(P\s*=\s*\d+)?", re.I), "a REPEAT label section"),
    (re.compile(r"^\s*(?:N\d+\s+)?(ENDLABEL|ENDFOR|ENDLOOP|ENDWHILE|ENDIF|LOOP)\b", re.I), "{0}"),
    (re.compile(r"^\s*(?:N\d+\s+)?FOR\s+\w+\s*=", re.I), "a FOR loop"),
    (re.compile(r"^\s*(?:N\d+\s+)?IF\s+[^\[]", re.I), "an IF condition without brackets"),
    (re.compile(r"^\s*(?:N\d+\s+)?(MSG|STOPRE|TRANS|ATRANS|ROT|AROT|SUPA|MCALL|TRAORI|ORIWKS|ORIAXES|CYCLE\d+|POCKET\d|SLOT\d)\b", re.I), "the command {0}"),
    (re.compile(r"^\s*(?:N\d+\s+)?(R\d+)\s*=", re.I), "an R parameter assignment ({0}=)"),
    (re.compile(r"^\s*(?:N\d+\s+)?(_?[A-Za-z_]\w*)\s*=", re.I), "the variable assignment {0} ="),
    (re.compile(r"\b[XYZABCIJKF]\s*=\s*(IC|AC|DC|ACN|ACP)\s*\(", re.I), "an {0}( ) coordinate"),
    (re.compile(r"^\s*%_N_\w+", re.I), "a %_N_ program header"),
    (re.compile(r"^\s*(?:N\d+\s+)?(\w+)\s*\(.*\)\s*(;.*)?$", re.I), "the subprogram call {0}( )"),
    (re.compile(r"^\s*(?:N\d+\s+)?[A-Za-z_]\w{2,}\s*(;.*)?$", re.I), "the subprogram call or label {0}"),
]
_HEIDENHAIN = [
    (re.compile(r"^\s*\d*\s*BEGIN\s+PGM\b", re.I), "BEGIN PGM"),
    (re.compile(r"^\s*\d*\s*END\s+PGM\b", re.I), "END PGM"),
    (re.compile(r"^\s*\d*\s*TOOL\s+CALL\b", re.I), "TOOL CALL"),
    (re.compile(r"^\s*\d*\s*CYCL\s+DEF\b", re.I), "CYCL DEF"),
    (re.compile(r"^\s*\d+\s+L\s+[XYZ][+-]", re.I), "an L line"),
    (re.compile(r"\bFMAX\b", re.I), "FMAX"),
]


def explain_line(source: str) -> str | None:
    """A message naming the foreign language of a line that did not parse, or None."""
    text = source.split(";", 1)[0].rstrip() if not source.lstrip().startswith("(") else source
    if not text.strip():
        return None
    for regex, what in _HEIDENHAIN:
        if regex.search(text):
            return (f"Heidenhain conversational programs are not supported ({what}): "
                    "post-process the part as RS-274 G-code (LinuxCNC, Fanuc) instead")
    for regex, what in _SINUMERIK:
        m = regex.search(text)
        if m:
            first = next((g for g in m.groups() if g), "") if m.groups() else ""
            if not first:
                first = m.group(0).strip().split()[0] if m.group(0).strip() else ""
            detail = what.format(first.upper() if not first.startswith("_") else first)
            return (f"Siemens Sinumerik NC language is not supported ({detail}): "
                    "post-process the part as RS-274 G-code (LinuxCNC, Fanuc) instead")
    return None
