"""Synthetic calibration campaigns: a perturbed "real" robot and its measurements.

The real robot is a copy of the nominal Pinocchio model with every chain
joint placement moved by a small random SE(3). The measurements are the
forward kinematics of that copy, seen from a measuring device placed
anywhere, with uniform (as in the paper) or Gaussian noise.

A plan may also ask for what real campaigns bring (measurement file v2):
several targets, sweeps recorded as points only, a device registered to the
base or no base information, joints without a sweep, coupled controller
readings, sweeps streamed at 100 Hz (``stream``); campaigns of poses alone
(every joint without a sweep), joints parked for the whole campaign, and a
per-point uncertainty (each point's noise of its own σ, written in the file).
The default plan draws the same random numbers in the same order as it always
did: its file is unchanged.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..measurements import BASE, POSE, Coupling, Measurements
from ..measurements.value import BASE_FRAMES
from ..robot.joint_errors import JointErrors
from ..robot.model import Robot
from ..util.noise import sample_noise
from .stream import StreamProfile, stream_readings

__all__ = [
    "CampaignPlan",
    "Perturbation",
    "SimulatedCampaign",
    "base_plane_points",
    "perturb_robot",
    "random_configurations",
    "random_device_in_root",
    "simulate",
    "sweep_angles",
    "target_offsets",
]

#: Default fixture point in the tip frame [m]: off the last axis, like a tracker nest.
DEFAULT_FIXTURE = np.array([0.05, 0.03, 0.08])
#: Side of the triangle of three targets around the fixture point [m].
TARGET_SIDE = 0.06


@dataclass(frozen=True, eq=False)
class Perturbation:
    """How the real robot differs from the nominal one.

    Attributes:
        twists: (n, 6) per chain joint (v [m], ω [rad]); the real joint
            placement is ``nominal · exp6(twist)``.
        translation: Size of the translation per axis [m].
        rotation: Size of the rotation per axis [rad].
        seed: Random seed used.
    """

    twists: np.ndarray
    translation: float
    rotation: float
    seed: int | None


def perturb_robot(
    robot: Robot, translation: float = 1e-3, rotation: float = np.deg2rad(0.1), seed: int | None = 0
) -> tuple[Robot, Perturbation]:
    """A copy of ``robot`` with each chain joint placement moved by a random SE(3).

    Each component of the twist is uniform in ±``translation`` [m] (linear)
    or ±``rotation`` [rad] (angular). The input robot is not modified.
    """
    rng = np.random.default_rng(seed)
    n = robot.n_joints
    twists = np.hstack([
        rng.uniform(-translation, translation, (n, 3)),
        rng.uniform(-rotation, rotation, (n, 3)),
    ])
    model = robot.model.copy()
    for jid, twist in zip(robot.joint_ids, twists):
        model.jointPlacements[jid] = model.jointPlacements[jid] * pin.exp6(pin.Motion(twist[:3], twist[3:]))
    return robot.with_model(model), Perturbation(twists, translation, rotation, seed)


def sweep_angles(
    lower: float, upper: float, n_points: int, arc: float | None = None, center: float = 0.0
) -> np.ndarray:
    """(n_points,) readings [rad] of one sweep inside [lower, upper].

    Without ``arc``, the widest arc the limits allow: a full turn of
    ``n_points`` evenly spaced readings if the range spans 2π, else the whole
    range. With ``arc`` [rad], that arc centred as near ``center`` as the
    limits allow.
    """
    span = upper - lower
    if arc is None:
        if span >= 2 * np.pi:
            mid = float(np.clip(center, lower + np.pi, upper - np.pi))
            return mid - np.pi + 2 * np.pi * np.arange(n_points) / n_points
        return np.linspace(lower, upper, n_points)
    if arc > span:
        raise ValueError(f"arc {np.rad2deg(arc):.1f} deg exceeds the joint range {np.rad2deg(span):.1f} deg")
    mid = float(np.clip(center, lower + arc / 2, upper - arc / 2))
    return np.linspace(mid - arc / 2, mid + arc / 2, n_points)


def random_configurations(robot: Robot, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, n) uniform random readings inside the joint limits [rad]."""
    return rng.uniform(robot.lower, robot.upper, (count, robot.n_joints))


