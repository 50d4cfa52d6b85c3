"""A robot as its controller drives it: readings -> model angles -> Pinocchio's forward kinematics of a TCP.

A controller commands readings. The model's joint angles follow from them through a
*joint map*: the couplings of the result (``J += K * I``, a linear map; the identity without
them); a configuration-dependent joint-error model (compliance, harmonics) is another map,
composed here by whoever brings it. Pinocchio then places the TCP at those angles. ``Arm`` is
that composition: the TCP's pose and its Jacobian with respect to the readings, by the chain
rule (Pinocchio's joint Jacobian times the map's).

The TCP is a placement in the last chain joint's frame (``tcp_in_last``): a frame of the URDF
hanging on the last chain link, times an offset (a program's ``set_tcp``). The controller's
tool data are relative to its flange, so the nominal controller's TCP is the calibrated tool
(the TCP relative to the tip link, as the calibrated URDF holds it) on the nominal tip link:
``tool_placements``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from ..errors import PincalError
from ..geometry.spatial import skew
from ..measurements.value import Coupling
from ..robot.joint_errors import JointErrors
from ..robot.model import Robot

__all__ = ["Arm", "JointErrorMap", "JointMap", "LinearJointMap", "TCPFrameError", "tool_placements"]


class TCPFrameError(PincalError):
    """A frame cannot be a TCP: not in the model, or not on the last chain link.

    Attributes:
        frame: The frame's name.
        reason: What is wrong, in words.
    """

    def __init__(self, frame: str, reason: str):
        self.frame = frame
        self.reason = reason
        super().__init__(f"--tcp {frame}: {reason}")


@dataclass(frozen=True, eq=False)
class JointErrorMap:
    """``base``'s angles ``a`` plus the joint errors' ``Δ(a)`` (``robot.joint_errors``: compliance under the
    payload identified with, harmonics): the calibrated arm of a result identified with them.

    Attributes:
        base: The couplings' map (readings -> the angles the joint errors are functions of).
        errors: The joint error model of the result.
    """

    base: JointMap
    errors: JointErrors

    def angles(self, readings: np.ndarray) -> np.ndarray:
        a = self.base.angles(readings)
        return self.errors.model_angles(a)[0]

    def jacobian(self, readings: np.ndarray) -> np.ndarray:
        """``(I + ∂Δ/∂a) ∂a/∂readings``; ``∂Δ/∂a`` by central differences (step ``_STEP`` rad: Δ is
        smooth, its second derivative of the order of Δ itself, so the error is ~1e-15)."""
        a = self.base.angles(readings)
        n = len(a)
        steps = np.vstack([a + _STEP * np.eye(n), a - _STEP * np.eye(n)])
        delta = self.errors.delta(steps)
        d = (delta[:n] - delta[n:]).T / (2 * _STEP)  # (n, n): column k is ∂Δ/∂a_k
        return (np.eye(n) + d) @ self.base.jacobian(readings)


#: Central-difference step of ``JointErrorMap.jacobian`` [rad].
_STEP = 1e-6


class JointMap(Protocol):
    """The model's joint angles as a function of the controller's readings."""

    def angles(self, readings: np.ndarray) -> np.ndarray:
        """(n,) model angles [rad] at ``readings`` (n,) [rad]."""

    def jacobian(self, readings: np.ndarray) -> np.ndarray:
        """(n, n) d angles / d readings at ``readings`` (n,) [rad]."""


@dataclass(frozen=True, eq=False)
class LinearJointMap:
    """angles = ``matrix`` @ readings: the couplings (the identity without them).

    Attributes:
        matrix: (n, n) dimensionless.
    """

    matrix: np.ndarray

    @classmethod
    def of_couplings(cls, couplings: Sequence[Coupling], n: int) -> LinearJointMap:
        """model angle of J = reading(J) + K * reading(I) for each coupling ``J += K * I``."""
        matrix = np.eye(n)
        for c in couplings:
            matrix[c.joint, c.source] += c.factor
        return cls(matrix)

    def angles(self, readings: np.ndarray) -> np.ndarray:
        return self.matrix @ np.asarray(readings, dtype=float)

    def jacobian(self, readings: np.ndarray) -> np.ndarray:
        return self.matrix.copy()


@dataclass(frozen=True, eq=False)
class Arm:
    """A robot and the map from its controller's readings to its model angles.

    Attributes:
        robot: The robot (calibrated or nominal); its chain is driven, other joints neutral.
        joint_map: Readings -> model angles.
    """

    robot: Robot
    joint_map: JointMap

    @property
    def n_joints(self) -> int:
        return self.robot.n_joints

    def angles(self, readings: np.ndarray) -> np.ndarray:
        """(n,) the model angles at ``readings`` (n,) [rad]."""
        return self.joint_map.angles(np.asarray(readings, dtype=float))

    def tcp_pose(self, readings: np.ndarray, tcp_in_last: np.ndarray) -> np.ndarray:
        """(4, 4) placement of the TCP in the root frame [m] at ``readings`` (n,) [rad];
        ``tcp_in_last``: (4, 4) the TCP in the last chain joint frame."""
        model = self.robot.model
        data = model.createData()
        pin.forwardKinematics(model, data, self.robot.full_configuration(self.angles(readings)))
        return data.oMi[self.robot.joint_ids[-1]].homogeneous @ tcp_in_last

    def tcp_jacobian(self, readings: np.ndarray, tcp_in_last: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(pose (4, 4) [m], jacobian (6, n)) of the TCP at ``readings`` (n,) [rad].

        Rows of the Jacobian: the TCP origin's velocity [m/rad], then the angular velocity
        [rad/rad], both in the root frame's axes, per unit change of each reading.
        """
        readings = np.asarray(readings, dtype=float)
        model, robot = self.robot.model, self.robot
        data = model.createData()
        pin.computeJointJacobians(model, data, robot.full_configuration(self.angles(readings)))
        last = robot.joint_ids[-1]
        pose = data.oMi[last].homogeneous @ tcp_in_last
        world = pin.getJointJacobian(model, data, last, pin.ReferenceFrame.WORLD)
        columns = world[:, [model.joints[j].idx_v for j in robot.joint_ids]]
        # WORLD: the velocity of the point at the root's origin; the TCP's is v + ω × p.
        linear = columns[:3] - skew(pose[:3, 3]) @ columns[3:]
        jacobian = np.vstack([linear, columns[3:]]) @ self.joint_map.jacobian(readings)
        return pose, jacobian

    def frame_in_last(self, frame: str) -> np.ndarray:
        """(4, 4) placement of URDF frame ``frame`` in the last chain joint frame.

        Raises:
            TCPFrameError: no such frame, or it does not hang on the last chain joint.
        """
        model = self.robot.model
        if not model.existFrame(frame):
            raise TCPFrameError(frame, f"no frame {frame!r} in {self.robot.urdf_path}")
        placement = model.frames[model.getFrameId(frame)]
        last = self.robot.joint_ids[-1]
        if placement.parentJoint != last:
            raise TCPFrameError(frame, f"frame {frame!r} of {self.robot.urdf_path} hangs on joint "
                                f"{model.names[placement.parentJoint]!r}, not on the last chain joint "
                                f"{model.names[last]!r}: it is no TCP")
        return placement.placement.homogeneous.copy()


def tool_placements(calibrated: Arm, nominal: Arm, frame: str, offset: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(calibrated, nominal) (4, 4) placements of the TCP ``frame`` · ``offset`` in their last chain joint frames.

    The calibrated URDF's frame, and the same tool (its placement relative to the tip link) on
    the nominal tip link: what a controller holds as tool data, relative to its flange.

    Raises:
        TCPFrameError: ``frame`` is not a frame of the calibrated URDF on its last chain link.
    """
    offset = np.eye(4) if offset is None else np.asarray(offset, dtype=float)
    cal = calibrated.frame_in_last(frame) @ offset
    tool = np.linalg.inv(calibrated.robot.tip_placement().homogeneous) @ cal
    return cal, nominal.robot.tip_placement().homogeneous @ tool
