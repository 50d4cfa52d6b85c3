"""From plan to robot: a safe, ordered list of configurations to drive, and its JOINTS.csv.

``plan_campaign`` takes a :class:`~pincal.simulation.CampaignPlan` (one sweep per
chain joint about a lock configuration, optional random poses) and makes it
drivable:

1. every reading is brought inside the joint limits less a margin (readings
   moved there are *shifted*);
2. every configuration and the joint-space move to it must be free of
   self-collision and above the floor (``pincal.collision``). A sweep is
   walked outwards from the lock reading in both directions, the moves
   checked at ``step`` spacing; the first blocked reading ends that side,
   and the readings beyond it are *dropped*. So every kept sweep point is
   reachable from the lock configuration by moving its own joint alone;
3. poses are chosen for observability among random free configurations
   inside the margin (``poses.select_poses``: greedy D-optimal, the sweeps'
   information as the prior), each one's straight move from the lock
   configuration free;
4. the order: sweeps one after the other, each next sweep (and its
   direction, reversed when that is nearer) the one starting nearest where
   the robot is; then the poses, nearest first. A move between consecutive
   rows that is not free is *blocked*: it is to be driven through the lock
   configuration, which is free of both ends by construction (the URScript
   program does so).

Base-plane points are measured with the device on the base plane, not by the
robot: the campaign holds no rows for them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DegenerateSweepError
from ..measurements import POSE
from ..robot.joint_errors import JointErrorBasis
from ..robot.model import Robot
from ..simulation import CampaignPlan, sweep_angles
from ..util.arrays import distinct
from ..util.numbers import format_number
from ..util.output import atomic_file
from .collision import CollisionChecker, UnsafeConfigurationError
from .poses import PoseSelection, free_candidates, select_poses

__all__ = [
    "ANGLE_UNITS",
    "Campaign",
    "DroppedConfiguration",
    "ShiftedConfiguration",
    "plan_campaign",
    "write_joints",
]

#: Units ``write_joints`` writes the readings in.
ANGLE_UNITS = ("rad", "deg")
#: Fewest points a sweep keeps (a circle needs three).
MIN_SWEEP_POINTS = 3
#: Random free configurations the poses are chosen among.
POSE_CANDIDATES = 500


@dataclass(frozen=True, eq=False)
class DroppedConfiguration:
    """A planned configuration left out of the campaign.

    Attributes:
        label: ``sweep`` column text: the swept joint's name, or ``pose``.
        q: (n,) its readings [rad].
        reason: Why, in words.
    """

    label: str
    q: np.ndarray
    reason: str


@dataclass(frozen=True, eq=False)
class ShiftedConfiguration:
    """A planned configuration moved inside the joint limits less the margin.

    Attributes:
        label: ``sweep`` column text (joint name, or ``lock`` for the lock configuration).
        planned: (n,) readings as planned [rad].
        used: (n,) readings in the campaign [rad].
    """

    label: str
    planned: np.ndarray
    used: np.ndarray


@dataclass(frozen=True, eq=False)
class Campaign:
    """The configurations to drive, in execution order.

    Attributes:
        robot: Robot name.
        joint_names: (n,) chain joint names.
        q: (N, n) commanded readings [rad], in execution order.
        kind: (N,) row kind: chain joint index of a sweep row, ``POSE`` for a pose row.
        lock: (n,) the lock configuration [rad] (free; every row is reachable from it).
        plan: The plan the campaign came from.
        margin: Distance kept from every joint limit [rad].
        floor: Floor height in the root frame [m].
        step: Spacing of the configurations checked along a move [rad].
        dropped: Planned configurations left out, and why.
        shifted: Planned configurations moved inside the margin.
        blocked: Row indices ``i`` whose move from row ``i - 1`` (from the lock for ``i = 0``)
            is not free as a straight joint-space move: drive it through the lock configuration.
        poses: How the pose rows were chosen among their candidates, or ``None`` without poses.
    """

    robot: str
    joint_names: tuple[str, ...]
    q: np.ndarray
    kind: np.ndarray
    lock: np.ndarray
    plan: CampaignPlan
    margin: float
    floor: float
    step: float
    dropped: tuple[DroppedConfiguration, ...]
    shifted: tuple[ShiftedConfiguration, ...]
    blocked: tuple[int, ...]
    poses: PoseSelection | None = None

    def __len__(self) -> int:
        return len(self.kind)

    def label(self, i: int) -> str:
        """``sweep`` column text of row ``i``."""
        k = int(self.kind[i])
        return "pose" if k == POSE else self.joint_names[k]

    @property
    def steps(self) -> np.ndarray:
        """(N,) largest joint move [rad] to each row from the previous one (the lock for row 0)."""
        prev = np.vstack([self.lock, self.q[:-1]])
        return np.max(np.abs(self.q - prev), axis=1)

    def summary(self) -> str:
        """A printable account: rows per sweep, what was dropped or shifted, blocked moves (degrees)."""
        deg = np.rad2deg
        n_pose = int(np.sum(self.kind == POSE))
        lines = [
            f"campaign: {len(self)} robot rows ({len(self) - n_pose} sweep, {n_pose} pose) in execution order; "
            f"limits less {deg(self.margin):.3g} deg, floor at z = {self.floor:.4g} m, moves checked every "
            f"{deg(self.step):.3g} deg",
            f"the {self.plan.base_points} base-plane points are measured by the device on the base plane, "
            "not by the robot: no rows for them (for `pincal join`, add a `base` row with empty joint cells "
            "per base point)",
            ("lock configuration: (" if (self.kind >= 0).any() else "start configuration (no sweep): (")
            + ", ".join(f"{v:.4g}" for v in deg(self.lock)) + ") deg",
        ]
        for j, name in enumerate(self.joint_names):
            rows = np.flatnonzero(self.kind == j)
            if len(rows):
                span = self.q[rows, j]
                planned = len(rows) + sum(d.label == name for d in self.dropped)
                hint = "; another --lock may keep more" if len(rows) < planned / 2 else ""
                lines.append(f"  sweep {name}: {len(rows)} of {planned} planned points, "
                             f"{deg(span[0]):.4g} -> {deg(span[-1]):.4g} deg{hint}")
        if self.poses is not None and len(self.poses):
            how = "greedy D-optimal" if self.poses.criterion == "d-optimal" else "in the order drawn"
            start = "lock" if (self.kind >= 0).any() else "start"
            lines.append(f"  poses: {len(self.poses)} chosen for observability ({how}) among "
                         f"{len(self.poses.candidates)} random free configurations"
                         + (f"; {len(self.poses.refused)} passed over, their move from the {start} configuration "
                            "blocked" if self.poses.refused else ""))
        lines.append(f"largest joint move between consecutive rows: {deg(self.steps.max()):.4g} deg")
        beyond = 0
        for k, d in enumerate(self.dropped):
            if d.reason.startswith("beyond"):
                beyond += 1
            else:
                lines.append(f"dropped {d.label} at ({', '.join(f'{v:.4g}' for v in deg(d.q))}) deg: {d.reason}")
            last = k + 1 == len(self.dropped) or not self.dropped[k + 1].reason.startswith("beyond")
            if beyond and last:
                lines.append(f"  and {beyond} planned reading{'s' * (beyond > 1)} beyond it")
                beyond = 0
        for s in self.shifted:
            moved = np.flatnonzero(s.planned != s.used)
            what = ", ".join(f"{self.joint_names[k]} {deg(s.planned[k]):.4g} -> {deg(s.used[k]):.4g}" for k in moved)
            lines.append(f"shifted {s.label}: {what} deg (inside the margin)")
        for i in self.blocked:
            lines.append(f"row {i + 1} ({self.label(i)}): the straight move to it is not free; drive it through "
                         "the lock configuration")
        return "\n".join(lines)


def _sweep_side(checker, base_q, j, readings, label, step, dropped):
    """Readings (ordered outwards from the lock) reachable one after the other; the rest dropped."""
    kept, current = [], base_q
    for k, r in enumerate(readings):
        q = base_q.copy()
        q[j] = r
        if checker.path_free(current, q, step):
            kept.append(r)
            current = q
            continue
        contacts = checker.collisions(q)
        reason = ("in contact: " + "; ".join(f"{a} touches {b}" for a, b in contacts) if contacts
                  else "the move there from the previous reading is blocked")
        for rest in readings[k:]:
            qr = base_q.copy()
            qr[j] = rest
            dropped.append(DroppedConfiguration(label, qr, reason if rest == r else f"beyond {np.rad2deg(r):.4g} deg, "
                                                f"where the sweep is blocked"))
        break
    return kept


def _order(lock, sweeps, poses):
    """Blocks in execution order: greedy nearest start (max-abs joint distance), sweeps reversible."""
    def dist(a, b):
        return float(np.max(np.abs(a - b)))

    current, ordered, remaining = lock, [], list(sweeps)
    while remaining:
        _, i, rev = min(
            (dist(current, blk[0][-1 if rev else 0]), i, rev)
            for i, blk in enumerate(remaining) for rev in (False, True)
        )
        q, kind = remaining.pop(i)
        if rev:
            q = q[::-1]
        ordered.append((q, kind))
        current = q[-1]
    left = list(range(len(poses)))
    while left:
        i = min(left, key=lambda k: dist(current, poses[k]))
        left.remove(i)
        ordered.append((poses[i][None], np.array([POSE])))
        current = poses[i]
    return ordered


def _free_lock(robot: Robot, checker: CollisionChecker, planned: np.ndarray, limits, margin: float,
               shifted: list) -> np.ndarray:
    """(n,) the planned lock inside the ``limits`` (lower, upper) less the margin, a shift recorded."""
    lower, upper = limits
    if np.any(lower >= upper):
        j = int(np.argmax(lower >= upper))
        raise ValueError(f"a margin of {np.rad2deg(margin):.3g} deg leaves joint {robot.joint_names[j]!r} no range")
    lock = np.clip(planned, lower, upper)
    if np.any(lock != planned):
        shifted.append(ShiftedConfiguration("lock", planned, lock))
    contacts = checker.collisions(lock)
    if contacts:
        raise UnsafeConfigurationError("the lock configuration", lock, contacts)
    return lock


def plan_campaign(
    robot: Robot,
    plan: CampaignPlan,
    checker: CollisionChecker,
    margin: float = np.deg2rad(2.0),
    step: float = np.deg2rad(3.0),
    seed: int | None = 0,
    candidates: int = POSE_CANDIDATES,
    criterion: str = "d-optimal",
    errors: JointErrorBasis | None = None,
) -> Campaign:
    """The safe, ordered campaign of ``plan`` (see the module docstring).

    Args:
        robot: The nominal robot.
        plan: Sweeps (points, arc, lock; none for ``plan.no_sweep``) and ``plan.poses`` poses.
        checker: Collision queries of ``robot`` (floor and fixture ball included).
        margin: Distance kept from every joint limit [rad].
        step: Spacing of the configurations checked along every move [rad].
        seed: Seed of the pose candidates.
        candidates: Random free configurations the poses are chosen among.
        criterion: How (``poses.CRITERIA``): greedy D-optimal, or the candidates in the order drawn.
        errors: The joint error model the poses are chosen for (its coefficients among the
            information's parameters), or ``None``: rigid joints.

    Raises:
        UnsafeConfigurationError: the lock configuration is not free.
        DegenerateSweepError: collisions leave a sweep fewer than three points.
        ValueError: the margin leaves no range to a joint.
    """
    lower, upper = robot.lower + margin, robot.upper - margin
    dropped: list[DroppedConfiguration] = []
    shifted: list[ShiftedConfiguration] = []
    planned_lock = plan.lock_configuration(robot)
    lock = _free_lock(robot, checker, planned_lock, (lower, upper), margin, shifted)

    sweeps = [_free_sweep(robot, plan, checker, planned_lock, lock, j, (lower, upper), step, shifted, dropped)
              for j in range(robot.n_joints) if j not in plan.no_sweep]
    chosen = _choose_poses(robot, plan, checker, sweeps, lock, (margin, step), np.random.default_rng(seed),
                           (candidates, criterion), dropped, errors) if plan.poses else None
    poses = chosen.q if chosen is not None else np.zeros((0, robot.n_joints))
    blocks = _order(lock, sweeps, list(poses))
    q = np.vstack([b[0] for b in blocks])
    kind = np.concatenate([b[1] for b in blocks])
    # Moves within a sweep were checked as it was built (through the lock reading);
    # the moves between blocks are checked here.
    starts = np.cumsum([0] + [len(b[0]) for b in blocks[:-1]])
    prev = np.vstack([lock, q[:-1]])
    blocked = tuple(int(i) for i in starts if not checker.path_free(prev[i], q[i], step))
    return Campaign(
        robot=robot.name, joint_names=tuple(robot.joint_names), q=q, kind=kind, lock=lock,
        plan=dataclasses.replace(plan, poses=len(poses)), margin=float(margin), floor=checker.floor,
        step=float(step), dropped=tuple(dropped), shifted=tuple(shifted), blocked=blocked, poses=chosen,
    )


def _choose_poses(robot: Robot, plan: CampaignPlan, checker: CollisionChecker, sweeps: list, lock: np.ndarray,
                  spacing: tuple[float, float], rng: np.random.Generator, how: tuple[int, str],
                  dropped: list[DroppedConfiguration], errors: JointErrorBasis | None = None) -> PoseSelection:
    """``plan.poses`` poses chosen (``select_poses``) among ``how = (candidates, criterion)``'s count of
    random free configurations, the sweeps' rows the prior, each pose's straight move from ``lock`` free;
    spacing: (margin, step) [rad]. Too few found: said in ``dropped``."""
    (margin, step), (candidates, criterion) = spacing, how
    pool = free_candidates(robot, checker, max(candidates, plan.poses), rng, margin, lock)
    prior = np.vstack([q for q, _ in sweeps]) if sweeps else None
    point = robot.tip_placement().act(np.asarray(plan.fixture, dtype=float))[None]
    chosen = select_poses(robot, pool, plan.poses, point, prior=prior, criterion=criterion,
                          eligible=lambda q: checker.path_free(lock, q, step), errors=errors)
    if len(chosen) < plan.poses:
        dropped.append(DroppedConfiguration("pose", lock, f"only {len(chosen)} of {plan.poses} poses found free and "
                                            f"reachable among {len(pool)} free candidates"))
    return chosen


def _free_sweep(robot: Robot, plan: CampaignPlan, checker: CollisionChecker, planned_lock: np.ndarray,
                lock: np.ndarray, j: int, limits: tuple[np.ndarray, np.ndarray], step: float,
                shifted: list[ShiftedConfiguration], dropped: list[DroppedConfiguration]) -> tuple[np.ndarray, ...]:
    """Joint ``j``'s sweep about ``lock``, inside ``limits`` (the limits less the margin), each side
    walked out from the lock reading while free: (readings (K, n) [rad], kind (K,)); the readings
    moved inside the limits and the ones dropped are added to ``shifted`` and ``dropped``."""
    name = robot.joint_names[j]
    lower, upper = limits
    planned = sweep_angles(robot.lower[j], robot.upper[j], plan.points, plan.arc, planned_lock[j])
    readings = np.clip(planned, lower[j], upper[j])
    for p, r in zip(planned, readings):
        if p != r:
            a, b = lock.copy(), lock.copy()
            a[j], b[j] = p, r
            shifted.append(ShiftedConfiguration(name, a, b))
    readings = distinct(readings)  # ascending; readings shifted onto one another count once
    up = _sweep_side(checker, lock, j, readings[readings >= lock[j]], name, step, dropped)
    down = _sweep_side(checker, lock, j, readings[readings < lock[j]][::-1], name, step, dropped)
    values = np.array(down[::-1] + up)
    if len(values) < MIN_SWEEP_POINTS:
        raise DegenerateSweepError(
            name, len(values), float(np.rad2deg(np.ptp(values))) if len(values) else 0.0,
            "collisions and the floor leave fewer than 3 points about this lock configuration; "
            "choose another --lock",
        )
    q = np.tile(lock, (len(values), 1))
    q[:, j] = values
    return q, np.full(len(values), j)


def write_joints(path: str | Path, campaign: Campaign, angle_unit: str = "rad") -> None:
    """Write the campaign as a JOINTS.csv (the layout ``pincal join`` reads), atomically.

    Header ``sweep,<chain joint names>``, one row per robot point in execution
    order, readings in ``angle_unit`` as ``util.numbers.format_number`` writes
    them (the shortest text that round-trips; a value a few ulps off a round
    one as that value: ``-10``, not ``-9.99999999999999``).
    No comment lines, no base rows.

    Raises:
        ValueError: unknown ``angle_unit``.
    """
    if angle_unit not in ANGLE_UNITS:
        raise ValueError(f"unknown angle unit {angle_unit!r}; use one of {ANGLE_UNITS}")
    values = np.rad2deg(campaign.q) if angle_unit == "deg" else campaign.q
    lines = [",".join(["sweep", *campaign.joint_names])]
    for i, row in enumerate(values.tolist()):
        lines.append(",".join([campaign.label(i), *(format_number(v) for v in row)]))
    with atomic_file(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write("\n".join(lines) + "\n")
