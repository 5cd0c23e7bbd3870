"""Forward kinematics pinned to published robot descriptions (URDF / xacro), not to our chains.

The reference files are vendored UNMODIFIED under ``tests/reference/<repository>/<path>``
(``tests/reference/SOURCES.md`` gives repository, commit and licence of each). This module
parses them with ``xml.etree`` and computes their forward kinematics with numpy itself:
nothing of ``postproc`` is used on the reference side, and ``Robot.fk`` is the only thing
of ours under test.

URDF conventions (http://wiki.ros.org/urdf/XML/joint): a joint's pose in its parent link
is ``origin(xyz, rpy)`` with ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``; a revolute joint then
rotates by its value about its ``<axis>`` (in the joint frame; default ``1 0 0``); a
missing ``<origin>`` is the identity. Lengths in metres, angles in radians.

The frame compared is ``tool0`` in ``base_link``:

* KUKA: kuka_experimental and kroshu say of ``tool0`` "This frame corresponds to the $TOOL
  coordinate system in KUKA KRC controllers", i.e. with the all-zero $TOOL it is $FLANGE;
  ``tool0 = flange @ Ry(+90 deg)`` (REP-199 flange has X out of the flange; tool0 has Z out).
* ABB: ROS-Industrial ``tool0`` ("all-zeros tool frame") is ``tool0`` of the controller.

Controller joints -> URDF joint values:

* KUKA: the URDF joints carry KUKA's signs in their axes (``axis 0 0 -1`` for A1, ``-1 0 0``
  for A4 and A6), and the joint values ARE A1..A6 in radians: the ROS-Industrial RSI driver
  of the same repository, kuka_experimental ``kuka_rsi_hw_interface/src/
  kuka_hardware_interface.cpp`` (commit e78bbd15), publishes
  ``joint_position_[i] = DEG2RAD * rsi_state_.positions[i]`` where ``positions`` are the
  controller's ``<AIPos A1=.. A6=..>`` (``rsi_state.h``), with no sign nor offset.
  Checked here for A2 and A3: at A1..A6 = 0,-90,90,0,0,0 the URDF puts the upper arm up and
  tool0 forward with Z along +x (KUKA's home, A,B,C = 0,90,0), and the asymmetric A2/A3
  ranges of the xacros (from KUKA's data sheets, per their package.xml) are the controller's
  ranges of our robot files. The directions of A1, A4 and A6 (about -z, -x, -x) rest on the
  descriptions and the driver: nothing in a URDF alone can tell a symmetric axis's sign.
* ABB: ``abb_driver`` (ros-industrial/abb_driver ``rapid/ROS_messages.sys``: ``deg2rad``
  of ``rax_1..rax_6``; ``src/abb_robot_state_node.cpp`` + ``src/abb_utils.cpp``, commit
  f3068b92) publishes the controller axes in radians, except that with the parameter
  ``J23_coupled`` true it publishes ``joint_3 = axis3 - axis2`` ("correct for parallel
  linkage effects ... NEGATIVE factor for motor->joint correction"). The value of
  ``J23_coupled`` for each arm is the default of its support package's
  ``robot_interface_download_*.launch`` (vendored, read by this test): true for the
  IRB 2400, false for the IRB 4600 and IRB 140(T).
"""

from __future__ import annotations

import ast
import math
import operator
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from postproc.kinematics import load_robot

REF = Path(__file__).resolve().parents[1] / "reference"
N_RANDOM = 200
SEED = 20240611
TOL_MM = 1e-9
TOL_RAD = 1e-9
KUKA_HOME_DEG = (0.0, -90.0, 90.0, 0.0, 0.0, 0.0)  # upper arm up, forearm forward


# --------------------------------------------------------------------------------------------
# A tiny evaluator for xacro's ${...} (numbers, pi, radians(), + - * / **, unary -, properties)
# --------------------------------------------------------------------------------------------
_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv, ast.Pow: operator.pow}
_UNOPS = {ast.USub: operator.neg, ast.UAdd: operator.pos}
_FUNCS = {"radians": math.radians, "degrees": math.degrees}


