"""What added poses buy: the predicted accuracy of a campaign's sweeps with 0, 10, 30, 100 poses.

The poses counted are those the campaign chose (``poses.select_poses``), then
more chosen the same way among the same candidates, so each count's poses are
the greedy choice of that many; the poses beyond the campaign's own are
checked where they stand (free), not their moves: a pose a user adds needs
its move checked too (``pincal plan --poses N`` does it for the poses it writes).
"""

from __future__ import annotations

import numpy as np

from ..errors import DegenerateSweepError, IdentificationError
from ..measurements import POSE
from ..robot.joint_errors import JointErrorBasis
from ..robot.model import Robot
from .campaign import POSE_CANDIDATES, Campaign
from .collision import CollisionChecker
from .poses import free_candidates, select_poses

__all__ = ["pose_predictions", "pose_table"]


def pose_predictions(
    robot: Robot,
    campaign: Campaign,
    checker: CollisionChecker,
    noise: float,
    noise_kind: str = "uniform",
    counts: tuple[int, ...] = (0, 10, 30, 100),
    seed: int | None = 0,
    n_eval: int = 1000,
    candidates: int = POSE_CANDIDATES,
    errors: JointErrorBasis | None = None,
) -> tuple[tuple[int, float], ...]:
    """Predicted RMS position error [m] of the campaign's sweeps with each count of poses.

    The poses: the campaign's own in the order chosen, then more chosen by the same criterion
    among the same candidates (a campaign without poses: ``candidates`` random free ones, greedy
    D-optimal), up to the largest count (fewer if the candidates run out). ``errors``: the joint
    error model planned for (chosen and predicted with its coefficients), or ``None``.

    Returns:
        ((count, predicted RMS [m]; inf where the rows do not determine the robot), ...) in the
        order of ``counts``.
    """
    from .plan import predict_campaign

    sweeps = campaign.kind >= 0
    chosen = campaign.poses
    if chosen is None:
        rng = np.random.default_rng(None if seed is None else seed + 1)
        pool = free_candidates(robot, checker, max(candidates, max(counts)), rng, campaign.margin, campaign.lock)
        initial, criterion = (), "d-optimal"
    else:
        pool, initial, criterion = chosen.candidates, tuple(int(i) for i in chosen.chosen), chosen.criterion
    point = robot.tip_placement().act(np.asarray(campaign.plan.fixture, dtype=float))[None]
    prior = campaign.q[sweeps] if sweeps.any() else None
    order = select_poses(robot, pool, max(counts), point, prior=prior, initial=initial, criterion=criterion,
                         errors=errors).q
    out = []
    for c in counts:
        c = min(c, len(order))
        q = np.vstack([campaign.q[sweeps], order[:c]])
        kind = np.concatenate([campaign.kind[sweeps], np.full(c, POSE)])
        try:
            rms = predict_campaign(robot, q, kind, campaign.plan, noise, noise_kind, seed=seed,
                                   n_eval=n_eval, errors=errors).predicted_rms
        except (DegenerateSweepError, IdentificationError):
            rms = float("inf")
        out.append((c, rms))
    return tuple(out)


def pose_table(predictions: tuple[tuple[int, float], ...], target_rms: float | None = None) -> str:
    """Printable lines of :func:`pose_predictions` [mm], and the fewest poses for ``target_rms`` [m]."""
    lines = ["predicted RMS error with this many poses (chosen for observability), beside the sweeps if any:"]
    lines += [f"  {count:>4} poses: " + (f"{rms * 1e3:.4g} mm" if np.isfinite(rms) else "not determined")
              for count, rms in predictions]
    if target_rms is not None:
        enough = [count for count, rms in predictions if rms <= target_rms]
        if enough:
            lines.append(f"for a predicted RMS error of {target_rms * 1e3:g} mm: {min(enough)} poses "
                         f"(--poses {min(enough)})")
        else:
            lines.append(f"a predicted RMS error of {target_rms * 1e3:g} mm needs more than "
                         f"{predictions[-1][0]} poses, or a better device")
    return "\n".join(lines)
