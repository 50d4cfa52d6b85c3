"""Circle point analysis: measurements -> circles -> axes at zero readings -> Calibration.

1. fit the base plane and one circle per sweep (device frame);
2. take each circle's axis as a line, and rotate it back about the axes
   already found by the readings its upstream joints were locked at, so
   that all axes are those of the robot at zero readings;
3. put the measured point at zero readings the same way;
4. hand axes, plane and point to ``calibration.calibration_from_axes``
   (DH frames under the base heading convention, corrected chain).

The order of the whole job (outliers, this, refinement) is ``pipeline.calibrate``'s.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .calibration import Calibration, calibration_from_axes
from .circle import CircleFit, fit_circle, fit_plane, joint_scale
from .dh import PARALLEL_THRESHOLD
from .errors import DegenerateSweepError, IdentificationError, MeasurementFileError
from .geometry import rotation_about
from .lines import Line, Plane
from .measurements import Measurements
from .robots import Robot

__all__ = ["identify", "undo_readings", "zero_configuration_axes"]


def _sweep(meas: Measurements, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points (N, 3), swept readings (N,), lock readings (n,)) of joint j's sweep."""
    rows = meas.sweep_rows(j)
    if len(rows) == 0:
        raise MeasurementFileError(meas.source, None, f"no sweep of joint {meas.joint_names[j]!r}")
    lock = meas.q[rows[0]].copy()
    if rows[-1] - rows[0] + 1 == len(rows):  # one run of rows, as devices write: no index arrays
        rows = slice(rows[0], rows[-1] + 1)
    # Compact copies: the fits pass over them several times, and the reader's columns are
    # strided views of one (N, n + 3) array (a 10^6-row sweep would not stay in cache).
    return np.ascontiguousarray(meas.points[rows]), np.ascontiguousarray(meas.q[rows, j]), lock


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


def zero_configuration_axes(
    circles: list[CircleFit], locks: np.ndarray
) -> list[Line]:
    """Joint axes at zero readings from circles measured at ``locks`` (n, n) [rad]."""
    axes: list[Line] = []
    for j, circle in enumerate(circles):
        axes.append(circle.axis.transformed(*undo_readings(axes, locks[j])))
    return axes


def _oriented_plane(plane: Plane, robot: Robot, axis1: Line, meas: Measurements) -> Plane:
    """The base plane with its normal on the robot's side.

    The robot's side is where the nominal robot's axis 1 points relative to
    its root z (up or down), unless axis 1 lies nearly in the plane; then it
    is the side of the centroid of the sweep points (computed only then).
    """
    chain = robot.chain()  # axis 1 at zero readings in the root frame
    nominal_axis1 = chain.placements[0][:3, :3] @ chain.axes[0]
    if abs(nominal_axis1[2]) > 0.1:
        flip = np.sign(axis1.direction @ plane.normal) != np.sign(nominal_axis1[2])
    else:
        flip = plane.signed_distance(meas.points[meas.kind >= 0].mean(axis=0)) < 0
    return Plane(-plane.normal, -plane.offset) if flip else plane


def identify(
    meas: Measurements,
    robot: Robot,
    method: str = "sweep",
    parallel_threshold: float = PARALLEL_THRESHOLD,
    heading_point: np.ndarray | None = None,
    rejected_lines: tuple[int, ...] = (),
) -> Calibration:
    """Identify the robot's kinematics from one measurement campaign.

    Args:
        meas: Measurements whose joints are ``robot``'s chain.
        robot: The nominal robot (DH conventions, base heading, link frames).
        method: Circle fit: ``"algebraic"`` (the paper's), ``"geometric"`` or
            ``"sweep"`` (uses the joint readings; default).
        parallel_threshold: Pairs of axes closer to parallel than this [rad]
            use Hayati's parameters.
        heading_point: (3,) a measured reference point [m, device frame]:
            the base frame's x axis points at its projection on the base
            plane. Default: the nominal robot's heading at zero readings.
        rejected_lines: File lines of rows the caller excluded from ``meas``
            as gross outliers, recorded in the result.

    Raises:
        DegenerateSweepError, IdentificationError, MeasurementFileError.
    """
    if tuple(meas.joint_names) != tuple(robot.joint_names):
        raise IdentificationError(
            f"measurement joints {list(meas.joint_names)} are not the chain {list(robot.joint_names)}"
        )
    n = robot.n_joints
    circles, locks = [], np.zeros((n, n))
    for j in range(n):
        points, q, lock = _sweep(meas, j)
        if len(points) < 3:
            raise DegenerateSweepError(robot.joint_names[j], len(points), np.rad2deg(np.ptp(q)), "fewer than 3 points")
        circle = fit_circle(points, q, method)
        circles.append(dataclasses.replace(circle, scale_check=joint_scale(points, q, circle)))
        locks[j] = lock
    base_rows = meas.base_rows()
    plane, _ = fit_plane(meas.points[base_rows])
    axes = zero_configuration_axes(circles, locks)
    plane = _oriented_plane(plane, robot, axes[0], meas)

    last = circles[-1]
    point_at_lock = last.center + last.radius * last.zero_direction
    lock = locks[-1].copy()
    lock[-1] = 0.0
    rot, tr = undo_readings(axes, lock)
    point = rot @ point_at_lock + tr
    return calibration_from_axes(
        robot, meas, circles, locks, axes, plane, point, method, parallel_threshold=parallel_threshold,
        heading_point=heading_point, rejected_lines=rejected_lines,
    )