def _eval_expr(expr: str, names: dict[str, float]) -> float:
    def ev(node: ast.AST) -> float:
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
            return float(node.value)
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            return _BINOPS[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNOPS:
            return _UNOPS[type(node.op)](ev(node.operand))
        if isinstance(node, ast.Name) and node.id in names:
            return names[node.id]
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in _FUNCS
            and len(node.args) == 1
            and not node.keywords
        ):
            return _FUNCS[node.func.id](ev(node.args[0]))
        raise ValueError(f"unsupported xacro expression {expr!r} ({ast.dump(node)})")

    return ev(ast.parse(expr.strip(), mode="eval"))


_EXPR = re.compile(r"\$\{([^}]*)\}")


def _subst(text: str, names: dict[str, float]) -> str:
    """Replace every ${...} of an attribute: ${prefix} by "" (no prefix), others by their value."""

    def rep(m: re.Match[str]) -> str:
        inner = m.group(1).strip()
        if inner == "prefix":
            return ""
        return repr(_eval_expr(inner, names))

    return _EXPR.sub(rep, text)


def _vec(text: str | None, names: dict[str, float], default: tuple[float, float, float]) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=np.float64)
    vals = [float(v) for v in _subst(text, names).split()]
    if len(vals) != 3:
        raise ValueError(f"not a 3-vector: {text!r}")
    return np.array(vals, dtype=np.float64)


# --------------------------------------------------------------------------------------------
# The URDF chain base_link -> tool0 and its forward kinematics
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Joint:
    name: str
    type: str
    parent: str
    child: str
    xyz: np.ndarray  # m
    rpy: np.ndarray  # rad
    axis: np.ndarray  # unit
    lower: float | None
    upper: float | None