def random_device_in_root(rng: np.random.Generator, distance: tuple[float, float] = (2.0, 4.0)) -> np.ndarray:
    """(4, 4) placement of the device in the robot root frame: random
    orientation, 2–4 m away, at 0–1.5 m height."""
    placement = np.eye(4)
    placement[:3, :3] = pin.exp3(rng.normal(size=3) * np.pi)
    heading = rng.uniform(-np.pi, np.pi)
    r = rng.uniform(*distance)
    placement[:3, 3] = (r * np.cos(heading), r * np.sin(heading), rng.uniform(0.0, 1.5))
    return placement



def target_offsets(count: int, side: float = TARGET_SIDE) -> np.ndarray:
    """(count, 3) offsets [m] of ``count`` targets from the fixture point, in the tip frame:
    zero for one target; else the corners of a regular polygon in the tip's x-y plane
    centred on the fixture (three targets: an equilateral triangle of side ``side``)."""
    if count < 1:
        raise ValueError(f"targets must be >= 1, got {count}")
    if count == 1:
        return np.zeros((1, 3))
    radius = side / np.sqrt(3.0)
    angle = np.pi / 2 + 2 * np.pi * np.arange(count) / count
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(count)])


@dataclass(frozen=True)
class CampaignPlan:
    """What to measure: sweeps, base points, poses, and the device and fixture that measure them.

    Chain joints are 0-based indices here (``points_only``, ``no_sweep``, ``coupling``).

    Attributes:
        points: Points per sweep (a stream: about as many samples while the joint moves).
        arc: Arc of every sweep [rad]; ``None`` for the widest the limits allow.
        lock: (n,) readings [rad] the other joints are locked at; ``None``
            for zero (clipped into the limits).
        base_points: Points measured on the base plane (``base="plane"`` only).
        base_radius: (min, max) distance of base points from the root [m].
        poses: Extra points at random configurations (``pose`` rows).
        noise: Device noise per coordinate [m]: half-width (uniform) or σ (Gaussian).
        noise_kind: ``"uniform"`` (as in the paper) or ``"gaussian"``.
        fixture: (3,) measured point in the tip frame [m] (with several targets, their centroid).
        targets: Targets on the fixture (``target_offsets``), named ``smr1..smrN`` when
            more than one; each is measured at every configuration.
        points_only: Joints whose sweeps are recorded without the swept joint's readings.
        base: ``"plane"`` (base rows), ``"device"`` (no base rows; the device frame is the
            root frame: ``device_in_root`` is the identity) or ``"none"`` (no base rows, the
            device anywhere).
        no_sweep: Joints without a sweep (identified from the poses: needs ``poses``).
        coupling: (joint J, factor K, source I) per coupled joint: the file's readings are
            the controller's, model angle of J = reading(J) + K * reading(I).
        stream: Record each sweep as a stream (``stream_profile``): dwells, ramps,
            overshoots, repeated points where the joint stands still.
        stream_profile: How a streamed sweep moves and is sampled.
        parked: Joints held at their ``lock`` reading for the whole campaign (a torso or a
            track axis): no sweep of them, and every pose has them at the lock.
        sigma: (min, max) of each measurement's σ per coordinate [m], or ``None``: each σ is
            drawn uniformly in the range, the point's noise has that σ (the shape of
            ``noise_kind``; ``noise`` is then not used), and the σ's are the file's ``sigma`` column.
    """

    points: int = 36
    arc: float | None = None
    lock: tuple[float, ...] | None = None
    base_points: int = 36
    base_radius: tuple[float, float] = (0.25, 0.6)
    poses: int = 0
    noise: float = 1e-5
    noise_kind: str = "uniform"
    fixture: tuple[float, float, float] = tuple(DEFAULT_FIXTURE)
    targets: int = 1
    points_only: tuple[int, ...] = ()
    base: str = "plane"
    no_sweep: tuple[int, ...] = ()
    coupling: tuple[tuple[int, float, int], ...] = ()
    stream: bool = False
    stream_profile: StreamProfile = field(default_factory=StreamProfile)
    parked: tuple[int, ...] = ()
    sigma: tuple[float, float] | None = None

    def lock_configuration(self, robot: Robot) -> np.ndarray:
        lock = np.zeros(robot.n_joints) if self.lock is None else np.asarray(self.lock, dtype=float)
        return np.clip(lock, robot.lower, robot.upper)

    def check(self, joint_names: tuple[str, ...]) -> None:
        """Raise ``ValueError`` naming the first inconsistency of this plan for the chain ``joint_names``."""
        n_joints = len(joint_names)
        if self.base not in BASE_FRAMES:
            raise ValueError(f"base must be one of {BASE_FRAMES}, got {self.base!r}")
        if self.targets < 1:
            raise ValueError(f"targets must be >= 1, got {self.targets}")
        for what, joints in (("points_only", self.points_only), ("no_sweep", self.no_sweep),
                             ("parked", self.parked),
                             ("coupling", [j for c in self.coupling for j in (c[0], c[2])])):
            bad = [j for j in joints if not 0 <= j < n_joints]
            if bad:
                raise ValueError(f"{what}: joint index {bad[0]} outside the chain (0..{n_joints - 1})")
        if set(self.points_only) & set(self.no_sweep):
            raise ValueError("a joint cannot be both points_only and no_sweep")
        if set(self.points_only) & set(self.parked):
            raise ValueError("a parked joint has no sweep: it cannot be points_only")
        if self.sigma is not None and not (len(self.sigma) == 2 and 0 < self.sigma[0] <= self.sigma[1] < np.inf):
            raise ValueError(f"sigma must be (min, max) with 0 < min <= max, finite [m], got {self.sigma!r}")
        if self.no_sweep and self.poses == 0:
            raise ValueError("joints without a sweep are identified from poses: set poses > 0")
        coupled = [c[0] for c in self.coupling]
        if len(set(coupled)) < len(coupled):
            raise ValueError("coupling: one coupling per joint")
        for joint, _, source in self.coupling:
            if joint == source or source in coupled:
                raise ValueError("coupling: a joint coupled to itself or a chain of couplings")
            if source in self.points_only:
                raise ValueError(f"coupling: {joint_names[source]} is points-only, but its readings are "
                                 f"needed to convert {joint_names[joint]}'s")


