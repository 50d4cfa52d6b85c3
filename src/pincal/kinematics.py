"""Vectorised forward kinematics of a serial revolute chain.

Pinocchio computes one configuration per call; calibration needs the same
chain at thousands to millions of configurations at once. ``SerialChain``
holds the chain's constant joint placements and axes and evaluates all
configurations in numpy, one loop over joints, none over points. Tests check
it against Pinocchio's forward kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

__all__ = ["SerialChain", "rotation_about", "skew"]

REVOLUTE_AXES = {
    "JointModelRX": (1.0, 0.0, 0.0),
    "JointModelRY": (0.0, 1.0, 0.0),
    "JointModelRZ": (0.0, 0.0, 1.0),
}


def skew(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) cross-product matrices of (..., 3) vectors."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def rotation_about(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations by ``angle`` (N,) [rad] about the unit ``axis`` (3,)."""
    angle = np.asarray(angle, dtype=float)
    k = skew(np.asarray(axis, dtype=float))
    s = np.sin(angle)[..., None, None]
    c = (1.0 - np.cos(angle))[..., None, None]
    return np.eye(3) + s * k + c * (k @ k)


def _turn(axis: np.ndarray, angle: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors ``v`` (3, N), one per column, each turned by its ``angle`` (N,) [rad] about the unit ``axis`` (3,)."""
    c, s = np.cos(angle), np.sin(angle)
    hot = np.flatnonzero(axis)
    if len(hot) == 1 and axis[hot[0]] in (1.0, -1.0):  # a coordinate axis: a plane rotation
        a = int(hot[0])
        b, d = (a + 1) % 3, (a + 2) % 3
        s = s * axis[a]
        out = np.empty(v.shape)
        out[a] = v[a]
        out[b] = c * v[b] - s * v[d]
        out[d] = s * v[b] + c * v[d]
        return out
    kxv = np.cross(axis, v, axis=0)
    return c * v + s * kxv + np.outer(axis, (1.0 - c) * (axis @ v))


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
    def from_model(cls, model: pin.Model, joint_ids: tuple[int, ...]) -> "SerialChain":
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
            v = np.ascontiguousarray(m[:3, :3]) @ _turn(self.axes[i], q[:, i], v) + m[:3, 3:]
        return v.T.copy()

    def axis_lines(self, q: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Joint axes at one configuration as (directions (n, 3), points (n, 3)) in the root."""
        q = np.zeros(self.n_joints) if q is None else np.asarray(q, dtype=float)
        frames = self.joint_frames(q[None])[0]
        directions = np.einsum("nij,nj->ni", frames[:, :3, :3], self.axes)
        return directions, frames[:, :3, 3].copy()

    def with_placements(self, placements: np.ndarray) -> "SerialChain":
        """A copy with other joint placements (n, 4, 4)."""
        return SerialChain(np.array(placements, dtype=float), self.axes.copy())
