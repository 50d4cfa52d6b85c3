"""KUKA's conventions: axis values to URDF readings, the A B C angles, and the S and T flags.

**Axes.** ``KUKA_AXES`` is the one table from a KRL program's axis values (``E6AXIS``
``A1``..``A6``, degrees) to the URDF's readings: ``reading [rad] = sign · radians(Ai) + offset``.
The ROS-Industrial KUKA URDFs (``kuka_experimental``; pincal's ``kr5`` is one) are written so
that the two agree: each joint axis points the way KUKA's axis turns (A1 about -z of
``$ROBROOT``, A2, A3 and A5 about +y, A4 and A6 about -x at zero), zero where KUKA's zero is (the
arm stretched forward, A2 horizontal), and the limits are the data sheet's with their signs (KR5
arc: A1 ±155°, A2 -180°..+65°, A3 -15°..+158°, A4 ±350°, A5 ±130°, A6 ±350°): sign +1 and
offset 0 on every axis. Another chain is refused: its mapping would be a guess.

**Orientation.** ``A B C`` [deg]: ``R = Rz(A) Ry(B) Rx(C)`` (rotations about the fixed x, y, z
by C, B, A). Written back, of the two triples of a rotation the one nearer the old values.

**S and T.** KUKA's controller picks, for a ``PTP`` to a Cartesian point, the solution its
``S`` (status) and ``T`` (turn) bits name. T bit i is set when axis i+1 is negative. S bit 0:
the wrist point (where A4, A5, A6 meet) is behind axis 1 (negative x in the A1 frame: overhead
area); bit 1: A3 at or past the stretched elbow, ``A3 >= φ`` (φ the A3 at which the wrist point
lies on the line from A2 through A3, from the URDF); bit 2: ``A5 <= 0``. ``status_turn`` computes
them from the readings: a ``PTP`` point's nominal solution must have its program's S and T
(``flags_match``: a bit whose axis sits on its boundary, written rounded, counts as either), and
its compensated point is written with the S and T of the compensated readings.
"""

from __future__ import annotations

import numpy as np

from ..geometry.spatial import wrap_angle
from .model import Arm

__all__ = ["FLAG_TOLERANCE", "KUKA_AXES", "abc_near", "abc_rotation", "axis_readings", "axis_values",
           "branch_seeds", "elbow_angle", "flags_match", "status_turn"]

#: A flag whose quantity (an axis, A3 - φ, the wrist point's x over the reach) is this close to its
#: boundary [rad] may be either: a point on the boundary, written rounded, lands on both sides.
FLAG_TOLERANCE = np.deg2rad(0.01)
#: (KRL axis, URDF joint, sign, offset [rad]): reading = sign * radians(axis value) + offset.
KUKA_AXES = (
    ("A1", "joint_a1", 1.0, 0.0),
    ("A2", "joint_a2", 1.0, 0.0),
    ("A3", "joint_a3", 1.0, 0.0),
    ("A4", "joint_a4", 1.0, 0.0),
    ("A5", "joint_a5", 1.0, 0.0),
    ("A6", "joint_a6", 1.0, 0.0),
)


def _check_chain(joint_names: tuple[str, ...]) -> None:
    expected = tuple(joint for _, joint, _, _ in KUKA_AXES)
    if tuple(joint_names) != expected:
        raise ValueError(f"KRL axis values map to the readings of a ROS-Industrial KUKA chain "
                         f"({', '.join(expected)}), not of {', '.join(joint_names)}")


def axis_readings(values_deg: np.ndarray, joint_names: tuple[str, ...]) -> np.ndarray:
    """(6,) URDF readings [rad] of the axis values ``A1``..``A6`` (6,) [deg].

    Raises:
        ValueError: the chain is not a ROS-Industrial KUKA chain (``KUKA_AXES``).
    """
    _check_chain(joint_names)
    sign, offset = np.array([a[2] for a in KUKA_AXES]), np.array([a[3] for a in KUKA_AXES])
    return sign * np.deg2rad(np.asarray(values_deg, dtype=float)) + offset


def axis_values(readings: np.ndarray, joint_names: tuple[str, ...]) -> np.ndarray:
    """(6,) the axis values ``A1``..``A6`` [deg] of URDF readings (6,) [rad] (``axis_readings``'s inverse)."""
    _check_chain(joint_names)
    sign, offset = np.array([a[2] for a in KUKA_AXES]), np.array([a[3] for a in KUKA_AXES])
    return np.rad2deg((np.asarray(readings, dtype=float) - offset) / sign)


def abc_rotation(abc_deg: np.ndarray) -> np.ndarray:
    """(3, 3) ``Rz(A) Ry(B) Rx(C)`` of ``(A, B, C)`` (3,) [deg]."""
    a, b, c = np.deg2rad(np.asarray(abc_deg, dtype=float))
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rx = np.array([[1, 0, 0], [0, np.cos(c), -np.sin(c)], [0, np.sin(c), np.cos(c)]])
    return rz @ ry @ rx


