"""Benchmark of the collision check (not a test): path samples against a cell of 10 bodies.

    python bench/collisions.py [--samples 100000] [--margin 5] [--step 5] [--repeat 1]

A KR 210-2 with a 300 mm punch machines a table: raster rows of LIN moves (Cartesian sampling,
inverse kinematics per sample) joined by PTP lifts (joint sampling), until the path has about
``--samples`` samples. The cell has 10 bodies: floor (plane), table, workpiece (allowed against
the tool), four fence walls, a pillar (cylinder), a pipe (capsule) and a fixture given as a mesh.
Prints the counts (samples, pairs, bound evaluations, fcl calls), seconds per stage and the total;
target: 100,000 samples in <= 10 s.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from postproc.collision import check_collisions, load_cell_geometry
from postproc.kinematics import load_robot, pose_from_xyzabc

CELL = """\
name = "bench: 10 bodies"
allow = [["tool", "workpiece"]]

[[body]]
name = "floor"
shape = "plane"

[[body]]
name = "table"
shape = "box"
size_mm = [1200, 1400, 700]
frame = [1800, 0, 350, 0, 0, 0]

[[body]]
name = "workpiece"
shape = "box"
size_mm = [800, 1000, 40]
frame = [1800, 0, 720, 0, 0, 0]

[[body]]
name = "fence_front"
shape = "box"
size_mm = [40, 6000, 2000]
frame = [3300, 0, 1000, 0, 0, 0]

[[body]]
name = "fence_back"
shape = "box"
size_mm = [40, 6000, 2000]
frame = [-2500, 0, 1000, 0, 0, 0]

[[body]]
name = "fence_left"
shape = "box"
size_mm = [5800, 40, 2000]
frame = [400, 3000, 1000, 0, 0, 0]

[[body]]
name = "fence_right"
shape = "box"
size_mm = [5800, 40, 2000]
frame = [400, -3000, 1000, 0, 0, 0]

[[body]]
name = "pillar"
shape = "cylinder"
radius_mm = 150
length_mm = 3000
frame = [1200, 1900, 1500, 0, 0, 0]

[[body]]
name = "pipe"
shape = "capsule"
radius_mm = 60
length_mm = 2000
frame = [1800, -1500, 2700, 0, 90, 0]

[[body]]
name = "fixture"
shape = "mesh"
file = "fixture.stl"
frame = [2350, 0, 900, 0, 0, 0]
"""


def write_cell(folder: Path) -> Path:
    import trimesh

    trimesh.creation.cylinder(radius=80, height=360, sections=48).export(folder / "fixture.stl")
    p = folder / "cell.toml"
    p.write_text(CELL)
    return p


def raster(robot, rows: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Joints (N, 6), lines, continuous flags and the tool of ``rows`` raster rows over the workpiece."""
    tool = pose_from_xyzabc([0, 0, 300, 0, -90, 0])
    down = [0, 90, 0]  # tool X (the punch) pointing down
    seed = np.deg2rad([0, -60, 100, 0, 50, 0])
    z_work, z_lift = 760.0, 1000.0
    x_rows = np.arange(1500.0, 2100.0, 25.0)
    y = np.arange(-450.0, 450.0 + 1e-9, 12.0)
    rows_q, cont = [], []
    for k in range(rows):
        x = x_rows[k % len(x_rows)]
        ys = y if k % 2 == 0 else y[::-1]
        pts = [[x, ys[0], z_lift, *down]] + [[x, v, z_work, *down] for v in ys] + [[x, ys[-1], z_lift, *down]]
        T = pose_from_xyzabc(np.asarray(pts, dtype=np.float64)) @ np.linalg.inv(tool)
        q = robot.ik(T)[:, 0]  # the front, elbow-up branch throughout
        rows_q.append(q + 2 * np.pi * np.round((seed - q) / (2 * np.pi)))
        c = np.ones(len(q), dtype=bool)
        c[0] = False  # PTP to the lift point above the row
        cont.append(c)
    q = np.vstack(rows_q)
    return q, np.arange(len(q)) + 1, np.concatenate(cont), tool


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="kuka_kr210_2")
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--margin", type=float, default=5.0)
    ap.add_argument("--step", type=float, default=5.0)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    robot = load_robot(args.robot)
    with tempfile.TemporaryDirectory() as tmp:
        geometry = load_cell_geometry(write_cell(Path(tmp)))
    q1, l1, c1, tool = raster(robot, 24)  # one pass over the rows: samples per row, to size the path
    per_row = check_collisions(robot, q1, l1, c1, tool2flange=tool, geometry=geometry, step_mm=args.step).samples / 24
    q, lines, continuous, tool = raster(robot, max(1, math.ceil(args.samples / per_row)))
    print(f"robot {robot.id}, {len(q)} motions ({int(continuous.sum())} LIN), {len(geometry.bodies)} cell bodies, "
          f"margin {args.margin:g} mm, step {args.step:g} mm, numpy {np.__version__}, pid {os.getpid()}")
    best = None
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        res = check_collisions(robot, q, lines, continuous, tool2flange=tool, geometry=geometry,
                               margin_mm=args.margin, step_mm=args.step)
        wall = time.perf_counter() - t0
        if best is None or wall < best[0]:
            best = (wall, res)
    wall, res = best
    s = res.stats
    print(f"samples                 : {res.samples:,}")
    print(f"body pairs checked      : {s['pairs']} ({s['piece_pairs']} shape pairs)")
    print(f"bound evaluations       : {s['bound_evaluations']:,}")
    print(f"fcl distance calls      : {s['fcl_distance_calls']:,} ({s['fcl_distance_calls'] / max(res.samples, 1):.2f} per sample)")
    print(f"fcl collide calls       : {s['fcl_collide_calls']:,}")
    print(f"seconds: model {s['seconds_model']:.2f}, sampling {s['seconds_sampling']:.2f}, "
          f"FK + bounds {s['seconds_bounds']:.2f}, exact {s['seconds_exact']:.2f}")
    print(f"total                   : {wall:.2f} s ({res.samples / wall:,.0f} samples/s; target 100,000 in <= 10 s)")
    fin = res.min_clearance_mm[np.isfinite(res.min_clearance_mm)]
    print(f"min clearance           : {fin.min():.2f} mm (median {np.median(fin):.1f} mm); findings {len(res.hits)} "
          f"({len(res.collisions)} collisions)")
    for h in res.hits[:5]:
        print(f"  line {h.line}: {h.bodies[0]} / {h.bodies[1]} {h.distance_mm:.2f} mm at "
              f"({h.point[0]:.0f}, {h.point[1]:.0f}, {h.point[2]:.0f})")


if __name__ == "__main__":
    main()
