"""Robot link geometry for the collision check: shapes per link, adjacency, self pairs.

A link is the rigid body turned by one chain joint, in that joint's frame (``Robot.fk_frames``);
``"base"`` is the fixed body under the first joint. Shapes come from the robot file's optional
``[collision]`` table (``docs/robots.md``); every link it does not name gets the default:

- **segments**: from the joint's origin to the origin of each child joint (and of the flange, for
  the flange's parent), in the joint's frame; segments under 1 mm are dropped, so a link whose
  children all start at its origin (A4 and A6 of a KUKA chain) has no default geometry;
- **shape**: a cylinder for ``base`` (flat on the mounting plane), capsules for the others;
- **radius**: a fraction of ``L``, the summed length of the chain from the base to the flange
  (KR 210-2: 3681 mm), by the number of axes that turn the link: 0 or 1 (base, A1) 8 %, 2 (upper
  arm) 4.5 %, 3 (forearm) 3.5 %, 4 or more (wrist) 3 %; links off the path to the flange (the bars
  of a palletizer's parallelogram) 1.5 %. KR 210-2: base and A1 294 mm, upper arm 166 mm,
  forearm 129 mm, wrist 110 mm. These are envelopes for a first check, not the manufacturer's
  shapes: give meshes or measured capsules in the robot file for a tight check.

**Adjacent** links are never checked against each other: two links are adjacent when the chain
path between them passes only through links without geometry (so on a KUKA arm the forearm A3 and
the wrist A5 are adjacent through A4, and the tool is adjacent to A5 through A6), or when a closure
bar joins their joints. **Self pairs** checked (``collision.self_check``): ``"wrist"`` (default)
every non-adjacent pair with a wrist link (the joint of the fourth axis and everything after it:
A4–A6 on an arm, A6 on a palletizer) or the tool on one side; ``"all"`` every non-adjacent pair;
``"none"`` none. The arm links (base to forearm) are kept apart by the joint limits, and their
default envelopes overlap at the shoulder, so ``"wrist"`` leaves them out.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from postproc.collision.shapes import MeshError, Shape, load_mesh, primitive
from postproc.errors import RobotFileError
from postproc.kinematics.frames import pose_from_xyzabc

#: Default link radius as a fraction of the chain length, by the number of axes turning the link.
RADIUS_FRACTION = {0: 0.08, 1: 0.08, 2: 0.045, 3: 0.035}
RADIUS_FRACTION_WRIST = 0.03
RADIUS_FRACTION_OFF_PATH = 0.015
#: Default segments shorter than this (mm) are dropped.
MIN_SEGMENT_MM = 1.0


@dataclass(frozen=True, eq=False)
class Piece:
    """One shape on a moving body. ``frame``: the ``fk_frames`` key it rides on (``"base"`` for the
    fixed base, a joint name, ``"flange"``); ``shape2frame`` (4, 4) mm; ``name``: the body name in
    reports (the link, or the tool body); ``variant``: the tool variant it belongs to (-1: always)."""

    name: str
    frame: str
    shape: Shape
    shape2frame: NDArray[np.float64]
    variant: int = -1

    def capsule_in_frame(self) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
        a, b, r = self.shape.capsule_bound()
        T = self.shape2frame
        return T[:3, :3] @ a + T[:3, 3], T[:3, :3] @ b + T[:3, 3], r

    def extent(self) -> float:
        """Largest distance (mm) of a point of the piece from the origin of its frame."""
        a, b, r = self.capsule_in_frame()
        return float(max(np.linalg.norm(a), np.linalg.norm(b)) + r)


def segment_pose(a, b) -> NDArray[np.float64]:
    """``shape2frame`` (4, 4) of a Z-axis primitive centred between points a and b."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    T = np.eye(4)
    T[:3, 3] = (a + b) / 2.0
    d = b - a
    n = np.linalg.norm(d)
    if n > 0:
        z = d / n
        helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    return T


def segment_shape(kind: str, a, b, radius: float) -> tuple[Shape, NDArray[np.float64]]:
    """A capsule or cylinder of ``radius`` from a to b: (shape, shape2frame)."""
    length = float(np.linalg.norm(np.asarray(b, float) - np.asarray(a, float)))
    if kind == "capsule" and length <= 0:
        return primitive("sphere", (radius,)), segment_pose(a, b)
    return primitive(kind, (radius, length)), segment_pose(a, b)


_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def robot_links(robot) -> RobotLinks:
    """:class:`RobotLinks` of a robot, built once per robot object (meshes are read once)."""
    links = _CACHE.get(robot)
    if links is None:
        links = _CACHE[robot] = RobotLinks(robot)
    return links


