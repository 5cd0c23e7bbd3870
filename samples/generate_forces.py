"""Write samples/cone_spiral_forces.csv: a synthetic force log of the cone spiral (seed 001).

Seed 001 logged the forming force of a robot incremental forming run with a 3-component
piezo sensor (PCB 261A13) at 50 Hz; its data are not available, so this log is made from
the same toolpath (``generate_cone_spiral.spiral``) with a simple forming-force model:

- **Timing of the real run**: the tool follows the spiral at the programmed 50 mm/s
  ($VEL.CP 0.05, C_DIS blending, so no stops): a sample at log time t is where the TCP has
  travelled 50 mm/s · t along the spiral. The log starts with the first spiral motion
  (line 24 of cone_spiral.src; the plunge of line 23 is not logged) and ends with the last
  (line 2524), t = 0 at the start. Its duration is therefore the path length at a constant
  speed, not the duration of our timed program (which accelerates from rest and stops):
  the log is aligned by path fraction (``--align fraction --lines 24-2524``).
- **Axial force** (along the tool axis, pushing into the sheet): 400 N at the sheet surface
  growing with the depth to 900 N at the final 12 mm, with a saturating rise
  F = 400 + 500 · (1 − e^(−d/3 mm)) / (1 − e^(−4)) — the usual shape of SPIF force curves
  (the force rises over the first millimetres of depth, then levels off); ±3 % at twice the
  angular position (the sheet's rolling direction along BASE X: anisotropy).
- **Tangential components** (in the sheet plane): 30 % of the axial force outwards,
  normal to the wall (the tool pushes the wall out), and 12 % along the direction of motion
  (friction drags the sheet along), so they turn with the tool around the cone.
- **Sensor noise**: Gaussian, σ = 4 N on each axis (seeded, deterministic).

Values are the force the tool applies to the workpiece, in the tool frame ($TOOL: X along the
punch): fx is the axial force, fy and fz the tangential ones. Columns ``Time, Fx, Fy, Fz``
(seconds, newtons) to show that names are case-insensitive and ``time`` is accepted.

Run ``python samples/generate_forces.py`` to regenerate (deterministic).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RATE_HZ = 50.0
SPEED_MM_S = 50.0
F_SURFACE_N = 400.0
F_FINAL_N = 900.0
RISE_MM = 3.0
RADIAL_SHARE = 0.30
FRICTION_SHARE = 0.12
ANISOTROPY = 0.03
NOISE_N = 4.0
SEED = 20220531


def _cone_module():
    spec = importlib.util.spec_from_file_location("generate_cone_spiral", HERE / "generate_cone_spiral.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def axial_force(depth_mm: np.ndarray, depth_max_mm: float) -> np.ndarray:
    """Axial forming force (N) at a depth (mm): 400 N at 0, 900 N at ``depth_max_mm``."""
    rise = (1.0 - np.exp(-depth_mm / RISE_MM)) / (1.0 - np.exp(-depth_max_mm / RISE_MM))
    return F_SURFACE_N + (F_FINAL_N - F_SURFACE_N) * rise


def run_samples() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The logged run: (t (M,) s, TCP position (M, 3) mm and orientation (M, 3, 3) in BASE,
    unit tangent (M, 3), depth (M,) mm) at 50 Hz and 50 mm/s along the spiral."""
    from postproc.kinematics import pose_from_xyzabc

    cone = _cone_module()
    pts = cone.spiral()  # (N, 6) X, Y, Z, A, B, C in BASE (Z down into the part)
    p = pts[:, :3]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    duration = s[-1] / SPEED_MM_S
    t = np.arange(int(np.floor(duration * RATE_HZ + 1e-9)) + 1) / RATE_HZ
    sq = np.minimum(t * SPEED_MM_S, s[-1])
    pos = np.stack([np.interp(sq, s, p[:, i]) for i in range(3)], axis=1)
    seg = np.clip(np.searchsorted(s, sq, side="right") - 1, 0, len(s) - 2)
    tangent = p[seg + 1] - p[seg]
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    abc = np.stack([np.interp(sq, s, pts[:, i]) for i in range(3, 6)], axis=1)
    R = pose_from_xyzabc(np.c_[pos, abc])[:, :3, :3]
    return t, pos, R, tangent, pos[:, 2].copy()


def forces() -> tuple[np.ndarray, np.ndarray]:
    """(t (M,) s, force (M, 3) N in the tool frame)."""
    cone = _cone_module()
    t, pos, R, tangent, depth = run_samples()
    radial = np.c_[pos[:, 0], pos[:, 1], np.zeros(len(t))]
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    theta = np.arctan2(-pos[:, 1], pos[:, 0])
    f_ax = axial_force(depth, cone.DEPTH_MM) * (1.0 + ANISOTROPY * np.cos(2.0 * theta))
    tool_x = R[:, :, 0]  # the punch axis in BASE, pointing into the part
    f_base = f_ax[:, None] * (tool_x + RADIAL_SHARE * radial + FRICTION_SHARE * tangent)
    f_tool = np.einsum("mji,mj->mi", R, f_base)  # Rᵀ · f
    rng = np.random.default_rng(SEED)
    f_tool += rng.normal(0.0, NOISE_N, f_tool.shape)
    return t, f_tool


def write(path: Path) -> None:
    t, f = forces()
    rows = ["Time,Fx,Fy,Fz"] + [f"{ti:.2f},{a:.3f},{b:.3f},{c:.3f}" for ti, (a, b, c) in zip(t, f)]
    path.write_text("\n".join(rows) + "\n", encoding="ascii")


if __name__ == "__main__":
    write(HERE / "cone_spiral_forces.csv")