def _rot_rpy(rpy: np.ndarray) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _rot_axis(axis: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations by angles q (N,) about the unit axis (Rodrigues)."""
    x, y, z = axis
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]], dtype=np.float64)
    s, c = np.sin(q)[:, None, None], np.cos(q)[:, None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


_FIND = re.compile(r"^\$\(find ([A-Za-z0-9_]+)\)/(.+)$")


def _properties(rel: str, names: dict[str, float]) -> ET.Element:
    """Parse a vendored xacro; add its ``xacro:property`` values (and those of its vendored
    ``$(find pkg)/...`` includes, resolved within the same repository folder) to ``names``."""
    root = ET.parse(REF / rel).getroot()
    repo = rel.split("/", 1)[0]
    for el in root.iter():
        if not isinstance(el.tag, str):
            continue
        if el.tag.endswith("}include"):
            m = _FIND.match(el.get("filename", ""))
            inc = f"{repo}/{m.group(1)}/{m.group(2)}" if m else None
            if inc is not None and (REF / inc).is_file():  # materials and colours are not vendored
                _properties(inc, names)
        elif el.tag.endswith("}property") and el.get("value") is not None:
            names[el.get("name")] = _eval_expr(el.get("value"), names)
    return root


def load_chain(rel: str, tip: str = "tool0") -> list[Joint]:
    """The joints from ``base_link`` to ``tip`` of a vendored URDF / xacro macro file."""
    names: dict[str, float] = {"pi": math.pi}
    root = _properties(rel, names)
    by_child: dict[str, Joint] = {}
    for el in root.iter("joint"):
        parent, child = el.find("parent"), el.find("child")
        if parent is None or child is None:  # e.g. <joint> inside a <transmission>
            continue
        origin, axis, limit = el.find("origin"), el.find("axis"), el.find("limit")
        ax = _vec(axis.get("xyz") if axis is not None else None, names, (1.0, 0.0, 0.0))
        lo = up = None
        if limit is not None and limit.get("lower") is not None:
            lo = float(_subst(limit.get("lower"), names))
            up = float(_subst(limit.get("upper"), names))
        j = Joint(
            name=_subst(el.get("name"), names),
            type=el.get("type"),
            parent=_subst(parent.get("link"), names),
            child=_subst(child.get("link"), names),
            xyz=_vec(origin.get("xyz") if origin is not None else None, names, (0.0, 0.0, 0.0)),
            rpy=_vec(origin.get("rpy") if origin is not None else None, names, (0.0, 0.0, 0.0)),
            axis=ax / np.linalg.norm(ax),
            lower=lo,
            upper=up,
        )
        if j.child in by_child:
            raise ValueError(f"{rel}: link {j.child} has two parent joints")
        by_child[j.child] = j
    chain: list[Joint] = []
    link = tip
    while link != "base_link":
        if link not in by_child:
            raise ValueError(f"{rel}: no joint leads to {link!r}")
        chain.append(by_child[link])
        link = by_child[link].parent
    chain.reverse()
    if not all(j.type in ("revolute", "fixed") for j in chain):
        raise ValueError(f"{rel}: unexpected joint types {[(j.name, j.type) for j in chain]}")
    return chain


def urdf_fk(chain: list[Joint], q: np.ndarray) -> np.ndarray:
    """``T_base_link->tip`` (N, 4, 4) in METRES for URDF joint values q (N, n_revolute)."""
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    n = q.shape[0]
    T = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    k = 0
    for j in chain:
        O = np.eye(4)
        O[:3, :3] = _rot_rpy(j.rpy)
        O[:3, 3] = j.xyz
        T = T @ O
        if j.type == "revolute":
            Rj = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
            Rj[:, :3, :3] = _rot_axis(j.axis, q[:, k])
            T = T @ Rj
            k += 1
    if k != q.shape[1]:
        raise ValueError(f"{k} revolute joints, {q.shape[1]} joint values")
    return T


def revolute(chain: list[Joint]) -> list[Joint]:
    return [j for j in chain if j.type == "revolute"]


def j23_coupled(rel_launch: str) -> bool:
    """Default of the ``J23_coupled`` arg of an ABB support package's robot_interface launch file."""
    root = ET.parse(REF / rel_launch).getroot()
    vals = [a.get("default") for a in root.findall("arg") if a.get("name") == "J23_coupled"]
    if len(vals) != 1 or vals[0] not in ("true", "false"):
        raise ValueError(f"{rel_launch}: J23_coupled default {vals}")
    return vals[0] == "true"


def pose_errors_mm_rad(T_ours_mm: np.ndarray, T_ref_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position error (mm) and rotation angle of R_ours^T R_ref (rad), accurate near zero."""
    dp = np.linalg.norm(T_ours_mm[:, :3, 3] - 1000.0 * T_ref_m[:, :3, 3], axis=-1)
    D = np.swapaxes(T_ours_mm[:, :3, :3], -1, -2) @ T_ref_m[:, :3, :3]
    w = np.stack([D[:, 2, 1] - D[:, 1, 2], D[:, 0, 2] - D[:, 2, 0], D[:, 1, 0] - D[:, 0, 1]], axis=-1)
    s = 0.5 * np.linalg.norm(w, axis=-1)
    c = 0.5 * (np.trace(D, axis1=-2, axis2=-1) - 1.0)
    return dp, np.arctan2(s, c)


# --------------------------------------------------------------------------------------------
# Cases: which of our robots, which reference file, how controller joints map to URDF values
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    id: str
    robot: str
    urdf: str  # relative to tests/reference
    joints: tuple[str, ...]  # the revolute joints base_link -> tool0, controller axis 1..6
    vendor: str  # "KUKA" or "ABB"
    launch: str | None = None  # ABB: the launch file holding the J23_coupled default
    xfail: str | None = None


KUKA_A = tuple(f"joint_a{i}" for i in range(1, 7))
NUM = tuple(f"joint_{i}" for i in range(1, 7))

CASES = [
    Case("kr6_r700_sixx-kuka_experimental", "kuka_kr6_r700_sixx",
         "kuka_experimental/kuka_kr6_support/urdf/kr6r700sixx_macro.xacro", KUKA_A, "KUKA"),
    Case("kr6_r700_sixx-kroshu", "kuka_kr6_r700_sixx",
         "kuka_robot_descriptions/kuka_agilus_support/urdf/kr6_r700_sixx_macro.xacro", NUM, "KUKA"),
    Case("kr16_2-kuka_experimental", "kuka_kr16_2",
         "kuka_experimental/kuka_kr16_support/urdf/kr16_2_macro.xacro", KUKA_A, "KUKA"),
    Case("kr120_r2500_pro-kuka_experimental", "kuka_kr120_r2500_pro",
         "kuka_experimental/kuka_kr120_support/urdf/kr120r2500pro_macro.xacro", KUKA_A, "KUKA"),
    # The KR 150-2 (series 2000) description: no public KR 210-2 URDF was found. Our KR 210-2 file
    # equals it in every length, axis, limit (and speed); that the KR 210-2 shares the KR 150-2
    # arm is the robot file's claim (FreeCAD kr_210_2.csv, robotkinematicscatalogue), not this file's.
    Case("kr210_2-kuka_experimental_kr150_2", "kuka_kr210_2",
         "kuka_experimental/kuka_kr150_support/urdf/kr150_2_macro.xacro", KUKA_A, "KUKA"),
    Case("kr210_r2700_2-kroshu", "kuka_kr210_r2700_2",
         "kuka_robot_descriptions/kuka_quantec_support/urdf/kr210_r2700_2_macro.xacro", NUM, "KUKA"),
    # ROS-Industrial pull request #158 (not merged), "added support for kr210r2700".
    Case("kr210_r2700_extra-kuka_experimental_pr158", "kuka_kr210_r2700_extra",
         "kuka_experimental/kuka_kr210_support/urdf/kr210r2700extra_macro.xacro", KUKA_A, "KUKA"),
    # Third-party (a university lab), derived from the kuka_experimental KR 120 R2500 pro package.
    Case("kr300_r2500_ultra-raccoon_ncku", "kuka_kr300_r2500_ultra",
         "kuka_kr300_support/urdf/kr300r2500ultra_macro.xacro", KUKA_A, "KUKA"),
    Case("irb2400_10-abb", "abb_irb2400_10",
         "abb/abb_irb2400_support/urdf/irb2400_macro.xacro", NUM, "ABB",
         launch="abb/abb_irb2400_support/launch/robot_interface_download_irb2400.launch",
         xfail=(
             "IRB 2400 axis 3 is coupled: abb_irb2400_support sets J23_coupled=true, so the "
             "ROS-Industrial driver publishes joint_3 = axis3 - axis2 (the parallel linkage keeps "
             "the forearm angle a function of axis 3 alone; also ros-industrial/abb#193 on a real "
             "IRB 2400), while robots/abb_irb2400_10.toml treats A3 as relative to link 2 (OPW, "
             "no coupling). Lengths and axes agree to 6e-13 mm (test_geometry_with_urdf_joint_"
             "values: Robot.fk(q) equals the URDF at joint_3 = A3); with the driver's mapping "
             "they differ wherever A2 != 0, up to 1363 mm / 1.92 rad on 200 random poses."
         )),
    Case("irb4600_60_205-abb_experimental", "abb_irb4600_60_205",
         "abb_experimental/abb_irb4600_support/urdf/irb4600_60_205_macro.xacro", NUM, "ABB",
         launch="abb_experimental/abb_irb4600_support/launch/robot_interface_download_irb4600_60_205.launch"),
    # IRB 140T 6/0.81 (the IRB 140 arm); from a commit that is on no branch of abb_experimental.
    Case("irb140-abb_experimental_irb140t", "abb_irb140",
         "abb_experimental/abb_irb140_support/urdf/irb140t_6_81_macro.xacro", NUM, "ABB",
         launch="abb_experimental/abb_irb140_support/launch/robot_interface_download_irb140t_6_81.launch"),
]
KUKA_CASES = [c for c in CASES if c.vendor == "KUKA"]


def _param(cases: list[Case]) -> list:
    return [
        pytest.param(
            c, id=c.id, marks=[pytest.mark.xfail(strict=True, raises=AssertionError, reason=c.xfail)] if c.xfail else []
        )
        for c in cases
    ]


def controller_to_urdf(case: Case, q: np.ndarray) -> np.ndarray:
    """URDF joint values for controller joints q (N, 6) rad (mapping: module docstring)."""
    u = np.array(q, dtype=np.float64, copy=True)
    if case.vendor == "ABB" and j23_coupled(case.launch):
        u[:, 2] = q[:, 2] - q[:, 1]  # abb_robot_state_node: linkage_transform(factor -1)
    return u


def _sample(robot) -> np.ndarray:
    rng = np.random.default_rng(SEED)
    lim = robot.limits_rad
    q = rng.uniform(lim[:, 0], lim[:, 1], size=(N_RANDOM, 6))
    return np.vstack([robot.home_rad[None, :], np.zeros((1, 6)), q])


def _chain(case: Case) -> list[Joint]:
    ch = load_chain(case.urdf)
    if tuple(j.name for j in revolute(ch)) != case.joints:
        raise ValueError(f"{case.urdf}: revolute joints {[j.name for j in revolute(ch)]}")
    return ch


# --------------------------------------------------------------------------------------------
# Tests
# --------------------------------------------------------------------------------------------
def test_expression_evaluator() -> None:
    assert _eval_expr("radians(-90)", {}) == -math.pi / 2
    assert _eval_expr("-pi/2", {"pi": math.pi}) == -math.pi / 2
    assert _eval_expr("-DEG2RAD * 185", {"DEG2RAD": 0.5}) == -92.5
    assert _subst("0 ${radians(90)} 0", {}).split()[1] == repr(math.pi / 2)
    assert _subst("${prefix}link_1", {}) == "link_1"
    for bad in ("__import__('os')", "open", "radians.__class__", "[1]", "1 if 1 else 2"):
        with pytest.raises(ValueError):
            _eval_expr(bad, {})


@pytest.mark.parametrize("case", _param(CASES))
def test_fk_equals_published_description(case: Case) -> None:
    """Robot.fk(q) == T_base_link->tool0(map(q)) on the home pose, zeros and random joints."""
    robot = load_robot(case.robot)
    chain = _chain(case)
    q = _sample(robot)
    dp, dr = pose_errors_mm_rad(robot.fk(q), urdf_fk(chain, controller_to_urdf(case, q)))
    assert dp.max() < TOL_MM and dr.max() < TOL_RAD, (case.id, dp.max(), dr.max())


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id) for c in CASES if c.xfail])
def test_geometry_with_urdf_joint_values(case: Case) -> None:
    """Where the controller mapping fails, the geometry alone (q fed as URDF values) agrees."""
    robot = load_robot(case.robot)
    chain = _chain(case)
    q = _sample(robot)
    dp, dr = pose_errors_mm_rad(robot.fk(q), urdf_fk(chain, q))
    assert dp.max() < TOL_MM and dr.max() < TOL_RAD, (case.id, dp.max(), dr.max())


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id) for c in KUKA_CASES])
def test_kuka_tool0_at_home_has_z_forward(case: Case) -> None:
    """From the URDF alone: at A1..A6 = 0,-90,90,0,0,0, tool0 = Ry(+90°) (KUKA A,B,C = 0,90,0)."""
    chain = _chain(case)
    q = np.deg2rad(np.array([KUKA_HOME_DEG]))
    T = urdf_fk(chain, q)[0]
    R = T[:3, :3]
    assert np.allclose(R[:, 2], [1.0, 0.0, 0.0], atol=1e-12)  # Z out of the flange = +x of base
    assert np.allclose(R, [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-12)
    assert abs(T[1, 3]) < 1e-12 and T[0, 3] > 0  # in the XZ plane, in front of the base
    # upper arm up: the A3 joint (origin of its child link) lies above the A2 joint
    a2, a3 = revolute(chain)[1], revolute(chain)[2]
    z2 = urdf_fk(load_chain(case.urdf, tip=a2.child), q[:, :2])[0, 2, 3]
    z3 = urdf_fk(load_chain(case.urdf, tip=a3.child), q[:, :3])[0, 2, 3]
    assert z3 - z2 > 0.3  # metres: the whole upper arm


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id) for c in CASES if c.vendor == "ABB"])
def test_abb_tool0_at_zero_has_z_forward(case: Case) -> None:
    """From the URDF alone: at all-zero axes (ABB's calibration pose) tool0 = Ry(+90°), Z along +x."""
    T = urdf_fk(_chain(case), np.zeros((1, 6)))[0]
    assert np.allclose(T[:3, :3], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-9)  # irb2400: 1.57079632679
    assert abs(T[1, 3]) < 1e-12 and T[0, 3] > 0


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id) for c in KUKA_CASES])
def test_urdf_limits_are_the_controller_ranges(case: Case) -> None:
    """The xacro's joint limits (KUKA data-sheet ranges, per each package.xml) equal ours.

    A2 and A3 ranges are asymmetric, so they would not match if the URDF values were A2, A3
    with a sign change or an offset. (Several of our robot files took their limits from these
    very xacros; for them this is only a consistency check of the copy.)
    """
    robot = load_robot(case.robot)
    lim = np.array([[j.lower, j.upper] for j in revolute(_chain(case))])
    assert np.abs(lim - robot.limits_rad).max() < 1e-9, np.rad2deg(lim) - np.rad2deg(robot.limits_rad)
