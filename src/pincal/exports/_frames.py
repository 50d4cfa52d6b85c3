"""Small helpers shared by the export modules: chain geometry at zero, poses as xyz rpy."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import RobotModelError
from ..robot.model import Robot
from ..util.numbers import format_number

#: Values below this [m, rad] are rounding noise (``cos(π/2)`` = 6e-17): written ``0``.
NOISE = 1e-15


def read_only(array) -> np.ndarray:
    """A read-only float copy of ``array``."""
    out = np.array(array, dtype=float)
    out.flags.writeable = False
    return out


def root_link(robot: Robot) -> str:
    """Name of the URDF root link (the frame Pinocchio's universe sits in)."""
    for frame in robot.model.frames:
        if frame.type == pin.FrameType.BODY and frame.parentJoint == 0:
            return frame.name
    return "universe"


def tool_frames(robot: Robot) -> tuple[tuple[str, ...], np.ndarray]:
    """Names and (k, 4, 4) placements, in the last chain joint frame, of the
    tip link and (if on the last link) the ``measured_point`` frame."""
    model = robot.model
    names, placements = [robot.tip_frame], [robot.tip_placement().homogeneous]
    last = robot.joint_ids[-1]
    tip = model.frames[robot.tip_frame_id]
    if tip.parentJoint != last:  # load_robot guarantees it; keep the contract visible
        raise RobotModelError(robot.urdf_path, f"tip frame {robot.tip_frame!r} is not on the last chain joint")
    for frame in model.frames:
        if frame.name == "measured_point" and frame.parentJoint == last and frame.name not in names:
            names.append(frame.name)
            placements.append(frame.placement.homogeneous)
    return tuple(names), np.array(placements)


def pose_to_xyzrpy(placement: np.ndarray) -> np.ndarray:
    """(6,) x y z [m] roll pitch yaw [rad] of a (4, 4) placement (URDF rpy:
    R = Rz(yaw) Ry(pitch) Rx(roll))."""
    return np.concatenate([placement[:3, 3], pin.rpy.matrixToRpy(placement[:3, :3])])


def xyzrpy_to_pose(values) -> np.ndarray:
    """(4, 4) placement of x y z roll pitch yaw (URDF rpy)."""
    x, y, z, roll, pitch, yaw = (float(v) for v in values)
    out = np.eye(4)
    out[:3, :3] = pin.rpy.rpyToMatrix(roll, pitch, yaw)
    out[:3, 3] = (x, y, z)
    return out


def fmt(value: float) -> str:
    """Text of a length [m] or an angle [rad] in an export: ``util.numbers.format_number``, values
    below ``NOISE`` as ``0``."""
    return format_number(value, zero_below=NOISE)
