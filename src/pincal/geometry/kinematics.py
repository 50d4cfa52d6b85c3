"""Vectorised forward kinematics of a serial revolute chain.

Pinocchio computes one configuration per call; calibration needs the same
chain at thousands to millions of configurations at once. ``SerialChain``
holds the chain's constant joint placements and axes and evaluates all
configurations in numpy, one loop over joints, none over points. Tests check
it against Pinocchio's forward kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .spatial import rotation_about, turn_columns

if TYPE_CHECKING:
    from .lines import Line

__all__ = ["REVOLUTE_AXES", "SerialChain", "undo_readings"]

#: Pinocchio revolute joint models and their axes in the joint frame.
REVOLUTE_AXES = {
    "JointModelRX": (1.0, 0.0, 0.0),
    "JointModelRY": (0.0, 1.0, 0.0),
    "JointModelRZ": (0.0, 0.0, 1.0),
}


@dataclass(frozen=True, eq=False)
class SerialChain:
    """A chain of revolute joints, base to tip.

    Attributes:
        placements: (n, 4, 4) placement of joint i's frame in joint i-1's
            frame at zero angle (joint 0's in the root frame) [m].
        axes: (n, 3) unit rotation axis of each joint in its own frame.
    """

    placements: np.ndarray
    axes: np.ndarray

    @property
    def n_joints(self) -> int:
        return len(self.axes)

    @classmethod
    def from_model(cls, model: pin.Model, joint_ids: tuple[int, ...]) -> SerialChain:
        """The chain ``joint_ids`` of a Pinocchio model (each joint's parent the previous)."""
        placements, axes = [], []
        for k, jid in enumerate(joint_ids):
            expected_parent = joint_ids[k - 1] if k else 0
            if model.parents[jid] != expected_parent:
                raise ValueError(
                    f"joint {model.names[jid]!r} does not follow {model.names[expected_parent]!r}"
                )
            placements.append(model.jointPlacements[jid].homogeneous)
            axes.append(REVOLUTE_AXES[model.joints[jid].shortname()])
        return cls(np.array(placements), np.array(axes, dtype=float))

    def joint_frames(self, q: np.ndarray) -> np.ndarray:
        """(N, n, 4, 4) placement of each joint frame (after its rotation) in the root.

        Args:
            q: (N, n) joint angles [rad].
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n_conf = q.shape[0]
        out = np.empty((n_conf, self.n_joints, 4, 4))
        current = np.broadcast_to(np.eye(4), (n_conf, 4, 4))
        for i in range(self.n_joints):
            local = np.broadcast_to(self.placements[i], (n_conf, 4, 4)).copy()
            local[:, :3, :3] = local[:, :3, :3] @ rotation_about(self.axes[i], q[:, i])
            current = current @ local
            out[:, i] = current
        return out

    def points(self, q: np.ndarray, point: np.ndarray) -> np.ndarray:
        """(N, 3) root-frame position of ``point`` (3,), given in the last joint frame [m].

        Evaluated tip to base on vectors, ``v <- t_i + A_i R_i(q_i) v``, so
        no (N, 3, 3) rotation is ever formed.

        Args:
            q: (N, n) joint angles [rad].
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        v = np.repeat(np.asarray(point, dtype=float)[:, None], q.shape[0], axis=1)  # (3, N)
        for i in reversed(range(self.n_joints)):
            m = self.placements[i]
            turned = turn_columns(self.axes[i], np.cos(q[:, i]), np.sin(q[:, i]), v)
            v = np.ascontiguousarray(m[:3, :3]) @ turned + m[:3, 3:]
        return v.T.copy()


def undo_readings(axes: list[Line], lock: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rigid motion ``x -> R x + t`` that undoes the upstream joints' readings.

    Something seen with joints 0..k-1 at ``lock`` (≥ k,) [rad] is, by the
    product of exponentials, ``A_0(q_0) … A_{k-1}(q_{k-1})`` applied to its
    zero-reading self, ``A_i`` turning about zero-reading axis ``axes[i]``;
    the inverse turns about axis 0 first, then axis 1, and so on.
    """
    rot, tr = np.eye(3), np.zeros(3)
    for i, axis in enumerate(axes):
        if lock[i] != 0.0:
            turn = rotation_about(axis.direction, -lock[i])
            p = axis.point
            rot, tr = turn @ rot, turn @ (tr - p) + p
    return rot, tr
