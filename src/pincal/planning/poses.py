"""Poses chosen for observability: greedy D-optimal selection among random free configurations.

A pose row measures every target at one configuration; what it is worth is
the information it adds to the refinement's parameters, ``JᵀJ`` with ``J``
(3T × p) the Jacobian of its points with respect to the parameters of
``refinement.model.AxisModel`` (the zero-reading axes and the targets' points)
at the nominal robot: the same matrix ``plan`` predicts the accuracy from
(``plan.predict_campaign``), known before anyone measures.

The selection (``select_poses``) is greedy D-optimal: starting from the
information of the campaign's sweeps (the prior ``M``; none for a campaign of
poses alone), it adds, one at a time, the candidate that most increases
``log det M``: by the matrix determinant lemma, the one with the largest
``log det(I + J_k M⁻¹ J_kᵀ)``, a 3T × 3T determinant per candidate. The
parameters are those the sweeps and all the candidates together determine
(the base plane is the base rows' alone: pose rows do not see it); where the
prior leaves some undetermined (joints without a sweep, no sweep at all), a
ridge of a millionth of a candidate's mean information per parameter starts
the selection, negligible once the chosen poses determine them. Each prefix
of the greedy order is itself the greedy choice of that many poses, so one
run serves every count of the pose table.

Why the determinant and not the predicted RMS error itself (I-optimality):
``log det`` changes by a constant under any change of the parameters' units
or parameterisation (m or mm, axes or DH, which link frame carries which
offset), so the choice does not depend on the base frame convention, the
parameters held by conventions, or the configurations the error is evaluated
at; it spreads the information over every identifiable direction (Borm and
Menq's observability index, Sun and Hollerbach's D-optimal pose selection).
The predicted RMS error is what ``plan`` then reports for the poses chosen,
and ``benchmarks/poses.py`` measures what the selection buys in it against
random poses of the same count from the same candidates.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..refinement.model import AxisModel
from ..refinement.solver import unidentified
from ..robot.joint_errors import JointErrorBasis
from ..robot.model import Robot, nominal_axes
from .collision import CollisionChecker

__all__ = ["CRITERIA", "RIDGE", "PoseSelection", "free_candidates", "nominal_model", "select_poses"]

#: How poses are chosen among the candidates: greedy D-optimal, or in the order drawn.
CRITERIA = ("d-optimal", "random")
#: The ridge that starts a selection the prior leaves undetermined, per parameter, relative to a
#: candidate's mean information.
RIDGE = 1e-6


@dataclass(frozen=True, eq=False)
class PoseSelection:
    """Poses chosen among candidates, in the order chosen.

    Attributes:
        candidates: (K, n) the candidate configurations [rad].
        chosen: (N,) indices into ``candidates``, in the order chosen.
        gains: (N,) the increase of ``log det`` of the information each brought, in the order chosen.
        refused: Indices of candidates passed over because ``eligible`` said no (their move blocked).
        criterion: One of ``CRITERIA``.
    """

    candidates: np.ndarray
    chosen: np.ndarray
    gains: np.ndarray
    refused: tuple[int, ...]
    criterion: str

    @property
    def q(self) -> np.ndarray:
        """(N, n) the chosen configurations [rad], in the order chosen."""
        return self.candidates[self.chosen]

    def __len__(self) -> int:
        return len(self.chosen)


def nominal_model(robot: Robot, points_in_last: np.ndarray, errors: JointErrorBasis | None = None) -> AxisModel:
    """The nominal robot as the refinement's model, device frame = root frame: zero-reading axes,
    each target's point at zero readings from ``points_in_last`` (T, 3) [m, last joint frame], the
    root's x-y plane as base plane; with ``errors``, their coefficients (zero) among the parameters."""
    axes, frames = nominal_axes(robot)
    points = np.atleast_2d(np.asarray(points_in_last, dtype=float)) @ frames[-1][:3, :3].T + frames[-1][:3, 3]
    coef = None if errors is None else np.zeros(errors.size)
    return AxisModel(np.array([a.direction for a in axes]), np.array([a.point for a in axes]), points,
                     np.array([0.0, 0.0, 1.0]), np.zeros(3), errors, coef)


def _jacobians(model: AxisModel, q: np.ndarray) -> np.ndarray:
    """(K, 3T, p) the Jacobian of every target's point at each configuration of ``q`` (K, n)."""
    q = np.asarray(q, dtype=float).reshape(-1, model.n_joints)
    blocks = [model.point_jacobian(q, t)[1] for t in range(model.n_targets)]
    return np.concatenate(blocks, axis=1) if blocks else np.zeros((len(q), 0, model.n_params))


