"""The start of a campaign of poses alone (random configurations, no sweep): the nominal model,
registered to the measured points.

RoboDK, FIGAROH and ROS ``robot_calibration`` campaigns drive the robot to tens or hundreds of
random configurations and measure one or more targets at each (``pose`` rows). Without a sweep
there is no circle to fit; the joint refinement starts instead from the nominal robot:

1. ``registration.register_chain``: where the device sees the nominal root frame (a rigid
   motion) and each target's point in the last joint frame, fitted to every point whose
   readings are all known (weighted by ``1/σ²`` with per-point uncertainties);
2. the nominal axes at zero readings carried into the device frame by that rigid motion, the
   targets' points at zero readings where the registered model puts them;
3. the base plane as ``circle_point`` takes it: measured (``base`` rows), the device's x-y
   plane (``base: device``), or the nominal root plane carried by the registration (no base
   information: its tilt and frame 1's height on axis 1 keep their nominal values, the
   heading is the nominal robot's: the same conventions as a sweep campaign without base);
4. axes, plane and points to ``calibration.calibration_from_axes``, as ``identify`` hands them.

The refinement (``refinement.refine``) then fits every axis and point to the poses; its rank
test names any parameter the configurations do not determine. A joint parked for the whole
campaign (``parked``) keeps its nominal axis. Files that mix sweeps and poses go through
``circle_point.identify``, which starts a joint without a sweep from its nominal axis too.
"""

from __future__ import annotations

import numpy as np

from ..errors import CampaignError, IdentificationError
from ..geometry.dh import PARALLEL_THRESHOLD
from ..geometry.lines import Line
from ..measurements import BASE, LOCK_TOLERANCE, Measurements
from ..robot.model import Robot
from .calibration import Calibration, calibration_from_axes
from .circle_point import base_plane
from .parked import ParkedJoint, find_parked
from .registration import Registration, register_chain

__all__ = ["check_pose_count", "start_from_poses"]


def _configurations(q: np.ndarray) -> int:
    """The number of distinct rows of ``q`` (M, n)."""
    if len(q) == 0:
        return 0
    ordered = q[np.lexsort(q.T[::-1])]
    return 1 + int(np.count_nonzero((ordered[1:] != ordered[:-1]).any(axis=1)))


def check_pose_count(meas: Measurements, robot: Robot, parked: tuple[ParkedJoint, ...], rows: np.ndarray) -> None:
    """Refuse a campaign of poses whose point rows ``rows`` have fewer coordinates than the model has
    parameters to fit (4 per moving joint, 3 per target), one spare left for the noise, or where no
    joint moves at all.

    Raises:
        CampaignError: naming the file, the counts and the configurations needed.
    """
    moving = robot.n_joints - len(parked)
    if moving == 0:
        raise CampaignError(meas.source, "every joint keeps one reading on every row (all parked): the campaign "
                            f"measures one configuration ({len(rows)} points), which determines no axis")
    targets = meas.n_targets
    params = 4 * moving + 3 * targets
    coordinates = 3 * len(rows)
    if coordinates > params:
        return
    configurations = _configurations(meas.q[rows])
    needed = params // (3 * targets) + 1
    raise CampaignError(
        meas.source,
        f"{configurations} configuration(s) ({len(rows)} measured point(s), {coordinates} coordinates) for the "
        f"{params} parameters of the model ({moving} moving joints x 4, {targets} target(s) x 3): a campaign of "
        f"poses of this chain needs at least {needed} configurations with every target measured (several "
        "times more for a useful accuracy)",
    )


def _register(meas: Measurements, robot: Robot, rows: np.ndarray) -> Registration:
    """The nominal chain registered to the point rows ``rows`` (weighted by 1/σ² with per-point σ)."""
    weights = None if meas.sigma is None else 1.0 / meas.sigma[rows] ** 2
    try:
        return register_chain(robot.chain(), meas.q[rows], meas.target[rows], meas.points[rows], meas.n_targets,
                              weights=weights)
    except IdentificationError as exc:
        raise CampaignError(meas.source, f"the poses cannot place the nominal model: {exc}") from None


def start_from_poses(
    meas: Measurements,
    robot: Robot,
    method: str = "sweep",
    parallel_threshold: float = PARALLEL_THRESHOLD,
    heading_point: np.ndarray | None = None,
    rejected_lines: tuple[int, ...] = (),
    thinned: dict[int, tuple[int, int]] | None = None,
    lock_tolerance: float = LOCK_TOLERANCE,
) -> Calibration:
    """The calibration a campaign of poses starts from: the nominal model, registered.

    Args:
        meas: Measurements whose joints are ``robot``'s chain, with no sweep (pose rows,
            optional base rows).
        robot: The nominal robot.
        method, parallel_threshold, heading_point, rejected_lines, thinned: As
            ``circle_point.identify`` (the circle fit is recorded; no circle is fitted).
        lock_tolerance: A joint whose angle stays this close [rad] on every row was
            parked for the campaign (``parked.find_parked``).

    Raises:
        IdentificationError: the joints are not the chain's, or the file holds sweeps.
        CampaignError: too few configurations for the parameters (``check_pose_count``), or
            points that cannot place the model (all on one line).
    """
    if tuple(meas.joint_names) != tuple(robot.joint_names):
        raise IdentificationError(
            f"measurement joints {list(meas.joint_names)} are not the chain {list(robot.joint_names)}"
        )
    if meas.n_sweeps:
        raise IdentificationError("the measurements hold sweeps: their start is circle_point.identify")
    parked = find_parked(meas, lock_tolerance)
    rows = np.flatnonzero((np.asarray(meas.kind) != BASE) & ~np.isnan(meas.q).any(axis=1))
    check_pose_count(meas, robot, parked, rows)
    reg = _register(meas, robot, rows)
    rot, shift = reg.base_in_device[:3, :3], reg.base_in_device[:3, 3]
    chain = robot.chain()
    zero = np.zeros((1, robot.n_joints))
    frames = chain.joint_frames(zero)[0]
    axes = [Line.through(rot @ f[:3, 3] + shift, rot @ f[:3, :3] @ a) for f, a in zip(frames, chain.axes)]
    points = np.array([reg.predict_device(chain, zero, t)[0] for t in range(meas.n_targets)])
    plane = base_plane(meas, robot, axes, (rot, shift))
    return calibration_from_axes(
        robot, meas, (), axes, plane, points, method, parallel_threshold=parallel_threshold,
        heading_point=heading_point, rejected_lines=rejected_lines, thinned=thinned or {}, parked=parked,
    )
