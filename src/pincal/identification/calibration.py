"""The Calibration value: the identified kinematics of one robot, and the one map that makes it.

Every step that ends in a model of the robot's axes (the circle point
analysis, the refinement) hands them to :func:`calibration_from_axes`,
which applies the DH conventions and the base frame convention once, the
same way for all.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from ..geometry.dh import PARALLEL_THRESHOLD, ChainBatch, DHChain, as_arrays, extract_chain, extract_chains, pair_kinds
from ..geometry.kinematics import SerialChain
from ..geometry.lines import Line, Plane
from ..geometry.spatial import perpendicular_basis, wrap_angle
from ..measurements import Measurements
from ..robot.joint_errors import JointErrors
from ..robot.model import Robot, nominal_axes
from ..util.arrays import distinct

if TYPE_CHECKING:
    from ..geometry.circle import CircleFit
    from .parked import ParkedJoint
    from .sweep_circles import SweepFit


class RefinementResult(Protocol):
    """What the step that refined a calibration reports, as the layers above read it.

    ``pincal.refinement.Refinement`` is one. Typed here by what it offers, so
    that the value knows nothing of the step that improves it.
    """

    def parameter_std(self) -> dict[str, np.ndarray]:
        """Std of each DH parameter, ``{"b", "theta", "a", "alpha", "beta"}`` -> (n + 1,) [m, rad]."""
        ...

    def predicted_position_error(self, q: np.ndarray | None = None):
        """Predicted position error of the calibrated point at readings ``q`` (N, n) [rad]."""
        ...

__all__ = ["Calibration", "RefinementResult", "calibration_from_axes"]


@dataclass(frozen=True, eq=False)
class Calibration:
    """The identified kinematics of one robot.

    Frames: "device" is the measuring device's; "base" is the identified base
    frame B (on the base plane, at axis 1, nominal heading).

    Attributes:
        robot: The nominal robot.
        measurements: The rows used.
        sweeps: Per sweep, its circles (one per target) and lock (device frame).
        axes: Per joint, its axis at zero readings (device frame).
        base_plane: The base plane (device frame), normal towards the robot:
            measured (base rows), the device's x-y plane (``base: device``), or
            by convention (no base information; see ``base_convention``).
        base_residuals: (M,) signed distances of the base points to it [m].
        identified: DH frames of the identified robot (device frame).
        nominal: DH frames of the nominal robot (its root frame), with the
            identified measured point carried onto it.
        chain: The corrected chain, in the base frame B.
        points_in_last: (T, 3) each target's point in the last chain joint frame [m].
        method: Circle fit used (``circle.METHODS``).
        refinement: Result of the joint refinement (``refine``), or ``None``
            for the circle point analysis alone.
        rejected_lines: File lines of the rows excluded as gross outliers.
        heading_point: (3,) device-frame point the base x axis points at
            (projected on the base plane), or ``None`` for the nominal heading.
        thinned: {sweep index: (rows before, rows after)} of streamed sweeps thinned.
        parked: The joints held at one reading for the whole campaign (``parked.find_parked``):
            their axes stay where the start put them, and the model holds at those readings.
        joint_errors: The joint error model identified with the geometry (``robot.joint_errors``), or
            ``None`` (rigid joints): the chain then turns by the model angles ``q + Δ(q)``, not the readings.
    """

    robot: Robot
    measurements: Measurements
    sweeps: tuple[SweepFit, ...]
    axes: tuple[Line, ...]
    base_plane: Plane
    base_residuals: np.ndarray
    identified: DHChain
    nominal: DHChain
    chain: SerialChain
    points_in_last: np.ndarray
    method: str
    refinement: RefinementResult | None = None
    rejected_lines: tuple[int, ...] = ()
    heading_point: np.ndarray | None = None
    thinned: dict = dataclasses.field(default_factory=dict)
    parked: tuple[ParkedJoint, ...] = ()
    joint_errors: JointErrors | None = None

    def __repr__(self) -> str:
        """One line: robot, rows (sweeps, base, poses), targets, method, refined or not, outliers; no arrays."""
        meas = self.measurements
        targets = f"targets {', '.join(meas.targets)}" if meas.targets else "1 target"
        refined = "refined" if self.refinement is not None else "not refined"
        return (f"Calibration(robot={self.robot.name!r}, {self.robot.n_joints} joints, {len(meas)} rows from "
                f"{meas.source!r}: {len(self.sweeps)} sweeps, {len(meas.base_rows())} base, "
                f"{len(meas.pose_rows())} pose; {targets}; method {self.method!r}, {refined}, "
                f"{len(self.rejected_lines)} outliers rejected)")

    @property
    def point_in_last(self) -> np.ndarray:
        """(3,) the first target's point in the last chain joint frame [m] (DH frame n+1 sits on it)."""
        return self.points_in_last[0]

    def circles(self) -> list[tuple[str, int, np.ndarray, CircleFit]]:
        """Every fitted circle as (label, swept joint, its rows, the circle), sweep by sweep.

        The label is the joint name, with the sweep's number when the joint
        has several and the target's name when the file names targets.
        """
        meas, names = self.measurements, self.robot.joint_names
        per_joint = np.bincount([s.joint for s in self.sweeps], minlength=len(names))
        out = []
        for s in self.sweeps:
            label = names[s.joint]
            if per_joint[s.joint] > 1:
                label += f" #{1 + sum(1 for o in self.sweeps if o.joint == s.joint and o.index < s.index)}"
            for t, circle in zip(s.targets, s.circles):
                rows = s.rows[meas.target[s.rows] == t]
                out.append((f"{label} {meas.targets[t]}" if meas.targets else label, s.joint, rows, circle))
        return out

    @property
    def target_names(self) -> tuple[str, ...]:
        """(T,) target names; ``("",)`` for a file without a target column."""
        return self.measurements.targets or ("",)

    @property
    def base_in_device(self) -> np.ndarray:
        """(4, 4) placement of the root frame of the result in the device frame: the
        base frame B (DH frame 0) or, with ``base: device``, the device frame itself."""
        return np.eye(4) if self.measurements.base_frame == "device" else self.identified.base

    @property
    def encoder_offsets(self) -> np.ndarray:
        """(n,) identified minus nominal θ [rad]: the joint zero offsets.

        Joint 1's is zero by the base heading convention; the last joint's
        is relative to the measured point (its azimuth on the fixture is
        unknown), so both are conventions, not measurements.
        """
        d = self.identified.params.theta - self.nominal.params.theta
        return wrap_angle(d)

    @property
    def reading_offsets(self) -> np.ndarray:
        """(n,) the encoder offsets to add to the controller's own readings [rad]:
        ``encoder_offsets`` mapped back through the file's couplings (the same without)."""
        return self.measurements.reading_offsets(self.encoder_offsets)

    def joint_scales(self) -> np.ndarray:
        """(n, 2) per sweep: ratio of turned angle to joint reading and its σ.

        1 for a correct joint; a gear-ratio or encoder-scale error shows as
        a ratio away from 1 by many σ.
        """
        return np.array([
            c.scale_check if c.scale_check is not None else (np.nan, np.nan)
            for s in self.sweeps for c in s.circles
        ]).reshape(-1, 2)

    def model_angles(self, q: np.ndarray) -> np.ndarray:
        """(N, n) the angles the chain turns by at readings ``q`` (N, n) [rad]: the readings, plus the
        joint errors' ``Δ(q)`` when identified with them."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        return q if self.joint_errors is None else self.joint_errors.model_angles(q)

    def predict(self, q: np.ndarray, target: int = 0) -> np.ndarray:
        """(N, 3) target ``target``'s point at readings ``q`` (N, n), in the base frame [m] (the
        joint errors applied, if any)."""
        return self.chain.points(self.model_angles(q), self.points_in_last[target])

    def predict_device(self, q: np.ndarray, target: np.ndarray | int = 0) -> np.ndarray:
        """(N, 3) the point of ``target`` (an index, or one per row (N,)) at readings ``q``
        (N, n), in the device frame [m]."""
        q = np.atleast_2d(q)
        target = np.broadcast_to(np.asarray(target), (len(q),))
        out = np.empty((len(q), 3))
        for t in distinct(target):
            out[target == t] = self.predict(q[target == t], int(t))
        pose = self.base_in_device
        return out @ pose[:3, :3].T + pose[:3, 3]


def calibration_from_axes(
    robot: Robot,
    meas: Measurements,
    sweeps: tuple[SweepFit, ...],
    axes: list[Line],
    plane: Plane,
    points: np.ndarray,
    method: str,
    *,
    parallel_threshold: float = PARALLEL_THRESHOLD,
    heading_point: np.ndarray | None = None,
    rejected_lines: tuple[int, ...] = (),
    thinned: dict | None = None,
    refinement: RefinementResult | None = None,
    parked: tuple[ParkedJoint, ...] = (),
) -> Calibration:
    """A Calibration from zero-reading axes, base plane and points, all in the device frame.

    The one map from a model of the robot (circle point result or refined) to DH
    frames and the corrected chain: pair kinds (DH or Hayati, from the nominal and
    these axes), DH frames under the base frame convention (``dh_frames``), then each
    nominal link frame's offset from its DH frame carried onto the identified ones.

    Args:
        robot, meas, sweeps: The nominal robot, the rows used (the base residuals are
            those of its base rows), the sweeps' circles (device frame).
        axes: (n,) joint axes at zero readings (device frame).
        plane: The base plane (device frame), normal towards the robot.
        points: (T, 3) each target's point at zero readings (device frame) [m];
            DH frame n+1 sits on the first.
        method: Circle fit used.
        parallel_threshold: Pairs closer to parallel than this [rad] use Hayati's parameters.
        heading_point: (3,) device-frame point the base x axis points at, or ``None``.
        rejected_lines, thinned, refinement, parked: Recorded in the result (outlier rows' file lines,
            streamed sweeps thinned, the refinement these axes come from, joints held for the campaign).
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    nom_axes, nom_frames = nominal_axes(robot)
    kinds = [
        "hayati" if "hayati" in pair else "dh"
        for pair in zip(pair_kinds(nom_axes, parallel_threshold), pair_kinds(axes, parallel_threshold))
    ]
    root_plane = Plane(np.array([0.0, 0.0, 1.0]), 0.0)
    # Nominal DH frames first, with a provisional point: frames 1..n do not depend on it. It must
    # be off the last axis, which is any direction of the last joint frame (x on the Z1), not just z.
    provisional = nom_frames[-1][:3, 3] + perpendicular_basis(nom_axes[-1].direction)[0] * 0.1
    nominal = extract_chain(nom_axes, root_plane, provisional, kinds, x_base=np.array([1.0, 0.0, 0.0]))
    heading_point = None if heading_point is None else np.asarray(heading_point, dtype=float)
    identified, root = dh_frames(axes, plane, points[0], kinds, meas.base_frame, nominal, heading_point)
    plane = identified.base_plane
    chain, points_in_last = _corrected_chain(robot, nom_frames, nominal, identified, root, points)
    nominal_point = nom_frames[-1][:3, :3] @ points_in_last[0] + nom_frames[-1][:3, 3]
    nominal = extract_chain(nom_axes, root_plane, nominal_point, kinds, x_base=np.array([1.0, 0.0, 0.0]))
    return Calibration(
        robot=robot, measurements=meas, sweeps=tuple(sweeps), axes=tuple(axes),
        base_plane=plane, base_residuals=plane.signed_distance(meas.points[meas.base_rows()]),
        identified=identified, nominal=nominal, chain=chain, points_in_last=points_in_last, method=method,
        refinement=refinement, rejected_lines=tuple(rejected_lines), heading_point=heading_point,
        thinned=dict(thinned or {}), parked=tuple(parked),
    )


