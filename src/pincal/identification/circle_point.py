"""Circle point analysis: measurements -> circles -> axes at zero readings -> Calibration.

1. fit one circle per sweep and target (``sweep_circles``), the base plane
   (device frame); give points-only sweeps the nominal sense of rotation;
2. take each sweep's axis as a line, and rotate it back about the axes
   already found by the readings its upstream joints were locked at, so
   that all axes are those of the robot at zero readings (several sweeps of
   one joint: their mean); a joint with no sweep starts from the nominal
   axis, placed by the rigid motion that best maps the nominal axes onto
   the measured ones (the refinement then finds it from the pose rows);
3. put each target's point at zero readings the same way, from the rows
   whose readings are all known;
4. hand axes, plane and points to ``calibration.calibration_from_axes``
   (DH frames under the base frame convention, corrected chain).

The order of the whole job (outliers, this, refinement) is ``pipeline.calibrate``'s.
"""

from __future__ import annotations

import numpy as np

from ..errors import IdentificationError
from ..geometry.circle import fit_plane
from ..geometry.dh import PARALLEL_THRESHOLD
from ..geometry.kinematics import undo_readings
from ..geometry.lines import Line, Plane, fit_rigid
from ..geometry.spatial import perpendicular_basis
from ..measurements import BASE, LOCK_TOLERANCE, Measurements
from ..robot.model import Robot
from ..util.arrays import distinct
from .calibration import Calibration, calibration_from_axes
from .parked import find_parked
from .sweep_circles import SweepFit, fit_sweeps, orient_points_only

__all__ = ["base_plane", "device_from_root", "identify", "zero_configuration_axes"]

#: Rows per target used to place its point at zero readings (evenly spread).
_POINT_ROWS = 256


def _nominal_lines_at_locks(robot: Robot, sweeps: tuple[SweepFit, ...]) -> list[Line]:
    """The nominal axis of each sweep's joint at the sweep's lock (root frame)."""
    chain = robot.chain()
    frames = chain.joint_frames(np.array([s.lock for s in sweeps]))
    return [Line.through(frames[k, s.joint, :3, 3], frames[k, s.joint, :3, :3] @ chain.axes[s.joint])
            for k, s in enumerate(sweeps)]


def device_from_root(nominal: list[Line], measured: list[Line]) -> tuple[np.ndarray, np.ndarray]:
    """(R (3, 3), t (3,)) of the rigid motion that best maps the ``nominal`` axes (root
    frame) onto the ``measured`` ones (device frame): ``lines.fit_rigid``."""
    return fit_rigid(nominal, measured)[:2]


def zero_configuration_axes(
    sweeps: tuple[SweepFit, ...], n_joints: int, fallback: list[Line] | None = None,
) -> list[Line]:
    """Joint axes at zero readings (device frame), in chain order.

    Each sweep's axis is carried back by the readings of the joints before
    its own (``undo_readings``); several sweeps of one joint give the mean
    line. A joint with no sweep takes ``fallback[j]``.

    Raises:
        IdentificationError: a joint has no sweep and no fallback.
    """
    axes: list[Line] = []
    for j in range(n_joints):
        lines = [s.axis.transformed(*undo_readings(axes, s.lock)) for s in sweeps if s.joint == j]
        if lines:
            axes.append(_mean_line(lines))
        elif fallback is not None:
            axes.append(fallback[j])
        else:
            raise IdentificationError(f"joint {j + 1} has no sweep")
    return axes


def _mean_line(lines: list[Line]) -> Line:
    """The mean of nearly equal oriented lines: mean direction through the mean of their points."""
    if len(lines) == 1:
        return lines[0]
    direction = np.sum([line.direction for line in lines], axis=0)
    ref = lines[0].point
    return Line.through(np.mean([line.project(ref) for line in lines], axis=0), direction)