def abc_near(rotation: np.ndarray, old: np.ndarray | None = None) -> np.ndarray:
    """(3,) ``(A, B, C)`` [deg] of ``rotation`` (3, 3): of ``(A, B, C)`` (B in [-90°, 90°]) and
    ``(A + 180°, 180° - B, C + 180°)``, each angle wrapped to the turn nearest ``old`` (3,) [deg],
    the triple nearer ``old`` (default: the first, wrapped to (-180°, 180°])."""
    r = np.asarray(rotation, dtype=float)
    b = np.arctan2(-r[2, 0], np.hypot(r[0, 0], r[1, 0]))
    if np.hypot(r[0, 0], r[1, 0]) > 1e-12:
        a, c = np.arctan2(r[1, 0], r[0, 0]), np.arctan2(r[2, 1], r[2, 2])
    else:  # B = ±90°: only A ∓ C is fixed; keep C at 0 (or at the old C)
        c = np.deg2rad(old[2]) if old is not None else 0.0
        a = c + np.arctan2(-r[0, 1], r[1, 1]) if b > 0 else -c + np.arctan2(-r[0, 1], r[1, 1])
    first = np.rad2deg([a, b, c])
    if old is None:
        return np.rad2deg(wrap_angle(np.deg2rad(first)))
    old = np.asarray(old, dtype=float)
    candidates = [first, first + [180.0, 0.0, 180.0]]
    candidates[1][1] = 180.0 - first[1]
    near = [old + np.rad2deg(wrap_angle(np.deg2rad(c - old))) for c in candidates]
    return min(near, key=lambda v: float(np.abs(v - old).sum()))


def elbow_angle(arm: Arm) -> float:
    """φ [rad]: the A3 reading at which the wrist point lies on the line from A2 through A3, beyond A3."""
    frames = arm.robot.chain().joint_frames(np.zeros((1, arm.n_joints)))[0]
    axis = frames[2, :3, :3] @ arm.robot.chain().axes[2]
    upper, fore = frames[2, :3, 3] - frames[1, :3, 3], frames[4, :3, 3] - frames[2, :3, 3]
    upper, fore = upper - (upper @ axis) * axis, fore - (fore @ axis) * axis
    beta = np.arctan2(np.cross(upper, fore) @ axis, upper @ fore)  # fore is upper turned by beta about A3
    return float(wrap_angle(-beta))


def _flag_margins(arm: Arm, readings: np.ndarray) -> tuple[tuple[int, int], np.ndarray]:
    """((S, T), (9,) how far each flag's quantity is from its boundary: the wrist point's x in the A1
    frame / the reach, A3 - φ, A5 [rad], then A1..A6 [rad])."""
    values = np.deg2rad(axis_values(readings, arm.robot.joint_names))
    turn = sum(1 << i for i, v in enumerate(values) if v < 0)
    frames = arm.robot.chain().joint_frames(arm.angles(readings)[None])[0]
    wrist_x = (np.linalg.inv(frames[0]) @ np.r_[frames[4, :3, 3], 1.0])[0]
    elbow = values[2] - elbow_angle(arm)
    status = int(wrist_x < 0) | int(elbow >= 0) << 1 | int(values[4] <= 0) << 2
    return (status, turn), np.r_[wrist_x / arm.robot.reach, elbow, values[4], values]


def status_turn(arm: Arm, readings: np.ndarray) -> tuple[int, int]:
    """KUKA's (S, T) of the nominal readings ``readings`` (6,) [rad] (module docstring)."""
    return _flag_margins(arm, readings)[0]


def flags_match(arm: Arm, readings: np.ndarray, flags: tuple[int, int], tolerance: float = FLAG_TOLERANCE) -> bool:
    """Whether ``readings`` (6,) [rad] have the (S, T) ``flags``, bits whose quantity is within
    ``tolerance`` [rad] of its boundary (an axis at 0 written rounded) counting as either."""
    (status, turn), margins = _flag_margins(arm, readings)
    clear = np.abs(margins) > tolerance
    s_mask = sum(1 << i for i in range(3) if clear[i])
    t_mask = sum(1 << i for i in range(6) if clear[3 + i])
    return (status ^ flags[0]) & s_mask == 0 and (turn ^ flags[1]) & t_mask == 0


def branch_seeds(arm: Arm, seed: np.ndarray, turn: int) -> list[np.ndarray]:
    """Seeds for the nominal solution of a point with turn bits ``turn``: ``seed`` and its wrist
    flipped (A4 + 180°, -A5, A6 + 180°), with A4 and A6 moved by whole turns to the sign ``turn``
    asks where their limits allow."""
    lower, upper = arm.robot.lower, arm.robot.upper
    flipped = seed + np.array([0, 0, 0, np.pi, 0, np.pi])
    flipped[4] = -seed[4]
    out = []
    for base in (np.array(seed, dtype=float), flipped):
        candidate = base.copy()
        for j in (3, 5):
            negative = bool(turn >> j & 1)
            for value in (candidate[j], candidate[j] - 2 * np.pi, candidate[j] + 2 * np.pi):
                if (value < 0) == negative and lower[j] <= value <= upper[j]:
                    candidate[j] = value
                    break
        out += [base, candidate]
    return out