def _corrected_chain(robot: Robot, nom_frames: np.ndarray, nominal: DHChain, identified: DHChain,
                     root: np.ndarray, points: np.ndarray) -> tuple[SerialChain, np.ndarray]:
    """The corrected chain in the root frame (the identified base frame B, or the device frame
    ``root`` (4, 4)) and each target's point (T, 3) in the last link [m]: each nominal link frame's
    offset from its DH frame carried onto the identified DH frames."""
    to_base = np.linalg.inv(root)
    links = []
    for i in range(robot.n_joints):
        offset = np.linalg.inv(nominal.frames[i]) @ nom_frames[i]
        links.append(to_base @ identified.frames[i] @ offset)
    links = np.array(links)
    placements = [links[0]] + [np.linalg.inv(links[i - 1]) @ links[i] for i in range(1, robot.n_joints)]
    chain = SerialChain(np.array(placements), robot.chain().axes)
    points_base = points @ to_base[:3, :3].T + to_base[:3, 3]
    last_inv = np.linalg.inv(links[-1])
    return chain, points_base @ last_inv[:3, :3].T + last_inv[:3, 3]


def dh_frames(axes: list[Line], plane: Plane, point: np.ndarray, kinds: list[str], base_frame: str,
              nominal: DHChain, heading_point: np.ndarray | None = None) -> tuple[DHChain, np.ndarray]:
    """The DH frames of zero-reading axes under the base frame convention, and the root frame.

    The one place the convention is applied (the calibration and its
    uncertainty both call it; ``dh_frames_of`` on many models at once):

    - ``"plane"``: the measured base plane; heading x_B towards
      ``heading_point`` (a measured point, device frame) or as the nominal robot's;
    - ``"device"``: the device's x-y plane and x axis; the root frame of the
      result is the device frame itself;
    - ``"none"``: ``plane``'s tilt as given (the nominal one), moved along
      its normal so that frame 1 keeps its nominal height b_1 on axis 1; the
      nominal heading.

    Returns:
        (the DH chain, with ``base_plane`` the plane used; the root frame (4, 4) in the device frame).
    """
    batch, roots = dh_frames_of(*as_arrays([(axes, plane, point)]), kinds, base_frame, nominal, heading_point)
    return batch.chain(0, kinds), roots[0]