def _oriented_plane(plane: Plane, robot: Robot, axis1: Line, meas: Measurements) -> Plane:
    """The base plane with its normal on the robot's side.

    The robot's side is where the nominal robot's axis 1 points relative to
    its root z (up or down), unless axis 1 lies nearly in the plane; then it
    is the side of the centroid of the sweep points, or of the other points
    of a campaign without sweeps (computed only then).
    """
    chain = robot.chain()  # axis 1 at zero readings in the root frame
    nominal_axis1 = chain.placements[0][:3, :3] @ chain.axes[0]
    if abs(nominal_axis1[2]) > 0.1:
        flip = np.sign(axis1.direction @ plane.normal) != np.sign(nominal_axis1[2])
    else:
        arm = meas.kind >= 0 if (meas.kind >= 0).any() else meas.kind != BASE
        flip = plane.signed_distance(meas.points[arm].mean(axis=0)) < 0
    return Plane(-plane.normal, -plane.offset) if flip else plane


def base_plane(meas: Measurements, robot: Robot, axes: list[Line], root: tuple[np.ndarray, np.ndarray]) -> Plane:
    """The base plane in the device frame: measured (base rows), the device's own x-y
    plane (``base: device``), or the nominal root plane carried by ``root`` (no base:
    ``calibration_from_axes`` then sets its height by the nominal convention)."""
    if meas.base_frame == "device":
        return Plane(np.array([0.0, 0.0, 1.0]), 0.0)
    if meas.base_frame == "none":
        rot, shift = root
        normal = rot[:, 2]
        return Plane(normal, float(normal @ shift))
    plane, _ = fit_plane(meas.points[meas.base_rows()])
    return _oriented_plane(plane, robot, axes[0], meas)


