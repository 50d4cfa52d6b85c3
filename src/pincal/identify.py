"""The circle point pipeline: measurements -> circles -> axes -> DH frames -> Calibration.

This is the one module that knows the order of the steps:

1. fit the base plane and one circle per sweep (device frame);
2. take each circle's axis as a line, and rotate it back about the axes
   already found by the readings its upstream joints were locked at, so
   that all axes are those of the robot at zero readings;
3. put the measured point at zero readings the same way;
4. walk the chain to DH frames (``dh.extract_chain``), with the base
   heading of the nominal robot;
5. carry each nominal link frame's offset from its DH frame onto the
   identified DH frames: the corrected chain.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .circle import CircleFit, fit_circle, fit_plane, joint_scale
from .dh import PARALLEL_THRESHOLD, DHChain, extract_chain, pair_kinds
from .errors import DegenerateSweepError, IdentificationError, MeasurementFileError
from .kinematics import SerialChain, rotation_about
from .lines import Line, Plane
from .measurements import Measurements
from .robots import Robot

__all__ = [
    "Calibration",
    "assemble",
    "identify",
    "nominal_chain",
    "truth_chain",
    "truth_points",
    "zero_configuration_axes",
]


@dataclass(frozen=True, eq=False)
class Calibration:
    """The identified kinematics of one robot.

    Frames: "device" is the measuring device's; "base" is the identified base
    frame B (on the base plane, at axis 1, nominal heading).

    Attributes:
        robot: The nominal robot.
        measurements: The rows used.
        circles: Per joint, the circle of its sweep (device frame).
        locks: (n, n) readings of every joint during each sweep [rad].
        axes: Per joint, its axis at zero readings (device frame).
        base_plane: The base plane (device frame), normal towards the robot.
        base_residuals: (M,) signed distances of the base points to it [m].
        identified: DH frames of the identified robot (device frame).
        nominal: DH frames of the nominal robot (its root frame), with the
            identified measured point carried onto it.
        chain: The corrected chain, in the base frame B.
        point_in_last: (3,) measured point in the last chain joint frame [m].
        method: Circle fit used (``circle.METHODS``).
        refinement: Result of the joint refinement, or ``None``.
        rejected_lines: File lines of the points excluded as gross outliers.
        heading_point: (3,) device-frame point the base x axis points at
            (projected on the base plane), or ``None`` for the nominal heading.
    """

    robot: Robot
    measurements: Measurements
    circles: tuple[CircleFit, ...]
    locks: np.ndarray
    axes: tuple[Line, ...]
    base_plane: Plane
    base_residuals: np.ndarray
    identified: DHChain
    nominal: DHChain
    chain: SerialChain
    point_in_last: np.ndarray
    method: str
    refinement: object | None = None
    rejected_lines: tuple[int, ...] = ()
    heading_point: np.ndarray | None = None

    @property
    def device_pose(self) -> np.ndarray:
        """(4, 4) placement of the base frame B in the device frame."""
        return self.identified.base

    @property
    def encoder_offsets(self) -> np.ndarray:
        """(n,) identified minus nominal θ [rad]: the joint zero offsets.

        Joint 1's is zero by the base heading convention; the last joint's
        is relative to the measured point (its azimuth on the fixture is
        unknown), so both are conventions, not measurements.
        """
        d = self.identified.params.theta - self.nominal.params.theta
        return np.angle(np.exp(1j * d))

    def joint_scales(self) -> np.ndarray:
        """(n, 2) per sweep: ratio of turned angle to joint reading and its σ.

        1 for a correct joint; a gear-ratio or encoder-scale error shows as
        a ratio away from 1 by many σ.
        """
        return np.array([
            c.scale_check if c.scale_check is not None else (np.nan, np.nan) for c in self.circles
        ])

    def predict(self, q: np.ndarray) -> np.ndarray:
        """(N, 3) measured point at readings ``q`` (N, n), in the base frame [m]."""
        return self.chain.points(q, self.point_in_last)

    def predict_device(self, q: np.ndarray) -> np.ndarray:
        """(N, 3) measured point at readings ``q`` (N, n), in the device frame [m]."""
        pose = self.device_pose
        return self.predict(q) @ pose[:3, :3].T + pose[:3, 3]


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


def _undo_readings(axes: list[Line], lock: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
        axes.append(circle.axis.transformed(*_undo_readings(axes, locks[j])))
    return axes


def nominal_chain(robot: Robot) -> tuple[list[Line], np.ndarray]:
    """Nominal joint axes at zero readings (root frame) and joint frames (n, 4, 4)."""
    chain = robot.chain()
    frames = chain.joint_frames(np.zeros((1, robot.n_joints)))[0]
    directions = np.einsum("nij,nj->ni", frames[:, :3, :3], chain.axes)
    return [Line.through(p, d) for p, d in zip(frames[:, :3, 3], directions)], frames


def _oriented_plane(plane: Plane, robot: Robot, axis1: Line, meas: Measurements) -> Plane:
    """The base plane with its normal on the robot's side.

    The robot's side is where the nominal robot's axis 1 points relative to
    its root z (up or down), unless axis 1 lies nearly in the plane; then it
    is the side of the centroid of the sweep points (computed only then).
    """
    chain = robot.chain()  # axis 1 at zero readings in the root frame, as nominal_chain's first axis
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
    residuals = plane.signed_distance(meas.points[base_rows])

    last = circles[-1]
    point_at_lock = last.center + last.radius * last.zero_direction
    lock = locks[-1].copy()
    lock[-1] = 0.0
    rot, tr = _undo_readings(axes, lock)
    point = rot @ point_at_lock + tr
    return assemble(robot, meas, circles, locks, axes, plane, residuals, point, method, parallel_threshold,
                    heading_point=heading_point)


def assemble(
    robot: Robot,
    meas: Measurements,
    circles: list[CircleFit],
    locks: np.ndarray,
    axes: list[Line],
    plane: Plane,
    base_residuals: np.ndarray,
    point: np.ndarray,
    method: str,
    parallel_threshold: float = PARALLEL_THRESHOLD,
    refinement: object | None = None,
    *,
    heading_point: np.ndarray | None = None,
) -> Calibration:
    """A Calibration from zero-reading axes, base plane and point (device frame).

    ``heading_point`` as in ``identify``.
    """
    nom_axes, nom_frames = nominal_chain(robot)
    kinds = [
        "hayati" if "hayati" in pair else "dh"
        for pair in zip(pair_kinds(nom_axes, parallel_threshold), pair_kinds(axes, parallel_threshold))
    ]
    root_plane = Plane(np.array([0.0, 0.0, 1.0]), 0.0)
    # Nominal DH frames first, with a provisional point: frames 1..n do not depend on it.
    provisional = nom_frames[-1][:3, 3] + nom_frames[-1][:3, 0] * 0.1
    nominal = extract_chain(nom_axes, root_plane, provisional, kinds, x_base=np.array([1.0, 0.0, 0.0]))
    if heading_point is None:
        identified = extract_chain(axes, plane, point, kinds, heading_angle=nominal.heading_angle)
    else:
        heading_point = np.asarray(heading_point, dtype=float)
        origin = axes[0].meet_plane(plane)
        identified = extract_chain(axes, plane, point, kinds, x_base=heading_point - origin)

    # Corrected link frames, in the identified base frame B.
    to_base = np.linalg.inv(identified.base)
    links = []
    for i in range(robot.n_joints):
        offset = np.linalg.inv(nominal.frames[i]) @ nom_frames[i]
        links.append(to_base @ identified.frames[i] @ offset)
    links = np.array(links)
    placements = [links[0]] + [np.linalg.inv(links[i - 1]) @ links[i] for i in range(1, robot.n_joints)]
    chain = SerialChain(np.array(placements), robot.chain().axes)
    point_base = to_base[:3, :3] @ point + to_base[:3, 3]
    point_in_last = np.linalg.inv(links[-1])[:3] @ np.append(point_base, 1.0)

    nominal_point = nom_frames[-1][:3, :3] @ point_in_last + nom_frames[-1][:3, 3]
    nominal = extract_chain(nom_axes, root_plane, nominal_point, kinds, x_base=np.array([1.0, 0.0, 0.0]))
    return Calibration(
        robot=robot, measurements=meas, circles=tuple(circles), locks=locks, axes=tuple(axes),
        base_plane=plane, base_residuals=base_residuals, identified=identified, nominal=nominal,
        chain=chain, point_in_last=point_in_last, method=method, refinement=refinement,
        heading_point=heading_point,
    )


def truth_chain(truth: Robot, point_in_last: np.ndarray, like: Calibration) -> DHChain:
    """DH frames of a known robot (e.g. a simulation's truth) under the
    conventions of ``like``: same pair kinds, base plane z = 0 of its root,
    the nominal heading. Frames are in the truth's root frame."""
    axes, frames = nominal_chain(truth)
    point = frames[-1][:3, :3] @ point_in_last + frames[-1][:3, 3]
    kinds = list(like.identified.params.kind[:-1])
    root_plane = Plane(np.array([0.0, 0.0, 1.0]), 0.0)
    return extract_chain(axes, root_plane, point, kinds, heading_angle=like.nominal.heading_angle)


def truth_points(truth: Robot, point_in_last: np.ndarray, like: Calibration, q: np.ndarray) -> np.ndarray:
    """(N, 3) a known robot's measured point at readings ``q`` (N, n), in its
    base frame under ``like``'s conventions, comparable with ``like.predict(q)``."""
    base_inv = np.linalg.inv(truth_chain(truth, point_in_last, like).base)
    pts = truth.chain().points(q, point_in_last)
    return pts @ base_inv[:3, :3].T + base_inv[:3, 3]
