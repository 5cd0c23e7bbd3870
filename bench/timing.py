"""Benchmark of the timing stage (not a test): a dense CAM spiral, time-parameterized and verified.

    python bench/timing.py [--n 100000] [--vel 0.05] [--jitter 0.005] [--robot kuka_kr210_2]
                           [--no-reference] [--csv]

The path: the incremental-forming spiral of ``samples/cone_spiral.src`` made long enough
for ``--n`` points (a frustum of cone, 60 mm top radius, 50° wall, steps of ``--step`` mm,
positions rounded to 0.001 mm as CAM output is, plus uniform noise of ±``--jitter`` mm), on
the KR 210-2 with the cell of that sample. Prints the time of each phase (decimation and
densification, toppra, verification at 1 kHz), the point and knot counts, the cycle time
and, unless ``--no-reference``, the cycle time of the same run on a 4× finer toppra grid.
The first call includes importing toppra (which loads matplotlib): it is timed apart.
"""

from __future__ import annotations

import argparse
import io
import os
import time

import numpy as np

from postproc.kinematics import load_robot, pose_from_xyzabc
from postproc.kinematics.frames import invert_transforms
from postproc.timing import time_parameterize

BASE = (2432.5, 0.0, 300.0, 0.0, 0.0, 180.0)
TOOL = (0.0, 0.0, 300.0, 0.0, -90.0, 0.0)


def spiral(n: int, step: float = 0.45, top_radius: float = 60.0, wall_deg: float = 50.0, depth: float = 40.0) -> np.ndarray:
    """(n, 6) X, Y, Z, A, B, C in BASE: a cone spiral with constant steps of ``step`` mm."""
    cot = 1.0 / np.tan(np.radians(wall_deg))
    length = step * (n - 1)
    r_mean = top_radius - 0.5 * depth * cot
    turns = length / (2 * np.pi * r_mean)
    pitch = depth / turns
    th = np.linspace(0.0, turns * 2 * np.pi, 20 * n)
    z = th / (2 * np.pi) * pitch
    r = top_radius - z * cot
    xyz = np.c_[r * np.cos(th), -r * np.sin(th), z]
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))]
    s = np.linspace(0.0, arc[-1], n)
    pts = np.c_[[np.interp(s, arc, xyz[:, k]) for k in range(3)]].T
    b = -89.644 + 0.15 * pts[:, 2] / depth
    return np.c_[pts, np.full(n, 90.0), b, np.full(n, 90.0)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="kuka_kr210_2")
    ap.add_argument("--n", type=int, default=100_000, help="CAM points")
    ap.add_argument("--step", type=float, default=0.45, help="mm between points")
    ap.add_argument("--vel", type=float, default=0.05, help="$VEL.CP, m/s")
    ap.add_argument("--jitter", type=float, default=0.005, help="uniform noise on the positions, ± mm")
    ap.add_argument("--no-reference", action="store_true", help="skip the 4x finer toppra grid")
    ap.add_argument("--csv", action="store_true", help="also time writing the 250 Hz CSV (to memory)")
    args = ap.parse_args()

    robot = load_robot(args.robot)
    rng = np.random.default_rng(0)
    pts = spiral(args.n, args.step)
    pts[:, :3] = np.round(pts[:, :3] + rng.uniform(-args.jitter, args.jitter, (args.n, 3)), 3)
    tcp = pose_from_xyzabc(BASE) @ pose_from_xyzabc(pts)
    flange = tcp @ invert_transforms(pose_from_xyzabc(TOOL))
    q = np.unwrap(robot.ik(flange)[:, 0], axis=0)  # branch 0: front, elbow up (S 'B010')
    assert np.isfinite(q).all(), "the spiral leaves the work space"
    P = tcp[:, :3, 3]
    n = args.n
    kw = {
        "tcp_positions": P, "vel_cp": np.full(n, args.vel), "continuous": np.r_[False, np.ones(n - 1, bool)],
        "lines": np.arange(n) + 20,
    }
    length = float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())
    print(f"robot {robot.id}, {n} points, path {length / 1000:.2f} m, $VEL.CP {args.vel} m/s, "
          f"jitter ±{args.jitter} mm, numpy {np.__version__}, pid {os.getpid()}")

    t0 = time.perf_counter()
    import toppra  # noqa: F401  (imports matplotlib; timed apart from the stage)

    print(f"import toppra            : {time.perf_counter() - t0:8.3f} s (once per process)")
    t0 = time.perf_counter()
    res = time_parameterize(robot, q, **kw)
    wall = time.perf_counter() - t0
    sec = dict(res.stats.seconds)
    st = res.stats
    print(f"time_parameterize        : {wall:8.3f} s total  ({n / wall:,.0f} points/s)")
    print(f"  decimation + spline    : {sec['prepare']:8.3f} s  ({st.points} points -> {st.knots} knots)")
    print(f"  toppra                 : {sec['toppra']:8.3f} s  ({st.gridpoints} gridpoints, {st.replans} re-plans)")
    print(f"  verification @1 kHz    : {sec['verify']:8.3f} s  ({res.verification.n_samples:,} samples)")
    print(f"status {res.status.value}: {res.message}")
    print(f"cycle time               : {res.cycle_time_s:10.3f} s   (length / $VEL.CP = {length / 1000 / args.vel:.3f} s)")
    v = res.verification
    print(f"verification             : exceedance {v.exceedance * 100:.3f} % (allowed {v.tolerance * 100:.1f} %), "
          f"max TCP {v.tcp_speed_ratio * 100:.2f} %, joint vel {v.joint_vel_ratio.max() * 100:.2f} %, "
          f"joint acc {v.joint_acc_ratio.max() * 100:.2f} % of the limits")
    print("peak jerk (deg/s^3)      : " + ", ".join(f"{x:.0f}" for x in np.rad2deg(res.peak_jerk)))
    if not args.no_reference:
        t0 = time.perf_counter()
        ref = time_parameterize(robot, q, grid_factor=4, **kw)
        dt = time.perf_counter() - t0
        diff = (res.cycle_time_s - ref.cycle_time_s) / ref.cycle_time_s
        print(f"toppra on a 4x finer grid: {ref.cycle_time_s:10.3f} s ({ref.stats.gridpoints} gridpoints, {dt:.2f} s): "
              f"difference {diff * 100:+.3f} %")
    if args.csv:
        t0 = time.perf_counter()
        buf = io.StringIO()
        res.write_csv(buf)
        rows = buf.getvalue().count("\n") - 1
        print(f"CSV at 250 Hz            : {time.perf_counter() - t0:8.3f} s ({rows:,} rows, {len(buf.getvalue()) / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
