"""Shared helpers of the timing tests (imported explicitly, not a conftest)."""

from __future__ import annotations

from functools import cache

import numpy as np

from postproc.kinematics import load_robot, pose_from_xyzabc
from postproc.kinematics.frames import invert_transforms
from postproc.timing.path import wrap

TOOL_T = np.array([0.0, 0.0, 300.0])  # the TCP in the flange frame (Z out of the flange)
TOOL = pose_from_xyzabc([0, 0, 300.0, 0, -90, 0])


@cache
def robot(rid: str = "kuka_kr210_2"):
    return load_robot(rid)


def tcp_of(r, q: np.ndarray) -> np.ndarray:
    return (r.fk(q) @ TOOL)[..., :3, 3]


def joints_along(r, tcp_poses: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """IK of TCP poses (M, 4, 4) on the branch of ``q_ref`` (at the first pose), unwrapped."""
    sol = r.ik(tcp_poses @ invert_transforms(TOOL))
    b = int(np.nanargmin(np.abs(wrap(sol[0] - q_ref)).max(axis=1)))
    q = np.unwrap(sol[:, b], axis=0)
    return q + np.round((q_ref - q[0]) / (2 * np.pi)) * 2 * np.pi


def line(r, q0, direction, length_mm: float, n: int, jitter: float = 0.0, seed: int = 0):
    """A straight TCP line of n points from the TCP of q0, constant orientation: (joints, tcp)."""
    T0 = r.fk(q0) @ TOOL
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    f = np.linspace(0.0, 1.0, n)
    poses = np.repeat(T0[None], n, axis=0)
    poses[:, :3, 3] += f[:, None] * length_mm * d
    if jitter:
        poses[:, :3, 3] += np.random.default_rng(seed).uniform(-jitter, jitter, (n, 3))
    return joints_along(r, poses, q0), poses[:, :3, 3].copy()


def spiral(r, n: int, step: float = 0.9, jitter: float = 0.0, seed: int = 0):
    """A cone spiral (incremental forming, as samples/cone_spiral.src) of n points: (joints, tcp)."""
    cot = 1.0 / np.tan(np.radians(50.0))
    th = np.linspace(0.0, 1.0, 20 * n)
    length = step * (n - 1)
    turns = length / (2 * np.pi * 50.0)
    th = th * turns * 2 * np.pi
    z = th / (2 * np.pi) * 2.0
    rad = 60.0 - z * cot
    xyz = np.c_[rad * np.cos(th), -rad * np.sin(th), z]
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))]
    s = np.linspace(0.0, arc[-1], n)
    pts = np.c_[[np.interp(s, arc, xyz[:, k]) for k in range(3)]].T
    if jitter:
        pts = pts + np.random.default_rng(seed).uniform(-jitter, jitter, pts.shape)
    abc = np.c_[np.full(n, 90.0), -89.644 + 0.15 * pts[:, 2] / 12.0, np.full(n, 90.0)]
    base = pose_from_xyzabc([2432.5, 0.0, 300.0, 0.0, 0.0, 180.0])
    poses = base @ pose_from_xyzabc(np.c_[pts, abc])
    q = np.unwrap(r.ik(poses @ invert_transforms(TOOL))[:, 0], axis=0)
    return q, poses[:, :3, 3].copy()


def cp_args(q, P, v, lines=None):
    """Keyword arguments of a single CP run starting at point 0."""
    n = len(q)
    return {
        "tcp_positions": P,
        "vel_cp": np.broadcast_to(np.asarray(v, float), (n,)).copy(),
        "continuous": np.r_[False, np.ones(n - 1, bool)],
        "lines": np.arange(n) + 10 if lines is None else lines,
    }


def distance_to_line(p: np.ndarray, a: np.ndarray, d: np.ndarray) -> np.ndarray:
    d = d / np.linalg.norm(d)
    return np.linalg.norm(np.cross(p - a, d), axis=1)
