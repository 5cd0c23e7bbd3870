"""Cartesian error maps (seed 003 §2.4): measured position errors on commanded points.

A map holds, for commanded TCP positions c (mm, robot base), the error d(c) = attained − c,
measured at one tool orientation (and one configuration). Between the samples it is
interpolated:

* a regular grid with :class:`scipy.interpolate.RegularGridInterpolator`: ``"linear"``
  (evaluated as RGI's ``"slinear"``, the same trilinear interpolant by the compiled
  B-spline path) or ``"cubic"`` (tricubic spline, at least 4 samples per axis);
* scattered samples with :class:`scipy.interpolate.RBFInterpolator` (``"rbf"``, thin-plate
  spline by default).

Compensation needs the inverse: the commanded point c whose predicted attained point
c + d(c) is the target t. The fixed point c ← t − d(c) converges at the rate of the error
gradient (≈ 1e-3); it stops at ‖c + d(c) − t‖ < 1e-4 mm.

Volume: the grid's box, or the convex hull of scattered samples. A target outside is
refused unless ``extrapolate="nearest"``: the grid value at the nearest point of the box
(the target clamped), or the nearest sample of a scattered map. A cubic is never
evaluated outside its grid (30 mm outside a tricubic fit can be off by more than 10 mm).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import RBFInterpolator, RegularGridInterpolator
from scipy.spatial import Delaunay, cKDTree

from postproc.errors import InputError

#: Convergence of the inverse (mm).
INVERSE_TOL_MM = 1e-4
#: Default largest angle (deg) between a pose's tool orientation and the map's.
MAX_ANGLE_DEG = 10.0
#: Tolerance (mm) of the volume test: a target this close outside the box counts as inside.
VOLUME_TOL_MM = 1e-6

METHODS = ("linear", "cubic", "rbf")
EXTRAPOLATE = (None, "nearest")


@dataclass
class ErrorMap:
    """An interpolated error map. Grid maps: ``axes`` (3 increasing arrays) and ``values``
    (nx, ny, nz, 3); scattered maps: ``points`` (M, 3) and ``errors`` (M, 3). ``abc_deg`` the
    tool orientation (KUKA A, B, C) it was measured at, ``status`` the KUKA S (bits 0..2)
    or None, ``max_angle_deg`` the orientation tolerance."""

    method: str
    abc_deg: NDArray[np.float64]
    axes: list[NDArray[np.float64]] | None = None
    values: NDArray[np.float64] | None = None
    points: NDArray[np.float64] | None = None
    errors: NDArray[np.float64] | None = None
    status: int | None = None
    max_angle_deg: float = MAX_ANGLE_DEG
    kernel: str = "thin_plate_spline"
    smoothing: float = 0.0
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    # -- construction checks -----------------------------------------------------
    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"error map method must be one of {', '.join(METHODS)}, got {self.method!r}")
        self.abc_deg = np.asarray(self.abc_deg, dtype=np.float64).reshape(3)
        if self.method in ("linear", "cubic"):
            if self.axes is None or self.values is None:
                raise InputError("a grid map needs axes and values")
            self.axes = [np.asarray(a, dtype=np.float64) for a in self.axes]
            self.values = np.asarray(self.values, dtype=np.float64)
            shape = tuple(len(a) for a in self.axes)
            if self.values.shape != shape + (3,):
                raise InputError(f"grid values must have shape {shape + (3,)}, got {self.values.shape}")
            for i, a in enumerate(self.axes):
                if len(a) < 2 or np.any(np.diff(a) <= 0):
                    raise InputError(f"grid axis {'xyz'[i]} must have at least 2 increasing values")
                if self.method == "cubic" and len(a) < 4:
                    raise InputError(f"a cubic map needs at least 4 samples per axis; axis {'xyz'[i]} has {len(a)}")
        else:
            if self.points is None or self.errors is None:
                raise InputError("a scattered map needs points and errors")
            self.points = np.asarray(self.points, dtype=np.float64)
            self.errors = np.asarray(self.errors, dtype=np.float64)
            if self.points.ndim != 2 or self.points.shape[1] != 3 or self.errors.shape != self.points.shape:
                raise InputError("scattered map points and errors must be (M, 3)")
            if len(self.points) < 5:
                raise InputError("a scattered map needs at least 5 points")

    @property
    def is_grid(self) -> bool:
        return self.method in ("linear", "cubic")

    @property
    def bounds(self) -> NDArray[np.float64]:
        """(3, 2) box [min, max] per axis: the grid, or the samples' bounding box."""
        if self.is_grid:
            return np.array([[a[0], a[-1]] for a in self.axes])
        return np.stack([self.points.min(axis=0), self.points.max(axis=0)], axis=1)

    # -- evaluation --------------------------------------------------------------
    def _rgi(self) -> RegularGridInterpolator:
        f = self._cache.get("rgi")
        if f is None:
            meth = "slinear" if self.method == "linear" else "cubic"
            f = RegularGridInterpolator(tuple(self.axes), self.values, method=meth, bounds_error=False, fill_value=None)
            self._cache["rgi"] = f
        return f

    def _rbf(self) -> RBFInterpolator:
        f = self._cache.get("rbf")
        if f is None:
            f = RBFInterpolator(self.points, self.errors, kernel=self.kernel, smoothing=self.smoothing)
            self._cache["rbf"] = f
        return f

    def _hull(self) -> Delaunay:
        h = self._cache.get("hull")
        if h is None:
            h = Delaunay(self.points)
            self._cache["hull"] = h
        return h

    def inside(self, p: ArrayLike) -> NDArray[np.bool_]:
        """True where the points (N, 3) lie in the measured volume."""
        p = np.atleast_2d(np.asarray(p, dtype=np.float64))
        if self.is_grid:
            b = self.bounds
            return np.all((p >= b[:, 0] - VOLUME_TOL_MM) & (p <= b[:, 1] + VOLUME_TOL_MM), axis=1)
        return self._hull().find_simplex(p) >= 0

    def error_at(self, c: ArrayLike, *, extrapolate: str | None = None) -> NDArray[np.float64]:
        """Predicted error d(c) (N, 3) mm. Outside the volume: the nearest value when
        ``extrapolate="nearest"``, else NaN. Grid maps are never evaluated outside the grid."""
        if extrapolate not in EXTRAPOLATE:
            raise InputError(f"extrapolate must be None or 'nearest', got {extrapolate!r}")
        c = np.atleast_2d(np.asarray(c, dtype=np.float64))
        d = self._nearest(c)
        if extrapolate is None:
            d[~self.inside(c)] = np.nan
        return d

    def _nearest(self, c: NDArray[np.float64]) -> NDArray[np.float64]:
        """d(c) with the nearest value outside the volume: the grid at c clamped into the box,
        or the nearest sample of a scattered map."""
        if self.is_grid:
            b = self.bounds
            return self._rgi()(np.clip(c, b[:, 0], b[:, 1]))
        d = self._rbf()(c)
        out = ~self.inside(c)
        if out.any():
            _, j = self._tree().query(c[out])
            d[out] = self.errors[j]
        return d

    def _tree(self) -> cKDTree:
        t = self._cache.get("tree")
        if t is None:
            t = cKDTree(self.points)
            self._cache["tree"] = t
        return t

    def inverse(self, target: ArrayLike, *, tol_mm: float = INVERSE_TOL_MM, max_iter: int = 20):
        """Commanded points c (N, 3) with c + d(c) = target, by the fixed point c ← t − d(c).

        Returns (c, converged (N,), inside (N,), residual (N,) mm). Targets outside the
        volume are solved with the nearest values and flagged ``inside = False``: the caller
        refuses them unless it was asked to extrapolate. While iterating, d is taken at c
        clamped into the volume, so that a commanded point just outside the box (near the
        boundary, by the size of the error) uses the boundary value.
        """
        t = np.atleast_2d(np.asarray(target, dtype=np.float64))
        ins = self.inside(t)
        c = t - self._nearest(t)
        res = np.empty(len(t))
        idx = None  # points still iterating (None: all, and then ca is c itself)
        ca, ta = c, t
        for it in range(max_iter + 1):
            r = ca + self._nearest(ca) - ta
            nr = np.sqrt(r[:, 0] ** 2 + r[:, 1] ** 2 + r[:, 2] ** 2)
            done = nr < tol_mm
            if idx is None:
                res[:] = nr
            else:
                res[idx] = nr
            if it == max_iter or done.all():
                break
            if not done.any():
                ca -= r  # c ← t − d(c), in place (ca is c or its active part)
                if idx is not None:
                    c[idx] = ca
                continue
            keep = ~done
            ca = ca[keep] - r[keep]
            idx = np.flatnonzero(keep) if idx is None else idx[keep]
            ta = ta[keep]
            c[idx] = ca
        return c, res < tol_mm, ins, res