def free_candidates(robot: Robot, checker: CollisionChecker, count: int, rng: np.random.Generator, margin: float,
                    start: np.ndarray | None = None, max_draws: int = 20, step: float | None = None) -> np.ndarray:
    """(≤ count, n) random configurations inside the limits less ``margin`` [rad], free where they stand.

    With ``start`` (n,), each reading is taken a whole number of turns nearer it where the limits
    allow (the same pose, a shorter move); with ``step`` [rad] too, the straight move from ``start``
    must be free, checked at that spacing (else the moves are not checked: ``select_poses`` checks
    those of the poses it chooses, ``eligible``). At most ``max_draws * count`` draws are made.
    """
    lower, upper = robot.lower + margin, robot.upper - margin
    out = []
    for _ in range(count * max_draws):
        if len(out) == count:
            break
        q = rng.uniform(lower, upper)
        if start is not None:
            near = q + 2 * np.pi * np.round((start - q) / (2 * np.pi))
            q = np.where((near >= lower) & (near <= upper), near, q)
        if not checker.is_free(q):
            continue
        if start is not None and step is not None and not checker.path_free(start, q, step):
            continue
        out.append(q)
    return np.array(out).reshape(-1, robot.n_joints)


# Reads better whole: the greedy loop (scaled information, one determinant per candidate, the pick,
# its check, the update) in one place; split, the pieces would pass the scaled matrices back and forth.
def select_poses(
    robot: Robot,
    candidates: np.ndarray,
    count: int,
    points_in_last: np.ndarray,
    *,
    prior: np.ndarray | None = None,
    initial: Sequence[int] = (),
    eligible: Callable[[np.ndarray], bool] | None = None,
    criterion: str = "d-optimal",
    errors: JointErrorBasis | None = None,
) -> PoseSelection:
    """Choose ``count`` of ``candidates`` (K, n) [rad] for observability (see the module docstring).

    Args:
        robot: The nominal robot.
        candidates: (K, n) configurations to choose from [rad].
        count: Poses to choose (fewer come back if the candidates run out).
        points_in_last: (T, 3) the targets' points in the last joint frame [m].
        prior: (M, n) the configurations already measured (the sweeps' rows; every target at each), or None.
        initial: Candidate indices taken first, in this order (a selection continued).
        eligible: Whether a candidate's configuration may be taken (e.g. its move from the lock is
            free); asked only of the candidates the selection would choose, once each.
        criterion: ``"d-optimal"`` (greedy) or ``"random"`` (the candidates in their order).
        errors: The joint error model planned for (its coefficients among the parameters), or ``None``.

    Raises:
        ValueError: An unknown criterion, or an ``initial`` index out of range.
    """
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
    candidates = np.asarray(candidates, dtype=float).reshape(-1, robot.n_joints)
    k_count = len(candidates)
    if any(not 0 <= i < k_count for i in initial):
        raise ValueError(f"initial indices {list(initial)} outside the {k_count} candidates")
    model = nominal_model(robot, points_in_last, errors)
    jac = _jacobians(model, candidates)[:, :, : model.n_params - 3]  # the base plane: the base rows' alone
    prior_info = np.zeros((jac.shape[2],) * 2)
    if prior is not None and len(prior):
        jp = _jacobians(model, prior)[:, :, : model.n_params - 3]
        prior_info = np.einsum("kmp,kmq->pq", jp, jp)
    if not k_count:
        return PoseSelection(candidates, np.zeros(0, dtype=int), np.zeros(0), (), criterion)
    total = prior_info + np.einsum("kmp,kmq->pq", jac, jac)
    keep = np.ones(len(total), dtype=bool)
    keep[unidentified(total)[0]] = False
    scale = np.sqrt(np.diag(total)[keep] / k_count)
    js = jac[:, :, keep] / scale
    m = prior_info[np.ix_(keep, keep)] / np.outer(scale, scale) + RIDGE * np.eye(int(keep.sum()))
    available = np.ones(k_count, dtype=bool)
    chosen, gains, refused = [], [], []
    queue = list(initial)
    eye = np.eye(js.shape[1])
    while len(chosen) < count and available.any():
        if queue:
            best = int(queue.pop(0))
        elif criterion == "random":
            best = int(np.flatnonzero(available)[0])
        else:
            g = np.einsum("kmp,pq,knq->kmn", js, np.linalg.inv(m), js)
            score = np.linalg.slogdet(eye + g)[1]
            score[~available] = -np.inf
            best = int(np.argmax(score))
        available[best] = False
        if eligible is not None and best not in initial and not eligible(candidates[best]):
            refused.append(best)
            continue
        gain = float(np.linalg.slogdet(eye + js[best] @ np.linalg.solve(m, js[best].T))[1])
        gains.append(gain)
        m = m + js[best].T @ js[best]
        chosen.append(best)
    return PoseSelection(candidates, np.array(chosen, dtype=int), np.array(gains), tuple(refused), criterion)
