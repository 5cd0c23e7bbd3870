"""``postproc ik ROBOT X Y Z A B C``: every inverse-kinematics solution, with Status/Turn and singularity measures."""

from __future__ import annotations

import argparse
import json

import numpy as np

from postproc.commands.fk import (
    f4,
    format_measures,
    measures,
    parse_numbers,
    tool_transform,
)
from postproc.errors import EXIT_FINDINGS, EXIT_OK
from postproc.kinematics import load_robot, pose_from_xyzabc
from postproc.kinematics.frames import invert_transforms


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ik", help="inverse kinematics: flange pose (mm, deg) -> every joint solution (deg)")
    p.add_argument("robot", help="robot id (see `postproc robots`) or a .toml path")
    p.add_argument("pose", nargs=6, metavar="X Y Z A B C", help="KUKA frame: mm and degrees")
    p.add_argument("--tool", metavar="X,Y,Z,A,B,C",
                   help="TCP in the flange frame (mm, deg; six numbers, also as six words X Y Z A B C): the pose is then the TCP's")
    p.add_argument("--hint", nargs="+", metavar="AXIS",
                   help="previous joints (deg), used at singularities (A4 at A5 = 0)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot)
    pose = parse_numbers(args.pose, 6, "pose X Y Z A B C")
    T = pose_from_xyzabc(pose)
    tool = tool_transform(args)
    if tool is not None:
        T = T @ invert_transforms(tool)
    hint = None
    if args.hint:
        hint = np.deg2rad(parse_numbers(args.hint, robot.n_axes, "--hint"))
    sols = robot.ik(T, q_hint=hint)
    rows = []
    for b, q in enumerate(sols):
        if np.isnan(q).any():
            rows.append({"branch": b, "reachable": False})
            continue
        rows.append({"branch": b, "reachable": True, "joints_deg": np.round(np.rad2deg(q), 9).tolist(), **measures(robot, q)})
    n_ok = sum(r["reachable"] for r in rows)
    inside = [r["branch"] for r in rows if r["reachable"] and r["within_limits"]]
    if args.json:
        print(json.dumps({"robot": robot.id, "pose": dict(zip("XYZABC", pose.tolist())), "solutions": rows,
                          "reachable": n_ok, "within_limits": inside}, indent=2))
    else:
        which = ", ".join(f"[{b}]" for b in inside) if inside else "none"
        print(f"{robot.name} ({robot.id}): {n_ok} of {len(rows)} branches reachable, "
              f"{len(inside)} inside the joint limits: {which}")
        for r in rows:
            if not r["reachable"]:
                print(f"  [{r['branch']}] unreachable")
                continue
            joints = "  ".join(f"{n} {f4(v):>9}" for n, v in zip(robot.joint_names, r["joints_deg"]))
            print(f"  [{r['branch']}] {joints}")
            print(f"      {format_measures(r)}")
    return EXIT_OK if inside else EXIT_FINDINGS
