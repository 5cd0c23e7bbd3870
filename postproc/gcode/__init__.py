"""G-code front end: RS-274/NGC (LinuxCNC) parsing and interpretation, G-code to KRL.

    from postproc.gcode import parse_file, interpret, Options
    toolpath = interpret(parse_file("part.nc"), Options(dialect="linuxcnc"))

    result = postproc.gcode.convert_gcode("part.nc", "kuka_kr210_2", tool="200,0,0,0,0,0",
                                          base="1500,0,800,0,0,0", outdir="out")

docs/gcode.md describes the accepted language, the options and the KRL written.
"""

from postproc.gcode.interp import Options, ToolEntry, interpret
from postproc.gcode.parser import parse_bytes, parse_file, parse_text
from postproc.gcode.toolpath import Event, GcodeToolpath

__all__ = [
    "Event",
    "GcodeToolpath",
    "Options",
    "ToolEntry",
    "interpret",
    "parse_bytes",
    "parse_file",
    "parse_text",
]
