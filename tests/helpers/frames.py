"""Independent elementary transforms and frame distances for the export tests (not pincal's own):
rotations about x, y, z, a translation, a URDF ``xyz rpy`` pose, Pinocchio's frames of a robot."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def tr(x, y, z):
    out = np.eye(4)
    out[:3, 3] = (x, y, z)
    return out


def pose(x, y, z, roll, pitch, yaw):
    """URDF xyz rpy: translation, then Rz(yaw) Ry(pitch) Rx(roll)."""
    return tr(x, y, z) @ rz(yaw) @ ry(pitch) @ rx(roll)


def frame_errors(a, b):
    """(position [m], rotation [rad]) distance between two placements."""
    return np.linalg.norm(a[:3, 3] - b[:3, 3]), np.linalg.norm(pin.log3(a[:3, :3].T @ b[:3, :3]))


def pinocchio_frames(robot, q, names):
    """{name: (4, 4)} the frames ``names`` of ``robot``'s model at chain readings ``q`` (Pinocchio)."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.full_configuration(q))
    return {n: data.oMf[robot.model.getFrameId(n)].homogeneous for n in names}


def configurations(robot, seed=1, count=200):
    """(count, n) random readings inside the limits (and ±π)."""
    lo, hi = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
    return np.random.default_rng(seed).uniform(lo, hi, (count, robot.n_joints))