def dh_frames_of(directions: np.ndarray, moments: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                 points: np.ndarray, kinds: list[str], base_frame: str, nominal: DHChain,
                 heading_point: np.ndarray | None = None) -> tuple[ChainBatch, np.ndarray]:
    """``dh_frames`` of K models at once: axes (K, n, 3) directions and moments, planes (K, 3)
    normals and (K,) offsets, (K, 3) points; returns their chains and (K, 4, 4) root frames."""
    k = len(points)
    if base_frame == "device":
        chains = extract_chains(directions, moments, np.tile([0.0, 0.0, 1.0], (k, 1)), np.zeros(k), points,
                                kinds, x_base=np.tile([1.0, 0.0, 0.0], (k, 1)))
        return chains, np.tile(np.eye(4), (k, 1, 1))
    if heading_point is not None:
        origins = np.array([Line(d[0], m[0]).meet_plane(Plane(nv, float(o)))
                            for d, m, nv, o in zip(directions, moments, normals, offsets)])
        chains = extract_chains(directions, moments, normals, offsets, points, kinds,
                                x_base=np.asarray(heading_point, dtype=float) - origins)
        return chains, chains.base
    chains = extract_chains(directions, moments, normals, offsets, points, kinds, heading_angle=nominal.heading_angle)
    if base_frame == "none":
        cosine = np.einsum("ki,ki->k", directions[:, 0], normals)
        moved = offsets + (chains.params[:, 0, 0] - nominal.params.b[0]) * cosine
        chains = extract_chains(directions, moments, normals, moved, points, kinds, heading_angle=nominal.heading_angle)
    return chains, chains.base
