"""``postproc convert PROGRAM.src --robot ID [...]`` and the shared options of ``check``."""

from __future__ import annotations

import argparse
import sys

from postproc.pipeline import Settings, convert


def add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("program", metavar="PROGRAM", help="KRL program (.src; its .dat beside it is read too)")
    p.add_argument("--robot", required=True, metavar="ID", help="robot id (see 'postproc robots') or a robot .toml file")
    p.add_argument("--tool", metavar="X,Y,Z,A,B,C", help="TCP in the flange frame (mm, deg), when the program sets none")
    p.add_argument("--base", metavar="X,Y,Z,A,B,C", help="BASE in the robot base frame (mm, deg), when the program sets none")
    p.add_argument("--config", metavar="CONFIG.DAT", help="$config.dat with TOOL_DATA[n] / BASE_DATA[n]")
    p.add_argument("--report", metavar="REPORT.json", help="write the JSON report (docs/report.md)")
    p.add_argument("--strict", action="store_true", help="refuse on warnings (singularity proximity) too")
    p.add_argument("--margin", type=float, default=1.0, metavar="DEG", help="joint limit margin (default 1°)")
    p.add_argument("--wrist", type=float, default=2.0, metavar="DEG", help="wrist singularity threshold on |A5| (default 2°)")
    p.add_argument("--shoulder", type=float, default=50.0, metavar="MM", help="shoulder singularity: wrist centre distance from A1 (default 50 mm)")
    p.add_argument("--elbow", type=float, default=2.0, metavar="DEG", help="elbow singularity: angle from the stretched arm (default 2°)")
    p.add_argument("--sample-mm", type=float, default=5.0, metavar="MM", help="sampling step along motions (default 5 mm)")
    p.add_argument("--sample-deg", type=float, default=1.0, metavar="DEG", help="sampling step of the orientation (default 1°)")


def settings_of(args: argparse.Namespace) -> Settings:
    return Settings(
        margin_deg=args.margin, wrist_deg=args.wrist, shoulder_mm=args.shoulder, elbow_deg=args.elbow,
        sample_mm=args.sample_mm, sample_deg=args.sample_deg, strict=args.strict,
    )


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("convert", help="convert a KRL program: configure, check, write the corrected program")
    add_common(p)
    p.add_argument("-o", "--outdir", default="out", metavar="OUTDIR", help="output folder (default ./out)")
    p.add_argument("--force", action="store_true", help="write over existing output files")
    p.add_argument("--max-lines", type=int, metavar="N", help="split into a main program calling parts of at most N lines (KRC4: 1400, KRC2: 2500)")
    p.add_argument("--max-bytes", type=int, metavar="N", help="split into parts of at most N bytes")
    p.set_defaults(func=run)


def print_problems(result, stream) -> None:
    for p in result.problems:
        kind = "error" if p.error else "warning"
        print(f"{result.program_path}:{p.line}: {kind}: {p.message}", file=stream)


def run(args: argparse.Namespace) -> int:
    result = convert(
        args.program, args.robot, tool=args.tool, base=args.base, config=args.config,
        outdir=args.outdir, report=args.report, settings=settings_of(args), force=args.force,
        max_lines=args.max_lines, max_bytes=args.max_bytes,
    )
    print_problems(result, sys.stderr)
    n = len(result.toolpath)
    if result.status == "written":
        print(f"{result.program_path}: {n} motions, {len(result.warnings)} warnings; wrote {', '.join(result.outputs)}")
    else:
        print(
            f"{result.program_path}: refused: {len(result.errors)} errors, {len(result.warnings)} warnings; nothing written",
            file=sys.stderr,
        )
    return result.exit_code
