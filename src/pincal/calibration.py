"""The Calibration value: the identified kinematics of one robot, and the one map that makes it.

Every step that ends in a model of the robot's axes (the circle point
analysis, the refinement) hands them to :func:`calibration_from_axes`,
which applies the DH conventions and the base frame convention once, the
same way for all.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .circle import CircleFit
from .dh import PARALLEL_THRESHOLD, DHChain, extract_chain, pair_kinds
from .geometry import wrap_angle
from .kinematics import SerialChain
from .lines import Line, Plane
from .measurements import Measurements
from .robots import Robot

if TYPE_CHECKING:  # the refinement is made from a Calibration: typed here, imported there
    from .refine import Refinement

__all__ = ["Calibration", "calibration_from_axes", "nominal_axes"]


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
        refinement: Result of the joint refinement (``refine``), or ``None``
            for the circle point analysis alone.
        rejected_lines: File lines of the rows excluded as gross outliers.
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
    refinement: Refinement | None = None
    rejected_lines: tuple[int, ...] = ()
    heading_point: np.ndarray | None = None

    @property
    def base_in_device(self) -> np.ndarray:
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
        return wrap_angle(d)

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
        pose = self.base_in_device
        return self.predict(q) @ pose[:3, :3].T + pose[:3, 3]


def nominal_axes(robot: Robot) -> tuple[list[Line], np.ndarray]:
    """Nominal joint axes at zero readings (root frame) and joint frames (n, 4, 4)."""
    chain = robot.chain()
    frames = chain.joint_frames(np.zeros((1, robot.n_joints)))[0]
    directions = np.einsum("nij,nj->ni", frames[:, :3, :3], chain.axes)
    return [Line.through(p, d) for p, d in zip(frames[:, :3, 3], directions)], frames


def calibration_from_axes(
    robot: Robot,
    meas: Measurements,
    circles: list[CircleFit],
    locks: np.ndarray,
    axes: list[Line],
    plane: Plane,
    point: np.ndarray,
    method: str,
    *,
    parallel_threshold: float = PARALLEL_THRESHOLD,
    heading_point: np.ndarray | None = None,
    rejected_lines: tuple[int, ...] = (),
    refinement: Refinement | None = None,
) -> Calibration:
    """A Calibration from zero-reading axes, base plane and point, all in the device frame.

    The one map from a model of the robot (circle point result or refined)
    to DH frames and the corrected chain: pair kinds (DH or Hayati, from the
    nominal and these axes), DH frames under the base heading convention
    (``heading_point`` as in ``identify.identify``), then each nominal link
    frame's offset from its DH frame carried onto the identified DH frames.

    Args:
        robot: The nominal robot.
        meas: The rows used (the base residuals are those of its base rows).
        circles: Per joint, its sweep's circle (device frame).
        locks: (n, n) readings of every joint during each sweep [rad].
        axes: (n,) joint axes at zero readings (device frame).
        plane: The base plane (device frame), normal towards the robot.
        point: (3,) measured point at zero readings (device frame) [m].
        method: Circle fit used.
        parallel_threshold: Pairs closer to parallel than this [rad] use Hayati's parameters.
        heading_point: (3,) device-frame point the base x axis points at, or ``None``.
        rejected_lines: File lines of rows excluded as gross outliers (recorded).
        refinement: The refinement these axes come from, or ``None``.
    """
    nom_axes, nom_frames = nominal_axes(robot)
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
        base_plane=plane, base_residuals=plane.signed_distance(meas.points[meas.base_rows()]),
        identified=identified, nominal=nominal, chain=chain, point_in_last=point_in_last, method=method,
        refinement=refinement, rejected_lines=tuple(rejected_lines), heading_point=heading_point,
    )
