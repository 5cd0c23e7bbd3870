"""Write the small convert samples beside this file (deterministic):

- ``wrist_pass.src``: a LIN path on which A5 goes from +10° to -10°: it passes the wrist
  singularity (warnings; refused with --strict);
- ``unreachable.src``: two LIN targets out of the robot's reach (exit 1, both lines named);
- ``turn_change.src``: a LIN path turning the tool 400° about its axis: A6 must start one
  turn down (-260°) to stay inside ±350°;
- ``dat_points.src`` + ``.dat``: targets declared in the .dat, S/T given for the PTP points,
  the second PTP asking for the elbow-down configuration (a configuration change between runs).

All on the KUKA KR 210-2, BASE = the robot's base, TOOL a 300 mm punch along the flange
axis ($FLANGE Z), taught as {X 0, Y 0, Z 300, A 0, B -90, C 0} so that its X axis (KUKA's
working direction) points out of it.
Targets are made from joint values through the robot's forward kinematics, so they are reachable.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from postproc.kinematics import load_robot, xyzabc_from_pose
from postproc.kinematics.frames import pose_from_xyzabc

ROBOT = load_robot("kuka_kr210_2")
TOOL = (0.0, 0.0, 300.0, 0.0, -90.0, 0.0)  # along the flange axis, X (working direction) out: as a KUKA user teaches it
HEAD = [
    "&ACCESS RVP",
    "&REL 1",
]


def tcp(q_deg) -> np.ndarray:
    """TCP X, Y, Z, A, B, C (mm, deg) in the robot base for joints in degrees."""
    flange = ROBOT.fk(np.radians(np.atleast_2d(q_deg)))
    return xyzabc_from_pose(flange @ pose_from_xyzabc(TOOL))


def f3(x: float) -> str:
    """Three decimals, never '-0.000' (a rounded zero has no sign)."""
    s = f"{x:.3f}"
    return "0.000" if s == "-0.000" else s


def agg(v, extra: str = "") -> str:
    return "{" + ", ".join(f"{k} {f3(x)}" for k, x in zip("XYZABC", v)) + extra + "}"


def program(name: str, body: list[str]) -> str:
    lines = HEAD + [
        f"DEF {name}( )",
        "  BAS (#INITMOV,0 )",
        "$BASE = $NULLFRAME",
        "$TOOL = {X %g, Y %g, Z %g, A %g, B %g, C %g}" % TOOL,
        "$VEL.CP = 0.1",
        "PTP {A1 0, A2 -90, A3 90, A4 0, A5 0, A6 0}",
    ] + body + ["PTP {A1 0, A2 -90, A3 90, A4 0, A5 0, A6 0}", "END", ""]
    return "\n".join(lines)


def e6pos(v, st: str = "") -> str:
    """An E6POS aggregate as KSS writes it in a .dat: no blanks, S/T after C, then E1..E6."""
    return "{" + ",".join(f"{k} {f3(x)}" for k, x in zip("XYZABC", v)) + st.replace(", ", ",") + ",E1 0.0,E2 0.0,E3 0.0,E4 0.0,E5 0.0,E6 0.0}"


def st_text(q_deg) -> str:
    S, T = ROBOT.status_turn(np.radians(q_deg))
    return f", S 'B{int(S):03b}', T 'B{int(T):06b}'"


def main(folder: Path) -> None:
    # wrist singularity crossing
    a5 = np.linspace(10.0, -10.0, 21)
    qs = np.array([[0.0, -80.0, 80.0, 0.0, v, 0.0] for v in a5])
    pts = tcp(qs)
    body = [f"PTP {agg(pts[0], st_text(qs[0]))}"] + [f"LIN {agg(p)} C_DIS" for p in pts[1:]]
    (folder / "wrist_pass.src").write_text(program("wrist_pass", body))

    # unreachable points
    q0 = [0.0, -70.0, 80.0, 0.0, 60.0, 0.0]
    p0 = tcp(q0)[0]
    far1 = p0 + [1500.0, 0, 0, 0, 0, 0]
    far2 = p0 + [1600.0, 100.0, 0, 0, 0, 0]
    body = [
        f"PTP {agg(p0, st_text(q0))}",
        f"LIN {agg(p0 + [50.0, 0, 0, 0, 0, 0])} C_DIS",
        f"LIN {agg(far1)} C_DIS",
        f"LIN {agg(far2)} C_DIS",
        f"LIN {agg(p0)}",
    ]
    (folder / "unreachable.src").write_text(program("unreachable", body))

    # turning the tool 400 degrees about its axis
    a6 = np.linspace(100.0, 500.0, 41)
    qs = np.array([[0.0, -60.0, 80.0, 0.0, 60.0, v] for v in a6])
    pts = tcp(qs)
    body = [f"PTP {agg(pts[0])}"] + [f"LIN {agg(p)} C_DIS" for p in pts[1:]]
    (folder / "turn_change.src").write_text(program("turn_change", body))

    # declared points with S/T, elbow up then elbow down
    up = [[10.0, -70.0, 90.0, 0.0, 50.0, 0.0], [14.0, -70.0, 90.0, 0.0, 50.0, 0.0], [18.0, -72.0, 92.0, 0.0, 48.0, 0.0]]
    p_up = tcp(up)
    q_down = [0.0, -30.0, -20.0, 0.0, 50.0, 0.0]  # A3 below the stretched arm: elbow down, S 'B000'
    assert int(ROBOT.status_turn(np.radians(q_down))[0]) == 0
    p_down = tcp(q_down)[0]
    p_down2 = tcp([3.0, -30.0, -20.0, 0.0, 50.0, 0.0])[0]
    dat = HEAD + [
        "DEFDAT  dat_points",
        ";FOLD EXTERNAL DECLARATIONS;%{PE}%V3.2.0,%MKUKATPBASIS,%CEXT,%VCOMMON,%P",
        "EXT  BAS (BAS_COMMAND  :IN,REAL  :IN )",
        "DECL INT SUCCESS",
        ";ENDFOLD (EXTERNAL DECLARATIONS)",
        f"DECL E6POS XP1={e6pos(p_up[0], st_text(up[0]))}",
        f"DECL E6POS XP2={e6pos(p_up[1])}",
        f"DECL E6POS XP3={e6pos(p_up[2])}",
        f"DECL E6POS XP4={e6pos(p_down, ',S 0')}",
        "DECL POS XP5={" + ",".join(f"{k} {f3(x)}" for k, x in zip("XYZABC", p_down2)) + "}",
        "ENDDAT",
        "",
    ]
    body = ["PTP XP1", "LIN XP2 C_DIS", "LIN XP3", "PTP XP4", "LIN XP5"]
    (folder / "dat_points.src").write_text(program("dat_points", body))
    (folder / "dat_points.dat").write_text("\n".join(dat))


if __name__ == "__main__":
    main(Path(__file__).resolve().parent)
