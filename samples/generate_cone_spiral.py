"""Write samples/cone_spiral.src and .dat: the incremental-forming case of seed 001.

A continuous spiral on a frustum of cone, steps of at most 1 mm, the tool axis nearly
fixed (A 90, B from -89.644 to -89.494, C 90, as in the paper's figure 16), on a KUKA
KR 210-2 with the workpiece base at X = 2432.5 mm from the robot origin.

The cell: with R = Rz(A)·Ry(B)·Rx(C) those angles point the tool's X axis (its working
direction) along +Z of BASE, so BASE has its Z axis pointing down (C 180): the punch
points down at the sheet, and going deeper is +Z in BASE. BASE origin: the top centre
of the part, 2432.5 mm in front of the robot, 300 mm above its base plate. TOOL: a
punch 300 mm long along the flange axis ($FLANGE Z), taught as {X 0, Y 0, Z 300, A 0,
B -90, C 0}: its X axis, KUKA's working direction, points out of the punch.

Run ``python samples/generate_cone_spiral.py`` to regenerate (deterministic).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

TOP_RADIUS_MM = 60.0
WALL_ANGLE_DEG = 50.0  # from the sheet plane
DEPTH_MM = 12.0
PITCH_MM = 2.0  # depth per revolution
MAX_STEP_MM = 0.95


def spiral() -> np.ndarray:
    """(N, 6) X, Y, Z, A, B, C in BASE, mm and degrees."""
    cot = 1.0 / np.tan(np.radians(WALL_ANGLE_DEG))
    turns = DEPTH_MM / PITCH_MM
    # angular step from the smallest radius so that no chord exceeds MAX_STEP_MM
    r_min = TOP_RADIUS_MM - DEPTH_MM * cot
    n = int(np.ceil(turns * 2 * np.pi * TOP_RADIUS_MM / MAX_STEP_MM * 1.05)) + 1
    theta = np.linspace(0.0, turns * 2 * np.pi, n)
    z = theta / (2 * np.pi) * PITCH_MM
    r = TOP_RADIUS_MM - z * cot
    x = r * np.cos(theta)
    y = -r * np.sin(theta)
    steps = np.linalg.norm(np.diff(np.c_[x, y, z], axis=0), axis=1)
    assert steps.max() <= 1.0, steps.max()
    assert r_min > 0
    b = -89.644 + 0.15 * z / DEPTH_MM
    return np.c_[x, y, z, np.full(n, 90.0), b, np.full(n, 90.0)]


BASE = (2432.5, 0.0, 300.0, 0.0, 0.0, 180.0)
TOOL = (0.0, 0.0, 300.0, 0.0, -90.0, 0.0)  # along the flange axis, X (working direction) out: as a KUKA user teaches it


def status_turn(xyzabc) -> tuple[str, str]:
    """S and T of the front, elbow-up, non-flipped solution (S 'B010') for a BASE target."""
    from postproc.kinematics import load_robot, pose_from_xyzabc
    from postproc.kinematics.frames import invert_transforms

    robot = load_robot("kuka_kr210_2")
    flange = pose_from_xyzabc(BASE) @ pose_from_xyzabc(xyzabc) @ invert_transforms(pose_from_xyzabc(TOOL))
    q = robot.ik(flange)[0]
    S, T = robot.status_turn(q)
    return f"'B{int(S):03b}'", f"'B{int(T):06b}'"


def write(folder: Path) -> None:
    pts = spiral()
    lines = [
        "&ACCESS RVP",
        "&REL 1",
        "&PARAM TEMPLATE = C:\\KRC\\Roboter\\Template\\vorgabe",
        "&PARAM EDITMASK = *",
        "DEF cone_spiral( )",
        ";* incremental forming: continuous spiral on a frustum of cone, DC04 sheet 0.8 mm",
        ";* robot KUKA KR 210-2, workpiece base 2432.5 mm in front of the robot",
        ";FOLD INI;%{PE}%V3.2.0,%MKUKATPBASIS,%CINIT,%VCOMMON,%P",
        "  ;FOLD BAS INI;%{E}%V3.2.0,%MKUKATPBASIS,%CINIT,%VINIT,%P",
        "  GLOBAL INTERRUPT DECL 3 WHEN $STOPMESS==TRUE DO IR_STOPM ( )",
        "  INTERRUPT ON 3",
        "  BAS (#INITMOV,0 )",
        "  ;ENDFOLD (BAS INI)",
        ";ENDFOLD (INI)",
        "$BASE = {X %g, Y %g, Z %g, A %g, B %g, C %g}" % BASE,
        "$TOOL = {X %g, Y %g, Z %g, A %g, B %g, C %g}" % TOOL,
        "$ORI_TYPE = #VAR",
        "PTP XHOME",
        "PTP XAPPROACH",
        "$VEL.CP = 0.05",
        "$APO.CDIS = 0.5",
        ";-- spiral toolpath, steps <= 1 mm",
    ]
    for x, y, z, a, b, c in pts:
        lines.append(f"LIN {{X {x:.3f}, Y {y:.3f}, Z {z:.3f}, A {a:g}, B {b:.3f}, C {c:g}}} C_DIS")
    lines += ["$VEL.CP = 0.2", "LIN XRETRACT", "PTP XHOME", "END", ""]
    (folder / "cone_spiral.src").write_text("\n".join(lines), newline="\r\n")
    x0, y0, _ = pts[0, :3]
    approach = (round(x0, 3), round(y0, 3), -50.0, 90.0, -89.644, 90.0)
    retract = (round(pts[-1, 0], 3), round(pts[-1, 1], 3), -50.0, 90.0, -89.494, 90.0)
    s_a, t_a = status_turn(approach)
    s_r, t_r = status_turn(retract)
    dat = [
        "&ACCESS RVP",
        "&REL 1",
        "DEFDAT  cone_spiral",
        ";FOLD EXTERNAL DECLARATIONS;%{PE}%V3.2.0,%MKUKATPBASIS,%CEXT,%VCOMMON,%P",
        "EXT  BAS (BAS_COMMAND  :IN,REAL  :IN )",
        "DECL INT SUCCESS",
        ";ENDFOLD (EXTERNAL DECLARATIONS)",
        "DECL E6AXIS XHOME={A1 0.0,A2 -90.0,A3 90.0,A4 0.0,A5 0.0,A6 0.0,E1 0.0,E2 0.0,E3 0.0,E4 0.0,E5 0.0,E6 0.0}",
        f"DECL E6POS XAPPROACH={{X {x0:.3f},Y {y0:.3f},Z -50.0,A 90.0,B -89.644,C 90.0,S {s_a},T {t_a},E1 0.0,E2 0.0,E3 0.0,E4 0.0,E5 0.0,E6 0.0}}",
        f"DECL E6POS XRETRACT={{X {retract[0]:.3f},Y {retract[1]:.3f},Z -50.0,A 90.0,B -89.494,C 90.0,E1 0.0,E2 0.0,E3 0.0,E4 0.0,E5 0.0,E6 0.0}}",
        "ENDDAT",
        "",
    ]
    (folder / "cone_spiral.dat").write_text("\n".join(dat), newline="\r\n")


if __name__ == "__main__":
    write(Path(__file__).resolve().parent)
