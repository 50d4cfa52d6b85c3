"""Measurement planning: the accuracy a campaign will reach, before anyone measures.

The covariance of the joint refinement depends on the measurement plan
(which readings, how many points, where the base points lie) and on the
device noise, not on the measured values: it is ``σ² (JᵀJ)⁻¹`` with ``J``
the Jacobian of the residuals, which is known at the nominal robot. So
``plan_calibration`` simulates the plan noise-free on the nominal robot,
builds the Fisher information of the refinement there, and predicts from it
what the calibration will reach: the position error of the calibrated robot
over its workspace, the standard deviation of every DH parameter, and which
group of rows (a sweep, the base points, the poses) is the weakest link,
i.e. the one whose loss of half its information raises the error most.

Everything scales with the device noise: halving it halves every predicted
error, so ``PlanResult.required_noise`` answers "what device accuracy do I
need?" directly.

With a joint error model (``errors=``, ``robot.joint_errors``) its
coefficients join the parameters: the predicted error includes their
uncertainty, so it is never below the rigid prediction of the same plan. A
joint's compliance ``c_j`` is told from its zero offset only by how much its
gravity torque varies over the measured rows; ``PlanResult.torque_spreads``
gives that range per compliance column with the predicted std of ``c_j``,
and ``weak_torque`` the joints whose std exceeds ``WEAK_COMPLIANCE_STD``: a
tenth of a typical joint compliance (``TYPICAL_COMPLIANCE``, 1e-5 rad/Nm), i.e.
a compliance of that size would be known to worse than 10 % (one σ). The std,
not the torque range alone, is the test: it weighs the range against the
noise, the lever arm and the other parameters; it grows as the range shrinks
(as 1/range for a nearly constant torque) and is infinite when the torque is
constant over the rows.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..geometry.lines import Plane
from ..identification.calibration import Calibration, calibration_from_axes
from ..identification.circle_point import identify
from ..measurements import BASE, Measurements
from ..refinement.model import AxisModel
from ..refinement.solver import FixedParameter, fit_model
from ..refinement.uncertainty import ErrorPrediction, SweepImpact, Uncertainty
from ..robot.joint_errors import JointErrorBasis
from ..robot.model import Robot, nominal_axes
from ..simulation import CampaignPlan, base_plane_points, simulate, target_offsets
from ..util.noise import check_noise_kind

__all__ = ["TYPICAL_COMPLIANCE", "WEAK_COMPLIANCE_STD", "PlanResult", "TorqueSpread", "plan_calibration",
           "predict_campaign"]

#: A typical joint compliance of a small industrial arm [rad/Nm].
TYPICAL_COMPLIANCE = 1e-5
#: Predicted std of a compliance above which the plan does not vary that joint's torque enough [rad/Nm].
WEAK_COMPLIANCE_STD = 0.1 * TYPICAL_COMPLIANCE
#: Joint angle [rad] an undetermined direction may move a coefficient's term by, per unit, and leave it determined.
_SENSITIVITY = 1e-6


@dataclass(frozen=True)
class TorqueSpread:
    """How much a plan varies one joint's gravity torque, and what that gives its compliance.

    Attributes:
        joint: The chain joint's name.
        low, high: Its smallest and largest gravity torque over the measured rows [Nm].
        std: Predicted std of its compliance [rad/Nm] (``inf``: not determined).
        workspace: (smallest, largest) torque over the configurations the error is predicted at [Nm].
    """

    joint: str
    low: float
    high: float
    std: float
    workspace: tuple[float, float]

    @property
    def weak(self) -> bool:
        """Whether the compliance's std exceeds ``WEAK_COMPLIANCE_STD`` (or is not determined)."""
        return not self.std <= WEAK_COMPLIANCE_STD

    @property
    def spans_workspace(self) -> bool:
        """Whether the rows span at least half the torque range of the workspace: a weak compliance is
        then a torque small everywhere (a heavier payload shows it), not a plan that varies it too little."""
        return self.high - self.low >= 0.5 * (self.workspace[1] - self.workspace[0])


