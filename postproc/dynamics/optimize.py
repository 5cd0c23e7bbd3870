"""``--optimize``: the placement (x, y, rotation about z) that minimises the process torques.

Objective over the force samples, with per-joint weights w (default 1 for A1–A3, 0 else):

- ``max``: max_j w_j · peak_j, peak_j = max_t |τ_j(t)| (the peak torque of A1–A3);
- ``sum``: Σ_j w_j · peak_j (a weighted sum).

Constraints: every point reachable and inside the joint limits with the check margin, no
flip, no singularity warning (wrist, shoulder, elbow thresholds of the check), every force
sample solved. A placement that breaks one gets a penalty far above any torque (1e9 plus
the share of points in trouble, so the search is pulled towards the valid region).

Search: ``scipy.optimize.differential_evolution`` over the bounds, seeded (deterministic),
the given placement in the initial population when it lies inside the bounds; the best
*valid* evaluation is kept, and the given placement wins ties, so the result is never worse
than the given placement when that one is valid and inside the bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from postproc.check import CheckSettings
from postproc.dynamics.placement import (
    DEFAULT_CHECK,
    Placement,
    PlacementResult,
    evaluate_placement,
    workpiece_origin,
)
from postproc.errors import InputError

OBJECTIVES = ("max", "sum")
PENALTY = 1e9
_KEYS = ("x", "y", "rz")


@dataclass(frozen=True)
class Bounds:
    """Search bounds relative to the given placement: ``x``, ``y`` (mm) and ``rz`` (deg) as
    (low, high); a fixed value has low == high."""

    x: tuple[float, float] = (0.0, 0.0)
    y: tuple[float, float] = (0.0, 0.0)
    rz: tuple[float, float] = (0.0, 0.0)

    def as_list(self) -> list[tuple[float, float]]:
        return [self.x, self.y, self.rz]

    def contains(self, v) -> bool:
        return all(lo - 1e-12 <= x <= hi + 1e-12 for x, (lo, hi) in zip(v, self.as_list()))


def parse_bounds(text: str) -> Bounds:
    """``"x=LO:HI,y=LO:HI,rz=LO:HI"`` (mm, deg; keys in any order, a missing key stays 0,
    ``x=V`` fixes a value)."""
    vals: dict[str, tuple[float, float]] = {}
    for item in str(text).split(","):
        if not item.strip():
            continue
        key, sep, rng = item.partition("=")
        key = key.strip().lower()
        if not sep or key not in _KEYS:
            raise InputError(f"--optimize: {item.strip()!r}: expected x=LO:HI, y=LO:HI or rz=LO:HI (mm, deg)")
        if key in vals:
            raise InputError(f"--optimize: {key} given twice")
        parts = rng.split(":")
        try:
            nums = [float(p) for p in parts]
        except ValueError:
            raise InputError(f"--optimize: {item.strip()!r}: bounds must be numbers LO:HI") from None
        if len(nums) == 1:
            nums = nums * 2
        if len(nums) != 2 or not all(math.isfinite(v) for v in nums) or nums[0] > nums[1]:
            raise InputError(f"--optimize: {item.strip()!r}: needs LO:HI with LO <= HI")
        vals[key] = (nums[0], nums[1])
    if not vals:
        raise InputError(f"--optimize: no bounds in {text!r} (x=LO:HI,y=LO:HI,rz=LO:HI)")
    return Bounds(**vals)


def parse_weights(text: str | None, n: int) -> np.ndarray:
    """``"w1,…,wn"`` → (n,) non-negative weights; None → 1 for the first three axes, 0 else."""
    if text is None:
        w = np.zeros(n)
        w[: min(3, n)] = 1.0
        return w
    try:
        w = np.array([float(p) for p in str(text).split(",")])
    except ValueError:
        raise InputError(f"--weights needs {n} numbers, got {text!r}") from None
    if w.shape != (n,) or not np.isfinite(w).all() or (w < 0).any() or not (w > 0).any():
        raise InputError(f"--weights needs {n} non-negative numbers, not all 0, got {text!r}")
    return w


def objective(result: PlacementResult, weights: np.ndarray, kind: str = "max") -> float:
    """The objective of a valid placement (N·m); +inf for an invalid one."""
    if not result.valid or result.singular:
        return math.inf
    peak = result.stats["peak"]
    return float(np.max(weights * peak)) if kind == "max" else float(np.sum(weights * peak))


@dataclass(frozen=True, eq=False)
class OptimizeResult:
    """``best`` and ``given`` placements evaluated; their objective values (N·m);
    ``evaluations`` counted; ``improved``: best is another placement, strictly better."""

    best: PlacementResult
    given: PlacementResult
    best_value: float
    given_value: float
    evaluations: int
    bounds: Bounds
    weights: np.ndarray
    kind: str
    message: str

    @property
    def improved(self) -> bool:
        return self.best_value < self.given_value and not self.best.placement.is_identity


def optimize_placement(robot, toolpath, configuration, series, bounds: Bounds, settings: CheckSettings = DEFAULT_CHECK,
                       weights: np.ndarray | None = None, kind: str = "max", maxiter: int = 20, popsize: int = 6,
                       seed: int = 0, given: PlacementResult | None = None) -> OptimizeResult:
    """Search the placement within ``bounds``; see the module docstring."""
    from scipy.optimize import differential_evolution

    if kind not in OBJECTIVES:
        raise InputError(f"--objective must be one of {', '.join(OBJECTIVES)}, got {kind!r}")
    if maxiter < 1 or popsize < 1:
        raise InputError("--maxiter must be at least 1")
    w = parse_weights(None, robot.n_axes) if weights is None else np.asarray(weights, dtype=np.float64)
    o = workpiece_origin(toolpath)
    n_points = max(len(toolpath), 1)
    cache: dict[tuple[float, float, float], tuple[float, PlacementResult]] = {}

    def run(v) -> tuple[float, PlacementResult]:
        key = tuple(round(float(x), 9) + 0.0 for x in v)
        if key not in cache:
            pl = Placement(key[0], key[1], 0.0, key[2])
            res = evaluate_placement(robot, toolpath, configuration, series, pl, settings, o)
            val = objective(res, w, kind)
            if not math.isfinite(val):
                bad = res.check.flags != 0 if res.check is not None else np.ones(n_points, bool)
                val = PENALTY * (1.0 + float(np.count_nonzero(bad)) / n_points)
            cache[key] = (val, res)
        return cache[key]

    if given is None:
        given = evaluate_placement(robot, toolpath, configuration, series, Placement(), settings, o)
    given_value = objective(given, w, kind)
    if given.valid and not given.singular:
        cache[(0.0, 0.0, 0.0)] = (given_value, given)
    lims = bounds.as_list()
    free = [i for i, (lo, hi) in enumerate(lims) if hi > lo]
    x0 = np.array([min(max(0.0, lo), hi) for lo, hi in lims])
    if free:
        def f(z):
            v = x0.copy()
            v[free] = z
            return run(v)[0]

        de = differential_evolution(
            f, [lims[i] for i in free], seed=seed, maxiter=maxiter, popsize=popsize, tol=1e-6, atol=0.0,
            polish=False, init="sobol" if popsize * len(free) >= 4 else "latinhypercube",
            x0=x0[free], updating="immediate", workers=1,
        )
        message = str(de.message)
    else:
        run(x0)
        message = "every bound is fixed: one placement evaluated"
    valid = [(val, key, res) for key, (val, res) in cache.items() if val < PENALTY and bounds.contains(key)]
    if valid:
        # the given placement wins ties; then the nearest to it, for a stable answer
        val, _, res = min(valid, key=lambda t: (t[0], 0 if t[2].placement.is_identity else 1, float(np.hypot(t[1][0], t[1][1])), abs(t[1][2]), t[1]))
        best = res
        best_value = val
    else:
        best, best_value = given, given_value
        message += "; no valid placement found inside the bounds"
    if given_value <= best_value:
        best, best_value = given, given_value
    return OptimizeResult(best, given, best_value, given_value, len(cache), bounds, w, kind, message)
