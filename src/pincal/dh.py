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

import numpy as np

from .errors import IdentificationError
from .geometry import cross3, norm3, rot_x, rot_y
from .lines import Line, Plane, common_normal

__all__ = [
    "DHChain",
    "DHParameters",
    "PARALLEL_THRESHOLD",
    "extract_chain",
    "link_transform",
    "pair_kinds",
]

#: Axes closer than this to parallel use Hayati's parameters [rad] (5°).
PARALLEL_THRESHOLD = np.deg2rad(5.0)
#: Below this distance [m] two points count as the same.
_TINY = 1e-12


def link_transform(kind: str, b: float, theta: float, a: float, alpha: float, beta: float) -> np.ndarray:
    """(4, 4) frame i+1 in frame i for one parameter row (``kind`` "dh" or "hayati"):
    ``Rz(θ) Tz(b) Tx(a) Rx(α)``, or ``Rz(θ) Tx(a) Rx(α) Ry(β)``, multiplied out."""
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    if kind == "hayati":
        cb, sb = math.cos(beta), math.sin(beta)
        r0, r1, r2 = (cb, 0.0, sb), (sa * sb, ca, -sa * cb), (-ca * sb, sa, ca * cb)  # Rx(α) Ry(β)
        return np.array([
            [ct * r0[0] - st * r1[0], -st * r1[1], ct * r0[2] - st * r1[2], a * ct],
            [st * r0[0] + ct * r1[0], ct * r1[1], st * r0[2] + ct * r1[2], a * st],
            [r2[0], r2[1], r2[2], 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ])
    return np.array([
        [ct, -st * ca, st * sa, a * ct],
        [st, ct * ca, -ct * sa, a * st],
        [0.0, sa, ca, b],
        [0.0, 0.0, 0.0, 1.0],
    ])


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
        return _heading_angle(self.base, self.frames[1][:3, 0])


def _heading_angle(base: np.ndarray, x2: np.ndarray) -> float:
    xb, yb = base[:3, 0], base[:3, 1]
    return float(np.arctan2(x2 @ yb, x2 @ xb))


def pair_kinds(axes: list[Line], threshold: float = PARALLEL_THRESHOLD) -> list[str]:
    """``"hayati"`` for each consecutive pair closer than ``threshold`` to parallel, else ``"dh"``."""
    kinds = []
    for u, v in zip(axes[:-1], axes[1:]):
        sin = norm3(cross3(u.direction, v.direction))
        kinds.append("hayati" if sin < np.sin(threshold) else "dh")
    return kinds


def _frame(origin, x, z) -> np.ndarray:
    out = np.eye(4)
    out[:3, 0], out[:3, 1], out[:3, 2] = x, cross3(z, x), z
    out[:3, 3] = origin
    return out


def _signed_angle(u, v, axis) -> float:
    return math.atan2(float(cross3(u, v) @ axis), float(u @ v))


def _unit(v) -> np.ndarray:
    return v / norm3(v)


def _next_frame(frame: np.ndarray, axis: Line, kind: str) -> tuple[np.ndarray, tuple]:
    """Frame on ``axis`` after ``frame``, and the parameters (b, θ, a, α, β)."""
    origin, x_i, z_i = frame[:3, 3], frame[:3, 0], frame[:3, 2]
    z_next = axis.direction
    if kind == "hayati":
        o_next = axis.meet_plane(Plane(z_i, float(z_i @ origin)))
        gap = o_next - origin
        a = norm3(gap)
        x_next = gap / a if a > _TINY else x_i
        theta = _signed_angle(x_i, x_next, z_i)
        y_next = cross3(z_i, x_next)
        zx, zy, zz = z_next @ x_next, z_next @ y_next, z_next @ z_i
        beta = float(np.arcsin(np.clip(zx, -1, 1)))
        alpha = float(np.arctan2(-zy, zz))
        new = frame @ link_transform("hayati", 0.0, theta, a, alpha, beta)
        return new, (0.0, theta, a, alpha, beta)
    foot, normal, dist, alpha = common_normal(Line.through(origin, z_i), axis)
    b = float((foot - origin) @ z_i)
    theta = _signed_angle(x_i, normal, z_i)
    new = frame @ link_transform("dh", b, theta, dist, alpha, 0.0)
    return new, (b, theta, dist, alpha, 0.0)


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
    n = len(axes)
    z_b = plane.normal
    try:
        origin = axes[0].meet_plane(plane)
    except ValueError:
        raise IdentificationError("axis 1 is parallel to the base plane") from None
    # Provisional base heading; frame 1 and everything after it are rotated
    # rigidly about axis 1 when the heading changes, so fix it first.
    ref = x_base if x_base is not None else np.eye(3)[np.argmin(np.abs(z_b))]
    x_b = _unit(ref - (ref @ z_b) * z_b)
    z_1 = axes[0].direction
    x_1 = _unit(x_b - (x_b @ z_1) * z_1)
    frame1 = _frame(origin, x_1, z_1)
    if heading_angle is not None:
        x2 = _next_frame(frame1, axes[1], kinds[0])[0][:3, 0] if n > 1 else _unit(
            point - axes[0].project(point)
        )
        turn = heading_angle - _heading_angle(_frame(origin, x_b, z_b), x2)
        # Turn x_B by -turn about z_B so that x_2 sits at heading_angle from it.
        c, s = np.cos(-turn), np.sin(-turn)
        x_b = c * x_b + s * cross3(z_b, x_b)
        x_1 = _unit(x_b - (x_b @ z_1) * z_1)
        frame1 = _frame(origin, x_1, z_1)
    base = _frame(origin, x_b, z_b)
    tilt = np.linalg.inv(base) @ frame1
    gamma = float(np.arctan2(-tilt[1, 2], tilt[2, 2]))
    delta = float(np.arcsin(np.clip(tilt[0, 2], -1, 1)))

    frames, rows = [frame1], []
    for i in range(1, n):
        frame, row = _next_frame(frames[-1], axes[i], kinds[i - 1])
        frames.append(frame)
        rows.append(row)
    # Last row: the measured point.
    last = frames[-1]
    o_n, x_n, z_n = last[:3, 3], last[:3, 0], last[:3, 2]
    foot = axes[-1].project(point)
    radius = norm3(point - foot)
    if radius < 1e-9:
        raise IdentificationError("the measured point lies on the last joint axis")
    x_p = (point - foot) / radius
    b = float((foot - o_n) @ z_n)
    theta = _signed_angle(x_n, x_p, z_n)
    frames.append(last @ link_transform("dh", b, theta, radius, 0.0, 0.0))
    rows.append((b, theta, radius, 0.0, 0.0))
    cols = np.array(rows).T
    params = DHParameters(
        tuple(kinds) + ("point",), cols[0], cols[1], cols[2], cols[3], cols[4],
        np.array([gamma, delta]),
    )
    return DHChain(base, np.array(frames), params)