@dataclass(frozen=True, eq=False)
class PlanResult:
    """What a measurement plan will reach, predicted from its Fisher information.

    Attributes:
        robot: Name of the nominal robot.
        joint_names: (n,) chain joint names.
        plan: The plan (its own ``noise`` ignored; see ``noise``).
        noise: Device noise per coordinate [m]: half-width (uniform) or σ (Gaussian).
        noise_kind: ``"uniform"`` or ``"gaussian"``.
        sigma: σ per coordinate [m].
        error: Predicted position error of the calibrated robot at ``n_eval``
            random configurations inside the limits (base frame).
        parameter_std: Std of each DH parameter, ``{"b", "theta", "a",
            "alpha", "beta"}`` → (n + 1,) [m, rad], row 0 the base tilt.
        impacts: Per group of rows, the predicted RMS error with half its information.
        unidentified: Parameters the plan cannot determine (empty for a sound plan).
        rows: Measured rows the plan takes.
        error_names: (m,) the joint error model's coefficients (empty for rigid joints).
        error_std: (m,) their predicted std [rad/Nm, rad, ...]; ``inf`` where not determined.
        torque_spreads: Per compliance column, the torque range over the measured rows and the
            compliance's std (``TorqueSpread``).
    """

    robot: str
    joint_names: tuple[str, ...]
    plan: CampaignPlan
    noise: float
    noise_kind: str
    sigma: float
    error: ErrorPrediction
    parameter_std: dict[str, np.ndarray]
    impacts: tuple[SweepImpact, ...]
    unidentified: tuple[FixedParameter, ...]
    rows: int
    error_names: tuple[str, ...] = ()
    error_std: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    torque_spreads: tuple[TorqueSpread, ...] = ()

    @property
    def weak_torque(self) -> tuple[TorqueSpread, ...]:
        """The compliance columns whose joint's torque the rows do not vary enough (``TorqueSpread.weak``)."""
        return tuple(s for s in self.torque_spreads if s.weak)

    @property
    def unidentified_errors(self) -> tuple[FixedParameter, ...]:
        """The rank test's undetermined joint error coefficients."""
        return tuple(f for f in self.unidentified if f.name in self.error_names)

    @property
    def predicted_rms(self) -> float:
        """Predicted RMS position error [m]."""
        return self.error.rms

    @property
    def predicted_max(self) -> float:
        """Expected largest position error over the evaluated configurations [m]."""
        return self.error.expected_max

    @property
    def weakest(self) -> SweepImpact:  # a property, as ``Refinement.weakest``
        """The group whose loss of half its information raises the error most."""
        return max(self.impacts, key=lambda s: s.increase)

    def required_noise(self, target_rms: float) -> float:
        """Device noise [m] (same kind as ``noise``) for a predicted RMS error of ``target_rms`` [m]."""
        if not np.isfinite(self.error.rms) or self.error.rms <= 0:
            return float("nan")
        return self.noise * target_rms / self.error.rms


def plan_calibration(
    robot: Robot,
    plan: CampaignPlan,
    noise: float,
    noise_kind: str = "uniform",
    seed: int | None = 0,
    n_eval: int = 1000,
    errors: JointErrorBasis | None = None,
) -> PlanResult:
    """Predict what calibrating ``robot`` with ``plan`` will reach at device noise ``noise``.

    Args:
        robot: The nominal robot (the truth is close enough to it for the
            prediction: the information changes to first order only).
        plan: What to measure (its ``noise`` is replaced by ``noise``).
        noise: Device noise per coordinate [m]: half-width (uniform) or σ (Gaussian).
        noise_kind: ``"uniform"`` or ``"gaussian"``.
        seed: Seed of the simulated base points, poses and configurations evaluated.
        n_eval: Random configurations the position error is predicted at.
        errors: The joint error model identified with the geometry (``robot.joint_errors``), or
            ``None``: rigid joints.

    Raises:
        DegenerateSweepError, IdentificationError: the plan cannot identify the robot at all.
    """
    _check_noise(noise, noise_kind)
    clean = dataclasses.replace(plan, noise=0.0, noise_kind=noise_kind)
    campaign = simulate(robot, clean, seed=seed, device_in_root=np.eye(4))
    return _predict(robot, campaign.measurements, plan, noise, noise_kind, seed, n_eval, errors)


def predict_campaign(
    robot: Robot,
    q: np.ndarray,
    kind: np.ndarray,
    plan: CampaignPlan,
    noise: float,
    noise_kind: str = "uniform",
    seed: int | None = 0,
    n_eval: int = 1000,
    errors: JointErrorBasis | None = None,
) -> PlanResult:
    """Predict what calibrating ``robot`` from an explicit campaign will reach.

    Like :func:`plan_calibration`, but the robot rows are given, not drawn
    from the plan: a campaign cleared of collisions, reordered, with poses
    of its own (``pincal.campaign``). The plan gives the base points (drawn
    as ``simulate`` draws them), the fixture, and the report's labels.

    Args:
        robot: The nominal robot.
        q: (N, n) commanded readings of the measured rows [rad].
        kind: (N,) row kind: chain joint index of a sweep row, ``POSE`` for a pose row.
        plan: Base points, base radius and fixture of the campaign.
        noise: Device noise per coordinate [m]: half-width (uniform) or σ (Gaussian).
        noise_kind: ``"uniform"`` or ``"gaussian"``.
        seed: Seed of the base points and of the configurations evaluated.
        n_eval: Random configurations the position error is predicted at.
        errors: The joint error model, or ``None`` (as :func:`plan_calibration`'s).

    Raises:
        ValueError: ``q`` and ``kind`` disagree in shape, or bad noise.
        DegenerateSweepError, IdentificationError: the campaign cannot identify the robot.
    """
    _check_noise(noise, noise_kind)
    q = np.asarray(q, dtype=float)
    kind = np.asarray(kind, dtype=int)
    if q.ndim != 2 or q.shape[1] != robot.n_joints or kind.shape != (len(q),):
        raise ValueError(f"q {q.shape} and kind {kind.shape} do not describe rows of {robot.n_joints} readings")
    base = base_plane_points(plan, np.random.default_rng(seed))
    point_in_last = robot.tip_placement().act(np.asarray(plan.fixture, dtype=float))
    n = robot.n_joints
    meas = Measurements(
        joint_names=robot.joint_names,
        kind=np.concatenate([np.full(plan.base_points, BASE), kind]),
        q=np.vstack([np.full((plan.base_points, n), np.nan), q]),
        points=np.vstack([base, robot.chain().points(q, point_in_last)]),
        source_lines=np.zeros(plan.base_points + len(q), dtype=int),
    )
    poses = int(np.sum(kind < 0))
    return _predict(robot, meas, dataclasses.replace(plan, poses=poses), noise, noise_kind, seed, n_eval, errors)


