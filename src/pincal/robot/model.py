"""The nominal robot: its Pinocchio model and the revolute chain pincal calibrates."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..geometry.kinematics import SerialChain
from ..geometry.lines import Line

__all__ = ["UR_JOINTS", "Robot", "is_universal_robot", "nominal_axes"]

#: Chain joint names of a Universal Robots arm's URDF, base to tip.
UR_JOINTS = (
    "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
    "wrist_1_joint", "wrist_2_joint", "wrist_3_joint",
)


def is_universal_robot(joint_names: tuple[str, ...] | list[str]) -> bool:
    """Whether a chain is a UR arm's: its six joints named as in the UR URDFs, all with one
    common prefix (``""``, or a cell's ``left_``, ``ur5e_`` ...)."""
    if len(joint_names) != 6 or not joint_names[0].endswith(UR_JOINTS[0]):
        return False
    prefix = joint_names[0][: -len(UR_JOINTS[0])]
    return tuple(joint_names) == tuple(prefix + name for name in UR_JOINTS)


@dataclass(frozen=True, eq=False)
class Robot:
    """A nominal robot and its calibrated chain.

    Attributes:
        name: Robot name or URDF file stem.
        urdf_path: The URDF the model was built from (for a xacro source,
            its expansion in a temporary file that lives as long as the process).
        package_dirs: Folders where ``package://`` mesh URIs resolve, for
            Pinocchio's lookup (``packages.mesh_package_dirs``).
        model: The Pinocchio model (all joints, chain or not).
        joint_names: Chain joint names, base to tip, as in the URDF.
        joint_ids: Pinocchio joint ids of the chain, base to tip.
        tip_frame: Name of the tip link (a Pinocchio body frame).
        lower: (n,) joint lower limits [rad].
        upper: (n,) joint upper limits [rad].
        source_path: The file the robot was loaded from: the ``.xacro`` file
            for xacro input, else ``urdf_path``.
        xacro_args: The ``name:=value`` arguments the xacro file was expanded
            with, as ``(name, value)`` pairs in the order given (empty for a URDF).
        placeholder_inertials: The URDF's inertials are placeholders, not the robot's (a URDF
            built from a DH table): no gravity can be computed from them.
    """

    name: str
    urdf_path: Path
    package_dirs: tuple[str, ...]
    model: pin.Model
    joint_names: tuple[str, ...]
    joint_ids: tuple[int, ...]
    tip_frame: str
    lower: np.ndarray
    upper: np.ndarray
    source_path: Path | None = None
    xacro_args: tuple[tuple[str, str], ...] = ()
    placeholder_inertials: bool = False

    def __post_init__(self):
        if self.source_path is None:
            object.__setattr__(self, "source_path", self.urdf_path)

    @property
    def tip_frame_id(self) -> int:
        """Pinocchio frame id of the tip link: its body frame, whatever else shares its name
        (a URDF may name a joint as a link, as the SO-100's ``gripper``)."""
        return self.model.getFrameId(self.tip_frame, pin.FrameType.BODY)

    @property
    def n_joints(self) -> int:
        return len(self.joint_ids)

    @property
    def q_indices(self) -> np.ndarray:
        """(n,) index of each chain joint in the model's configuration vector."""
        return np.array([self.model.joints[j].idx_q for j in self.joint_ids])

    @property
    def reach(self) -> float:
        """Upper bound of the tip's distance from the root [m]: the chain's
        link lengths added up, tip offset included."""
        lengths = np.linalg.norm(self.chain().placements[:, :3, 3], axis=1).sum()
        return float(lengths + np.linalg.norm(self.tip_placement().translation))

    def full_configuration(self, q: np.ndarray) -> np.ndarray:
        """Model configuration (nq,) with the chain at ``q`` (n,) [rad], the rest neutral."""
        full = pin.neutral(self.model)
        full[self.q_indices] = q
        return full

    def chain(self) -> SerialChain:
        """The chain as a vectorised kinematic model (root frame = model world)."""
        return SerialChain.from_model(self.model, self.joint_ids)

    def tip_placement(self) -> pin.SE3:
        """Placement of the tip frame in the last chain joint frame."""
        return self.model.frames[self.tip_frame_id].placement

    def with_model(self, model: pin.Model) -> Robot:
        """A copy of this robot on another model of the same structure."""
        return Robot(
            self.name, self.urdf_path, self.package_dirs, model, self.joint_names,
            self.joint_ids, self.tip_frame, self.lower.copy(), self.upper.copy(),
            self.source_path, self.xacro_args, self.placeholder_inertials,
        )


def nominal_axes(robot: Robot) -> tuple[list[Line], np.ndarray]:
    """The nominal joint axes at zero readings (root frame) and the joint frames (n, 4, 4)."""
    chain = robot.chain()
    frames = chain.joint_frames(np.zeros((1, robot.n_joints)))[0]
    directions = np.einsum("nij,nj->ni", frames[:, :3, :3], chain.axes)
    return [Line.through(p, d) for p, d in zip(frames[:, :3, 3], directions)], frames
