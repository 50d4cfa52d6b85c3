"""A UR arm's chain as ``ur_description``'s ``default_kinematics.yaml`` values, in the factory layout.

ur_description's macro builds the arm as

    base_link · Rz(π) · O_1 · Rz(q1) · O_2 · Rz(q2) · ... · O_6 · Rz(q6) = wrist_3_link

(Rz(π) is base_link → base_link_inertia; ``O_1 .. O_6`` the entries
``shoulder, upper_arm, forearm, wrist_1, wrist_2, wrist_3``, each
``{x, y, z, roll, pitch, yaw}`` = URDF xyz rpy); every joint turns about its
own z, and ``tool0`` is ``wrist_3_link`` (flange · rpy(π/2, 0, π/2), flange
= wrist_3_link · rpy(0, −π/2, −π/2)). Write ``W_0 = base_link · Rz(π)`` and
``W_i = W_{i-1} · O_i`` the frame of joint i at zero readings: z_i along
axis i (the URDF's axis direction, so the readings keep their sign), origin
on it. The stock file is the UR's DH table in that layout: ``O_i = Tx(a) ·
Rx(α) · Tz(d)`` as the factory writes it (UR5: shoulder ``z = d1``,
upper_arm ``roll = π/2``, forearm ``x = a2``, wrist_1 ``x = a3, z = d4``,
wrist_2 ``y = −d5, roll = π/2``, wrist_3 ``y = d6, roll = π/2, pitch = yaw
= π``): every ``W_i`` keeps ``W_0``'s x, and sits where axis i meets the next.

The decomposition. Given the axes as lines (any model: the URDF's own
layout is not used) and the tool0 frame, each ``W_i`` (i = 1..5) may turn
about and slide along its own axis without changing the chain (``Rz(φ)
Tz(s)`` commutes with ``Rz(q_i)``; ``O_i`` and ``O_{i+1}`` absorb it). The
freedom is spent to land on the factory layout:

- turn: x_i is x_{i-1} projected on the plane normal to z_i. Then the
  rotation of ``O_i`` has no turn about its new z: it is ``Rx(α) · Ry(β)``
  exactly (x_i = x_{i-1} projected ⇔ no Rz part), the twist α as the factory
  writes it and a tilt β that is zero on the nominal arm;
- slide: the origin is the foot on axis i of the common normal with axis
  i+1 (where the two axes meet: shoulder at d1, wrist_1 at d4, wrist_2 at
  d5); for a near-parallel pair (``pincal.dh.PARALLEL_THRESHOLD``: upper_arm,
  forearm) the foot on axis i of ``W_{i-1}``'s origin (Hayati's choice: no
  slide along a parallel axis), so forearm is ``x = a2`` with no y or z.

What does not fit the nominal numbers (the axes' tilts, a joint zero
offset's turn of the next axis, the offsets of a skew pair) goes into the
next origin as small deviations of its numbers. ``W_6`` is the calibrated
tool0 (the chain's tip link does not matter): its origin and z are on axis
6 (a screw along the axis, the URDF's tool0), so ``O_6 = W_5⁻¹ · tool0`` and
the chain reproduces tool0 exactly. A tool0 off axis 6 (a fixture-identified
tip frame tilted from the axis) cannot be ``wrist_3_link``: then ``W_6`` is
the frame on axis 6 nearest it (its origin's foot; the turn about the axis
nearest its rotation, maximising trace) and ``tool`` is what is left.

The angles are written in the factory's branch: of the two roll-pitch-yaw
triples of a rotation, the one with roll in [−π/4, 3π/4) (the factory writes
every twist as 0 or π/2: a twist of −π/2 as ``(π/2, π, π)``), pitch and yaw
taken in [−π/2, 3π/2), so that a calibrated value reads beside the stock one.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import RobotModelError
from ..geometry.dh import pair_kinds
from ..geometry.lines import Line, common_normal
from ..robot.model import UR_JOINTS, Robot, is_universal_robot, nominal_axes
from ..util.numbers import yaml_number
from ._frames import NOISE, read_only, root_link, xyzrpy_to_pose

__all__ = ["FLANGE", "UR_ENTRIES", "URKinematics", "factory_rpy", "ur_forward", "ur_kinematics"]

#: Their entries in ``default_kinematics.yaml``.
UR_ENTRIES = ("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3")
#: Keys of one entry, in file order.
POSE_KEYS = ("x", "y", "z", "roll", "pitch", "yaw")
#: The link ur_description's wrist_3_link stands for (with the arm's prefix).
FLANGE = "tool0"

_RZ_PI = np.array([[-1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])


@dataclass(frozen=True, eq=False)
class URKinematics:
    """ur_description kinematics of a UR arm (see the module docstring).

    Attributes:
        values: (6, 6) per entry of ``UR_ENTRIES``: x y z [m] roll pitch yaw [rad].
        reference: Link of the calibrated model taken as ur_description's base_link.
        tool_name: The calibrated link ur_description's wrist_3_link stands for (tool0, or the
            chain's tip link in a model without one).
        tool: (4, 4) that link in ur_description's wrist_3_link [m] (the identity when it is on axis 6).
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
    def texts(self) -> tuple[tuple[str, ...], ...]:
        """(6, 6) the values as the yaml writes them (``util.numbers.yaml_number``, below 1e-15 ``0.0``)."""
        return tuple(tuple(yaml_number(v, zero_below=NOISE) for v in row) for row in self.values)

    @property
    def hash(self) -> str:
        """``calib_`` and a digest of the 36 values as written."""
        text = ",".join(v for row in self.texts for v in row)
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