def is_regular_grid(points: NDArray[np.float64], decimals: int = 6):
    """Axes and the index of every point if ``points`` (N, 3) fill a full regular grid, else None."""
    pr = np.round(points, decimals)
    axes, inv = [], []
    for i in range(3):
        u, k = np.unique(pr[:, i], return_inverse=True)
        axes.append(u)
        inv.append(k)
    shape = tuple(len(a) for a in axes)
    if int(np.prod(shape)) != len(points):
        return None
    flat = np.ravel_multi_index(tuple(inv), shape)
    if len(np.unique(flat)) != len(points):
        return None
    return axes, flat, shape


def fit_errormap(commanded: ArrayLike, errors: ArrayLike, abc_deg: ArrayLike, *, method: str = "auto",
                 status: int | None = None, max_angle_deg: float = MAX_ANGLE_DEG,
                 kernel: str = "thin_plate_spline", smoothing: float = 0.0) -> ErrorMap:
    """Build a map from samples: ``commanded`` (N, 3) mm, ``errors`` (N, 3) mm = attained − commanded.

    ``method``: ``"auto"`` (``"linear"`` on a full regular grid, else ``"rbf"``), ``"linear"``,
    ``"cubic"`` (regular grids only) or ``"rbf"``.
    """
    c = np.asarray(commanded, dtype=np.float64)
    e = np.asarray(errors, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 3 or e.shape != c.shape:
        raise InputError(f"error map samples must be (N, 3), got {c.shape} and {e.shape}")
    if method not in ("auto", *METHODS):
        raise InputError(f"--method must be auto, linear, cubic or rbf, got {method!r}")
    grid = is_regular_grid(c)
    if method == "auto":
        method = "linear" if grid is not None else "rbf"
    if method in ("linear", "cubic"):
        if grid is None:
            raise InputError(f"method {method!r} needs the samples on a full regular grid (use rbf for scattered points)")
        axes, flat, shape = grid
        vals = np.empty((int(np.prod(shape)), 3))
        vals[flat] = e
        return ErrorMap(method, abc_deg, axes=axes, values=vals.reshape(shape + (3,)), status=status,
                        max_angle_deg=max_angle_deg)
    return ErrorMap("rbf", abc_deg, points=c, errors=e, status=status, max_angle_deg=max_angle_deg,
                    kernel=kernel, smoothing=smoothing)
