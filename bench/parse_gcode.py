"""Rate of G-code into the interpreted toolpath, against a plain lark parse.

    python bench/parse_gcode.py [--lines 1000000] [--lark-lines 20000] [--repeat 3]

Generates a CAM-style program (a pocket of concentric passes: G1 X Y Z lines, modal
X Y lines, G2/G3 arcs with I J on the same circles, F changes, G0 retracts and plunges),
then times postproc's parse (fast path) plus the interpretation into the GcodeToolpath
(modal state, end points, arc centres, feeds) on the whole file, best of --repeat runs.
For comparison, in the same run: a plain lark LALR parse (the grammar alone, no tree
walk, no interpretation) of each of the first --lark-lines normalised lines, and the
grammar-only path of postproc (``use_fast_path=False``) with interpretation, on the same
lines. Prints lines per second and the ratios.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from postproc.gcode import interpret, parse_text
from postproc.gcode.parser import gcode_parser
from postproc.gcode.source import normalize


def generate(n_lines: int) -> str:
    """A pocket: rings of radius 1..40 mm, each a polyline with some of it as arcs."""
    out = ["%", "(bench: generated pocket)", "G21 G90 G17 G94 G54", "T1 M6", "S12000 M3", "G0 Z5.000", "G0 X0.000 Y0.000"]
    n = len(out)
    ring = 0
    depth = -1.0
    while n < n_lines - 3:
        ring += 1
        r = 1.0 + (ring % 40)
        if ring % 40 == 0:
            depth -= 0.5
        steps = 720
        th = np.linspace(0.0, 2 * np.pi, steps + 1)
        x = 50.0 + r * np.cos(th)
        y = 50.0 + r * np.sin(th)
        out.append("G0 Z1.000")
        out.append(f"G0 X{x[0]:.3f} Y{y[0]:.3f}")
        out.append(f"G1 Z{depth:.3f} F{300 + ring % 7 * 10}")
        n += 3
        k = 1
        first = True
        while k <= steps and n < n_lines - 3:
            if k % 120 == 1 and k + 60 <= steps:  # an arc over the next 60 points of the ring
                x0, y0 = x[k - 1], y[k - 1]
                e = k + 59
                out.append(f"G3 X{x[e]:.3f} Y{y[e]:.3f} I{50.0 - x0:.3f} J{50.0 - y0:.3f}")
                k = e + 1
                first = True  # back to G1 after the arc
            elif first:
                out.append(f"G1 X{x[k]:.3f} Y{y[k]:.3f} Z{depth:.3f} F{1200 + ring % 5 * 100}")
                first = False
                k += 1
            elif k % 3 == 0:
                out.append(f"G1 X{x[k]:.3f} Y{y[k]:.3f} Z{depth + 0.0005 * (k % 2):.3f}")
                k += 1
            else:
                out.append(f"X{x[k]:.3f} Y{y[k]:.3f}")
                k += 1
            n += 1
    out += ["G0 Z5.000", "M5", "M30"]
    return "\n".join(out[:n_lines]) + "\n"


def best(f, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lines", type=int, default=1_000_000)
    ap.add_argument("--lark-lines", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--keep", metavar="FILE", help="also write the generated program here")
    args = ap.parse_args()
    text = generate(args.lines)
    n_lines = text.count("\n")
    if args.keep:
        with open(args.keep, "w") as fh:
            fh.write(text)
    print(f"{n_lines:,} lines, {len(text) / 1e6:.1f} MB, pid {os.getpid()}")

    result = {}

    def full() -> None:
        program = parse_text(text, "bench.nc")
        result["tp"] = interpret(program)

    t_full = best(full, args.repeat)
    tp = result["tp"]
    t0 = time.perf_counter()
    program = parse_text(text, "bench.nc")
    t_parse = time.perf_counter() - t0
    n_arcs = int(np.count_nonzero(tp.turns))
    print(f"postproc parse + interpret    : {n_lines / t_full:12,.0f} lines/s  ({t_full:.2f} s; "
          f"parse {t_parse:.2f} s; {len(tp):,} motions, {n_arcs:,} arcs; "
          f"{len(program.table):,} fast-path rows)")

    sample_lines = text.splitlines()[: args.lark_lines]
    normalised = [normalize(line).text for line in sample_lines]
    parser = gcode_parser()

    def lark_only() -> None:
        for line in normalised:
            if line:
                parser.parse(line)

    t_lark = best(lark_only, 1)
    sample_text = "\n".join(sample_lines) + "\n"
    t_grammar = best(lambda: interpret(parse_text(sample_text, "bench.nc", use_fast_path=False)), 1)
    rate_full = n_lines / t_full
    rate_lark = len(sample_lines) / t_lark
    rate_grammar = len(sample_lines) / t_grammar
    print(f"plain lark LALR parse         : {rate_lark:12,.0f} lines/s  (first {len(sample_lines):,} lines)")
    print(f"grammar only + interpretation : {rate_grammar:12,.0f} lines/s  (first {len(sample_lines):,} lines)")
    print(f"ratio postproc / plain lark   : {rate_full / rate_lark:8.1f}x")
    print(f"ratio postproc / grammar only : {rate_full / rate_grammar:8.1f}x")
    print(f"target 300,000 lines/s        : {'met' if rate_full >= 300_000 else 'NOT met'}")


if __name__ == "__main__":
    main()
