"""Inverse kinematics by damped least squares on Pinocchio's Jacobians, from a seed, the branch kept.

One solver serves both sides: the calibrated model (the readings that put the real TCP on a
target) and the nominal controller (the readings it takes for a target, from the configuration
it starts from). Each step solves ``(J Jᵀ + μ I) y = e``, ``Δr = Jᵀ y`` (Levenberg–Marquardt:
μ shrinks after a step that lowers the error and grows after one that does not), ``e`` the
position error [m] and the rotation vector [rad] from the TCP's orientation to the target's,
in the root frame's axes. Near the solution μ vanishes and the step is Newton's, so the
residual falls to rounding (about 1e-15 m); a target counts as reached below ``TOLERANCE_M``
and ``TOLERANCE_RAD``.

No step moves a joint more than ``MAX_STEP`` and μ is never zero, so from a seed on the right
branch the solver stays on it; that it did is checked by the caller (``compensate``). Why not
pin-pink's differential IK: its strength is weighted tasks, limits as constraints and
redundancy at the velocity level; this is an exact solve of six equations near a known
solution, which twenty lines do to 1e-15 with nothing to tune.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .model import Arm

__all__ = ["MAX_STEP", "TOLERANCE_M", "TOLERANCE_RAD", "IKSolution", "singularity_distance", "solve_ik"]

#: A target is reached when the TCP is this close [m] ...
TOLERANCE_M = 1e-9
#: ... and turned this little from it [rad] (oriented targets).
TOLERANCE_RAD = 1e-9
#: Largest change of a reading in one step [rad].
MAX_STEP = np.deg2rad(20.0)
#: The solver stops below this error (m and rad): rounding, well under the tolerances.
_STOP = 1e-13


@dataclass(frozen=True)
class IKSolution:
    """The readings the solver reached and how close they put the TCP.

    Attributes:
        readings: (n,) [rad].
        residual_m: Distance from the TCP to the target [m].
        residual_rad: Rotation from the TCP's orientation to the target's [rad]; NaN for a
            position target.
        iterations: Steps taken.
    """

    readings: np.ndarray
    residual_m: float
    residual_rad: float
    iterations: int

    @property
    def reached(self) -> bool:
        """Whether the residual is within ``TOLERANCE_M`` (and ``TOLERANCE_RAD``)."""
        return self.residual_m <= TOLERANCE_M and not self.residual_rad > TOLERANCE_RAD


def _error(arm: Arm, readings: np.ndarray, target: np.ndarray, tcp_in_last: np.ndarray, oriented: bool):
    """(error (6,) or (3,), its Jacobian) at ``readings``: target minus TCP."""
    pose, jacobian = arm.tcp_jacobian(readings, tcp_in_last)
    position = target[:3, 3] - pose[:3, 3]
    if not oriented:
        return position, jacobian[:3]
    return np.concatenate([position, pin.log3(target[:3, :3] @ pose[:3, :3].T)]), jacobian


def _residuals(error: np.ndarray, oriented: bool) -> tuple[float, float]:
    return float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:])) if oriented else float("nan")


def solve_ik(arm: Arm, target: np.ndarray, tcp_in_last: np.ndarray, seed: np.ndarray, oriented: bool = True,
             max_iterations: int = 200) -> IKSolution:
    """The readings nearest ``seed`` that put the TCP on ``target``.

    Args:
        arm: The model and its joint map.
        target: (4, 4) the TCP's placement wanted, root frame [m]; only its translation
            without ``oriented``.
        tcp_in_last: (4, 4) the TCP in the last chain joint frame.
        seed: (n,) readings to start from [rad].
        oriented: Reach the orientation too (six equations), or the position alone (three:
            the readings change as little as the position needs, to first order).
        max_iterations: Steps at most.

    Returns the last readings even when the target is not reached (``IKSolution.reached``).
    """
    readings = np.array(seed, dtype=float)
    error, jacobian = _error(arm, readings, target, tcp_in_last, oriented)
    cost, mu, done = float(error @ error), 1e-6, 0
    while done < max_iterations and float(np.abs(error).max()) > _STOP and mu < 1e6:
        done += 1
        step = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + mu * np.eye(len(error)), error)
        step *= min(1.0, MAX_STEP / max(float(np.abs(step).max()), 1e-300))
        trial = readings + step
        trial_error, trial_jacobian = _error(arm, trial, target, tcp_in_last, oriented)
        trial_cost = float(trial_error @ trial_error)
        if trial_cost < cost:
            readings, error, jacobian, cost, mu = trial, trial_error, trial_jacobian, trial_cost, max(mu / 10, 1e-15)
        elif cost < (0.1 * TOLERANCE_M) ** 2:
            break  # at rounding: no step lowers the error any more
        else:
            mu *= 10
    residual_m, residual_rad = _residuals(error, oriented)
    return IKSolution(readings, residual_m, residual_rad, done)


def singularity_distance(arm: Arm, readings: np.ndarray, tcp_in_last: np.ndarray, oriented: bool = True,
                         step: float = 1e-6) -> float:
    """First-order distance [rad] in joint space from ``readings`` (n,) to the nearest singular
    configuration: ``σ / |∇σ|``, σ the smallest singular value of the TCP Jacobian (its position
    rows divided by the robot's reach, so that both kinds of row weigh alike; position rows
    alone without ``oriented``), its gradient by forward differences of ``step`` [rad].

    Near a wrist singularity it is about the wrist angle itself (σ ≈ c sin q5).
    """
    readings = np.asarray(readings, dtype=float)
    scale = np.r_[np.full(3, 1.0 / arm.robot.reach), np.ones(3)][: 6 if oriented else 3]

    def sigma(r: np.ndarray) -> float:
        jacobian = arm.tcp_jacobian(r, tcp_in_last)[1][: len(scale)] * scale[:, None]
        return float(np.linalg.svd(jacobian, compute_uv=False)[-1])

    s = sigma(readings)
    gradient = np.array([sigma(readings + step * e) - s for e in np.eye(len(readings))]) / step
    return s / max(float(np.linalg.norm(gradient)), 1e-12)