def _points_at_zero(meas: Measurements, robot: Robot, axes: list[Line], sweeps: tuple[SweepFit, ...],
                    root: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """(T, 3) each target's point at zero readings (device frame) [m].

    On the last joint's circle at its zero reading (the paper's way) where
    that sweep has readings; else from the rows whose readings are all known
    (other sweeps with readings, poses): each carried back by all of its
    readings, then averaged. A target seen
    only in points-only sweeps takes the nominal phase: its point where the
    nominal model, placed by ``root``, puts it, carried onto its circle.
    """
    n = robot.n_joints
    out = np.empty((meas.n_targets, 3))
    known = ~np.isnan(meas.q).any(axis=1)
    last = [s for s in sweeps if s.joint == n - 1 and not s.points_only]
    for t in range(meas.n_targets):
        circles = [c for s in last[:1] for tt, c in zip(s.targets, s.circles) if tt == t]
        if circles:  # the paper's way: on the last joint's circle, at its zero reading
            at_lock = circles[0].center + circles[0].radius * circles[0].zero_direction
            rot, tr = undo_readings(axes, last[0].lock)
            out[t] = rot @ at_lock + tr
            continue
        rows = np.flatnonzero(known & (meas.target == t))
        if len(rows):
            rows = rows[distinct(np.linspace(0, len(rows) - 1, min(len(rows), _POINT_ROWS)).astype(int))]
            moved = [undo_readings(axes, meas.q[r]) for r in rows]
            out[t] = np.mean([rot @ meas.points[r] + tr for (rot, tr), r in zip(moved, rows)], axis=0)
            continue
        out[t] = _nominal_phase_point(meas, robot, axes, sweeps, root, t, n)
    return out


def _nominal_phase_point(meas, robot, axes, sweeps, root, t: int, n: int) -> np.ndarray:
    """A target seen only in points-only sweeps: its point at zero readings.

    On the circle of its sweep nearest the tip, carried to zero readings;
    its angle about that sweep's axis (which the sweep cannot tell) is the
    one that puts the point at the radius and height of every other sweep's
    circle of that target (a search over the full turn, 0.5° apart); with
    no other sweep, the angle of the nominal tip frame's origin.
    """
    candidates = [(s, c) for s in sweeps for tt, c in zip(s.targets, s.circles) if tt == t]
    if not candidates:
        raise IdentificationError(f"target {t} is measured in no sweep and at no pose")
    sweep, circle = max(candidates, key=lambda sc: sc[0].joint)
    rot_back, tr_back = undo_readings(axes, sweep.lock)
    centre = rot_back @ circle.center + tr_back
    normal = rot_back @ circle.normal
    u, v = perpendicular_basis(normal)
    phase = np.deg2rad(np.arange(0.0, 360.0, 0.5))
    ring = centre + circle.radius * (np.cos(phase)[:, None] * u + np.sin(phase)[:, None] * v)  # zero readings
    others = [(s, c) for s, c in candidates if s is not sweep]
    if not others:
        rot, shift = root
        tip = robot.chain().points(np.zeros((1, n)), robot.tip_placement().translation)[0]
        return ring[int(np.argmin(np.linalg.norm(ring - (rot @ tip + shift), axis=1)))]
    cost = np.zeros(len(phase))
    for s, c in others:
        rot, tr = undo_readings(axes, s.lock)
        at_lock = (ring - tr) @ rot  # x = Rᵀ (x₀ - t): the ring at the sweep's lock
        d = at_lock - c.center
        height = d @ c.normal
        radius = np.linalg.norm(d - height[:, None] * c.normal, axis=1)
        cost += height**2 + (radius - c.radius) ** 2
    return ring[int(np.argmin(cost))]


def identify(
    meas: Measurements,
    robot: Robot,
    method: str = "sweep",
    parallel_threshold: float = PARALLEL_THRESHOLD,
    heading_point: np.ndarray | None = None,
    rejected_lines: tuple[int, ...] = (),
    thinned: dict[int, tuple[int, int]] | None = None,
    lock_tolerance: float = LOCK_TOLERANCE,
) -> Calibration:
    """Identify the robot's kinematics from one measurement campaign.

    Args:
        meas: Measurements whose joints are ``robot``'s chain.
        robot: The nominal robot (DH conventions, base heading, link frames).
        method: Circle fit: ``"algebraic"`` (the paper's), ``"geometric"`` or
            ``"sweep"`` (uses the joint readings; default; points-only
            sweeps are fitted geometrically).
        parallel_threshold: Pairs of axes closer to parallel than this [rad]
            use Hayati's parameters.
        heading_point: (3,) a measured reference point [m, device frame]:
            the base frame's x axis points at its projection on the base
            plane. Default: the nominal robot's heading at zero readings.
        rejected_lines: File lines of rows the caller excluded from ``meas``
            as gross outliers, recorded in the result.
        thinned: {sweep index: (rows before, rows after)} of streamed sweeps
            the caller thinned (``sweep_circles.thin_streams``), recorded.
        lock_tolerance: A joint whose angle stays this close [rad] on every row was
            parked for the campaign (``parked.find_parked``).

    Raises:
        DegenerateSweepError, IdentificationError.
    """
    if tuple(meas.joint_names) != tuple(robot.joint_names):
        raise IdentificationError(
            f"measurement joints {list(meas.joint_names)} are not the chain {list(robot.joint_names)}"
        )
    sweeps = fit_sweeps(meas, method)
    if not sweeps:
        raise IdentificationError("the measurements hold no sweep: circle point analysis needs at least one "
                                  "(a campaign of poses alone starts from the nominal model: pose_start)")
    nominal_lines = _nominal_lines_at_locks(robot, sweeps)
    sweeps = orient_points_only(sweeps, nominal_lines)
    root = device_from_root(nominal_lines, [s.axis for s in sweeps])
    nominal_zero = robot.chain().joint_frames(np.zeros((1, robot.n_joints)))[0]
    fallback = [
        Line.through(root[0] @ f[:3, 3] + root[1], root[0] @ f[:3, :3] @ a)
        for f, a in zip(nominal_zero, robot.chain().axes)
    ]
    axes = zero_configuration_axes(sweeps, robot.n_joints, fallback)
    plane = base_plane(meas, robot, axes, root)
    points = _points_at_zero(meas, robot, axes, sweeps, root)
    return calibration_from_axes(
        robot, meas, sweeps, axes, plane, points, method, parallel_threshold=parallel_threshold,
        heading_point=heading_point, rejected_lines=rejected_lines, thinned=thinned or {},
        parked=find_parked(meas, lock_tolerance),
    )
