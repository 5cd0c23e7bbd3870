"""check_collisions: the robot's links and tool against the cell and against each other, at every
motion's target and along every motion.

Sampling (``step_mm``, default 5 mm): a motion into point i is cut into ``n`` equal steps with
``n = ceil(Σ_j |Δθ_j| · R_j / step_mm)``, where Δθ_j is the turn of chain joint j over the motion
and R_j the largest distance from joint j's axis origin to any point of the geometry it carries
(summed chain offsets plus the shape's extent). With joints moving linearly this bounds the path
of every point of every link and of the tool: **no point moves more than step_mm between two
samples**, so the distance between samples is at most step_mm / 2 below the smaller sampled
value for a link against the cell, and step_mm below it for two moving links.

PTP motions are interpolated in joint space. Continuous motions (LIN, CIRC, splines) are sampled
in Cartesian space by default (``interpolation="auto"``): the TCP on the straight line between
the two targets, the orientation turned about one axis (LIN with ``#VAR``), each sample solved by
inverse kinematics nearest to the joint interpolation; a motion whose solutions leave the reach or
jump falls back to joint interpolation. CIRC arcs are sampled as their chord: for an exact arc pass
its intermediate points as rows. ``interpolation="joint"`` samples every motion in joint space.

Queries: a cheap lower bound of every pair's distance at every sample (capsules around the moving
shapes, oriented boxes or capsules around the cell bodies, vectorized over all samples) decides
which pairs fcl is asked about; per motion and pair the exact minimum is found by evaluating the
samples in increasing order of their bound until the bound exceeds the best distance found (and,
for findings, the margin). Every reported distance is python-fcl's.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from postproc.collision.cellfile import CellGeometry, CellGeometryError
from postproc.collision.links import Piece, robot_links, segment_shape
from postproc.collision.shapes import BOUND_EPS_MM, segment_box_bound, segment_distance
from postproc.errors import InputError

TWO_PI = 2.0 * math.pi
#: Samples processed together (forward kinematics, bounds).
CHUNK_SAMPLES = 16384
#: Tool frames that differ by less than this (mm, and 1e-9 in rotation) are one tool.
_TOOL_ROUND = 9


@dataclass(frozen=True)
class Hit:
    """A collision or clearance violation: the worst sample of one motion line and one pair.

    ``bodies``: (robot link or tool, cell body or other link); ``distance_mm``: fcl's distance,
    negative (the penetration depth) or 0 for contact; ``point``: where it occurs, mm in the
    robot base (the middle of fcl's nearest points, or the deepest contact point);
    ``collision``: True for contact (distance <= 0), False when only inside the margin;
    ``index``: the motion (row of ``joints``) it belongs to."""

    line: int
    bodies: tuple[str, str]
    distance_mm: float
    point: tuple[float, float, float]
    collision: bool
    index: int

    def as_dict(self) -> dict:
        return {
            "line": self.line,
            "bodies": list(self.bodies),
            "distance_mm": round(self.distance_mm, 3),
            "point": [round(v, 3) for v in self.point],
            "collision": self.collision,
            "index": self.index,
        }


@dataclass(frozen=True, eq=False)
class CollisionResult:
    """``min_clearance_mm`` (N,): the smallest distance over each motion (its samples and its
    target) of every checked pair; NaN where the joints are NaN, +inf where no pair is checked.
    ``closest`` (N,): the pair giving it (None where none). ``hits``: findings sorted by line
    and distance. ``samples``: poses checked. ``pairs``: the body pairs checked.
    ``stats``: counts and seconds (bounds, fcl calls, stages)."""

    min_clearance_mm: NDArray[np.float64]
    hits: tuple[Hit, ...]
    samples: int
    margin_mm: float
    step_mm: float
    closest: tuple[tuple[str, str] | None, ...] = ()
    pairs: tuple[tuple[str, str], ...] = ()
    stats: dict = field(default_factory=dict)

    @property
    def collisions(self) -> tuple[Hit, ...]:
        return tuple(h for h in self.hits if h.collision)

    @property
    def ok(self) -> bool:
        """No collision and no clearance violation."""
        return not self.hits


class CollisionDependencyError(InputError):
    """python-fcl (or trimesh, for meshes) is not installed."""


# ---------------------------------------------------------------------------
# the model: pieces, bodies, pairs


class _Model:
    def __init__(self, robot, geometry: CellGeometry, tools: NDArray[np.float64]):
        links = robot_links(robot)
        self.links = links
        pieces = list(links.pieces)
        link_names = set(links.names)
        for b in geometry.bodies:
            if b.name in link_names:
                raise CellGeometryError(f"{geometry.path}: body {b.name!r}: the name of a link of {robot.id}; rename the body")
        tool_names: list[str] = []
        if geometry.tool:
            for b in geometry.tool:
                if b.name in link_names:
                    raise CellGeometryError(f"{geometry.path}: tool body {b.name!r}: the name of a link of {robot.id}")
                tool_names.append(b.name)
                if b.parent == "flange":
                    pieces.append(Piece(b.name, "flange", b.shape, np.asarray(b.shape2parent)))
                else:
                    for v, T in enumerate(tools):
                        pieces.append(Piece(b.name, "flange", b.shape, T @ b.shape2parent, v))
        else:
            tool_names.append("tool")
            for v, T in enumerate(tools):
                tip = T[:3, 3]
                if np.linalg.norm(tip) >= 1.0:
                    shape, S = segment_shape("cylinder", np.zeros(3), tip, geometry.tool_radius_mm)
                    pieces.append(Piece("tool", "flange", shape, S, v))
        self.pieces = pieces
        self.bodies = list(geometry.bodies)
        self.tool_names = tool_names
        moving = [n for n in links.names if n in links.with_geometry] + [n for n in tool_names if any(p.name == n for p in pieces)]
        self._check_allow(geometry, list(link_names) + tool_names + [b.name for b in self.bodies], robot.id)

        # pairs of names
        name_pairs: list[tuple[str, str, str]] = []  # (a, b, kind)
        for a in moving:
            if a == "base" and not geometry.check_base:
                continue
            for b in self.bodies:
                if not geometry.allowed(a, b.name):
                    name_pairs.append((a, b.name, "cell"))
        tools_set = set(tool_names)
        wrist = links.wrist | tools_set
        mode = links.self_check
        for i, a in enumerate(moving):
            for b in moving[i + 1 :]:
                if (a in tools_set and b in tools_set) or mode == "none":
                    continue
                if mode == "wrist" and a not in wrist and b not in wrist:
                    continue
                if self._adjacent(a, b, tools_set) or self._robot_allowed(a, b, tools_set) or geometry.allowed(a, b):
                    continue
                name_pairs.append((a, b, "self"))
        self.name_pairs = [(a, b) for a, b, _ in name_pairs]
        # pieces per name
        by_name: dict[str, list[int]] = {}
        for k, p in enumerate(pieces):
            by_name.setdefault(p.name, []).append(k)
        body_index = {b.name: k for k, b in enumerate(self.bodies)}
        pa, pb, kind, pid = [], [], [], []
        for n, (a, b, knd) in enumerate(name_pairs):
            for i in by_name.get(a, []):
                if knd == "cell":
                    pa.append(i), pb.append(body_index[b]), kind.append(0), pid.append(n)
                else:
                    for j in by_name.get(b, []):
                        pa.append(i), pb.append(j), kind.append(1), pid.append(n)
        self.pair_a = np.asarray(pa, dtype=np.int64)
        self.pair_b = np.asarray(pb, dtype=np.int64)
        self.pair_self = np.asarray(kind, dtype=bool)
        self.pair_name = np.asarray(pid, dtype=np.int64)
        # bounds
        caps = [p.capsule_in_frame() for p in pieces]
        self.cap_a = np.array([c[0] for c in caps]).reshape(-1, 3)
        self.cap_b = np.array([c[1] for c in caps]).reshape(-1, 3)
        self.cap_r = np.array([c[2] for c in caps], dtype=np.float64)
        self.body_bounds = []
        for b in self.bodies:
            T = np.asarray(b.shape2parent)
            if b.shape.kind in ("capsule", "sphere"):
                a, e, r = b.shape.capsule_bound()
                self.body_bounds.append(("capsule", T[:3, :3] @ a + T[:3, 3], T[:3, :3] @ e + T[:3, 3], r))
            else:
                c, ax, h = b.shape.box_bound()
                self.body_bounds.append(("box", T[:3, :3] @ c + T[:3, 3], T[:3, :3] @ ax, h))
        self.piece_fcl = [p.shape2frame @ p.shape.fcl_offset() for p in pieces]
        self.piece_mesh = np.array([p.shape.is_mesh for p in pieces], dtype=bool)
        self.body_mesh = np.array([b.shape.is_mesh for b in self.bodies], dtype=bool)
        self.step_radii = self._step_radii(robot)

    def _adjacent(self, a: str, b: str, tools: set[str]) -> bool:
        L = self.links
        if a in tools or b in tools:
            link = b if a in tools else a
            path = L.tree_path(L.flange_parent, link)
            return all(x not in L.with_geometry for x in path[:-1])
        return L.adjacent(a, b)

    def _robot_allowed(self, a: str, b: str, tools: set[str]) -> bool:
        a2 = "tool" if a in tools else a
        b2 = "tool" if b in tools else b
        return any({a2, b2} == {p, q} for p, q in self.links.allow)

    @staticmethod
    def _check_allow(geometry: CellGeometry, names: list[str], rid: str) -> None:
        from fnmatch import fnmatchcase

        for i, (p, q) in enumerate(geometry.allow):
            for pat in (p, q):
                if not any(fnmatchcase(n, pat) for n in names):
                    raise CellGeometryError(
                        f"{geometry.path}: allow[{i}]: {pat!r} matches no body, tool or link of {rid} "
                        f"(names: {', '.join(names)})"
                    )

    def _step_radii(self, robot) -> NDArray[np.float64]:
        """R_j (J,) mm: the largest distance from chain joint j's origin to geometry it moves."""
        L = self.links
        joints = [j.name for j in robot.chain.joints]
        R = np.zeros(len(joints))
        for p in self.pieces:
            ext = p.extent()
            if p.frame == "flange":
                frame, extra = L.flange_parent, float(np.linalg.norm(L.flange_xyz)) + ext
            else:
                frame, extra = p.frame, ext
            if frame == "base":
                continue
            anc = L.ancestors(frame)
            for k, j in enumerate(joints):
                if j in anc:
                    R[k] = max(R[k], L.path_length(j, frame) + extra)
        return R


# ---------------------------------------------------------------------------
# sampling


def _intervals(model: _Model, C: NDArray[np.float64], q0, q1, step: float) -> NDArray[np.float64]:
    """Point-path bound (mm) of joint-linear motions from q0 to q1 (each (K, n))."""
    dth = np.abs((q1 - q0) @ C.T)
    return dth @ model.step_radii


def _sample(robot, model: _Model, q, continuous, tool_T, step, interpolation):
    """Samples: (joints (M, n), motion index (M,)). Motion i owns its interior samples and its target."""
    N = len(q)
    C = np.array([j.coeffs for j in robot.chain.joints], dtype=np.float64)
    ok = np.isfinite(q).all(axis=1)
    prev_ok = np.r_[False, ok[:-1]] & ok
    counts = ok.astype(np.int64)
    if N > 1:
        D = np.zeros(N)
        idx = np.flatnonzero(prev_ok)
        D[idx] = _intervals(model, C, q[idx - 1], q[idx], step)
        counts[idx] = np.maximum(1, np.ceil(D[idx] / step - 1e-9)).astype(np.int64)
    owner = np.repeat(np.arange(N), counts)
    k = np.arange(owner.size) - np.repeat(np.cumsum(counts) - counts, counts) + 1
    t = k / np.maximum(counts[owner], 1)
    qs = q[owner].copy()
    mov = prev_ok[owner] & (t < 1.0)
    qs[mov] = q[owner[mov] - 1] + t[mov, None] * (q[owner[mov]] - q[owner[mov] - 1])
    if interpolation == "auto":
        cart = np.flatnonzero(prev_ok & continuous & (counts > 1))
        if cart.size:
            qs, owner = _cartesian(robot, model, C, q, tool_T, step, cart, qs, owner, counts)
    return qs, owner


def _cartesian(robot, model, C, q, tool_T, step, motions, qs, owner, counts):
    """Replace the samples of continuous motions by IK solutions along the straight TCP line."""
    from scipy.spatial.transform import Rotation

    from postproc.kinematics.frames import invert_transforms

    n_of = counts.copy()
    todo = motions
    result: dict[int, NDArray[np.float64]] = {}
    for _ in range(4):
        if todo.size == 0:
            break
        cnt = n_of[todo]
        own = np.repeat(todo, cnt - 1)
        kk = np.arange(own.size) - np.repeat(np.cumsum(cnt - 1) - (cnt - 1), cnt - 1) + 1
        t = kk / n_of[own]
        q0, q1 = q[own - 1], q[own]
        guess = q0 + t[:, None] * (q1 - q0)
        tool = tool_T[own]
        T0 = robot.fk(q[todo - 1]) @ tool_T[todo]
        T1 = robot.fk(q[todo]) @ tool_T[todo]
        j = np.searchsorted(todo, own)  # todo is sorted
        R0 = Rotation.from_matrix(T0[:, :3, :3])
        rel = (R0.inv() * Rotation.from_matrix(T1[:, :3, :3])).as_rotvec()
        tcp = np.zeros((own.size, 4, 4))
        tcp[:, 3, 3] = 1.0
        tcp[:, :3, 3] = T0[j, :3, 3] + t[:, None] * (T1[j, :3, 3] - T0[j, :3, 3])
        tcp[:, :3, :3] = (R0[j] * Rotation.from_rotvec(rel[j] * t[:, None])).as_matrix()
        flange = tcp @ invert_transforms(tool)
        sol = robot.ik(flange, guess)  # (K, B, n)
        sol = sol + TWO_PI * np.round((guess[:, None, :] - sol) / TWO_PI)
        dev = np.abs(sol - guess[:, None, :]).max(axis=2)
        dev = np.where(np.isnan(dev), np.inf, dev)
        b = np.argmin(dev, axis=1)
        pick = sol[np.arange(own.size), b]
        bad = ~np.isfinite(dev[np.arange(own.size), b]) | (dev[np.arange(own.size), b] > 0.5)
        starts = np.r_[0, np.cumsum(cnt - 1)][:-1]
        first = np.zeros(own.size, dtype=bool)
        first[starts] = True
        prev = np.where(first[:, None], q[own - 1], np.roll(pick, 1, axis=0))
        step_in = _intervals(model, C, prev, pick, step)  # into each sample
        last = starts + cnt - 2
        step_out = _intervals(model, C, pick[last], q[todo], step)  # from the last sample to the target
        worst = np.maximum(np.maximum.reduceat(step_in, starts), step_out)
        any_bad = np.logical_or.reduceat(bad, starts)
        nxt = []
        for i, m in enumerate(todo.tolist()):
            if any_bad[i]:
                result.pop(m, None)
                continue
            result[m] = pick[starts[i] : starts[i] + cnt[i] - 1]
            if worst[i] > step * (1.0 + 1e-9):
                n_of[m] = math.ceil(n_of[m] * worst[i] / step)
                nxt.append(m)
        todo = np.asarray(nxt, dtype=np.int64)
    if not result:
        return qs, owner
    # rebuild the sample arrays: the Cartesian motions' samples replace their joint samples
    keys = np.asarray(sorted(result), dtype=np.int64)
    new_counts = counts.copy()
    new_counts[keys] = [len(result[m]) + 1 for m in keys.tolist()]
    new_owner = np.repeat(np.arange(len(q)), new_counts)
    replaced = np.isin(new_owner, keys)
    new_q = np.empty((new_owner.size, q.shape[1]))
    new_q[~replaced] = qs[~np.isin(owner, keys)]
    new_q[replaced] = np.vstack([np.vstack([result[m], q[m][None]]) for m in keys.tolist()])
    return new_q, new_owner


# ---------------------------------------------------------------------------
# exact queries


class _Exact:
    """fcl objects and the exact distance of (sample, pair) entries of one chunk."""

    def __init__(self, model: _Model):
        try:
            import fcl
        except ImportError:  # pragma: no cover - depends on the environment
            raise CollisionDependencyError("collision checking needs python-fcl (pip install python-fcl)") from None

        self.fcl = fcl
        self.model = model
        self.piece_obj = [fcl.CollisionObject(p.shape.fcl_geometry(), fcl.Transform()) for p in model.pieces]
        self.body_obj = []
        for b in model.bodies:
            T = np.asarray(b.shape2parent) @ b.shape.fcl_offset()
            self.body_obj.append(fcl.CollisionObject(b.shape.fcl_geometry(), fcl.Transform(T[:3, :3], T[:3, 3])))
        self.req = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
        self.creq = fcl.CollisionRequest(num_max_contacts=64, enable_contact=True)
        self.distance_calls = 0
        self.collide_calls = 0

    def world(self, frames: dict, piece: int, rows: NDArray[np.int64]) -> NDArray[np.float64]:
        p = self.model.pieces[piece]
        F = frames[p.frame][rows]
        return F @ self.model.piece_fcl[piece]

    def run(self, frames: dict, rows: NDArray[np.int64], pairs: NDArray[np.int64]):
        """Distances (K,) and points (K, 3) of entries (sample row in the chunk, pair)."""
        m = self.model
        K = rows.size
        d = np.empty(K)
        pts = np.empty((K, 3))
        if K == 0:
            return d, pts
        pa = m.pair_a[pairs]
        pb = m.pair_b[pairs]
        selfp = m.pair_self[pairs]
        Ta = np.empty((K, 4, 4))
        for piece in np.unique(pa).tolist():
            sel = pa == piece
            Ta[sel] = self.world(frames, piece, rows[sel])
        Tb = np.empty((K, 4, 4))
        if selfp.any():
            for piece in np.unique(pb[selfp]).tolist():
                sel = selfp & (pb == piece)
                Tb[sel] = self.world(frames, piece, rows[sel])
        fcl = self.fcl
        Ra, ta = Ta[:, :3, :3], Ta[:, :3, 3]
        Rb, tb = Tb[:, :3, :3], Tb[:, :3, 3]
        pa_l, pb_l, self_l = pa.tolist(), pb.tolist(), selfp.tolist()
        mesh_b = np.zeros(K, dtype=bool)
        mesh_b[selfp] = m.piece_mesh[pb[selfp]]
        mesh_b[~selfp] = m.body_mesh[pb[~selfp]]
        mesh = (m.piece_mesh[pa] | mesh_b).tolist()
        for k in range(K):
            oa = self.piece_obj[pa_l[k]]
            oa.setRotation(Ra[k])
            oa.setTranslation(ta[k])
            if self_l[k]:
                ob = self.piece_obj[pb_l[k]]
                ob.setRotation(Rb[k])
                ob.setTranslation(tb[k])
            else:
                ob = self.body_obj[pb_l[k]]
            res = fcl.DistanceResult()
            dist = fcl.distance(oa, ob, self.req, res)
            self.distance_calls += 1
            np_ = res.nearest_points
            point = (np.asarray(np_[0]) + np.asarray(np_[1])) / 2.0
            if dist <= 0.0 and mesh[k]:
                cres = fcl.CollisionResult()
                fcl.collide(oa, ob, self.creq, cres)
                self.collide_calls += 1
                if cres.contacts:
                    c = max(cres.contacts, key=lambda c: c.penetration_depth)
                    dist = -float(c.penetration_depth)
                    point = np.asarray(c.pos, dtype=np.float64)
                else:
                    dist = 0.0
            d[k] = dist
            pts[k] = point
        return d, pts


# ---------------------------------------------------------------------------
# bounds


def _bounds(model: _Model, frames: dict, variant_rows: NDArray[np.int64]) -> NDArray[np.float64]:
    """Lower bounds (M, P) of every pair's distance at every sample of a chunk."""
    M = len(variant_rows)
    P = model.pair_a.size
    lb = np.full((M, P), np.inf)
    if P == 0:
        return lb
    A = np.empty((len(model.pieces), M, 3))
    B = np.empty((len(model.pieces), M, 3))
    for i, p in enumerate(model.pieces):
        F = frames[p.frame]
        A[i] = F[:, :3, :3] @ model.cap_a[i] + F[:, :3, 3]
        B[i] = F[:, :3, :3] @ model.cap_b[i] + F[:, :3, 3]
    for k in range(P):
        i = model.pair_a[k]
        j = model.pair_b[k]
        if model.pair_self[k]:
            v = segment_distance(A[i], B[i], A[j], B[j]) - model.cap_r[i] - model.cap_r[j]
        else:
            bb = model.body_bounds[j]
            if bb[0] == "capsule":
                v = segment_distance(A[i], B[i], bb[1], bb[2]) - model.cap_r[i] - bb[3]
            else:
                v = segment_box_bound(A[i], B[i], bb[1], bb[2], bb[3]) - model.cap_r[i]
        v = v - BOUND_EPS_MM
        for piece in (i, j) if model.pair_self[k] else (i,):
            var = model.pieces[piece].variant
            if var >= 0:
                v = np.where(variant_rows == var, v, np.inf)
        lb[:, k] = v
    return lb


# ---------------------------------------------------------------------------
# branch and bound over (sample, pair) entries


def _bnb(group, lb, entries, cap, best, best_entry, evaluate) -> None:
    """Exact minimum per group: evaluate entries in increasing bound until the bound reaches
    min(best, cap) of the group. ``best``/``best_entry`` (G,) are updated in place."""
    if entries.size == 0:
        return
    order = np.lexsort((lb, group))
    g = group[order]
    l_ = lb[order]
    e = entries[order]
    ug, start = np.unique(g, return_index=True)
    end = np.r_[start[1:], g.size]
    ptr = start.copy()
    k = 1
    while True:
        thr = np.minimum(best[ug], cap[ug])
        live = ptr < end
        live[live] = l_[ptr[live]] < thr[live]
        if not live.any():
            return
        gi = np.flatnonzero(live)
        offs = np.arange(k)
        idx = ptr[gi][:, None] + offs[None, :]
        valid = idx < end[gi][:, None]
        idx_c = np.minimum(idx, g.size - 1)
        valid &= l_[idx_c] < thr[gi][:, None]
        take = idx_c[valid]
        vals = evaluate(e[take])
        grp = g[take]
        np.minimum.at(best, grp, vals)
        win = vals <= best[grp]
        best_entry[grp[win]] = e[take][win]
        ptr[gi] += k
        k = min(2 * k, 64)


# ---------------------------------------------------------------------------


def _check_inputs(robot, joints, lines, continuous, tool2flange, margin_mm, step_mm, interpolation):
    q = np.asarray(joints, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != robot.n_axes:
        raise InputError(f"joints must have shape (N, {robot.n_axes}), got {np.shape(joints)}")
    N = q.shape[0]
    ln = np.asarray(lines)
    if ln.shape != (N,):
        raise InputError(f"lines must have shape ({N},), got {ln.shape}")
    cont = np.asarray(continuous, dtype=bool)
    if cont.shape != (N,):
        raise InputError(f"continuous must have shape ({N},), got {cont.shape}")
    T = np.asarray(tool2flange, dtype=np.float64)
    if T.shape == (4, 4):
        T = np.broadcast_to(T, (N, 4, 4))
    if T.shape != (N, 4, 4) or not np.isfinite(T).all():
        raise InputError(f"tool2flange must be (4, 4) or ({N}, 4, 4) finite, got {np.shape(tool2flange)}")
    if not (math.isfinite(margin_mm) and margin_mm >= 0):
        raise InputError(f"margin_mm must be a finite number >= 0, got {margin_mm!r}")
    if not (math.isfinite(step_mm) and step_mm > 0):
        raise InputError(f"step_mm must be a positive number, got {step_mm!r}")
    if interpolation not in ("auto", "joint"):
        raise InputError(f"interpolation must be 'auto' or 'joint', got {interpolation!r}")
    return q, ln.astype(np.int64), cont, T


def check_collisions(
    robot,
    joints: ArrayLike,
    lines: ArrayLike,
    continuous: ArrayLike,
    *,
    tool2flange: ArrayLike,
    geometry: CellGeometry,
    margin_mm: float = 5.0,
    step_mm: float = 5.0,
    interpolation: str = "auto",
) -> CollisionResult:
    """Check links and tool against the cell and each other along a path.

    ``joints`` (N, n) rad, the targets in execution order; ``lines`` (N,) source lines;
    ``continuous`` (N,) True where the motion into the point is LIN/CIRC/spline;
    ``tool2flange`` (4, 4) or (N, 4, 4) mm, the TCP of each motion; ``geometry`` from
    :func:`~postproc.collision.load_cell_geometry`. A pair closer than ``margin_mm`` is a finding;
    see the module docstring for sampling (``step_mm``, ``interpolation``) and queries.
    """
    t_start = time.perf_counter()
    q, lines_a, cont, tool_T = _check_inputs(robot, joints, lines, continuous, tool2flange, margin_mm, step_mm, interpolation)
    N = len(q)
    key = np.round(tool_T.reshape(N, 16), _TOOL_ROUND)
    if N:
        uniq, variant_of = np.unique(key, axis=0, return_inverse=True)
        variant_of = variant_of.reshape(-1)
        tools = uniq.reshape(-1, 4, 4)
    else:
        variant_of = np.zeros(0, dtype=np.int64)
        tools = np.eye(4)[None]
    model = _Model(robot, geometry, tools)
    t_model = time.perf_counter()
    qs, owner = _sample(robot, model, q, cont, tool_T, float(step_mm), interpolation)
    t_sample = time.perf_counter()
    M = len(qs)
    P = model.pair_a.size
    names = model.name_pairs
    n_names = max(len(names), 1)
    min_cl = np.full(N, np.inf)
    min_cl[~np.isfinite(q).all(axis=1)] = np.nan
    closest: list[tuple[str, str] | None] = [None] * N
    hit_best: dict[tuple[int, int], tuple[float, NDArray[np.float64], int]] = {}
    exact = _Exact(model) if P else None
    t_bounds = t_fcl = 0.0
    n_bound = 0
    # chunks of whole motions
    if M and P:
        bounds_at = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
        cuts = [0]
        for b in bounds_at.tolist():
            if b - cuts[-1] >= CHUNK_SAMPLES:
                cuts.append(b)
        cuts.append(M)
        for c0, c1 in itertools.pairwise(cuts):
            tb = time.perf_counter()
            qc = qs[c0:c1]
            oc = owner[c0:c1]
            Mc = c1 - c0
            frames = robot.fk_frames(qc)
            frames["base"] = np.broadcast_to(np.eye(4), (Mc, 4, 4))
            lb = _bounds(model, frames, variant_of[oc])
            n_bound += lb.size
            t_bounds += time.perf_counter() - tb
            tf = time.perf_counter()
            flat_lb = lb.reshape(-1)
            ex_val = np.full(flat_lb.size, np.nan)
            ex_pt: dict[int, NDArray[np.float64]] = {}

            def evaluate(entries, flat_lb=flat_lb, ex_val=ex_val, ex_pt=ex_pt, frames=frames):
                need = entries[np.isnan(ex_val[entries])]
                need = np.unique(need)
                if need.size:
                    d, pts = exact.run(frames, need // P, need % P)
                    ex_val[need] = d
                    for e, p in zip(need.tolist(), pts):
                        ex_pt[e] = p
                return ex_val[entries]

            # motions of the chunk, relabelled 0..G-1
            mot, mot_local = np.unique(oc, return_inverse=True)
            G = mot.size
            # 1. findings: per (motion, pair name) the worst entry with a bound below the margin
            rows, cols = np.nonzero(lb < margin_mm)
            if rows.size:
                grp = mot_local[rows] * n_names + model.pair_name[cols]
                ent = rows * P + cols
                hb = np.full(G * n_names, np.inf)
                he = np.full(G * n_names, -1, dtype=np.int64)
                _bnb(grp, lb[rows, cols], ent, np.full(G * n_names, float(margin_mm)), hb, he, evaluate)
                for gid in np.flatnonzero(hb < margin_mm).tolist():
                    m_i, name_i = int(mot[gid // n_names]), gid % n_names
                    e = int(he[gid])
                    key_h = (m_i, name_i)
                    hit_best[key_h] = (float(hb[gid]), ex_pt[e], m_i)
            # 2. minimum clearance per motion
            best = np.full(G, np.inf)
            best_e = np.full(G, -1, dtype=np.int64)
            done = np.flatnonzero(~np.isnan(ex_val))
            if done.size:
                g_done = mot_local[done // P]
                np.minimum.at(best, g_done, ex_val[done])
                win = ex_val[done] <= best[g_done]
                best_e[g_done[win]] = done[win]
            row_min = lb.min(axis=1)
            row_arg = lb.argmin(axis=1)
            seg_start = np.flatnonzero(np.r_[True, mot_local[1:] != mot_local[:-1]])
            seg_min = np.minimum.reduceat(row_min, seg_start)
            first = np.full(G, -1, dtype=np.int64)
            is_min = row_min == seg_min[mot_local]
            cand_rows = np.flatnonzero(is_min)
            first[mot_local[cand_rows[::-1]]] = cand_rows[::-1]
            seed = first * P + row_arg[first]
            fin = np.isfinite(seg_min)
            _bnb(np.flatnonzero(fin), seg_min[fin], seed[fin], np.full(G, np.inf), best, best_e, evaluate)
            cand = flat_lb < best[mot_local].repeat(P)
            cand &= np.isnan(ex_val)
            ent = np.flatnonzero(cand)
            if ent.size:
                _bnb(mot_local[ent // P], flat_lb[ent], ent, np.full(G, np.inf), best, best_e, evaluate)
            for g_i in range(G):
                m_i = int(mot[g_i])
                if best_e[g_i] >= 0 and np.isfinite(best[g_i]):
                    if not np.isnan(min_cl[m_i]):
                        min_cl[m_i] = min(min_cl[m_i], best[g_i])
                    closest[m_i] = names[int(model.pair_name[best_e[g_i] % P])]
            t_fcl += time.perf_counter() - tf
    # findings per (line, pair): the worst motion of that line
    per_line: dict[tuple[int, int], Hit] = {}
    for (m_i, name_i), (dist, pt, _) in hit_best.items():
        line = int(lines_a[m_i])
        h = Hit(line, names[name_i], dist, tuple(float(v) for v in pt), bool(dist <= 0.0), m_i)
        old = per_line.get((line, name_i))
        if old is None or h.distance_mm < old.distance_mm:
            per_line[(line, name_i)] = h
    hits = tuple(sorted(per_line.values(), key=lambda h: (h.line, h.distance_mm, h.bodies)))
    stats = {
        "pairs": len(names),
        "piece_pairs": int(P),
        "bound_evaluations": int(n_bound),
        "fcl_distance_calls": exact.distance_calls if exact else 0,
        "fcl_collide_calls": exact.collide_calls if exact else 0,
        "seconds_model": t_model - t_start,
        "seconds_sampling": t_sample - t_model,
        "seconds_bounds": t_bounds,
        "seconds_exact": t_fcl,
        "seconds_total": time.perf_counter() - t_start,
    }
    return CollisionResult(min_cl, hits, int(M), float(margin_mm), float(step_mm), tuple(closest), tuple(names), stats)
