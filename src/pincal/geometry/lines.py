"""Lines in space as unit dual vectors (Plücker coordinates).

A line through point ``p`` with unit direction ``a`` is the dual vector
``â = a + ε a*`` with moment ``a* = p × a`` (the paper's convention; note that
the twist of a Pinocchio revolute joint carries ``v = -ω × p = p × ω``, the
same sign, only because its linear part is the velocity of the point at the
origin). The dual dot and cross products (paper Eq. 3–4)

    â · b̂ = a·b + ε (a·b* + a*·b) = cos θ - ε d sin θ
    â × b̂ = a×b + ε (a×b* + a*×b)

give the angle θ and distance d between two lines and their common normal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from .spatial import cross3, kabsch, norm3, rotation_about

__all__ = [
    "Line",
    "Plane",
    "Relation",
    "common_normal",
    "fit_rigid",
    "dual_cross",
    "dual_dot",
    "relation",
]

#: Default tolerances of ``relation``: angle [rad] and distance [m].
ANGLE_TOLERANCE = 1e-6
DISTANCE_TOLERANCE = 1e-6


class Relation(Enum):
    """How two lines sit relative to each other."""

    COINCIDENT = "coincident"
    PARALLEL = "parallel"
    INTERSECTING = "intersecting"
    SKEW = "skew"


@dataclass(frozen=True, eq=False)
class Line:
    """An oriented line ``a + ε a*``.

    Attributes:
        direction: (3,) unit direction ``a``.
        moment: (3,) moment ``a* = p × a`` [m] for any point ``p`` on the line.
    """

    direction: np.ndarray
    moment: np.ndarray

    @classmethod
    def through(cls, point: np.ndarray, direction: np.ndarray) -> Line:
        """The line through ``point`` (3,) [m] along ``direction`` (3,), normalised."""
        a = np.asarray(direction, dtype=float)
        a = a / norm3(a)
        return cls(a, cross3(np.asarray(point, dtype=float), a))

    @property
    def point(self) -> np.ndarray:
        """(3,) the point of the line closest to the origin [m]: ``a × a*``."""
        return cross3(self.direction, self.moment)

    def distance_to(self, x: np.ndarray) -> np.ndarray:
        """Distance [m] from point(s) ``x`` (..., 3) to the line."""
        x = np.asarray(x, dtype=float)
        return np.linalg.norm(np.cross(x - self.point, self.direction), axis=-1)

    def project(self, x: np.ndarray) -> np.ndarray:
        """Foot of the perpendicular from ``x`` (3,) on the line (3,) [m]."""
        p = self.point
        return p + np.dot(np.asarray(x, dtype=float) - p, self.direction) * self.direction

    def reversed(self) -> Line:
        return Line(-self.direction, -self.moment)

    def transformed(self, rotation: np.ndarray, translation: np.ndarray) -> Line:
        """The line moved by the rigid motion ``x -> R x + t``."""
        a = rotation @ self.direction
        return Line(a, rotation @ self.moment + cross3(translation, a))

    def rotated_about(self, axis: Line, angle: float) -> Line:
        """The line rotated by ``angle`` [rad] about ``axis`` (right hand)."""
        rot = rotation_about(axis.direction, angle)
        p = axis.point
        return self.transformed(rot, p - rot @ p)

    def meet_plane(self, plane: Plane) -> np.ndarray:
        """(3,) intersection with ``plane`` (paper Eq. 7, for ``n · x = d``) [m].

        ``p = (n × a* + d a) / (a · n)``; raises ``ValueError`` if the line is
        parallel to the plane.
        """
        a, m = self.direction, self.moment
        denom = float(np.dot(a, plane.normal))
        if abs(denom) < 1e-12:
            raise ValueError("line parallel to plane")
        return (cross3(plane.normal, m) + plane.offset * a) / denom


@dataclass(frozen=True, eq=False)
class Plane:
    """The plane ``n · x = d``.

    Attributes:
        normal: (3,) unit normal ``n``.
        offset: ``d`` [m], the signed distance of the plane from the origin.
    """

    normal: np.ndarray
    offset: float

    def signed_distance(self, x: np.ndarray) -> np.ndarray:
        """Signed distance [m] of point(s) ``x`` (..., 3) to the plane."""
        return np.asarray(x, dtype=float) @ self.normal - self.offset


def dual_dot(u: Line, v: Line) -> tuple[float, float]:
    """Dual dot product (real, dual) = (cos θ, -d sin θ) (paper Eq. 3)."""
    return (
        float(np.dot(u.direction, v.direction)),
        float(np.dot(u.direction, v.moment) + np.dot(u.moment, v.direction)),
    )


def dual_cross(u: Line, v: Line) -> tuple[np.ndarray, np.ndarray]:
    """Dual cross product (real, dual) (paper Eq. 4): the common normal times ``sin θ + ε d cos θ``."""
    return (
        cross3(u.direction, v.direction),
        cross3(u.direction, v.moment) + cross3(u.moment, v.direction),
    )


def relation(
    u: Line, v: Line, angle_tol: float = ANGLE_TOLERANCE, distance_tol: float = DISTANCE_TOLERANCE
) -> Relation:
    """Classify two lines, with the angle [rad] and distance [m] tolerances given."""
    sin_angle = norm3(cross3(u.direction, v.direction))
    if sin_angle < np.sin(angle_tol):
        gap = norm3(cross3(v.point - u.point, u.direction))
        return Relation.COINCIDENT if gap < distance_tol else Relation.PARALLEL
    distance = abs(dual_dot(u, v)[1]) / sin_angle
    return Relation.INTERSECTING if distance < distance_tol else Relation.SKEW


def common_normal(u: Line, v: Line) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The common normal of two non-parallel lines, along ``n = u × v / |u × v|``.

    Returns:
        (foot on u (3,) [m], unit normal n (3,), signed distance [m] from u
        to v along n, angle [rad] from u to v about n, in (0, π)).

    Raises:
        ValueError: the lines are parallel (no unique common normal).
    """
    a, b = u.direction, v.direction
    cross = cross3(a, b)
    s = norm3(cross)
    if s < 1e-12:
        raise ValueError("parallel lines have no unique common normal")
    n = cross / s
    # Closest points pu + t a and pv + t' b differ by (distance) n.
    w = v.point - u.point
    t = float(cross3(w, b) @ n) / s
    return u.point + t * a, n, float(w @ n), math.atan2(s, float(a @ b))


def fit_rigid(source: list[Line], target: list[Line]) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The rigid motion ``x -> R x + t`` that best maps the ``source`` lines onto the ``target`` ones.

    R by Kabsch on the directions (oriented lines: a direction must map onto
    its partner's, not its opposite); t by least squares on the distances of
    the moved source points to the target lines (``Σ P_k t = Σ P_k (m_k - R s_k)``,
    ``P_k`` the projector normal to target line k).

    Returns:
        (R (3, 3), t (3,) [m], Σ |R a_k - b_k|² of the directions, Σ of the squared
        distances of the moved source points from the target lines [m²]).
    """
    a = np.array([s.direction for s in source])
    b = np.array([m.direction for m in target])
    rot = kabsch(a, b)
    projectors = np.eye(3) - np.einsum("ki,kj->kij", b, b)
    points = np.array([s.point for s in source]) @ rot.T
    gaps = np.array([m.point for m in target]) - points
    shift = np.linalg.lstsq(projectors.sum(axis=0), np.einsum("kij,kj->i", projectors, gaps), rcond=None)[0]
    off = np.einsum("kij,kj->ki", projectors, gaps - shift)
    return rot, shift, float(np.sum((a @ rot.T - b) ** 2)), float(np.sum(off**2))
