"""The placement study: the same toolpath with the workpiece moved in the robot's cell.

A placement (dx, dy, dz mm; rz deg) moves the workpiece rigidly in the robot base frame:
a rotation by rz about the vertical axis through the workpiece origin (the BASE origin of
the first Cartesian point), then the shift (dx, dy, dz)::

    P = Trans(o + d) · Rz(rz) · Trans(−o)

Every Cartesian point moves with it (``flange2robot' = P · flange2robot``, every BASE frame
``base2robot' = P · base2robot``: the program frames override ``--base``, so the BASE
itself is what moves); joint targets (PTP to E6AXIS, the home position) stay. Each placement
is configured and checked again (reach, limits, flips, singularities), like the paper's
three positions at X = 2432.5 mm and ±625 mm (seed 001, tables 1–4).

The force samples keep their place on the path: a sample of a CP motion is at the same
TCP pose in the workpiece, solved by IK in the placement's configuration (the branch
whose joints are nearest to the placement's own joints at that point of the motion); a
sample of a PTP motion keeps its fraction of the joint-space move between the placement's
joints. The process forces move with the workpiece (they belong to the process, whatever
frame they were logged in): ``w' = R_P · w``. The timing of the given placement is kept: at
the programmed $VEL.CP the time along the path changes only where the joints limit the speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from postproc.cell import Frame
from postproc.check import CheckResult, CheckSettings, check
from postproc.configure import Configuration, ConfigureSettings, Problem, configure
from postproc.dynamics.series import (
    TorqueSeries,
    base_transforms,
    tcp_jacobians,
    tool_transforms,
)
from postproc.dynamics.wrench import joint_torques, rotate_wrench, torque_stats
from postproc.errors import InputError
from postproc.kinematics.frames import rot_z, xyzabc_from_pose
from postproc.toolpath import FLAG_ELBOW, FLAG_SHOULDER, FLAG_WRIST, Toolpath

TWO_PI = 2.0 * math.pi
SINGULAR_FLAGS = FLAG_WRIST | FLAG_SHOULDER | FLAG_ELBOW
DEFAULT_CHECK = CheckSettings()


@dataclass(frozen=True)
class Placement:
    """A rigid move of the workpiece in the robot base frame: shift (mm), rotation about the
    vertical through the workpiece origin (deg)."""

    dx: float = 0.0
    dy: float = 0.0
    dz: float = 0.0
    rz_deg: float = 0.0

    @property
    def is_identity(self) -> bool:
        return self.dx == 0.0 and self.dy == 0.0 and self.dz == 0.0 and self.rz_deg == 0.0

    @property
    def label(self) -> str:
        def part(name, v, unit=""):
            return f"{name}{v:+g}{unit}" if v != 0.0 else ""

        s = " ".join(p for p in (part("X", self.dx), part("Y", self.dy), part("Z", self.dz), part("RZ", self.rz_deg, "deg")) if p)
        return s or "given"

    def transform(self, origin_mm: np.ndarray) -> np.ndarray:
        """(4, 4) P in the robot base frame for a workpiece origin ``origin_mm`` (3,)."""
        o = np.asarray(origin_mm, dtype=np.float64)
        P = np.eye(4)
        R = rot_z(math.radians(self.rz_deg))
        P[:3, :3] = R
        P[:3, 3] = o + np.array([self.dx, self.dy, self.dz]) - R @ o
        return P


def parse_placements(text: str) -> list[Placement]:
    """``"dx,dy,dz[,rz];dx,dy,dz[,rz];…"`` (mm, deg) → placements, in the given order."""
    out = []
    for item in str(text).split(";"):
        if not item.strip():
            continue
        parts = [p.strip() for p in item.split(",")]
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            raise InputError(f"--placements: {item.strip()!r} is not dx,dy,dz[,rz] (mm, deg)") from None
        if not 3 <= len(vals) <= 4 or not all(math.isfinite(v) for v in vals):
            raise InputError(f"--placements: {item.strip()!r} needs 3 or 4 finite numbers dx,dy,dz[,rz] (mm, deg)")
        out.append(Placement(*vals))
    if not out:
        raise InputError(f"--placements: no placement in {text!r}")
    return out


def workpiece_origin(toolpath: Toolpath) -> np.ndarray:
    """(3,) mm: origin of the BASE of the first Cartesian point (the workpiece)."""
    cart = np.flatnonzero(~toolpath.is_joint)
    bases = base_transforms(toolpath)
    b = int(toolpath.base_id[cart[0]]) if cart.size else 0
    return bases[b][:3, 3].copy()


def shifted_toolpath(toolpath: Toolpath, P: np.ndarray) -> Toolpath:
    """The toolpath with every Cartesian point and every BASE moved by ``P`` (4, 4)."""
    cart = ~toolpath.is_joint
    F = toolpath.flange2robot.copy()
    F[cart] = P @ F[cart]
    bases = tuple(
        Frame(tuple(float(v) for v in xyzabc_from_pose(P @ T)), f"{b.source}, placement-shifted")
        for b, T in zip(toolpath.bases, base_transforms(toolpath))
    )
    return toolpath.with_(flange2robot=F, bases=bases)


def joints_at_samples(robot, toolpath: Toolpath, q_given: np.ndarray, q_points: np.ndarray, series: TorqueSeries,
                      P: np.ndarray, flip_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """Joints (K, n) of the force samples at placement ``P`` and whether each is valid (K,):
    ``q_given`` (N, n) the configured joints of the given placement, ``q_points`` (N, n) those
    of the placement; see the module docstring."""
    k = series.point
    prev = np.maximum(k - 1, 0)
    d = q_given[k] - q_given[prev]
    dd = np.einsum("ij,ij->i", d, d)
    u = np.where(dd > 1e-18, np.einsum("ij,ij->i", series.q - q_given[prev], d) / np.where(dd > 1e-18, dd, 1.0), 1.0)
    u = np.clip(u, 0.0, 1.0)
    ref = q_points[prev] + u[:, None] * (q_points[k] - q_points[prev])
    q = ref.copy()
    isj = toolpath.is_joint
    cart = series.cp & (k > 0) & ~isj[k] & ~isj[prev]
    ok = np.isfinite(ref).all(axis=1)
    cart &= ok
    if cart.any():
        T = P @ series.flange[cart]
        r = ref[cart]
        sol = robot.ik(T, q_hint=r)  # (K', b, n)
        sol = sol + TWO_PI * np.round((r[:, None, :] - sol) / TWO_PI)
        dist = np.abs(sol - r[:, None, :]).max(axis=2)
        dist = np.where(np.isfinite(dist), dist, np.inf)
        best = np.argmin(dist, axis=1)
        qs = sol[np.arange(len(best)), best]
        near = dist[np.arange(len(best)), best] <= flip_rad
        q[cart] = qs
        ok[cart] = near
    ok &= np.isfinite(q).all(axis=1)
    ok &= robot.within_limits(np.where(np.isfinite(q), q, 0.0))
    return q, ok


@dataclass(frozen=True, eq=False)
class PlacementResult:
    """One placement, checked and (when valid) with its torques.

    ``ok``: every point reachable, in the limits, no flip (no errors); ``singular``: a
    singularity warning somewhere; ``samples_ok``: every force sample solved in the limits.
    ``margins``: least ``wrist_deg``, ``shoulder_mm``, ``elbow_deg``, ``limit_deg`` over the
    Cartesian points (NaN when refused). ``tau`` (K, n) and ``stats`` (min, max, range, peak
    per joint, N·m) only when ``valid``; ``travel_deg`` (n,): joint travel over the motions the
    log covers; ``work_distance_mm``: mean horizontal distance of the TCP from the A1 axis over
    the force samples."""

    placement: Placement
    transform: np.ndarray
    base_origin: np.ndarray
    ok: bool
    singular: bool
    samples_ok: bool
    errors: tuple[Problem, ...]
    warnings: tuple[Problem, ...]
    margins: dict[str, float]
    q: np.ndarray | None
    tau: np.ndarray | None
    wrench: np.ndarray | None
    stats: dict[str, np.ndarray]
    travel_deg: np.ndarray
    work_distance_mm: float
    configuration: Configuration | None = field(default=None, repr=False)
    check: CheckResult | None = field(default=None, repr=False)

    @property
    def valid(self) -> bool:
        return self.ok and self.samples_ok

    @property
    def status(self) -> str:
        if not self.ok:
            return "refused"
        if not self.samples_ok:
            return "samples"
        return "singular" if self.singular else "ok"


def _nan_stats(n: int) -> dict[str, np.ndarray]:
    return torque_stats(np.zeros((0, n)))


def evaluate_placement(robot, toolpath: Toolpath, configuration: Configuration, series: TorqueSeries,
                       placement: Placement, settings: CheckSettings = DEFAULT_CHECK,
                       origin: np.ndarray | None = None) -> PlacementResult:
    """Configure and check the toolpath at ``placement``, then the torques of the force samples."""
    n = robot.n_axes
    o = workpiece_origin(toolpath) if origin is None else np.asarray(origin, dtype=np.float64)
    P = placement.transform(o)
    if placement.is_identity:
        tp, cfg = toolpath, configuration
    else:
        tp = shifted_toolpath(toolpath, P)
        cfg = configure(robot, tp, ConfigureSettings(settings.margin_deg, settings.flip_deg, settings.sample_mm, settings.sample_deg))
    chk = check(robot, tp, cfg, settings)
    errors = tuple(p for p in chk.problems if p.error)
    warnings = tuple(p for p in chk.problems if not p.error)
    cart = ~tp.is_joint
    singular = bool((chk.flags[cart] & SINGULAR_FLAGS).any())
    base_origin = (P @ np.r_[o, 1.0])[:3]
    w = series.alignment.window
    lo = max(w.first, 1)
    travel = np.full(n, np.nan)
    empty = (None, None, None)
    if errors:
        return PlacementResult(placement, P, base_origin, False, singular, False, errors, warnings,
                               {"wrist_deg": math.nan, "shoulder_mm": math.nan, "elbow_deg": math.nan, "limit_deg": math.nan},
                               *empty, _nan_stats(n), travel, math.nan, cfg, chk)

    def least(a):
        v = a[cart]
        v = v[np.isfinite(v)]
        return float(v.min()) if v.size else math.nan

    margins = {"wrist_deg": least(chk.wrist_deg), "shoulder_mm": least(chk.shoulder_mm),
               "elbow_deg": least(chk.elbow_deg), "limit_deg": least(chk.limit_margin_deg)}
    if w.last >= lo:
        travel = np.degrees(np.abs(np.diff(cfg.joints[lo - 1: w.last + 1], axis=0)).sum(axis=0))
    else:
        travel = np.zeros(n)
    if placement.is_identity:
        q, ok = series.q, np.ones(len(series), dtype=bool)
        wr = series.wrench
    else:
        q, ok = joints_at_samples(robot, toolpath, configuration.joints, cfg.joints, series, P,
                                  math.radians(settings.flip_deg))
        wr = rotate_wrench(P[:3, :3], series.wrench)
    tcp = P @ series.tcp
    dist = float(np.hypot(tcp[:, 0, 3], tcp[:, 1, 3]).mean())
    if not ok.all():
        return PlacementResult(placement, P, base_origin, True, singular, False, errors, warnings, margins,
                               *empty, _nan_stats(n), travel, dist, cfg, chk)
    tools = tool_transforms(toolpath)
    tool_id = toolpath.tool_id[series.point] if len(toolpath) else np.zeros(len(series), dtype=np.int64)
    tau = series.tau if placement.is_identity else joint_torques(tcp_jacobians(robot, q, tool_id, tools), wr)
    return PlacementResult(placement, P, base_origin, True, singular, True, errors, warnings, margins,
                           q, tau, wr, torque_stats(tau), travel, dist, cfg, chk)


def study(robot, toolpath: Toolpath, configuration: Configuration, series: TorqueSeries, placements: list[Placement],
          settings: CheckSettings = DEFAULT_CHECK) -> list[PlacementResult]:
    """:func:`evaluate_placement` for each placement, in order."""
    o = workpiece_origin(toolpath)
    return [evaluate_placement(robot, toolpath, configuration, series, p, settings, o) for p in placements]


@dataclass(frozen=True)
class Trend:
    """Whether a joint's torque range falls as the workpiece comes closer to the robot:
    ``verdict`` 'falls', 'rises', 'mixed' (not monotonic), 'flat' or 'n/a'; ``ranges`` and ``distances`` sorted by
    distance, nearest first."""

    joint: str
    verdict: str
    distances_mm: tuple[float, ...]
    ranges: tuple[float, ...]


def closer_trend(results: list[PlacementResult], joint_names, joints=(0, 1, 2)) -> list[Trend]:
    """Seed 001's finding, tested on our placements: for each of ``joints``, do the torque
    ranges fall monotonically as the work distance falls? Only valid placements count."""
    valid = [r for r in results if r.valid and math.isfinite(r.work_distance_mm)]
    valid.sort(key=lambda r: r.work_distance_mm)
    out = []
    for j in joints:
        d = tuple(r.work_distance_mm for r in valid)
        rng = tuple(float(r.stats["range"][j]) for r in valid)
        if len(valid) < 2 or max(d) - min(d) < 1.0:
            out.append(Trend(joint_names[j], "n/a", d, rng))
            continue
        steps = np.diff(rng)  # nearest first: falls-as-closer means ranges grow with distance
        if np.ptp(rng) <= 1e-9 * max(abs(v) for v in rng):
            verdict = "flat"
        elif (steps > 0).all():
            verdict = "falls"
        elif (steps < 0).all():
            verdict = "rises"
        else:
            verdict = "mixed"
        out.append(Trend(joint_names[j], verdict, d, rng))
    return out