@dataclass(frozen=True, eq=False)
class SimulatedCampaign:
    """A simulated measurement campaign and the truth behind it.

    Attributes:
        measurements: The measured rows (device frame).
        device_in_root: (4, 4) placement of the device in the truth root frame
            (the identity for ``base="device"``).
        points_in_last: (T, 3) each target's point in the last chain joint frame [m].
        target_names: (T,) the targets' names (``("",)`` for one unnamed target).
        plan: The plan measured.
    """

    measurements: Measurements
    device_in_root: np.ndarray
    points_in_last: np.ndarray
    target_names: tuple[str, ...] = ("",)
    plan: CampaignPlan = field(default_factory=CampaignPlan)

    @property
    def point_in_last(self) -> np.ndarray:
        """(3,) the first target's point in the last chain joint frame [m]."""
        return self.points_in_last[0]


def _sweep_configurations(robot: Robot, plan: CampaignPlan, lock: np.ndarray) -> tuple[list, list, list]:
    """Per swept joint: readings (K, n), kind (K,) and whether each equals the one before."""
    blocks_q, blocks_kind, blocks_repeat = [], [], []
    for j in range(robot.n_joints):
        if j in plan.no_sweep or j in plan.parked:
            continue
        angles = sweep_angles(robot.lower[j], robot.upper[j], plan.points, plan.arc, lock[j])
        if plan.stream:
            margin = plan.stream_profile.overshoot
            ends = np.clip(angles[[0, -1]], robot.lower[j] + margin, robot.upper[j] - margin)
            angles = stream_readings(ends[0], ends[1], plan.points, plan.stream_profile)
        q = np.tile(lock, (len(angles), 1))
        q[:, j] = angles
        blocks_q.append(q)
        blocks_kind.append(np.full(len(angles), j))
        blocks_repeat.append(np.concatenate([[False], angles[1:] == angles[:-1]]))
    return blocks_q, blocks_kind, blocks_repeat


def base_plane_points(plan: CampaignPlan, rng: np.random.Generator) -> np.ndarray:
    """(B, 3) the plan's base points in the root frame [m]: on z = 0, at random angles and at
    distances in ``plan.base_radius`` from the root."""
    radius = rng.uniform(*plan.base_radius, plan.base_points)
    angle = rng.uniform(-np.pi, np.pi, plan.base_points)
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(plan.base_points)])


