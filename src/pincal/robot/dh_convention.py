"""The sign and zero convention of a robot's own DH table, for pincal's DH rows of it.

pincal's DH rows (``pincal.dh``: the paper's convention) put x_{i+1} along
z_i × z_{i+1}, so α_i is in (0, π); a user's table may point it the other
way (``α = −90°``), which is the same frame turned by π about its z. Frame
i+1 turned so, a row reads

    Rz(θ_i + π) · Tz(d_i) · Tx(−a_i) · Rx(−α_i)              (Hayati: · Ry(−β_i))

and the next row's θ_{i+1} loses the π. So a robot built from its table
(``dh_table.table_urdf``, whose URDF carries the rows: ``embedded_table``)
gets pincal's rows in the table's signs by one flip per frame: frame i's x
is the opposite of pincal's when it points away from the x of the table's
own frame there. The table's frames are found on the robot's links (as
``table_urdf`` builds them: classic, frame i-1 = link i · Rz(−θ_i); modified,
frame i = link i), so a calibrated URDF (the links moved by millimetres)
has the same flips as its nominal. Angles are then taken within π of the
table's own values (θ 0 stays 0, not 360°; α −90° stays −90°), so that a
calibration reads as small changes of the user's numbers. Modified tables
are rows of the same frames (Craig frame i-1's x is classic frame i's):
their α_{i-1} is classic row i-1's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..geometry.spatial import rot_z
from .dh_table import BASE_LINK, TIP_LINK, DHTable, embedded_table
from .model import Robot, nominal_axes

__all__ = ["TableConvention", "table_convention"]


def _wrap(angle: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * np.asarray(angle, dtype=float)))


@dataclass(frozen=True, eq=False)
class TableConvention:
    """The flips that turn pincal's DH rows of a robot into its table's signs (module docstring).

    Attributes:
        table: The table the robot was built from (SI), as its URDF carries it.
        flips: (n + 1,) per pincal DH frame 1..n+1: its x is the opposite of the table's frame's.
    """

    table: DHTable
    flips: np.ndarray

    @property
    def name(self) -> str:
        """The table's file name, as its URDF records it."""
        return self.table.source.name

    def theta_reference(self) -> np.ndarray:
        """(n,) the table's θ_i [rad]: a row's θ is taken within π of it."""
        return self.table.theta

    def alpha_reference(self) -> np.ndarray:
        """(n,) α_i of the table's classic rows [rad] (a modified table's α_i is on its row i+1; α_n = 0)."""
        if self.table.convention == "classic":
            return self.table.alpha
        return np.concatenate([self.table.alpha[1:], [0.0]])

    def rows(self, theta, a, alpha, beta, point_last: bool = False):
        """(θ, a, α, β) (n,) each of pincal's rows 1..n in the table's signs [rad, m, rad, rad]; ``d``
        does not change. ``point_last``: row n places a measured point (``kind`` "point"), not the
        table's flange: its frame n+1 is pincal's, its θ wrapped to (−π, π]."""
        f_in, f_out = self.flips[:-1].copy(), self.flips[1:].copy()
        if point_last:
            f_out[-1] = False
        sign = np.where(f_out, -1.0, 1.0)
        theta = np.asarray(theta, dtype=float) + np.pi * f_out - np.pi * f_in
        alpha = sign * np.asarray(alpha, dtype=float)
        theta_ref, alpha_ref = self.theta_reference().copy(), self.alpha_reference().copy()
        if point_last:
            theta_ref[-1] = alpha_ref[-1] = 0.0
        return (theta_ref + _wrap(theta - theta_ref), sign * np.asarray(a, dtype=float),
                alpha_ref + _wrap(alpha - alpha_ref), sign * np.asarray(beta, dtype=float))


def _table_x_axes(robot: Robot, table: DHTable) -> np.ndarray:
    """(n + 1, 3) in the root frame at zero readings, the x of the table's frame at pincal's DH frames
    1..n+1 (NaN where the robot has no such frame: a flange link not on the last joint)."""
    model = robot.model
    links = nominal_axes(robot)[1]  # (n, 4, 4) the chain's link frames
    out = np.full((robot.n_joints + 1, 3), np.nan)
    base = np.eye(4)
    if model.existFrame(BASE_LINK, pin.FrameType.BODY):
        base = model.frames[model.getFrameId(BASE_LINK, pin.FrameType.BODY)].placement.homogeneous
    for i in range(robot.n_joints):
        if table.convention == "classic":
            out[i] = (links[i] @ rot_z(-table.theta[i]))[:3, 0]
        else:
            out[i] = (links[i - 1] if i else base)[:3, 0]
    if model.existFrame(TIP_LINK):
        frame = model.frames[model.getFrameId(TIP_LINK)]
        if frame.parentJoint == robot.joint_ids[-1]:
            out[-1] = (links[-1] @ frame.placement.homogeneous)[:3, 0]
    return out


def table_convention(robot: Robot, frames: np.ndarray) -> TableConvention | None:
    """The flips of pincal's DH frames of ``robot`` into its table's signs, or None for a robot not
    built from a table (its URDF carries none) or of another chain.

    Args:
        robot: The robot (nominal or calibrated) whose links the frames are on.
        frames: (n + 1, 4, 4) pincal's DH frames 1..n+1 of it at zero readings, in its root frame.
    """
    table = embedded_table(robot.urdf_path)
    if table is None or table.n_joints != robot.n_joints:
        return None
    x = _table_x_axes(robot, table)
    dots = np.einsum("ki,ki->k", np.asarray(frames)[:, :3, 0], x)
    return TableConvention(table, np.nan_to_num(dots, nan=1.0) < 0)
