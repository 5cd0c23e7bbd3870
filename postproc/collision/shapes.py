"""Shapes of links, tools and cell bodies: primitives and meshes, their fcl geometry, and the
cheap bounds that let the check skip pairs far apart before fcl is asked.

A :class:`Shape` lives in its own frame (mm):

- ``box``: ``dims = (x, y, z)`` edge lengths, centred on the frame origin;
- ``cylinder``: ``dims = (radius, length)``, axis along the frame's Z, centred;
- ``capsule``: ``dims = (radius, length)``, the segment between the sphere centres along Z, centred;
- ``sphere``: ``dims = (radius,)``;
- ``plane``: the half-space ``z <= 0`` of the frame; fcl gets a box of
  ``2·PLANE_HALF_MM`` × ``2·PLANE_HALF_MM`` × ``PLANE_DEPTH_MM`` under the XY plane (python-fcl's
  ``Halfspace`` crashes in distance queries);
- ``mesh``: ``vertices`` (V, 3) mm and ``faces`` (F, 3), an fcl ``BVHModel`` (triangle soup; a
  mesh need not be closed, and an object inside a closed mesh does not touch it).

Bounds (never larger than the true distance, so a pair whose bound exceeds what is asked for
needs no exact query): a moving shape (link, tool) is enclosed in a capsule (a segment and a
radius), a fixed one (cell body) in an oriented box or a capsule. The distance between two
segments, and the distance from a segment to a box, are computed for all samples at once.
Exact distances and contacts come from python-fcl only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

SHAPES = ("box", "cylinder", "capsule", "sphere", "plane", "mesh")
#: Half side (mm) of the box that stands for a plane.
PLANE_HALF_MM = 20000.0
#: Depth (mm) of the box that stands for a plane, below the plane.
PLANE_DEPTH_MM = 10000.0
#: Safety subtracted from every bound (mm): rounding never turns a bound into an overestimate.
BOUND_EPS_MM = 1e-6


class MeshError(ValueError):
    """A mesh file that cannot be used (missing, unreadable, no triangles)."""


@dataclass(frozen=True, eq=False)
class Shape:
    """A primitive or a mesh in its own frame (see the module docstring for ``dims``)."""

    kind: str
    dims: tuple[float, ...] = ()
    vertices: NDArray[np.float64] | None = None
    faces: NDArray[np.int64] | None = None
    source: str = ""
    _fcl: list = field(default_factory=list, repr=False, compare=False)

    @property
    def is_mesh(self) -> bool:
        return self.kind == "mesh"

    def describe(self) -> str:
        if self.kind == "mesh":
            return f"mesh {self.source} ({len(self.faces)} triangles)"
        if self.kind == "plane":
            return "plane"
        return f"{self.kind} " + " × ".join(f"{d:g}" for d in self.dims) + " mm"

    # -- fcl ------------------------------------------------------------------
    def fcl_geometry(self):
        """The fcl geometry (built once per shape)."""
        if not self._fcl:
            self._fcl.append(_make_fcl(self))
        return self._fcl[0]

    def fcl_offset(self) -> NDArray[np.float64]:
        """``geometry2shape`` (4, 4): where the fcl geometry sits in the shape frame."""
        T = np.eye(4)
        if self.kind == "plane":
            T[2, 3] = -PLANE_DEPTH_MM / 2.0
        return T

    # -- bounds -----------------------------------------------------------------
    def capsule_bound(self) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
        """A capsule (a, b, r) in the shape frame that contains the shape."""
        k, d = self.kind, self.dims
        if k == "sphere":
            return np.zeros(3), np.zeros(3), d[0]
        if k in ("cylinder", "capsule"):
            h = d[1] / 2.0
            return np.array([0.0, 0.0, -h]), np.array([0.0, 0.0, h]), d[0]
        if k == "box":
            half = np.asarray(d) / 2.0
            i = int(np.argmax(half))
            a = np.zeros(3)
            a[i] = half[i]
            others = np.delete(half, i)
            return -a, a, float(np.hypot(*others))
        if k == "mesh":
            return _mesh_capsule(self.vertices)
        raise ValueError(f"no capsule bound for a {k}")

    def box_bound(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """An oriented box (centre (3,), axes (3, 3) as columns, half extents (3,)) in the shape frame."""
        k, d = self.kind, self.dims
        eye = np.eye(3)
        if k == "box":
            return np.zeros(3), eye, np.asarray(d) / 2.0
        if k == "cylinder":
            return np.zeros(3), eye, np.array([d[0], d[0], d[1] / 2.0])
        if k == "capsule":
            return np.zeros(3), eye, np.array([d[0], d[0], d[1] / 2.0 + d[0]])
        if k == "sphere":
            return np.zeros(3), eye, np.full(3, d[0])
        if k == "plane":
            return np.array([0.0, 0.0, -PLANE_DEPTH_MM / 2.0]), eye, np.array([PLANE_HALF_MM, PLANE_HALF_MM, PLANE_DEPTH_MM / 2.0])
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        return (lo + hi) / 2.0, eye, (hi - lo) / 2.0

    def extent(self) -> float:
        """The largest distance of a point of the shape from its frame origin (mm)."""
        if self.kind == "mesh":
            return float(np.linalg.norm(self.vertices, axis=1).max())
        if self.kind == "plane":
            return math.inf
        a, b, r = self.capsule_bound()
        return float(max(np.linalg.norm(a), np.linalg.norm(b)) + r)


def _make_fcl(shape: Shape):
    import fcl

    k, d = shape.kind, shape.dims
    if k == "box":
        return fcl.Box(*d)
    if k == "cylinder":
        return fcl.Cylinder(d[0], d[1])
    if k == "capsule":
        return fcl.Capsule(d[0], d[1])
    if k == "sphere":
        return fcl.Sphere(d[0])
    if k == "plane":
        return fcl.Box(2.0 * PLANE_HALF_MM, 2.0 * PLANE_HALF_MM, PLANE_DEPTH_MM)
    m = fcl.BVHModel()
    m.beginModel(len(shape.vertices), len(shape.faces))
    m.addSubModel(np.ascontiguousarray(shape.vertices), np.ascontiguousarray(shape.faces, dtype=np.int32))
    m.endModel()
    return m


def primitive(kind: str, dims: tuple[float, ...]) -> Shape:
    """A primitive :class:`Shape`; ``dims`` as in the module docstring (positive numbers)."""
    if kind not in SHAPES or kind == "mesh":
        raise ValueError(f"unknown primitive {kind!r}")
    need = {"box": 3, "cylinder": 2, "capsule": 2, "sphere": 1, "plane": 0}[kind]
    dims = tuple(float(x) for x in dims)
    if len(dims) != need or not all(math.isfinite(x) and x > 0 for x in dims):
        raise ValueError(f"a {kind} needs {need} positive dimensions, got {dims}")
    return Shape(kind, dims)


def mesh_from_arrays(vertices, faces, source: str = "mesh") -> Shape:
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise MeshError(f"{source}: no triangles")
    if not np.isfinite(v).all() or f.min() < 0 or f.max() >= len(v):
        raise MeshError(f"{source}: invalid vertices or faces")
    v.setflags(write=False)
    f.setflags(write=False)
    return Shape("mesh", (), v, f, source)


def load_mesh(path: Path, scale: float = 1.0) -> Shape:
    """A mesh :class:`Shape` from an STL/OBJ/PLY/OFF file via trimesh, vertices × ``scale`` (to mm)."""
    path = Path(path)
    if not path.is_file():
        raise MeshError(f"{path}: mesh file not found")
    try:
        import trimesh
    except ImportError:  # pragma: no cover - depends on the environment
        raise MeshError(f"{path}: meshes need the trimesh package (pip install trimesh)") from None
    try:
        m = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # noqa: BLE001 - trimesh raises many kinds for bad files
        raise MeshError(f"{path}: cannot read the mesh: {exc}") from None
    v = getattr(m, "vertices", None)
    f = getattr(m, "faces", None)
    if v is None or f is None or len(f) == 0:
        raise MeshError(f"{path}: the file holds no triangles")
    return mesh_from_arrays(np.asarray(v, dtype=np.float64) * scale, f, str(path))


def _mesh_capsule(v: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """A capsule containing all vertices: axis along the longest side of their bounding box."""
    lo, hi = v.min(axis=0), v.max(axis=0)
    c = (lo + hi) / 2.0
    i = int(np.argmax(hi - lo))
    u = np.zeros(3)
    u[i] = 1.0
    d = v - c
    t = d[:, i]
    rho2 = np.einsum("ij,ij->i", d, d) - t * t
    r = float(np.sqrt(max(rho2.max(), 0.0))) * (1.0 + 1e-12) + 1e-9
    reach = np.sqrt(np.maximum(r * r - rho2, 0.0))
    t0 = float((t + reach).min())  # every vertex is within r of the segment [t0, t1]
    t1 = float((t - reach).max())
    if t0 > t1:
        t0 = t1 = (t0 + t1) / 2.0
        r = float(np.sqrt((rho2 + (t - t0) ** 2).max())) * (1.0 + 1e-12) + 1e-9
    return c + t0 * u, c + t1 * u, r


# ---------------------------------------------------------------------------
# vectorized distances for the bounds


def segment_distance(A, B, C, D) -> NDArray[np.float64]:
    """Distances (...) between segments AB and CD (arrays (..., 3), broadcast)."""
    d1 = B - A
    d2 = D - C
    r = A - C
    a = np.einsum("...i,...i->...", d1, d1)
    e = np.einsum("...i,...i->...", d2, d2)
    f = np.einsum("...i,...i->...", d2, r)
    c = np.einsum("...i,...i->...", d1, r)
    b = np.einsum("...i,...i->...", d1, d2)
    a, e, f, c, b = np.broadcast_arrays(a, e, f, c, b)
    tiny = 1e-12
    denom = a * e - b * b
    a_safe = np.where(a <= tiny, 1.0, a)
    e_safe = np.where(e <= tiny, 1.0, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        # Ericson, Real-Time Collision Detection 5.1.9, for all pairs at once
        s = np.where(denom > tiny * np.maximum(a * e, tiny), np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        s = np.where(e <= tiny, np.clip(-c / a_safe, 0.0, 1.0), s)
        s = np.where(a <= tiny, 0.0, s)
        t = np.where(e <= tiny, 0.0, (b * s + f) / e_safe)
        t_c = np.clip(t, 0.0, 1.0)
        s = np.where((t != t_c) & (a > tiny), np.clip((b * t_c - c) / a_safe, 0.0, 1.0), s)
        t = t_c
    p = A + s[..., None] * d1
    q = C + t[..., None] * d2
    return np.linalg.norm(p - q, axis=-1)


def segment_box_bound(A, B, centre, axes, half) -> NDArray[np.float64]:
    """A lower bound (...) of the distance from segment AB (..., 3) to an oriented box.

    Per box axis the gap between the segment's projection interval and the box's; the
    Euclidean norm of the three gaps never exceeds the true distance (each point of the
    segment has per-axis gaps at least these)."""
    a = (A - centre) @ axes
    b = (B - centre) @ axes
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    gap = np.maximum(np.maximum(lo - half, -half - hi), 0.0)
    return np.sqrt(np.einsum("...i,...i->...", gap, gap))
