"""DH frames and parameters from a chain of joint axes (Rajeevlochana et al.).

Naming follows the paper (Saha's DH convention): frame i has ``z_i`` along
joint axis i; ``x_{i+1}`` runs along the common normal of axes i and i+1;

    b_i  distance along z_i from x_i to x_{i+1}       [m]
    θ_i  angle about z_i from x_i to x_{i+1}          [rad]
    a_i  distance along x_{i+1} from z_i to z_{i+1}   [m]
    α_i  angle about x_{i+1} from z_i to z_{i+1}      [rad]

so that frame i+1 = frame i · Rz(θ_i) Tz(b_i) Tx(a_i) Rx(α_i), and joint i
adds its reading to θ_i. Here, with n joints, frames 1..n sit on the axes,
frame 1's origin on the base plane, and frame n+1 is the measured point:
``x_{n+1}`` points from axis n to it, ``z_{n+1} = z_n`` (α_n = 0), so
(b_n, θ_n, a_n) are the point's height, azimuth and radius about axis n.

The common normal ``x_{i+1}`` is ``z_i × z_{i+1}`` normalised, so α_i is
in (0, π) and a_i is signed. For a nearly parallel pair (angle below
``PARALLEL_THRESHOLD``), classic DH puts the common normal arbitrarily far
away; those pairs use Hayati's modified parameters instead:

    frame i+1 = frame i · Rz(θ_i) Tx(a_i) Rx(α_i) Ry(β_i),   b_i = 0,

with frame i+1's origin where axis i+1 crosses the plane through frame i's
origin normal to z_i, and ``x_{i+1}`` pointing at it.

The base frame B sits on the base plane (``z_B`` its normal, towards the
robot) at axis 1. Its heading ``x_B`` is the one thing the measurements
cannot fix; by convention it makes the same angle with the arm at zero
configuration (the projection of ``x_2`` on the plane) as on the nominal
robot. Frame 1 = B · Rx(γ) Ry(δ): the tilt of axis 1 on the base plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import IdentificationError
from .lines import Line, Plane
from .spatial import cross3, cross_columns, norm3, rot_x, rot_y

__all__ = [
    "ChainBatch",
    "DHChain",
    "DHParameters",
    "PARALLEL_THRESHOLD",
    "as_arrays",
    "extract_chain",
    "extract_chains",
    "link_transform",
    "pair_kinds",
]

#: Axes closer than this to parallel use Hayati's parameters [rad] (5°).
PARALLEL_THRESHOLD = np.deg2rad(5.0)
#: Below this distance [m] two points count as the same.
_TINY = 1e-12


def link_transform(kind: str, b, theta, a, alpha, beta) -> np.ndarray:
    """Frame i+1 in frame i for one parameter row (``kind`` "dh" or "hayati"):
    ``Rz(θ) Tz(b) Tx(a) Rx(α)``, or ``Rz(θ) Tx(a) Rx(α) Ry(β)``, multiplied out.

    Floats give a (4, 4) matrix; (K,) arrays give (K, 4, 4), one per row.
    """
    if np.ndim(theta) == 0:
        trig = math.cos, math.sin
        b, theta, a, alpha, beta = float(b), float(theta), float(a), float(alpha), float(beta)
    else:
        trig = np.cos, np.sin
    ct, st = trig[0](theta), trig[1](theta)
    ca, sa = trig[0](alpha), trig[1](alpha)
    zero, one = 0.0 * ct, 0.0 * ct + 1.0
    if kind == "hayati":
        cb, sb = trig[0](beta), trig[1](beta)
        r0, r1, r2 = (cb, zero, sb), (sa * sb, ca, -sa * cb), (-ca * sb, sa, ca * cb)  # Rx(α) Ry(β)
        rows = [
            [ct * r0[0] - st * r1[0], -st * r1[1], ct * r0[2] - st * r1[2], a * ct],
            [st * r0[0] + ct * r1[0], ct * r1[1], st * r0[2] + ct * r1[2], a * st],
            [r2[0], r2[1], r2[2], zero],
            [zero, zero, zero, one],
        ]
    else:
        rows = [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [zero, sa, ca, b + zero],
            [zero, zero, zero, one],
        ]
    out = np.array(rows)
    return out if out.ndim == 2 else np.moveaxis(out, (0, 1), (-2, -1))


@dataclass(frozen=True, eq=False)
class DHParameters:
    """One row per joint, base to tip (row n is the measured point's).

    Attributes:
        kind: (n,) ``"dh"``, ``"hayati"`` (near-parallel pair) or ``"point"`` (last row).
        b, theta, a, alpha, beta: (n,) parameters [m, rad, m, rad, rad]
            (``beta`` is 0 on DH rows, ``b`` is 0 on Hayati rows).
        base_tilt: (2,) (γ, δ) [rad], frame 1 = B · Rx(γ) Ry(δ).
    """

    kind: tuple[str, ...]
    b: np.ndarray
    theta: np.ndarray
    a: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    base_tilt: np.ndarray

    def transforms(self, q: np.ndarray | None = None) -> np.ndarray:
        """(n+1, 4, 4) frames 1..n+1 in the base frame B, joints at ``q`` (n,) [rad]."""
        n = len(self.kind)
        q = np.zeros(n) if q is None else np.asarray(q, dtype=float)
        current = rot_x(self.base_tilt[0]) @ rot_y(self.base_tilt[1])
        out = [current]
        for i in range(n):
            current = current @ link_transform(
                self.kind[i], self.b[i], self.theta[i] + q[i], self.a[i], self.alpha[i], self.beta[i]
            )
            out.append(current)
        return np.array(out)


@dataclass(frozen=True, eq=False)
class DHChain:
    """DH frames of one robot at zero joint readings.

    Attributes:
        base: (4, 4) base frame B in the frame the axes were given in.
        frames: (n+1, 4, 4) frames 1..n+1 in that same frame.
        params: The parameters linking them.
    """

    base: np.ndarray
    frames: np.ndarray
    params: DHParameters

    @property
    def base_plane(self) -> Plane:
        """The base plane the frames were extracted on: through B's origin, normal z_B."""
        normal = self.base[:3, 2].copy()
        return Plane(normal, float(normal @ self.base[:3, 3]))

    @property
    def heading_angle(self) -> float:
        """Angle [rad] about z_B from x_B to x_2 projected on the base plane."""
        return float(_heading_angles(self.base[None], self.frames[1][None, :3, 0])[0])


def pair_kinds(axes: list[Line], threshold: float = PARALLEL_THRESHOLD) -> list[str]:
    """``"hayati"`` for each consecutive pair closer than ``threshold`` to parallel, else ``"dh"``."""
    kinds = []
    for u, v in zip(axes[:-1], axes[1:]):
        sin = norm3(cross3(u.direction, v.direction))
        kinds.append("hayati" if sin < np.sin(threshold) else "dh")
    return kinds


# --------------------------------------------------------------------------- the extraction
# On K chains at once (the uncertainty's finite differences ask for dozens): vectors are (K, 3),
# frames (K, 4, 4); extract_chain is the case K = 1.


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return (u * v).sum(axis=1)


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row by row ``u × v`` of (K, 3) arrays (``np.cross`` costs four times more on a few rows)."""
    return cross_columns(u.T, v.T).T


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.sqrt(_dot(v, v))[:, None]


def _frame(origin: np.ndarray, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    out = np.zeros((len(origin), 4, 4))
    out[:, :3, 0], out[:, :3, 1], out[:, :3, 2], out[:, :3, 3] = x, _cross(z, x), z, origin
    out[:, 3, 3] = 1.0
    return out


def _heading_angles(base: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """(K,) angles [rad] about z_B from x_B of the frames ``base`` (K, 4, 4) to ``x2`` (K, 3)."""
    return np.arctan2(_dot(x2, base[:, :3, 1]), _dot(x2, base[:, :3, 0]))


def _signed_angle(u: np.ndarray, v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    return np.arctan2(_dot(_cross(u, v), axis), _dot(u, v))


def _meet_plane(direction: np.ndarray, moment: np.ndarray, normal: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """(K, 3) where the lines meet the planes ``n · x = d`` (``Line.meet_plane``); ValueError if
    one is parallel to its plane."""
    denom = _dot(direction, normal)
    if np.any(np.abs(denom) < 1e-12):
        raise ValueError("line parallel to plane")
    return (_cross(normal, moment) + offset[:, None] * direction) / denom[:, None]


def _project(direction: np.ndarray, point: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(K, 3) feet of the perpendiculars from ``x`` on the lines through ``point`` (``Line.project``)."""
    return point + _dot(x - point, direction)[:, None] * direction


def _next_frame(frame: np.ndarray, direction: np.ndarray, moment: np.ndarray, kind: str,
                axis_point: np.ndarray):
    """(K, 4, 4) frames on the axes after ``frame``, and (5, K) their parameters (b, θ, a, α, β);
    ``axis_point``: (K, 3) each axis's point nearest the origin, ``direction × moment``."""
    origin, x_i, z_i = frame[:, :3, 3], frame[:, :3, 0], frame[:, :3, 2]
    zero = np.zeros(len(frame))
    if kind == "hayati":
        o_next = _meet_plane(direction, moment, z_i, _dot(z_i, origin))
        gap = o_next - origin
        a = np.sqrt(_dot(gap, gap))
        far = a > _TINY
        x_next = np.where(far[:, None], gap / np.where(far, a, 1.0)[:, None], x_i)
        theta = _signed_angle(x_i, x_next, z_i)
        y_next = _cross(z_i, x_next)
        zx, zy, zz = _dot(direction, x_next), _dot(direction, y_next), _dot(direction, z_i)
        beta = np.arcsin(np.clip(zx, -1, 1))
        alpha = np.arctan2(-zy, zz)
        row = (zero, theta, a, alpha, beta)
    else:
        # The common normal of the line through the origin along z_i and the axis (``lines.common_normal``).
        u_dir = _unit(z_i)
        u_point = origin - _dot(origin, u_dir)[:, None] * u_dir  # u × (origin × u), u a unit vector
        cross = _cross(u_dir, direction)
        sin = np.sqrt(_dot(cross, cross))
        if np.any(sin < 1e-12):
            raise ValueError("parallel lines have no unique common normal")
        normal = cross / sin[:, None]
        w = axis_point - u_point
        foot = u_point + (_dot(_cross(w, direction), normal) / sin)[:, None] * u_dir
        b = _dot(foot - origin, z_i)
        row = (b, _signed_angle(x_i, normal, z_i), _dot(w, normal), np.arctan2(sin, _dot(u_dir, direction)), zero)
    return frame @ link_transform(kind, *row), np.array(row)


class ChainBatch(NamedTuple):
    """The DH frames and parameters of K chains (``extract_chains``)."""

    base: np.ndarray       # (K, 4, 4)
    frames: np.ndarray     # (K, n + 1, 4, 4)
    params: np.ndarray     # (K, 5, n): b, θ, a, α, β
    base_tilt: np.ndarray  # (K, 2): γ, δ

    def chain(self, k: int, kinds: list[str]) -> DHChain:
        """Chain ``k`` as a DHChain (its pair ``kinds``, then the point row)."""
        b, theta, a, alpha, beta = (self.params[k, f].copy() for f in range(5))
        params = DHParameters(tuple(kinds) + ("point",), b, theta, a, alpha, beta, self.base_tilt[k].copy())
        return DHChain(self.base[k].copy(), self.frames[k].copy(), params)


def as_arrays(chains: list[tuple[list[Line], Plane, np.ndarray]]) -> tuple[np.ndarray, ...]:
    """The arrays ``extract_chains`` takes, of K (axes, base plane, point) triples: (K, n, 3) axis
    directions and moments, (K, 3) plane normals, (K,) offsets, (K, 3) points."""
    return (np.array([[a.direction for a in axes] for axes, _, _ in chains], dtype=float),
            np.array([[a.moment for a in axes] for axes, _, _ in chains], dtype=float),
            np.array([plane.normal for _, plane, _ in chains], dtype=float),
            np.array([plane.offset for _, plane, _ in chains], dtype=float),
            np.array([point for _, _, point in chains], dtype=float))


def extract_chains(
    directions: np.ndarray,
    moments: np.ndarray,
    normals: np.ndarray,
    offsets: np.ndarray,
    points: np.ndarray,
    kinds: list[str],
    *,
    x_base: np.ndarray | None = None,
    heading_angle: float | None = None,
) -> ChainBatch:
    """``extract_chain`` of K chains at once: axes as (K, n, 3) unit directions and moments,
    base planes as (K, 3) normals and (K,) offsets, (K, 3) measured points; ``x_base`` (K, 3)
    or one ``heading_angle`` for all. Raises as ``extract_chain`` does if any chain would."""
    n = directions.shape[1]
    axis_points = _cross(directions.reshape(-1, 3), moments.reshape(-1, 3)).reshape(directions.shape)
    base, frame1 = _base_and_first_frame(directions, moments, normals, offsets, points, kinds, axis_points,
                                         x_base, heading_angle)
    # Frame 1 = B · Rx(γ) Ry(δ): z_1 in B is (sin δ, -sin γ cos δ, cos γ cos δ).
    z_in_base = [_dot(base[:, :3, c], directions[:, 0]) for c in range(3)]
    tilts = np.stack([np.arctan2(-z_in_base[1], z_in_base[2]), np.arcsin(np.clip(z_in_base[0], -1, 1))], axis=1)
    frames, rows = [frame1], []
    for i in range(1, n):
        frame, row = _next_frame(frames[-1], directions[:, i], moments[:, i], kinds[i - 1], axis_points[:, i])
        frames.append(frame)
        rows.append(row)
    # Last row: the measured point.
    last = frames[-1]
    o_n, x_n, z_n = last[:, :3, 3], last[:, :3, 0], last[:, :3, 2]
    foot = _project(directions[:, -1], axis_points[:, -1], points)
    radius = np.sqrt(_dot(points - foot, points - foot))
    if np.any(radius < 1e-9):
        raise IdentificationError("the measured point lies on the last joint axis")
    x_p = (points - foot) / radius[:, None]
    b = _dot(foot - o_n, z_n)
    theta = _signed_angle(x_n, x_p, z_n)
    zero = np.zeros(len(points))
    frames.append(last @ link_transform("dh", b, theta, radius, zero, zero))
    rows.append(np.array([b, theta, radius, zero, zero]))
    return ChainBatch(base, np.stack(frames, axis=1), np.moveaxis(np.stack(rows, axis=-1), 1, 0), tilts)


def _base_and_first_frame(directions, moments, normals, offsets, points, kinds, axis_points,
                          x_base: np.ndarray | None, heading_angle: float | None) -> tuple[np.ndarray, np.ndarray]:
    """(K, 4, 4) base frames B and frames 1 of ``extract_chains``' K chains: B at axis 1's foot on
    the base plane, x_B along ``x_base`` or turned so that x_2 makes ``heading_angle`` with it."""
    n = directions.shape[1]
    z_b = normals
    try:
        origin = _meet_plane(directions[:, 0], moments[:, 0], normals, offsets)
    except ValueError:
        raise IdentificationError("axis 1 is parallel to the base plane") from None
    # Provisional base heading; frame 1 and everything after it are rotated
    # rigidly about axis 1 when the heading changes, so fix it first.
    ref = x_base if x_base is not None else np.eye(3)[np.argmin(np.abs(z_b), axis=1)]
    x_b = _unit(ref - _dot(ref, z_b)[:, None] * z_b)
    z_1 = directions[:, 0]
    x_1 = _unit(x_b - _dot(x_b, z_1)[:, None] * z_1)
    frame1 = _frame(origin, x_1, z_1)
    if heading_angle is not None:
        if n > 1:
            x2 = _next_frame(frame1, directions[:, 1], moments[:, 1], kinds[0], axis_points[:, 1])[0][:, :3, 0]
        else:
            x2 = _unit(points - _project(directions[:, 0], axis_points[:, 0], points))
        turn = heading_angle - _heading_angles(_frame(origin, x_b, z_b), x2)
        # Turn x_B by -turn about z_B so that x_2 sits at heading_angle from it.
        c, s = np.cos(-turn)[:, None], np.sin(-turn)[:, None]
        x_b = c * x_b + s * _cross(z_b, x_b)
        x_1 = _unit(x_b - _dot(x_b, z_1)[:, None] * z_1)
        frame1 = _frame(origin, x_1, z_1)
    return _frame(origin, x_b, z_b), frame1


def extract_chain(
    axes: list[Line],
    plane: Plane,
    point: np.ndarray,
    kinds: list[str],
    *,
    x_base: np.ndarray | None = None,
    heading_angle: float | None = None,
) -> DHChain:
    """DH frames and parameters of a chain of joint axes at zero readings.

    Args:
        axes: n joint axes, base to tip, oriented as the joints turn.
        plane: The base plane, normal towards the robot.
        point: (3,) the measured point [m].
        kinds: n-1 pair kinds (``pair_kinds``): ``"dh"`` or ``"hayati"``.
        x_base: (3,) heading of the base frame (projected on the plane), or
        heading_angle: the angle [rad] the arm's x_2 must make with x_B
            (``DHChain.heading_angle`` of the nominal robot). Give one.

    Raises:
        IdentificationError: axis 1 parallel to the base plane, or the
            measured point on the last axis.
    """
    batch = extract_chains(*as_arrays([(axes, plane, point)]), kinds,
                           x_base=None if x_base is None else np.array([x_base], dtype=float),
                           heading_angle=heading_angle)
    return batch.chain(0, kinds)