def _about(robot: Robot, meas: Measurements, plan: CampaignPlan) -> Calibration:
    """The calibration the prediction is linearised about: the circle point analysis of the noise-free
    rows (the nominal robot, to rounding) or, for a campaign of poses alone, the nominal robot itself:
    its zero-reading axes, the plan's targets and the root's x-y plane (the device frame is the root)."""
    if (meas.kind >= 0).any():
        return identify(meas, robot, method="sweep")
    axes, frames = nominal_axes(robot)
    fixture = np.asarray(plan.fixture, dtype=float)
    tip = robot.tip_placement()
    in_last = np.array([tip.act(fixture + offset) for offset in target_offsets(plan.targets)])
    points = in_last @ frames[-1][:3, :3].T + frames[-1][:3, 3]
    return calibration_from_axes(robot, meas, (), axes, Plane(np.array([0.0, 0.0, 1.0]), 0.0), points, "sweep")


def _check_noise(noise: float, noise_kind: str) -> None:
    check_noise_kind(noise_kind)
    if not noise > 0:
        raise ValueError(f"device noise must be positive, got {noise!r} m")


def _predict(
    robot: Robot, meas: Measurements, plan: CampaignPlan, noise: float, noise_kind: str,
    seed: int | None, n_eval: int, errors: JointErrorBasis | None = None,
) -> PlanResult:
    """The prediction from noise-free measurements ``meas`` of the nominal robot (root = device frame)."""
    cal = _about(robot, meas, plan)
    fit = fit_model(AxisModel.from_calibration(cal, errors), meas, noise=noise, noise_kind=noise_kind, iterate=False)
    rng = np.random.default_rng(seed)
    q_eval = rng.uniform(robot.lower, robot.upper, (n_eval, robot.n_joints))
    unc = Uncertainty.of(fit, cal, evaluation=q_eval)
    unidentified = tuple(f for f in fit.fixed if f.kind == "unidentified")
    extra = {} if errors is None else _error_fields(errors, fit, unc, meas.q[meas.kind != BASE], q_eval)
    return PlanResult(
        robot=robot.name,
        joint_names=tuple(robot.joint_names),
        plan=dataclasses.replace(plan, noise=noise, noise_kind=noise_kind),
        noise=float(noise),
        noise_kind=noise_kind,
        sigma=fit.sigma,
        error=unc.predict_error(),
        parameter_std=unc.parameter_std(),
        impacts=unc.impacts(),
        unidentified=unidentified,
        rows=len(meas),
        **extra,
    )


def _error_fields(errors: JointErrorBasis, fit, unc: Uncertainty, q_rows: np.ndarray, q_eval: np.ndarray) -> dict:
    """``PlanResult``'s joint error fields: each coefficient's std from the covariance of the free
    parameters (``inf`` for one held, or one an undetermined direction moves by more than 1e-6 rad of
    joint angle per unit), and the torque spreads over the measured rows ``q_rows`` (N, n) [rad]
    (and over the evaluated configurations ``q_eval``)."""
    values = errors.evaluate(q_rows)                         # (N, m): τ [Nm], sin, cos, ...
    around = errors.evaluate(q_eval) if len(q_eval) else values
    columns = np.arange(fit.free.size)[unc.model.error_columns]
    position = np.cumsum(fit.free) - 1                       # parameter -> row of the covariance
    variance = np.diag(unc.covariance)
    null = unc.null_directions                               # (k, p)
    std = np.full(errors.size, np.inf)
    for m, p in enumerate(columns):
        angle_moved = np.abs(null[:, p]).max(initial=0.0) * np.abs(values[:, m]).max(initial=0.0)
        if fit.free[p] and not angle_moved > _SENSITIVITY:
            std[m] = np.sqrt(max(variance[position[p]], 0.0))
    spreads = tuple(TorqueSpread(errors.robot.joint_names[j], float(values[:, m].min()), float(values[:, m].max()),
                                 float(std[m]), (float(around[:, m].min()), float(around[:, m].max())))
                    for m, (kind, j, _) in enumerate(errors.kinds) if kind == "compliance")
    return {"error_names": tuple(errors.names), "error_std": std, "torque_spreads": spreads}
