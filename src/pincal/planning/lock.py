"""The lock configuration of a campaign when the user names none: zero readings, or the first free ready pose.

Zero readings are the natural lock (every joint at its zero), but on many
arms they are not a pose the robot can stand in: the UR arms at zero lie
stretched out level with their base, the wrist and the fixture on the floor.
When zero readings are not free, the lock is the first candidate of a fixed
list about which the campaign plans (free, every sweep keeping at least three
points; :func:`plan_default_campaign`):

1. zero readings (clipped into the limits less the margin);
2. zero readings with one joint turned: joint 2 to +30°, −30°, +60°, −60°,
   +90°, −90°, then joint 3 the same, and so on to the last joint (each value
   clipped into the limits less the margin; joint 1, turning about the
   vertical, lifts nothing).

The rule is deterministic (no seed) and the pose it picks is easy to read and
to drive (UR5: shoulder lift −30°). An explicit lock (``--lock``) is never
replaced: if it is not free, that stays an error naming what collides.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import DegenerateSweepError, PincalError
from ..robot.model import Robot
from ..simulation import CampaignPlan
from .campaign import Campaign, plan_campaign
from .collision import CollisionChecker

__all__ = ["READY_TURNS_DEG", "LockChoice", "NoFreeLockError", "lock_candidates", "plan_default_campaign"]

#: The turns [deg] tried on each joint from zero readings, in order.
READY_TURNS_DEG = (30.0, -30.0, 60.0, -60.0, 90.0, -90.0)


class NoFreeLockError(PincalError):
    """No candidate of the default rule is a lock the campaign can be planned about.

    Attributes:
        tried: How many candidates were tried.
        zero_contacts: ((geometry, geometry), ...) in contact at zero readings.
    """

    def __init__(self, tried: int, zero_contacts: tuple[tuple[str, str], ...]):
        self.tried = tried
        self.zero_contacts = tuple(zero_contacts)
        touching = "; ".join(f"{a} touches {b}" for a, b in self.zero_contacts) or "sweeps blocked"
        super().__init__(f"the default lock: zero readings are not free ({touching}) and none of the {tried} ready "
                         "poses of the default rule (one joint turned from zero) is; give one with --lock DEG,...")


@dataclass(frozen=True)
class LockChoice:
    """The lock the default rule picked.

    Attributes:
        lock: (n,) its readings [rad].
        joint_names: (n,) chain joint names.
        zero_contacts: The pairs in contact at zero readings (empty: zero was free).
        rank: Its place in the list of candidates (0: zero readings).
    """

    lock: tuple[float, ...]
    joint_names: tuple[str, ...]
    zero_contacts: tuple[tuple[str, str], ...]
    rank: int

    def note(self) -> str:
        """One printable line: which lock, and why (degrees)."""
        deg = ", ".join(f"{v:.4g}" for v in np.rad2deg(self.lock))
        if self.rank == 0:
            return f"lock: zero readings ({deg}) deg, the default"
        why = (f"zero readings are not free ({'; '.join(f'{a} touches {b}' for a, b in self.zero_contacts)})"
               if self.zero_contacts else "about zero readings a sweep keeps fewer than 3 points")
        moved = [f"{n} {np.rad2deg(v):+.4g} deg" for n, v in zip(self.joint_names, self.lock) if v != 0.0]
        return (f"lock: {why}; planned about ({deg}) deg ({', '.join(moved)}), "
                f"candidate {self.rank} of the default rule (one joint turned from zero); --lock sets another")


def lock_candidates(robot: Robot, margin: float) -> np.ndarray:
    """(K, n) the default rule's candidates in order [rad] (see the module docstring), repeats dropped."""
    lower, upper = robot.lower + margin, robot.upper - margin
    zero = np.clip(np.zeros(robot.n_joints), lower, upper)
    out = [zero]
    for j in range(1, robot.n_joints):
        for turn in np.deg2rad(READY_TURNS_DEG):
            q = zero.copy()
            q[j] = np.clip(turn, lower[j], upper[j])
            if not any(np.array_equal(q, c) for c in out):
                out.append(q)
    return np.array(out)


def plan_default_campaign(
    robot: Robot,
    plan: CampaignPlan,
    checker: CollisionChecker,
    margin: float = np.deg2rad(2.0),
    step: float = np.deg2rad(3.0),
    seed: int | None = 0,
    **poses,
) -> tuple[Campaign, LockChoice]:
    """``plan_campaign`` about the first candidate lock it plans about (``plan.lock`` is ignored).

    Args:
        robot, plan, checker, margin, step, seed: As ``plan_campaign``'s.
        poses: ``plan_campaign``'s ``candidates``, ``criterion`` and ``errors``.

    Returns:
        The campaign, and the lock chosen with why.

    Raises:
        NoFreeLockError: no candidate is free with three points on every sweep.
        ValueError: the margin leaves no range to a joint (``plan_campaign``).
    """
    candidates = lock_candidates(robot, margin)
    zero_contacts = checker.collisions(candidates[0])
    for rank, lock in enumerate(candidates):
        if (rank == 0 and zero_contacts) or (rank > 0 and not checker.is_free(lock)):
            continue
        try:
            campaign = plan_campaign(robot, dataclasses.replace(plan, lock=tuple(lock)), checker, margin, step, seed,
                                     **poses)
        except DegenerateSweepError:
            continue
        return campaign, LockChoice(tuple(float(v) for v in lock), tuple(robot.joint_names), zero_contacts, rank)
    raise NoFreeLockError(len(candidates), zero_contacts)
