"""Parse rate of a CAM-style KRL program: the full parse into the IR against plain lark.

    python bench/parse_krl.py [--lines 200000] [--lark-lines 20000]

Generates a program of LIN {X, Y, Z, A, B, C} C_DIS lines (every 7th with E1..E6,
every 50th a $VEL.CP line, some PTPs with S/T), parses it with postproc (fast path on)
and prints lines/s, the memory of the motion table per motion, and the ratio to a plain
lark LALR parse (no positions, no IR) of the first --lark-lines lines of the same text
in the same run (plain lark on all 200,000 lines takes minutes).
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np
from lark import Lark

from postproc.krl import parse_text
from postproc.resources import grammar_path


def generate(n_lines: int, seed: int = 0) -> str:
    rng = np.random.default_rng(seed)
    xyz = np.cumsum(rng.uniform(-0.7, 0.7, (n_lines, 3)), axis=0) + [1200.0, 0.0, 800.0]
    b = -89.644 + 0.1 * np.sin(np.arange(n_lines) / 500.0)
    lines = ["DEF bench( )", "$VEL.CP = 0.1", "PTP {A1 0, A2 -90, A3 90, A4 0, A5 0, A6 0}"]
    for i in range(n_lines - 4):
        x, y, z = xyz[i]
        if i % 50 == 49:
            lines.append("$VEL.CP = 0.12")
        elif i % 997 == 0:
            lines.append(f"PTP {{X {x:.3f}, Y {y:.3f}, Z {z:.3f}, A 90, B {b[i]:.3f}, C 90, S 'B010', T 'B000010'}} C_PTP")
        elif i % 7 == 0:
            lines.append(
                f"LIN {{X {x:.3f}, Y {y:.3f}, Z {z:.3f}, A 90.000, B {b[i]:.3f}, C 90.000, "
                f"E1 {i * 0.01:.3f}, E2 850.000, E3 0.000, E4 0.000, E5 0.000, E6 0.000}} C_DIS"
            )
        else:
            lines.append(f"LIN {{X {x:.3f}, Y {y:.3f}, Z {z:.3f}, A 90, B {b[i]:.3f}, C 90}} C_DIS")
    lines.append("END")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--lines", type=int, default=200_000)
    ap.add_argument("--lark-lines", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    text = generate(args.lines)
    n = text.count("\n")
    parse_text("DEF w()\nEND\n")  # build the grammar once, outside the timing

    best = float("inf")
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        program = parse_text(text, "bench.src")
        best = min(best, time.perf_counter() - t0)
    rate = n / best
    motions = program.motion_count()

    tracemalloc.start()
    program = parse_text(text, "bench.src")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    table_bytes = program.motions.nbytes / max(len(program.motions), 1)

    head = "\n".join(text.split("\n")[: args.lark_lines - 1] + ["END", ""])
    plain = Lark(grammar_path("krl").read_text(), parser="lalr", lexer="contextual")
    t0 = time.perf_counter()
    plain.parse(head)
    lark_time = time.perf_counter() - t0
    lark_rate = head.count("\n") / lark_time

    print(f"program: {n} lines, {motions} motions ({len(program.motions)} in the motion table)")
    print(f"postproc parse into the IR: {best:.3f} s, {rate:,.0f} lines/s (best of {args.repeat})")
    print(f"plain lark LALR on the first {head.count(chr(10))} lines: {lark_time:.3f} s, {lark_rate:,.0f} lines/s")
    print(f"ratio: {rate / lark_rate:.1f}x   (target >= 300,000 lines/s, >= 30x)")
    print(f"motion table: {table_bytes:.0f} bytes per motion (target <= 200); parse peak traced memory {peak / 1e6:.1f} MB for {len(text) / 1e6:.1f} MB of text")


if __name__ == "__main__":
    main()