def factory_rpy(rotation: np.ndarray) -> np.ndarray:
    """(3,) roll, pitch, yaw [rad] of ``rotation`` in the factory file's branch (module docstring)."""
    roll, pitch, yaw = pin.rpy.matrixToRpy(rotation)
    if not -np.pi / 4 <= (roll + np.pi / 4) % (2 * np.pi) - np.pi / 4 < 3 * np.pi / 4:
        roll, pitch, yaw = roll + np.pi, np.pi - pitch, yaw + np.pi  # the other triple of the rotation
    return np.array([(roll + np.pi / 4) % (2 * np.pi) - np.pi / 4,
                     (pitch + np.pi / 2) % (2 * np.pi) - np.pi / 2, (yaw + np.pi / 2) % (2 * np.pi) - np.pi / 2])


def _frame(origin: np.ndarray, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """(4, 4) the frame at ``origin`` with z along the unit ``z`` and x along ``x`` made normal to it."""
    x = x - (x @ z) * z
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("a joint axis lies along the previous frame's x axis")
    x = x / np.linalg.norm(x)
    out = np.eye(4)
    out[:3, 0], out[:3, 1], out[:3, 2], out[:3, 3] = x, np.cross(z, x), z, origin
    return out


def _reference(robot: Robot) -> tuple[str, np.ndarray]:
    """The link taken as base_link and its placement in the root link."""
    model = robot.model
    if model.existFrame("base_link", pin.FrameType.BODY):
        frame = model.frames[model.getFrameId("base_link", pin.FrameType.BODY)]
        if frame.parentJoint == 0:
            return "base_link", frame.placement.homogeneous
    return root_link(robot), np.eye(4)


def _flange(robot: Robot) -> tuple[str, np.ndarray]:
    """The link wrist_3_link stands for (tool0 on the last chain joint, else the tip link) and its
    placement in the last chain joint frame."""
    model, last = robot.model, robot.joint_ids[-1]
    name = robot.joint_names[0][: -len(UR_JOINTS[0])] + FLANGE
    if model.existFrame(name):
        frame = model.frames[model.getFrameId(name)]
        if frame.parentJoint == last:
            return name, frame.placement.homogeneous
    return robot.tip_frame, robot.tip_placement().homogeneous


def _on_axis(flange: np.ndarray, axis: Line) -> np.ndarray:
    """(4, 4) the frame on ``axis`` nearest ``flange`` (4, 4): its origin's foot, z along the axis,
    the turn about it that maximises trace with the flange's rotation."""
    frame = _frame(axis.project(flange[:3, 3]), flange[:3, 0] if abs(flange[:3, 0] @ axis.direction) < 0.9
                   else flange[:3, 1], axis.direction)
    rot = frame[:3, :3].T @ flange[:3, :3]
    phi = float(np.arctan2(rot[1, 0] - rot[0, 1], rot[0, 0] + rot[1, 1]))
    turn = np.eye(4)
    turn[:3, :3] = pin.utils.rotate("z", phi)
    return frame @ turn


def ur_kinematics(robot: Robot) -> URKinematics:
    """ur_description kinematics of a UR arm's chain (its model as loaded), in the factory layout.

    Raises:
        RobotModelError: the chain is not a UR arm (``robot.model.is_universal_robot``).
    """
    if not is_universal_robot(robot.joint_names):
        raise RobotModelError(
            robot.urdf_path, f"chain joints {', '.join(robot.joint_names)} are not a UR arm's {', '.join(UR_JOINTS)}"
        )
    try:
        return _ur_kinematics(robot)
    except ValueError as exc:  # a chain far from a UR's: an axis along the frame before it
        raise RobotModelError(robot.urdf_path, f"no ur_description layout of this chain: {exc}") from None


def _ur_kinematics(robot: Robot) -> URKinematics:
    reference, base = _reference(robot)
    to_base = np.linalg.inv(base)
    lines, joint_frames = nominal_axes(robot)
    lines = [line.transformed(to_base[:3, :3], to_base[:3, 3]) for line in lines]
    kinds = pair_kinds(lines)
    frames = [_RZ_PI]
    for i in range(5):
        if kinds[i] == "dh":
            origin = common_normal(lines[i], lines[i + 1])[0]
        else:
            origin = lines[i].project(frames[-1][:3, 3])
        frames.append(_frame(origin, frames[-1][:3, 0], lines[i].direction))
    name, flange_in_last = _flange(robot)
    flange = to_base @ joint_frames[-1] @ flange_in_last
    frames.append(_on_axis(flange, lines[5]))
    values = []
    for before, after in zip(frames[:-1], frames[1:]):
        origin = np.linalg.inv(before) @ after
        values.append(np.concatenate([origin[:3, 3], factory_rpy(origin[:3, :3])]))
    return URKinematics(
        values=read_only(values), reference=reference, tool_name=name,
        tool=read_only(np.linalg.inv(frames[-1]) @ flange),
    )
