"""Synthetic calibration campaigns: a perturbed "real" robot and its measurements.

The real robot is a copy of the nominal Pinocchio model with every chain
joint placement moved by a small random SE(3). The measurements are the
forward kinematics of that copy, seen from a measuring device placed
anywhere, with uniform (as in the paper) or Gaussian noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..measurements import BASE, POSE, Measurements
from ..noise import sample_noise
from ..robots import Robot

__all__ = [
    "CampaignPlan",
    "Perturbation",
    "SimulatedCampaign",
    "perturb_robot",
    "random_configurations",
    "random_device_in_root",
    "simulate",
    "sweep_angles",
]

#: Default fixture point in the tip frame [m]: off the last axis, like a tracker nest.
DEFAULT_FIXTURE = np.array([0.05, 0.03, 0.08])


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


@dataclass(frozen=True)
class CampaignPlan:
    """What to measure: sweeps, base points, poses, and the device and fixture that measure them.

    Attributes:
        points: Points per sweep.
        arc: Arc of every sweep [rad]; ``None`` for the widest the limits allow.
        lock: (n,) readings [rad] the other joints are locked at; ``None``
            for zero (clipped into the limits).
        base_points: Points measured on the base plane.
        base_radius: (min, max) distance of base points from the root [m].
        poses: Extra points at random configurations (``pose`` rows).
        noise: Device noise per coordinate [m]: half-width (uniform) or σ (Gaussian).
        noise_kind: ``"uniform"`` (as in the paper) or ``"gaussian"``.
        fixture: (3,) measured point in the tip frame [m].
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

    def lock_configuration(self, robot: Robot) -> np.ndarray:
        lock = np.zeros(robot.n_joints) if self.lock is None else np.asarray(self.lock, dtype=float)
        return np.clip(lock, robot.lower, robot.upper)


@dataclass(frozen=True, eq=False)
class SimulatedCampaign:
    """A simulated measurement campaign and the truth behind it.

    Attributes:
        measurements: The measured rows (device frame).
        device_in_root: (4, 4) placement of the device in the truth root frame.
        point_in_last: (3,) measured point in the last chain joint frame [m].
        plan: The plan measured.
    """

    measurements: Measurements
    device_in_root: np.ndarray
    point_in_last: np.ndarray
    plan: CampaignPlan = field(default_factory=CampaignPlan)


def simulate(
    robot: Robot, plan: CampaignPlan = CampaignPlan(), seed: int | None = 0,
    device_in_root: np.ndarray | None = None,
) -> SimulatedCampaign:
    """Measure ``robot`` (the real one) as ``plan`` says.

    Rows: base points first, then one sweep per chain joint, then poses.
    ``device_in_root``: (4, 4) placement of the device in the root frame;
    default: random (``random_device_in_root``).
    """
    rng = np.random.default_rng(seed)
    n = robot.n_joints
    lock = plan.lock_configuration(robot)
    blocks_q, blocks_kind = [], []
    for j in range(n):
        angles = sweep_angles(robot.lower[j], robot.upper[j], plan.points, plan.arc, lock[j])
        q = np.tile(lock, (len(angles), 1))
        q[:, j] = angles
        blocks_q.append(q)
        blocks_kind.append(np.full(len(angles), j))
    if plan.poses:
        blocks_q.append(random_configurations(robot, plan.poses, rng))
        blocks_kind.append(np.full(plan.poses, POSE))
    q = np.vstack(blocks_q)
    kind = np.concatenate(blocks_kind)
    tip = robot.tip_placement()
    point_in_last = tip.act(np.asarray(plan.fixture, dtype=float))
    root_points = robot.chain().points(q, point_in_last)

    radius = rng.uniform(*plan.base_radius, plan.base_points)
    angle = rng.uniform(-np.pi, np.pi, plan.base_points)
    base = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(plan.base_points)])

    if device_in_root is None:
        device_in_root = random_device_in_root(rng)
    all_root = np.vstack([base, root_points])
    device = (all_root - device_in_root[:3, 3]) @ device_in_root[:3, :3]
    device = device + sample_noise(rng, device.shape, plan.noise, plan.noise_kind)
    q_all = np.vstack([np.full((plan.base_points, n), np.nan), q])
    kind_all = np.concatenate([np.full(plan.base_points, BASE), kind])
    meas = Measurements(
        joint_names=robot.joint_names,
        kind=kind_all,
        q=q_all,
        points=device,
        source_lines=np.zeros(len(kind_all), dtype=int),
        comments=(
            f"robot: {robot.name}",
            f"simulated: noise {plan.noise_kind} {plan.noise * 1e3:g} mm, "
            f"{plan.points} points a sweep, seed {seed}",
        ),
    )
    return SimulatedCampaign(meas, device_in_root, point_in_last, plan)
