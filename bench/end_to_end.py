"""End to end: a generated CAM program through convert, per stage, at 10k, 100k and 1M points.

    python bench/end_to_end.py [--points 10000 100000 1000000] [--calibration] [--timing]

The program is a spiral and zig-zag on the cone-spiral cell of the KUKA KR 210-2 (steps
<= 1 mm, fixed and varying orientation). Prints per-stage time against the budget of
issue 10, the total, points/s and the peak RSS of each run (each size in its own process).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BUDGET_S = {"parse": 3.5, "extract": 0.5, "configure": 1.5, "check": 1.5, "compensate": 3.0, "time": 5.0, "emit": 2.0, "verify": 2.0}


def generate(n: int, path: Path) -> None:
    import numpy as np

    k = np.arange(n)
    half = n // 2
    # spiral: radius 60 -> 40 mm, about 0.9 mm steps, tool axis nearly fixed
    turns = max(half * 0.9 / (2 * np.pi * 50), 1)
    th = np.linspace(0, turns * 2 * np.pi, half)
    r = 60 - 20 * th / th[-1]
    z = 12 * th / th[-1]
    x1, y1 = r * np.cos(th), -r * np.sin(th)
    b1 = -89.644 + 0.15 * z / 12
    # zig-zag: 0.9 mm steps over a 100 x 100 mm field, orientation varying
    m = n - half
    row = 110
    xs = (k[:m] % row) * 0.9 - 50
    xs = np.where((k[:m] // row) % 2 == 1, -xs, xs)
    ys = (k[:m] // row) * 0.9 * 0.1 - 50
    ys = np.mod(ys + 50, 100) - 50
    b2 = -89.0 + 0.5 * np.sin(k[:m] / 200.0)
    X = np.r_[x1, xs]
    Y = np.r_[y1, ys]
    Z = np.r_[z, np.full(m, 12.0)]
    B = np.r_[b1, b2]
    lines = ["DEF bench( )", "$BASE = {X 2432.5, Y 0, Z 300, A 0, B 0, C 180}", "$TOOL = {X 300, Y 0, Z 0, A 0, B 0, C 0}",
             "PTP {A1 0, A2 -90, A3 90, A4 0, A5 0, A6 0}", f"PTP {{X {X[0]:.3f}, Y {Y[0]:.3f}, Z -50, A 90, B -89.644, C 90}}",
             "$VEL.CP = 0.1"]
    body = [f"LIN {{X {x:.3f}, Y {y:.3f}, Z {zz:.3f}, A 90, B {b:.3f}, C 90}} C_DIS" for x, y, zz, b in zip(X, Y, Z, B)]
    path.write_text("\n".join(lines + body + ["PTP {A1 0, A2 -90, A3 90, A4 0, A5 0, A6 0}", "END", ""]))


def run_one(n: int, calibration: bool, timing: bool) -> dict:
    import numpy as np

    from postproc import pipeline as pl
    from postproc.check import check
    from postproc.configure import configure
    from postproc.extract import extract
    from postproc.kinematics import load_robot
    from postproc.krl import emit_bytes, parse_file
    from postproc.verify import verify
    from postproc.write_krl import emit_edits

    tmp = Path("/tmp") / f"postproc_bench_{n}"
    tmp.mkdir(exist_ok=True)
    src = tmp / "bench.src"
    generate(n, src)
    times: dict[str, float] = {}
    robot = load_robot("kuka_kr210_2")
    t0 = time.perf_counter()
    program = parse_file(src)
    times["parse"] = time.perf_counter() - t0
    t = time.perf_counter()
    cell = pl.make_cell()
    tp = extract([program], cell, robot)
    times["extract"] = time.perf_counter() - t
    t = time.perf_counter()
    cfg = configure(robot, tp)
    times["configure"] = time.perf_counter() - t
    t = time.perf_counter()
    chk = check(robot, tp, cfg)
    times["check"] = time.perf_counter() - t
    new_targets = None
    if calibration:
        from postproc.calibration import load_calibration

        t = time.perf_counter()
        cal = load_calibration(ROOT / "samples" / "calibration" / "kr210_2_geometric.toml", robot)
        tp, cfg, new_targets, corr, probs = pl._compensate(robot, tp, cal, pl.Settings(), 5.0)
        times["compensate"] = time.perf_counter() - t
    if timing:
        from postproc.timing import time_parameterize
        from postproc.timing.inputs import timing_inputs

        t = time.perf_counter()
        tres = time_parameterize(robot, cfg.joints, **timing_inputs(robot, tp, cfg))
        times["time"] = time.perf_counter() - t
        times_info = {"cycle_time_s": tres.cycle_time_s, "timing": tres.status.value}
    else:
        times_info = {}
    t = time.perf_counter()
    emitted = emit_edits([program], tp, cfg.status, cfg.turn, ["; bench"], new_targets)
    data = emit_bytes(program, list(emitted.edits[0]))
    times["emit"] = time.perf_counter() - t
    t = time.perf_counter()
    problems = verify(robot, [(str(src), data)], cell, tp.flange2robot, cfg.joints, tp.line)
    times["verify"] = time.perf_counter() - t
    total = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return {"points": len(tp), "times": times, "total": total, "peak_rss": peak,
            "problems": len(chk.problems) + len(problems), "configured": bool(cfg.ok), **times_info}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--calibration", action="store_true", help="compensate with the KR 210-2 sample calibration")
    ap.add_argument("--timing", action="store_true", help="time-parameterize the path too")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(run_one(args.one, args.calibration, args.timing)))
        return
    results = []
    for n in args.points:
        cmd = [sys.executable, __file__, "--one", str(n)] + (["--calibration"] if args.calibration else []) + (["--timing"] if args.timing else [])
        out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
        if out.returncode != 0:
            print(f"{n} points: failed\n{out.stderr[-2000:]}")
            continue
        r = json.loads(out.stdout.strip().splitlines()[-1])
        results.append(r)
        stages = "  ".join(f"{k} {v:.2f}s" + (f"/{BUDGET_S[k]:g}" if n >= 1_000_000 and k in BUDGET_S else "") for k, v in r["times"].items())
        print(f"{r['points']:>9} points: total {r['total']:.2f} s, {r['points'] / r['total']:,.0f} points/s, "
              f"peak RSS {r['peak_rss'] / 1e9:.2f} GB   [{stages}]")
    if len(results) >= 2:
        a, b = results[-2], results[-1]
        print(f"growth {a['points']:,} -> {b['points']:,} points: {b['total'] / a['total']:.1f}x (target <= 11x for 10x points)")


if __name__ == "__main__":
    main()
