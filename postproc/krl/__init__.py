"""KRL front end: lossless parse into a Program, and emission that changes only what must change."""

from postproc.krl.emit import Edit, apply_edits, emit_bytes, emit_text, format_number
from postproc.krl.ir import Program
from postproc.krl.parser import parse_bytes, parse_file, parse_text

__all__ = [
    "Edit",
    "Program",
    "apply_edits",
    "emit_bytes",
    "emit_text",
    "format_number",
    "parse_bytes",
    "parse_file",
    "parse_text",
]
