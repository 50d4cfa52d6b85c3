"""Orientations as target files write them: unit quaternions and rotation vectors, to and from
rotation matrices; poses as (4, 4) placements and the change from one to another.

A rotation has two quaternions (q, -q) and, past half a turn, more than one rotation vector of
length up to 2π; written back, each is the one nearest what the file held, so that a target
that barely moved reads as barely changed.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = ["QUATERNION_TOLERANCE", "pose", "pose_change", "quaternion_matrix", "quaternion_near",
           "rotation_vector_near"]

#: How far from 1 the norm of a written quaternion may be (rounding of seven digits or so).
QUATERNION_TOLERANCE = 1e-6


def pose(position: np.ndarray, rotation: np.ndarray | None = None) -> np.ndarray:
    """(4, 4) placement of ``position`` (3,) [m] and ``rotation`` (3, 3) (default: none)."""
    out = np.eye(4)
    out[:3, 3] = position
    if rotation is not None:
        out[:3, :3] = rotation
    return out


def pose_change(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(distance [m], rotation angle [rad]) from placement ``a`` (4, 4) to ``b`` (4, 4)."""
    return (float(np.linalg.norm(b[:3, 3] - a[:3, 3])),
            float(np.linalg.norm(pin.log3(a[:3, :3].T @ b[:3, :3]))))


def quaternion_matrix(wxyz: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of the quaternion ``(w, x, y, z)`` (4,), normalised.

    Raises:
        ValueError: its norm is more than ``QUATERNION_TOLERANCE`` from 1.
    """
    wxyz = np.asarray(wxyz, dtype=float)
    norm = float(np.linalg.norm(wxyz))
    if not abs(norm - 1.0) <= QUATERNION_TOLERANCE:
        raise ValueError(f"the quaternion (qw, qx, qy, qz) has norm {norm:.9g}, not 1 "
                         f"(within {QUATERNION_TOLERANCE:g})")
    w, x, y, z = wxyz / norm
    return pin.Quaternion(w, x, y, z).toRotationMatrix()


def quaternion_near(rotation: np.ndarray, old: np.ndarray | None = None) -> np.ndarray:
    """(4,) ``(w, x, y, z)`` of ``rotation`` (3, 3): of q and -q, the one nearer ``old`` (4,)
    (default: w >= 0)."""
    q = pin.Quaternion(np.asarray(rotation, dtype=float))
    out = np.array([q.w, q.x, q.y, q.z])
    reference = np.array([1.0, 0, 0, 0]) if old is None else np.asarray(old, dtype=float)
    return -out if out @ reference < 0 else out


def rotation_vector_near(rotation: np.ndarray, old: np.ndarray | None = None) -> np.ndarray:
    """(3,) rotation vector (axis × angle [rad]) of ``rotation`` (3, 3): of ``v`` and its
    equivalent ``v - 2π v/|v|`` (the same turn the other way round), the one nearer ``old`` (3,)."""
    v = pin.log3(np.asarray(rotation, dtype=float))
    angle = float(np.linalg.norm(v))
    if old is None or angle < 1e-12:
        return v
    other = v - 2 * np.pi * v / angle
    return other if np.linalg.norm(other - old) < np.linalg.norm(v - old) else v
