"""A robot's chain as classic (standard) and modified (Craig) DH tables.

Standard DH (rows i = 1..n, frames 1..n+1, frame i on joint axis i, fixed in
link i-1; ``pincal.dh``'s convention with ``d`` for the paper's ``b``; in
the textbook numbering where A_i maps frame i-1 to frame i, subtract one
from every frame number: the base transform gives frame 0):

    frame i+1 = frame i · Rz(θ_i + q_i) Tz(d_i) Tx(a_i) Rx(α_i)        kind "dh"
    frame i+1 = frame i · Rz(θ_i + q_i) Tx(a_i) Rx(α_i) Ry(β_i)        kind "hayati", d_i = 0

Pairs of axes within ``pincal.dh.PARALLEL_THRESHOLD`` (5°) of parallel are
Hayati rows. Rows 1..n-1 come from ``pincal.dh.extract_chain`` on the axis
lines at zero readings. Frame 1 is the foot of the root origin on axis 1,
its x the root x projected on the plane normal to axis 1 (root y if axis 1
is within 26° of root x). The last row, free in DH, puts frame n+1 at the tip link's
origin (α_n = 0; with the origin on axis n, a_n = 0 and θ_n points x_{n+1}
along the tip's x projected), so the tip's tool transform is a rotation.

    tip(q) = base · Π_i A_i(q_i) · tool         (base: frame 1 in the root link)

That is pincal's sign convention (α in (0, π)). A robot built from its own
DH table (``--dh``: its URDF carries the table) gets the table's signs and
zeros instead (``robot.dh_convention``): a frame whose x the table points
the other way is turned by π about its z (α, a, β change sign, θ gains π,
the next θ loses it; the base or tool transform takes the turn at the ends),
and angles are taken within π of the table's (α −90° stays −90°, θ 0 stays 0).
The same frames, the same forward kinematics.

Modified DH (Craig; frame i on axis i, fixed in link i, x_i along the
common normal towards axis i+1):

    frame i = frame i-1 · Rx(α_{i-1}) Tx(a_{i-1}) Rz(θ_i + q_i) Tz(d_i)          kind "dh"
    frame i = frame i-1 · Rx(α_{i-1}) Tx(a_{i-1}) Ry(β_{i-1}) Rz(θ_i + q_i) Tz(d_i)  kind "hayati"

with frame 0 = base (α_0 = a_0 = 0) and row i carrying (α_{i-1}, a_{i-1},
β_{i-1}) of standard row i-1 and (θ_i, d_i) of standard row i: Craig frame
i = standard frame i · Rz(θ_i + q_i) Tz(d_i), an exact rewriting.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.dh import extract_chain, link_transform, pair_kinds
from ..geometry.lines import Plane
from ..geometry.spatial import cross3, rot_x, rot_y, rot_z, translation
from ..robot.dh_convention import table_convention
from ..robot.model import Robot, nominal_axes
from ._frames import read_only, root_link, tool_frames

__all__ = [
    "StandardDHTable",
    "ModifiedDHTable",
    "dh_forward",
    "modified_dh_forward",
    "modified_dh_table",
    "standard_dh_table",
]


@dataclass(frozen=True, eq=False)
class StandardDHTable:
    """Standard DH table of a chain (see the module docstring).

    Attributes:
        joints: (n,) chain joint names, base to tip.
        kind: (n,) ``"dh"`` or ``"hayati"`` (row i: axes i, i+1 near parallel).
        d, theta, a, alpha, beta: (n,) [m, rad, m, rad, rad]; ``beta`` is 0 on
            DH rows, ``d`` is 0 on Hayati rows.
        root: Name of the root link ``base`` is given in.
        base: (4, 4) DH frame 1 in the root link [m].
        tool_names: (k,) frames given by ``tools``: the tip link first, then
            ``measured_point`` if the model has it on the last link.
        tools: (k, 4, 4) each of those frames in DH frame n+1 [m].
        signs: Whose signs and zeros the rows follow: ``""`` pincal's, else the name of the DH table
            the robot was built from (``robot.dh_convention``).
    """

    joints: tuple[str, ...]
    kind: tuple[str, ...]
    d: np.ndarray
    theta: np.ndarray
    a: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    root: str
    base: np.ndarray
    tool_names: tuple[str, ...]
    tools: np.ndarray
    signs: str = ""

    def forward(self, q: np.ndarray) -> np.ndarray:
        """(N, k, 4, 4) tool frames in the root link at readings ``q`` (N, n) [rad]."""
        return dh_forward(self, q)


@dataclass(frozen=True, eq=False)
class ModifiedDHTable:
    """Modified (Craig) DH table of a chain (see the module docstring).

    Attributes:
        joints: (n,) chain joint names, base to tip.
        kind: (n,) ``"hayati"`` where row i's ``beta`` (axes i-1, i near parallel) applies.
        alpha, a, beta: (n,) α_{i-1} [rad], a_{i-1} [m], β_{i-1} [rad] (row 1: 0).
        theta, d: (n,) θ_i [rad], d_i [m].
        root: Name of the root link ``base`` is given in.
        base: (4, 4) frame 0 in the root link [m].
        tool_names: (k,) as in ``StandardDHTable``.
        tools: (k, 4, 4) each of those frames in frame n [m].
        signs: As in ``StandardDHTable``.
    """

    joints: tuple[str, ...]
    kind: tuple[str, ...]
    alpha: np.ndarray
    a: np.ndarray
    beta: np.ndarray
    theta: np.ndarray
    d: np.ndarray
    root: str
    base: np.ndarray
    tool_names: tuple[str, ...]
    tools: np.ndarray
    signs: str = ""

    def forward(self, q: np.ndarray) -> np.ndarray:
        """(N, k, 4, 4) tool frames in the root link at readings ``q`` (N, n) [rad]."""
        return modified_dh_forward(self, q)


def _unit(v):
    return v / np.linalg.norm(v)


def _signed_angle(u, v, axis) -> float:
    return float(np.arctan2(cross3(u, v) @ axis, u @ v))


def _last_row(frame_n: np.ndarray, tip: np.ndarray) -> tuple[float, float, float]:
    """(d, θ, a) putting frame n+1 at the tip origin (α = 0)."""
    origin, x_n, z_n = frame_n[:3, 3], frame_n[:3, 0], frame_n[:3, 2]
    gap = tip[:3, 3] - origin
    d = float(gap @ z_n)
    radial = gap - d * z_n
    a = float(np.linalg.norm(radial))
    if a > 1e-9:
        return d, _signed_angle(x_n, radial / a, z_n), a
    # Tip on axis n: point x_{n+1} along the tip's x (or y) projected.
    for ref in (tip[:3, 0], tip[:3, 1]):
        flat = ref - (ref @ z_n) * z_n
        if np.linalg.norm(flat) > 1e-6:
            return d, _signed_angle(x_n, _unit(flat), z_n), 0.0
    return d, 0.0, 0.0


def standard_dh_table(robot: Robot) -> StandardDHTable:
    """The robot's chain (its model as loaded) as a standard DH table."""
    axes = nominal_axes(robot)[0]
    n = len(axes)
    kinds = pair_kinds(axes)
    z1 = axes[0].direction
    x_ref = np.array([1.0, 0.0, 0.0]) if abs(z1[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    # A point off the last axis: extract_chain's point row is replaced below.
    last = axes[-1]
    off = cross3(last.direction, x_ref)
    off = off if np.linalg.norm(off) > 0.1 else cross3(last.direction, np.array([0.0, 0.0, 1.0]))
    chain = extract_chain(axes, Plane(z1, 0.0), last.point + _unit(off), kinds, x_base=x_ref)
    p = chain.params
    # Frame 1 on the plane normal to axis 1 through the root origin: the tilt is the identity.
    base = chain.base @ rot_x(p.base_tilt[0]) @ rot_y(p.base_tilt[1])
    frames = [base]
    for i in range(n - 1):
        frames.append(frames[-1] @ link_transform(kinds[i], p.b[i], p.theta[i], p.a[i], p.alpha[i], p.beta[i]))
    names, tools_in_joint = tool_frames(robot)
    joint_n = nominal_axes(robot)[1][-1]
    tip = joint_n @ tools_in_joint[0]
    d_n, theta_n, a_n = _last_row(frames[-1], tip)
    frame_end = frames[-1] @ link_transform("dh", d_n, theta_n, a_n, 0.0, 0.0)
    tools = np.array([np.linalg.inv(frame_end) @ joint_n @ t for t in tools_in_joint])
    col = lambda values, last_value: np.array(list(values[: n - 1]) + [last_value], dtype=float)  # noqa: E731
    theta, a, alpha, beta = col(p.theta, theta_n), col(p.a, a_n), col(p.alpha, 0.0), col(p.beta, 0.0)
    convention = table_convention(robot, np.array([*frames, frame_end]))
    signs = ""
    if convention is not None:  # the user's table's signs and zeros: frames turned by π about z where they differ
        theta, a, alpha, beta = convention.rows(theta, a, alpha, beta)
        base = base @ rot_z(np.pi) if convention.flips[0] else base
        tools = np.array([rot_z(np.pi) @ t for t in tools]) if convention.flips[-1] else tools
        signs = convention.name
    return StandardDHTable(
        joints=tuple(robot.joint_names),
        kind=tuple(kinds) + ("dh",),
        d=read_only(col(p.b, d_n)), theta=read_only(theta), a=read_only(a), alpha=read_only(alpha),
        beta=read_only(beta),
        root=root_link(robot), base=read_only(base),
        tool_names=names, tools=read_only(tools), signs=signs,
    )


def modified_dh_table(robot_or_table: Robot | StandardDHTable) -> ModifiedDHTable:
    """The chain as a modified (Craig) DH table, rewritten exactly from the standard one."""
    t = robot_or_table if isinstance(robot_or_table, StandardDHTable) else standard_dh_table(robot_or_table)
    n = len(t.joints)
    shift = lambda v: read_only(np.concatenate([[0.0], v[:-1]]))  # noqa: E731
    # Standard frame n+1 = Craig frame n · Tx(a_n) Rx(α_n).
    last = translation(t.a[-1], 0.0, 0.0) @ rot_x(t.alpha[-1])
    return ModifiedDHTable(
        joints=t.joints,
        kind=("dh",) + t.kind[: n - 1],
        alpha=shift(t.alpha), a=shift(t.a), beta=shift(t.beta),
        theta=read_only(t.theta), d=read_only(t.d),
        root=t.root, base=read_only(t.base),
        tool_names=t.tool_names, tools=read_only([last @ x for x in t.tools]), signs=t.signs,
    )


def _as_configurations(q, n: int) -> np.ndarray:
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.shape[1] != n:
        raise ValueError(f"expected readings of {n} joints, got {q.shape[1]}")
    return q


def dh_forward(table: StandardDHTable, q: np.ndarray) -> np.ndarray:
    """(N, k, 4, 4) tool frames in the root link of a standard DH table at ``q`` (N, n) [rad]."""
    q = _as_configurations(q, len(table.joints))
    out = np.empty((len(q), len(table.tools), 4, 4))
    for c, reading in enumerate(q):
        current = table.base
        for i, kind in enumerate(table.kind):
            current = current @ link_transform(
                kind, table.d[i], table.theta[i] + reading[i], table.a[i], table.alpha[i], table.beta[i]
            )
        out[c] = current @ table.tools
    return out


def modified_dh_forward(table: ModifiedDHTable, q: np.ndarray) -> np.ndarray:
    """(N, k, 4, 4) tool frames in the root link of a modified DH table at ``q`` (N, n) [rad]."""
    q = _as_configurations(q, len(table.joints))
    out = np.empty((len(q), len(table.tools), 4, 4))
    for c, reading in enumerate(q):
        current = table.base
        for i in range(len(table.joints)):
            step = rot_x(table.alpha[i]) @ translation(table.a[i], 0.0, 0.0)
            if table.kind[i] == "hayati":
                step = step @ rot_y(table.beta[i])
            current = current @ step @ rot_z(table.theta[i] + reading[i]) @ translation(0.0, 0.0, table.d[i])
        out[c] = current @ table.tools
    return out
