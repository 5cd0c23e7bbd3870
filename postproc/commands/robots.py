"""``postproc robots [--json] [ROBOT]``: list the robot library, or show one robot."""

from __future__ import annotations

import argparse
import json

import numpy as np

from postproc.errors import EXIT_OK
from postproc.kinematics import list_robots, load_robot


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("robots", help="list the bundled robot models (or show one)")
    p.add_argument("robot", nargs="?", help="a robot id or a .toml path: show its axes, limits and sources")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=run)


def _info(rid: str) -> dict:
    r = load_robot(rid)
    return {
        "id": r.id,
        "name": r.name,
        "vendor": r.vendor,
        "axes": r.n_axes,
        "kinematics": "opw" if r.opw is not None else "palletizer",
        "branches": r.n_branches,
        "joints": list(r.joint_names),
        "limits_deg": np.round(np.rad2deg(r.limits_rad), 6).tolist(),
        "vmax_deg_s": np.round(np.rad2deg(r.vmax_rad), 6).tolist(),
        "amax_deg_s2": np.round(np.rad2deg(r.amax_rad), 6).tolist(),
        "jmax_deg_s3": np.round(np.rad2deg(r.jmax_rad), 6).tolist(),
        "home_deg": np.round(np.rad2deg(r.home_rad), 6).tolist(),
        "source": dict(r.source),
    }


def run(args: argparse.Namespace) -> int:
    if args.robot:
        info = _info(args.robot)
        if args.json:
            print(json.dumps(info, indent=2))
            return EXIT_OK
        print(f"{info['id']}: {info['name']} ({info['vendor']}, {info['axes']} axes, {info['kinematics']}, "
              f"{info['branches']} IK branches)")
        print(f"{'axis':5} {'min deg':>9} {'max deg':>9} {'home':>8} {'v deg/s':>9} {'a deg/s2':>9} {'j deg/s3':>10}")
        for j, nm in enumerate(info["joints"]):
            lo, hi = info["limits_deg"][j]
            print(f"{nm:5} {lo:9.2f} {hi:9.2f} {info['home_deg'][j]:8.2f} {info['vmax_deg_s'][j]:9.2f} "
                  f"{info['amax_deg_s2'][j]:9.2f} {info['jmax_deg_s3'][j]:10.2f}")
        for k, v in info["source"].items():
            print(f"{k}: {v}")
        return EXIT_OK
    rows = [_info(rid) for rid in list_robots()]
    if args.json:
        print(json.dumps(rows, indent=2))
        return EXIT_OK
    w = max(len(r["id"]) for r in rows)
    print(f"{'id':{w}}  {'axes':>4}  {'kinematics':10}  name")
    for r in rows:
        print(f"{r['id']:{w}}  {r['axes']:>4}  {r['kinematics']:10}  {r['name']}")
    return EXIT_OK
