"""``postproc check PROGRAM --robot ID [...]``: convert's checks, no program written; a table of problems."""

from __future__ import annotations

import argparse
import sys

from postproc.commands.convert import add_common, settings_of
from postproc.pipeline import convert


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("check", help="check a KRL program against a robot without writing one")
    add_common(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    result = convert(
        args.program, args.robot, tool=args.tool, base=args.base, config=args.config,
        report=args.report, settings=settings_of(args), write=False,
    )
    out = sys.stdout
    if not result.problems:
        print(f"{result.program_path}: {len(result.toolpath)} motions, no problems", file=out)
        return result.exit_code
    print(f"{'line':>6}  {'severity':<8}  {'flag':<12}  message", file=out)
    from postproc.toolpath import flag_names

    for p in result.problems:
        print(f"{p.line:>6}  {'error' if p.error else 'warning':<8}  {(flag_names(p.flag) or ['name'])[0]:<12}  {p.message}", file=out)
    print(f"{result.program_path}: {len(result.errors)} errors, {len(result.warnings)} warnings", file=out)
    return result.exit_code
