"""The URDF elements of a robot built from its DH table (``dh_table.table_urdf``): origins and links
drawn as simple cylinders, numbers as every pincal file writes them (``util.numbers``)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..util.numbers import format_number

__all__ = ["link_element", "origin_element"]

#: Values below this [m, rad] are rounding noise (``cos(π/2)`` = 6e-17): written ``0``.
_NOISE = 1e-15


def _numbers(values) -> str:
    return " ".join(format_number(v, zero_below=_NOISE) for v in values)


def origin_element(placement: np.ndarray) -> str:
    """``<origin xyz=... rpy=.../>`` of a (4, 4) placement [m]."""
    rpy = pin.rpy.matrixToRpy(placement[:3, :3])
    return f'<origin xyz="{_numbers(placement[:3, 3])}" rpy="{_numbers(rpy)}"/>'


def _cylinder(start: np.ndarray, end: np.ndarray, radius: float) -> list[str]:
    """Visual and collision cylinder from ``start`` to ``end`` (3,) in the link frame; none if too short."""
    vector = end - start
    length = float(np.linalg.norm(vector))
    if length < radius:
        return []
    z = vector / length
    placement = np.eye(4)
    placement[:3, :3] = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), z).matrix()
    placement[:3, 3] = (start + end) / 2
    geometry = f'<geometry><cylinder radius="{format_number(radius)}" length="{format_number(length)}"/></geometry>'
    return [f"    <visual>{origin_element(placement)}{geometry}</visual>",
            f"    <collision>{origin_element(placement)}{geometry}</collision>"]


def link_element(name: str, segments: list[tuple[np.ndarray, np.ndarray, float]]) -> str:
    """A ``<link>`` with a small inertial and a cylinder per segment (start (3,), end (3,), radius) [m]."""
    body = [f'  <link name="{name}">',
            '    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/>'
            '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>']
    for start, end, radius in segments:
        body += _cylinder(start, end, radius)
    return "\n".join(body + ["  </link>"])
