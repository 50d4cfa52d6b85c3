"""A UR arm's chain as ``ur_description``'s ``default_kinematics.yaml`` values.

ur_description's macro builds the arm as

    base_link · Rz(π) · O_shoulder · Rz(q1) · O_upper_arm · Rz(q2) · O_forearm · Rz(q3)
              · O_wrist_1 · Rz(q4) · O_wrist_2 · Rz(q5) · O_wrist_3 · Rz(q6) = wrist_3_link

(Rz(π) is base_link → base_link_inertia), every joint turning about its own
z, each ``O`` one entry ``{x, y, z, roll, pitch, yaw}`` (URDF xyz rpy).

The calibrated model reads ``M_1 R_1(q1) M_2 R_2(q2) ... M_6 R_6(q6) T``, with
``M_i`` the Pinocchio placement of joint i in joint i-1 (M_1 in the
reference link, the model's ``base_link`` if it hangs on the root, else the
root link), ``R_i`` the rotation about joint i's own unit axis ``u_i`` and
``T`` the tip link in the last joint frame. Let ``S_i`` be the smallest
rotation taking z to ``u_i`` (identity when the axis is already z). Then
``R_i(q) = S_i Rz(q) S_i⁻¹`` for every q, so the chain is exactly

    O_shoulder = Rz(π)⁻¹ · M_1 · S_1,   O_i = S_{i-1}⁻¹ · M_i · S_i  (i = 2..6),
    tool = S_6⁻¹ · T   (the calibrated tip in ur_description's wrist_3_link).

Joint i's frame is only free to turn about (and slide along) its own axis:
any other change would tilt the axis off z or move it. The smallest ``S_i``
keeps a URDF already in ur_description's layout unchanged: its origins come
back as they are and ``tool`` is the identity. Same readings, same axes,
same flange for all q.

Joint 6 uses that freedom for the tool: ``S_6 = S · Tz(s) · Rz(φ)`` with
``S`` the smallest rotation, ``P = S⁻¹ · T`` (rotation A), ``s`` the height
of the tip origin along axis 6 (``P``'s z) and ``φ = atan2(A10 − A01, A00 +
A11)``, the turn about z nearest A (it maximises trace(Rz(−φ) A)). So
ur_description's wrist_3_link sits at the tip's foot on axis 6, turned as
near the tip frame as a turn about the axis allows: a tip at the flange
with z along axis 6 (``tool0``) gives tool = identity.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import RobotModelError
from ..robot.model import UR_JOINTS, Robot, is_universal_robot
from ._frames import pose_to_xyzrpy, read_only, root_link, tool_frames, xyzrpy_to_pose

__all__ = ["UR_ENTRIES", "URKinematics", "ur_forward", "ur_kinematics"]

#: Their entries in ``default_kinematics.yaml``.
UR_ENTRIES = ("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3")
#: Keys of one entry, in file order.
POSE_KEYS = ("x", "y", "z", "roll", "pitch", "yaw")

_RZ_PI = np.array([[-1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])


@dataclass(frozen=True, eq=False)
class URKinematics:
    """ur_description kinematics of a UR arm (see the module docstring).

    Attributes:
        values: (6, 6) per entry of ``UR_ENTRIES``: x y z [m] roll pitch yaw [rad].
        reference: Link of the calibrated model taken as ur_description's base_link.
        tool_name: The calibrated tip link.
        tool: (4, 4) that tip link in ur_description's wrist_3_link [m].
    """

    values: np.ndarray
    reference: str
    tool_name: str
    tool: np.ndarray

    @property
    def origins(self) -> np.ndarray:
        """(6, 4, 4) the joint origins the values stand for."""
        return np.array([xyzrpy_to_pose(v) for v in self.values])

    @property
    def hash(self) -> str:
        """``calib_`` and a digest of the 36 values as written (full precision)."""
        text = ",".join(repr(float(v)) for v in self.values.ravel())
        return "calib_" + hashlib.sha256(text.encode()).hexdigest()[:20]

    def forward(self, q: np.ndarray) -> np.ndarray:
        """(N, 4, 4) wrist_3_link in base_link at readings ``q`` (N, 6) [rad]."""
        return ur_forward(self.origins, q)


def ur_forward(origins: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(N, 4, 4) wrist_3_link in base_link, built as ur_description's macro does,
    from joint origins (6, 4, 4) [m] at readings ``q`` (N, 6) [rad]."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.empty((len(q), 4, 4))
    for c, reading in enumerate(q):
        current = _RZ_PI
        for origin, angle in zip(origins, reading):
            turn = np.eye(4)
            turn[:3, :3] = pin.utils.rotate("z", angle)
            current = current @ origin @ turn
        out[c] = current
    return out


def _z_to(axis: np.ndarray) -> np.ndarray:
    """(4, 4) the smallest rotation taking z to the unit ``axis``."""
    z = np.array([0.0, 0.0, 1.0])
    out = np.eye(4)
    cross = np.cross(z, axis)
    s, c = float(np.linalg.norm(cross)), float(z @ axis)
    if s < 1e-15:
        if c < 0:
            out[:3, :3] = np.diag([1.0, -1.0, -1.0])  # Rx(π)
        return out
    out[:3, :3] = pin.exp3(cross / s * np.arctan2(s, c))
    return out


def _reference(robot: Robot) -> tuple[str, np.ndarray]:
    """The link taken as base_link and its placement in the root link."""
    model = robot.model
    if model.existFrame("base_link", pin.FrameType.BODY):
        frame = model.frames[model.getFrameId("base_link", pin.FrameType.BODY)]
        if frame.parentJoint == 0:
            return "base_link", frame.placement.homogeneous
    return root_link(robot), np.eye(4)


def ur_kinematics(robot: Robot) -> URKinematics:
    """ur_description kinematics of a UR arm's chain (its model as loaded).

    Raises:
        RobotModelError: the chain is not a UR arm (``robot.model.is_universal_robot``).
    """
    if not is_universal_robot(robot.joint_names):
        raise RobotModelError(
            robot.urdf_path, f"chain joints {', '.join(robot.joint_names)} are not a UR arm's {', '.join(UR_JOINTS)}"
        )
    chain = robot.chain()
    reference, base = _reference(robot)
    turns = [_z_to(axis) for axis in chain.axes]
    origins = [np.linalg.inv(_RZ_PI) @ np.linalg.inv(base) @ chain.placements[0] @ turns[0]]
    for i in range(1, 6):
        origins.append(np.linalg.inv(turns[i - 1]) @ chain.placements[i] @ turns[i])
    tip = np.linalg.inv(turns[-1]) @ tool_frames(robot)[1][0]
    rot = tip[:3, :3]
    phi = float(np.arctan2(rot[1, 0] - rot[0, 1], rot[0, 0] + rot[1, 1]))
    slide = np.eye(4)
    slide[:3, :3] = pin.utils.rotate("z", phi)
    slide[2, 3] = tip[2, 3]
    origins[-1] = origins[-1] @ slide
    tool = np.linalg.inv(slide) @ tip
    return URKinematics(
        values=read_only([pose_to_xyzrpy(o) for o in origins]),
        reference=reference, tool_name=robot.tip_frame, tool=read_only(tool),
    )
