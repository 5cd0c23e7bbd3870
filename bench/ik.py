"""Benchmark of the analytic kinematics (not a test): IK with all 8 solutions, FK, Jacobian.

    python bench/ik.py [--robot ID] [--n 1000000] [--loop 20000]

Prints poses per second on one core (numpy ufuncs are single-threaded), for IK
into a fresh output array and into a reused one (the difference is the first-touch
cost of 384 bytes of new memory per pose), and the ratio to a per-pose Python loop
of the same formulas (``opw.ik_reference``) timed in the same run.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from postproc.kinematics import load_robot, opw


def best(f, repeat: int) -> float:
    t = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        t.append(time.perf_counter() - t0)
    return min(t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="kuka_kr210_2")
    ap.add_argument("--n", type=int, default=1_000_000, help="random poses")
    ap.add_argument("--loop", type=int, default=20_000, help="poses for the per-pose Python loop")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    robot = load_robot(args.robot)
    p = robot.opw
    rng = np.random.default_rng(0)
    lim = robot.limits_rad
    q = rng.uniform(lim[:, 0], lim[:, 1], size=(args.n, 6))
    T = robot.fk(q)
    print(f"robot {robot.id}, {args.n} random poses, numpy {np.__version__}, pid {os.getpid()}")

    out = np.empty((args.n, 8, 6))
    out[...] = 0.0
    t_reuse = best(lambda: opw.ik(p, T, limits=lim, out=out), args.repeat)
    t_fresh = best(lambda: opw.ik(p, T, limits=lim), args.repeat)
    sol = opw.ik(p, T, limits=lim)
    valid = ~np.isnan(sol[..., 0])
    n_loop = min(args.loop, args.n)
    t_loop = best(lambda: [opw.ik_reference(p, T[i], limits=lim) for i in range(n_loop)], 1)
    per_pose_loop = t_loop / n_loop
    print(f"IK, 8 solutions, fresh output : {args.n / t_fresh:12,.0f} poses/s  ({t_fresh / args.n * 1e9:6.0f} ns/pose)")
    print(f"IK, 8 solutions, reused output: {args.n / t_reuse:12,.0f} poses/s  ({t_reuse / args.n * 1e9:6.0f} ns/pose)")
    print(f"IK, per-pose Python loop      : {1 / per_pose_loop:12,.0f} poses/s  ({per_pose_loop * 1e9:6.0f} ns/pose, {n_loop} poses)")
    print(f"ratio vectorized / loop       : {per_pose_loop / (t_fresh / args.n):8.1f}x (fresh), "
          f"{per_pose_loop / (t_reuse / args.n):.1f}x (reused)")
    print(f"valid branches per pose       : {valid.sum() / args.n:.3f}")

    t_fk = best(lambda: robot.fk(q), args.repeat)
    print(f"FK (flange 4x4)               : {args.n / t_fk:12,.0f} poses/s")
    nj = args.n
    t_j = best(lambda: robot.jacobian(q[:nj]), args.repeat)
    print(f"Jacobian (6x6)                : {nj / t_j:12,.0f} poses/s  ({nj} poses)")
    t_s = best(lambda: robot.singularity(q), args.repeat)
    print(f"singularity measures          : {args.n / t_s:12,.0f} poses/s")
    print("target: >= 2,000,000 poses/s for IK, FK and Jacobian on one core; loop ratio >= 20x")


if __name__ == "__main__":
    main()