class RobotLinks:
    """The link pieces of a robot and its chain topology (adjacency, wrist group)."""

    def __init__(self, robot):
        self.robot = robot
        ch = robot.chain
        self.parent = {j.name: j.parent for j in ch.joints}
        self.xyz = {j.name: np.asarray(j.xyz, dtype=np.float64) for j in ch.joints}
        self.names = ("base", *(j.name for j in ch.joints))
        self.flange_parent = ch.flange_parent
        self.flange_xyz = np.asarray(ch.flange_xyz, dtype=np.float64)
        path = ch.path_to(ch.flange_parent) if ch.flange_parent != "base" else []
        self.flange_path = ["base", *(ch.joints[k].name for k in path)]
        self.chain_length = float(sum(np.linalg.norm(ch.joints[k].xyz) for k in path) + np.linalg.norm(self.flange_xyz))
        coll = robot.collision
        self.self_check = coll.self_check if coll is not None else "wrist"
        self.allow = tuple(coll.allow) if coll is not None else ()
        self.source = coll.source if coll is not None and coll.source else "default envelopes (postproc.collision.links)"
        given = {s.link for s in coll.links} if coll is not None else set()
        pieces: list[Piece] = []
        for name in self.names:
            if name in given:
                pieces.extend(self._given(name))
            else:
                pieces.extend(self._default(name))
        self.pieces = tuple(pieces)
        self.with_geometry = {p.name for p in self.pieces}
        self.closures = {frozenset((c.a, c.b)) for c in ch.closures}
        wrist_root = robot.joint_names[3] if len(robot.joint_names) > 3 else None
        self.wrist = {n for n in self.names if wrist_root is not None and wrist_root in self.ancestors(n)}

    # -- topology ---------------------------------------------------------------
    def ancestors(self, name: str) -> list[str]:
        """``name`` and its ancestors up to ``"base"``, nearest first."""
        out = [name]
        while name != "base":
            name = self.parent[name]
            out.append(name)
        return out

    def tree_path(self, a: str, b: str) -> list[str]:
        """Links on the chain path from a to b, both included."""
        pa, pb = self.ancestors(a), self.ancestors(b)
        common = next(x for x in pa if x in pb)
        return pa[: pa.index(common) + 1] + pb[: pb.index(common)][::-1]

    def adjacent(self, a: str, b: str) -> bool:
        """Links a, b (tool bodies: pass ``"flange"``-attached names as the flange's parent)."""
        if frozenset((a, b)) in self.closures:
            return True
        interior = self.tree_path(a, b)[1:-1]
        return all(x not in self.with_geometry for x in interior)

    def active_count(self, name: str) -> int:
        return sum(1 for x in self.ancestors(name) if x in self.robot.joint_names)

    def path_length(self, ancestor: str, name: str) -> float:
        """Summed joint offsets (mm) from ``ancestor``'s origin down to ``name``'s origin."""
        total = 0.0
        while name != ancestor:
            total += float(np.linalg.norm(self.xyz[name]))
            name = self.parent[name]
        return total

    # -- shapes -----------------------------------------------------------------
    def default_radius(self, name: str) -> float:
        if name not in self.flange_path:
            return RADIUS_FRACTION_OFF_PATH * self.chain_length
        return RADIUS_FRACTION.get(self.active_count(name), RADIUS_FRACTION_WRIST) * self.chain_length

    def default_segments(self, name: str) -> list[NDArray[np.float64]]:
        ends = [self.xyz[j] for j, p in self.parent.items() if p == name]
        if self.flange_parent == name:
            ends.append(self.flange_xyz)
        out: list[NDArray[np.float64]] = []
        for e in ends:  # closed chains repeat pivots: one segment per distinct end
            if np.linalg.norm(e) >= MIN_SEGMENT_MM and not any(np.allclose(e, o) for o in out):
                out.append(e)
        return out

    def _default(self, name: str) -> list[Piece]:
        r = self.default_radius(name)
        kind = "cylinder" if name == "base" else "capsule"
        out = []
        for e in self.default_segments(name):
            shape, T = segment_shape(kind, np.zeros(3), e, r)
            out.append(Piece(name, name, shape, T))
        return out

    def _given(self, name: str) -> list[Piece]:
        out = []
        for s in self.robot.collision.links:
            if s.link != name or s.shape == "none":
                continue
            if s.shape == "mesh":
                try:
                    mesh = load_mesh(s.file, s.scale)
                except MeshError as exc:
                    raise RobotFileError(f"{self.robot.path}: collision.link ({name}): {exc}") from None
                out.append(Piece(name, name, mesh, pose_from_xyzabc(np.asarray(s.frame))))
            else:
                shape, T = segment_shape(s.shape, s.from_mm, s.to_mm, s.radius_mm)
                out.append(Piece(name, name, shape, T))
        return out

    def describe(self) -> list[str]:
        return [f"{p.name}: {p.shape.describe()}" for p in self.pieces]
