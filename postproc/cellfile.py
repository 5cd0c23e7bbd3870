"""The cell file: ``postproc.toml`` in the working directory, or ``--cell FILE``.

It holds what a CAM plugin would otherwise repeat on every call, so the call is short::

    format = 2                           # required with a tool: the TCP in KUKA's $FLANGE (Z out)
    robot = "kuka_kr210_2"
    tool = [0, 0, 300, 0, -90, 0]        # X, Y, Z mm, A, B, C deg (or "0,0,300,0,-90,0")
    base = [2432.5, 0, 300, 0, 0, 180]
    config = "config.dat"                # TOOL_DATA / BASE_DATA; paths relative to this file
    calibration = "calibration.toml"

    [output]
    dir = "out"
    max_lines = 1400
    max_bytes = 4000000
    report = "report.json"
    points = "inline"                    # programs written from G-code: "inline" or "dat"
    rapid = "lin"                        # G0 as "lin" or "ptp"
    arcs = "circ"                        # G2/G3 as "circ" or "lin"

    [checks]
    margin_deg = 1.0
    wrist_deg = 2.0
    shoulder_mm = 50.0
    elbow_deg = 2.0
    sample_mm = 5.0
    sample_deg = 1.0
    strict = false

    [[external_axes]]                    # a linear track and turntables (postproc/external.py)
    kind = "track"
    e = 1
    direction = [1, 0, 0]
    limits = [0, 4000]
    speed = 1500
    accel = 2000

Options on the command line win over the cell file. Unknown keys, wrong types and
missing files are errors naming the file and the key (exit 2). The file is data: it is
read, never executed.
"""

from __future__ import annotations

from pathlib import Path

from postproc.errors import InputError
from postproc.tomlreader import load_toml

CELL_FILE = "postproc.toml"
#: Cell file format. 2: ``tool`` is in the controller's flange frame (KUKA $FLANGE, Z out of the flange).
CELL_FORMAT = 2
_TOP = {"format": int, "robot": str, "tool": (list, str), "base": (list, str), "config": str, "calibration": str, "output": dict, "checks": dict,
        "external_axes": list, "geometry": str}
_OUTPUT = {"dir": str, "max_lines": int, "max_bytes": int, "report": str, "points": str, "rapid": str, "arcs": str}
_CHECKS = {"margin_deg": (int, float), "wrist_deg": (int, float), "shoulder_mm": (int, float), "elbow_deg": (int, float),
           "sample_mm": (int, float), "sample_deg": (int, float), "strict": bool}  # fmt: skip


def _check(path: Path, table: dict, schema: dict, where: str) -> None:
    for key, value in table.items():
        name = f"{where}{key}"
        if key not in schema:
            raise InputError(f"{path}: {name}: unknown key (known: {', '.join(sorted(schema))})")
        want = schema[key]
        if isinstance(value, bool) and want is not bool and bool not in (want if isinstance(want, tuple) else (want,)):
            raise InputError(f"{path}: {name}: expected {want}, got a boolean")
        if not isinstance(value, want):
            raise InputError(f"{path}: {name}: expected {getattr(want, '__name__', want)}, got {type(value).__name__}")


def load_cell_file(path: str | Path | None) -> dict:
    """The cell file's settings as a flat dict (paths made absolute), or {} when there is none.

    ``path`` None looks for ``postproc.toml`` in the working directory."""
    explicit = path is not None
    p = Path(path) if explicit else Path(CELL_FILE)
    if not p.is_file():
        if explicit:
            raise InputError(f"cannot read the cell file {p}: no such file")
        return {}
    doc = load_toml(p, what="the cell file")
    _check(p, doc, _TOP, "")
    _check(p, doc.get("output", {}), _OUTPUT, "output.")
    _check(p, doc.get("checks", {}), _CHECKS, "checks.")
    fmt = doc.get("format")
    if fmt is not None and fmt != CELL_FORMAT:
        raise InputError(f"{p}: format: {fmt} is not supported (this version reads {CELL_FORMAT})")
    if fmt is None and "tool" in doc:
        raise InputError(
            f"{p}: tool without format = 2: a cell file written before format 2 gave the tool in a KUKA flange "
            "frame with X out of the flange (KUKA's $FLANGE has Z out). Convert a KUKA robot's tool T -> "
            "Ry(-90 deg)·T (a tool X, Y, Z, 0, 0, 0 becomes -Z, Y, X, 0, -90, 0: a 300 mm tool along the flange "
            "axis is [0, 0, 300, 0, -90, 0]); then write format = 2 (another vendor's file only needs that line)")
    out: dict = {}
    for key in ("robot", "tool", "base"):
        if key in doc:
            value = doc[key]
            if isinstance(value, list):
                if len(value) != 6 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                    raise InputError(f"{p}: {key}: expected 6 numbers X, Y, Z, A, B, C (mm, degrees)")
                value = ",".join(repr(float(v)) for v in value)
            out[key] = value
    for key in ("config", "calibration", "geometry"):
        if key in doc:
            out[key] = str((p.parent / doc[key]).resolve())
    output = doc.get("output", {})
    if "dir" in output:
        out["outdir"] = str((p.parent / output["dir"]).resolve())
    if "report" in output:
        out["report"] = str((p.parent / output["report"]).resolve())
    for key in ("max_lines", "max_bytes"):
        if key in output:
            out[key] = output[key]
    # output style of programs postproc writes anew (from G-code): points inline or in the .dat,
    # G0 as LIN or PTP, arcs as CIRC or linearised
    for key, allowed in (("points", ("inline", "dat")), ("rapid", ("lin", "ptp")), ("arcs", ("circ", "lin"))):
        if key in output:
            if output[key] not in allowed:
                raise InputError(f"{p}: output.{key}: expected one of {', '.join(allowed)}, got {output[key]!r}")
            out[f"gcode_{key}"] = output[key]
    for key, value in doc.get("checks", {}).items():
        out[key] = value
    if "external_axes" in doc:
        from postproc.external import parse_external_axes

        out["external_axes"] = parse_external_axes(doc["external_axes"], str(p))
    out["cell_file"] = str(p)
    return out