def simulate(
    robot: Robot, plan: CampaignPlan = CampaignPlan(), seed: int | None = 0,
    device_in_root: np.ndarray | None = None, joint_errors: JointErrors | None = None,
) -> SimulatedCampaign:
    """Measure ``robot`` (the real one) as ``plan`` says.

    Rows: base points first, then one sweep per chain joint (less
    ``plan.no_sweep``), then poses; with several targets, every target at
    each configuration, in turn. ``device_in_root``: (4, 4) placement of the
    device in the root frame; default: random (``random_device_in_root``),
    the identity for ``plan.base == "device"``. Samples of a stream where the
    joint stands still repeat one measurement (the same noise).

    The random draws (poses, base points, device, noise) come in the same
    order whatever the plan, so the default plan's output is unchanged. ``joint_errors``: the
    real arm's joints turn by their model angles ``q + Δ(q)`` (``robot.joint_errors``), the file
    holding the readings ``q``.

    Raises:
        ValueError: The plan does not fit the robot (``CampaignPlan.check``), a device pose
            other than the identity with ``base="device"``, or a target on the last joint's axis
            (``targets_in_last``).
    """
    plan.check(robot.joint_names)
    if plan.base == "device":
        if device_in_root is not None and not np.allclose(device_in_root, np.eye(4), rtol=0, atol=0):
            raise ValueError('base="device": the device frame is the root frame (device_in_root = identity)')
        device_in_root = np.eye(4)
    rng = np.random.default_rng(seed)
    q, kind, repeat = _configurations(robot, plan, rng)
    points_in_last = targets_in_last(robot, plan)
    t_count = plan.targets
    # Every target at each configuration, in turn: rows are (configuration, target).
    # A repeated configuration repeats the measurement of its run's first one, target by target.
    first = np.maximum.accumulate(np.where(repeat, 0, np.arange(len(q))))
    source = (first[:, None] * t_count + np.arange(t_count)).ravel()
    q = np.repeat(q, t_count, axis=0)
    kind = np.repeat(kind, t_count)
    target = np.tile(np.arange(t_count), len(q) // t_count)
    chain = robot.chain()
    root_points = np.empty((len(q), 3))
    angles = q if joint_errors is None else joint_errors.model_angles(q)
    for t in range(t_count):
        root_points[target == t] = chain.points(angles[target == t], points_in_last[t])

    base = base_plane_points(plan, rng)
    if plan.base != "plane":
        base = base[:0]
    if device_in_root is None:
        device_in_root = random_device_in_root(rng)
    # One noise draw per distinct measurement: a standing joint's samples repeat it.
    source = np.concatenate([np.arange(len(base)), len(base) + source])
    device, sigma = _seen_from(device_in_root, np.vstack([base, root_points]), source, plan, rng)
    meas = _measurements(robot, plan, seed, q, kind, target, len(base), device, sigma)
    names = meas.targets
    return SimulatedCampaign(meas, device_in_root, points_in_last, names or ("",), plan)


def targets_in_last(robot: Robot, plan: CampaignPlan) -> np.ndarray:
    """(T, 3) each target's point in the last joint frame [m]: ``plan.fixture`` in the tip frame and
    the targets' offsets about it.

    Raises:
        ValueError: a target within 1 µm of the last joint's axis (no measurement could see that
            joint turn).
    """
    tip = robot.tip_placement()
    fixture = np.asarray(plan.fixture, dtype=float)
    points = np.array([tip.act(fixture + offset) for offset in target_offsets(plan.targets)])
    axis = robot.chain().axes[-1]
    off = np.linalg.norm(points - np.outer(points @ axis, axis), axis=1)
    if np.any(off < 1e-6):
        raise ValueError(f"the measured point ({', '.join(f'{v * 1e3:g}' for v in points[np.argmin(off)])} mm in "
                         f"the last joint's frame) lies on the last joint's axis: no measurement can see "
                         f"{robot.joint_names[-1]} turn; move it off the axis")
    return points


def _configurations(robot: Robot, plan: CampaignPlan, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """(readings (K, n) [rad], kind (K,), repeats the one before (K,)) of every configuration
    of ``plan``: the sweeps, then the poses (drawn from ``rng``)."""
    blocks_q, blocks_kind, blocks_repeat = _sweep_configurations(robot, plan, plan.lock_configuration(robot))
    if plan.poses:
        poses = random_configurations(robot, plan.poses, rng)
        parked = list(plan.parked)
        poses[:, parked] = plan.lock_configuration(robot)[parked]
        blocks_q.append(poses)
        blocks_kind.append(np.full(plan.poses, POSE))
        blocks_repeat.append(np.zeros(plan.poses, dtype=bool))
    return np.vstack(blocks_q), np.concatenate(blocks_kind), np.concatenate(blocks_repeat)


def _seen_from(device_in_root: np.ndarray, root_points: np.ndarray, source: np.ndarray, plan: CampaignPlan,
               rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray | None]:
    """((N, 3) ``root_points`` in the device frame with the device noise [m], (N,) each point's σ
    [m] or ``None``); row i repeats the noise (and σ) of row ``source[i]`` (a standing joint's
    samples are one measurement). With ``plan.sigma``, each measurement's σ is drawn first."""
    device = (root_points - device_in_root[:3, 3]) @ device_in_root[:3, :3]
    fresh = source == np.arange(len(source))
    count, index = int(fresh.sum()), (np.cumsum(fresh) - 1)[source]
    if plan.sigma is None:
        noise = sample_noise(rng, (count, 3), plan.noise, plan.noise_kind)
        return device + noise[index], None
    sigma = rng.uniform(*plan.sigma, count)
    unit = sample_noise(rng, (count, 3), np.sqrt(3.0) if plan.noise_kind == "uniform" else 1.0, plan.noise_kind)
    return device + (unit * sigma[:, None])[index], sigma[index]


def _measurements(robot: Robot, plan: CampaignPlan, seed: int | None, q: np.ndarray, kind: np.ndarray,
                  target: np.ndarray, n_base: int, device: np.ndarray, sigma: np.ndarray | None = None,
                  ) -> Measurements:
    """The rows: ``n_base`` base rows first, then one per (configuration, target) at model angles ``q``;
    ``sigma``: (N,) each row's stated σ [m], or ``None``."""
    n, t_count = robot.n_joints, plan.targets
    q_all = np.vstack([np.full((n_base, n), np.nan), q])
    kind_all = np.concatenate([np.full(n_base, BASE), kind])
    for j in plan.points_only:
        q_all[kind_all == j, j] = np.nan
    names = tuple(f"smr{t + 1}" for t in range(t_count)) if t_count > 1 else ()
    size = f"{plan.noise * 1e3:g} mm" if plan.sigma is None else "of each point's sigma"
    comments = [
        f"robot: {robot.name}",
        f"simulated: noise {plan.noise_kind} {size}, {plan.points} points a sweep, seed {seed}",
    ]
    variant = _variant_text(plan, robot.joint_names)
    if variant:
        comments.append(f"simulated campaign: {variant}")
    meas = Measurements(
        joint_names=robot.joint_names,
        kind=kind_all,
        q=q_all,
        points=device,
        source_lines=np.zeros(len(kind_all), dtype=int),
        comments=tuple(comments),
        target=np.concatenate([np.full(n_base, -1), target]),
        targets=names,
        couplings=tuple(Coupling(int(j), float(k), int(i)) for j, k, i in plan.coupling),
        base_frame=plan.base,
        sigma=sigma,
    )
    return dataclasses.replace(meas, version=2) if meas.needs_version_2() else meas


def _variant_text(plan: CampaignPlan, names: tuple[str, ...]) -> str:
    """What sets ``plan`` apart from a plain campaign, in words ('' for none)."""
    parts = []
    if plan.targets > 1:
        parts.append(f"{plan.targets} targets")
    if plan.points_only:
        parts.append("points only: " + " ".join(names[j] for j in plan.points_only))
    if plan.base != "plane":
        parts.append(f"base {plan.base}")
    if plan.no_sweep:
        parts.append("no sweep: " + " ".join(names[j] for j in plan.no_sweep))
    if plan.parked:
        parts.append("parked: " + " ".join(names[j] for j in plan.parked))
    if plan.sigma is not None:
        parts.append(f"sigma per point {plan.sigma[0] * 1e3:g}-{plan.sigma[1] * 1e3:g} mm")
    for j, k, i in plan.coupling:
        parts.append(f"coupling {names[j]} += {k:g} * {names[i]}")
    if plan.stream:
        p = plan.stream_profile
        parts.append(f"stream {p.rate:g} Hz, dwell {p.dwell:g} s, overshoot {np.rad2deg(p.overshoot):g} deg")
    return "; ".join(parts)
