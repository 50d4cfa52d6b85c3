"""Small geometry, one copy each: rotations, cross products, bases, angle wrapping, 4×4 transforms.

Numpy only (no Pinocchio), so that the line, circle and DH modules can use
it at import time. Vectors are (3,) or, where a function says so,
component-major (3, N) so that every operation runs on contiguous rows of N
numbers.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "cross3",
    "cross_columns",
    "kabsch",
    "norm3",
    "perpendicular_basis",
    "rot_x",
    "rot_y",
    "rot_z",
    "rotation_about",
    "skew",
    "translation",
    "turn_columns",
    "wrap_angle",
]


def skew(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) cross-product matrices of (..., 3) vectors: ``skew(a) @ b = a × b``."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def rotation_about(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations by ``angle`` (scalar or (N,)) [rad] about the unit ``axis`` (3,) (Rodrigues)."""
    angle = np.asarray(angle, dtype=float)
    k = skew(np.asarray(axis, dtype=float))
    s = np.sin(angle)[..., None, None]
    c = (1.0 - np.cos(angle))[..., None, None]
    return np.eye(3) + s * k + c * (k @ k)


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` of two (3,) vectors; ``np.cross`` costs twenty times more on one pair (the
    components are taken as Python floats: the same IEEE arithmetic, without numpy's scalar overhead)."""
    a0, a1, a2 = a.tolist() if isinstance(a, np.ndarray) else a
    b0, b1, b2 = b.tolist() if isinstance(b, np.ndarray) else b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def norm3(v: np.ndarray) -> float:
    """Length of a (3,) vector; ``np.linalg.norm`` costs thirty times more on one."""
    x, y, z = v.tolist() if isinstance(v, np.ndarray) else v
    return math.sqrt(x * x + y * y + z * z)


def cross_columns(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` column by column of component-major (3, N) arrays (either may be (3, 1) or (3,))."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def turn_columns(axis: np.ndarray, cos: np.ndarray, sin: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(3, N) vectors ``v`` (3, N), each turned about the unit ``axis`` (3,) by its angle,
    given as ``cos`` and ``sin`` (N,) (Rodrigues; a plane rotation about a coordinate axis)."""
    hot = np.flatnonzero(axis)
    if len(hot) == 1 and axis[hot[0]] in (1.0, -1.0):
        a = int(hot[0])
        b, d = (a + 1) % 3, (a + 2) % 3
        sin = sin * axis[a]
        out = np.empty(np.shape(v))
        out[a] = v[a]
        out[b] = cos * v[b] - sin * v[d]
        out[d] = sin * v[b] + cos * v[d]
        return out
    along = axis @ v
    return cos * v + sin * cross_columns(axis[:, None], v) + np.outer(axis, (1.0 - cos) * along)


def kabsch(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(3, 3) the proper rotation R minimising Σ |R s_k - t_k|² over rows of ``source`` and
    ``target`` (K, 3) (Kabsch: SVD of their correlation, a reflection turned into a rotation).
    Centre the rows first for a rigid fit."""
    u, _, vt = np.linalg.svd(np.asarray(target, dtype=float).T @ np.asarray(source, dtype=float))
    sign = np.sign(np.linalg.det(u @ vt)) or 1.0
    return u @ np.diag([1.0, 1.0, sign]) @ vt


def perpendicular_basis(direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u, v): unit vectors with ``(u, v, direction)`` a right-handed orthonormal frame.

    ``u`` is ``e × direction`` normalised, ``e`` the coordinate axis least
    aligned with ``direction``: the same basis for the same direction, always.
    """
    d = np.asarray(direction, dtype=float)
    helper = _EYE3[np.argmin(np.abs(d))]
    u = cross3(helper, d)
    u /= norm3(u)
    return u, cross3(d, u)


def wrap_angle(angle):
    """Angle(s) [rad] wrapped into (-π, π]; a float for a float, an array for an array."""
    out = np.angle(np.exp(1j * np.asarray(angle, dtype=float)))
    return float(out) if np.ndim(out) == 0 else out


_EYE3 = np.eye(3)
_EYE3.flags.writeable = False
_EYE4 = np.eye(4)
_EYE4.flags.writeable = False


def translation(x: float, y: float, z: float) -> np.ndarray:
    """(4, 4) pure translation [m]."""
    out = _EYE4.copy()
    out[:3, 3] = (x, y, z)
    return out


def _rotation4(axis: int, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    b, d = (axis + 1) % 3, (axis + 2) % 3
    out = _EYE4.copy()
    out[b, b], out[b, d], out[d, b], out[d, d] = c, -s, s, c
    return out


def rot_x(angle: float) -> np.ndarray:
    """(4, 4) rotation about x by ``angle`` [rad]."""
    return _rotation4(0, angle)


def rot_y(angle: float) -> np.ndarray:
    """(4, 4) rotation about y by ``angle`` [rad]."""
    return _rotation4(1, angle)


def rot_z(angle: float) -> np.ndarray:
    """(4, 4) rotation about z by ``angle`` [rad]."""
    return _rotation4(2, angle)
