"""The joint refinement of the whole model on every row, and its result.

The circle point analysis fits each sweep alone. :func:`refine` fits one
model of the whole robot (``model.AxisModel``: the zero-reading axes, the
measured point and the base plane) to every measured row at once (sweep,
pose and base rows alike), started from the circle point result, and
reports how well the data determine it (``uncertainty``): the covariance of
the fitted parameters, the standard deviation of every DH parameter, and the
predicted position error of the calibrated robot over its workspace.

A sweep or pose row has the 3 residuals ``x(q) - x_measured``; a base row
has 1, its signed distance ``n · (x - c_B)`` to the base plane: the in-plane
position of a base point is unknown and carries no information. Every
residual has the same variance σ² (device noise per coordinate), so the fit
is unweighted; unless the file states an uncertainty per point
(``Measurements.sigma``): then each row is weighted by ``1/σ_i²``, the
covariance is ``(Jᵀ diag(σ_i⁻²) J)⁻¹`` with the stated σ's, and the
variance factor ``χ²/dof`` (about 1 when they are right) checks them.

A joint parked for the whole campaign (``Calibration.parked``) keeps its
axis where the start put it (a convention, listed in ``fit.fixed``); the
predicted errors are evaluated with it at its reading.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import PincalWarning
from ..identification.calibration import Calibration, calibration_from_axes
from ..robot.joint_errors import JointErrorBasis, JointErrors
from ..util.noise import check_noise_kind
from .model import AxisModel
from .normal_equations import CHUNK_ROWS
from .solver import MAX_ITERATIONS, FixedParameter, ModelFit, fit_model
from .uncertainty import ErrorPrediction, SweepImpact, Uncertainty

__all__ = ["Refinement", "refine"]

@dataclass(frozen=True, eq=False)
class Refinement:
    """Result of the joint refinement: the fit, and what its covariance says.

    Attributes:
        fit: The solver's result: model, free and fixed parameters,
            residuals, RMS, σ, iterations (``solver.ModelFit``).
        uncertainty: Covariance of the free parameters and what follows
            from it, under the DH conventions of the calibration it belongs to.
        noise_kind: ``"uniform"`` or ``"gaussian"`` (of the stated noise).
    """

    fit: ModelFit
    uncertainty: Uncertainty = dataclasses.field(repr=False)
    noise_kind: str = "uniform"

    @property
    def model(self) -> AxisModel:
        """The refined axes, point and base plane (device frame)."""
        return self.fit.model

    @property
    def covariance(self) -> np.ndarray:
        """(p_free, p_free) covariance of the free parameters, in ``free_names``
        order [rad², rad·m, m²]: ``σ² (JᵀJ)⁻¹``, the covariance of the
        least-squares estimate for any zero-mean noise of variance σ² per
        coordinate (uniform included)."""
        return self.uncertainty.covariance

    @property
    def free_names(self) -> tuple[str, ...]:
        return tuple(n for n, f in zip(self.fit.parameter_names, self.fit.free) if f)

    @property
    def free_std(self) -> np.ndarray:
        """(p_free,) standard deviation of each free parameter [rad or m]."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def unidentified(self) -> tuple[FixedParameter, ...]:
        """The parameters these data do not determine (empty for a sound campaign)."""
        return tuple(f for f in self.fit.fixed if f.kind == "unidentified")

    @property
    def joint_names(self) -> tuple[str, ...]:
        """(n,) chain joint names."""
        return self.fit.group_names[1:-1]

    def dh_std(self) -> np.ndarray:
        """(5n + 2,) std of b, θ, a, α, β (n each, as in ``cal.identified.params``)
        then the base tilt (γ, δ) [m, rad]; ``inf`` for what an unidentified
        parameter moves. Propagated from ``covariance`` by central differences
        of the map parameters → DH parameters."""
        return self.uncertainty.dh_std()

    def parameter_std(self) -> dict[str, np.ndarray]:
        """Std of each DH parameter, as ``{"b", "theta", "a", "alpha", "beta"}`` →
        (n + 1,) arrays [m, rad]: row 0 is the base tilt (γ as alpha, δ as
        beta), rows 1..n the joints as in ``cal.identified.params``."""
        return self.uncertainty.parameter_std()

    def predicted_position_error(self, q: np.ndarray | None = None) -> ErrorPrediction:
        """Predicted position error of the calibrated measured point at readings
        ``q`` (N, n) [rad] (default: 1000 uniform configurations inside the
        limits, seed 0), in the identified base frame B, from ``covariance``.

        This is the error against the truth expressed under the same base
        convention (``simulation.truth_points``)."""
        return self.uncertainty.predict_error(q)

    def sweep_contributions(self, q: np.ndarray | None = None) -> tuple[SweepImpact, ...]:
        """Per group of rows (base, each sweep, poses), the predicted RMS error
        at ``q`` with half that group's information: the largest increase is
        the weakest link of the campaign."""
        return self.uncertainty.impacts(q)

    @property
    def weakest(self) -> SweepImpact:
        """The group of rows whose loss of half its information would raise the
        error most (over the default workspace sample)."""
        return max(self.sweep_contributions(), key=lambda s: s.increase)


def refine(
    cal: Calibration,
    noise: float | None = None,
    noise_kind: str = "uniform",
    *,
    max_iterations: int = MAX_ITERATIONS,
    chunk_rows: int = CHUNK_ROWS,
    joint_errors: JointErrorBasis | None = None,
) -> Calibration:
    """Refine the whole model on every row of ``cal.measurements``, started from ``cal``.

    Args:
        cal: A circle point calibration (``identify.identify``).
        noise: Device noise per coordinate [m]: the half-width for uniform
            noise, σ for Gaussian. ``None``: estimate σ from the residuals (or,
            with ``cal.measurements.sigma``, the σ's stated per point; then ``noise``
            must be ``None``).
        noise_kind: ``"uniform"`` or ``"gaussian"``.
        max_iterations: Levenberg–Marquardt iterations at most.
        chunk_rows: Point rows per chunk of the normal equations.
        joint_errors: A joint error model to identify with the geometry (its coefficients start at 0),
            or ``None`` (rigid joints).

    Returns:
        A new Calibration from the refined axes, plane and point (same
        conventions as ``cal``), with ``refinement`` a :class:`Refinement`.

    Warns:
        PincalWarning: a parameter the data do not determine (held fixed and
        listed), or no convergence.
    """
    check_noise_kind(noise_kind)
    meas = cal.measurements
    fit = fit_model(
        AxisModel.from_calibration(cal, joint_errors), meas, noise=noise, noise_kind=noise_kind,
        max_iterations=max_iterations, chunk=chunk_rows, held={p.joint: p.reading for p in cal.parked},
    )
    model = fit.model
    refined = calibration_from_axes(
        cal.robot, meas, cal.sweeps, model.axes(), model.plane(), model.points, cal.method,
        heading_point=cal.heading_point, rejected_lines=cal.rejected_lines, thinned=cal.thinned,
        parked=cal.parked,
    )
    refinement = Refinement(fit, Uncertainty.of(fit, refined), noise_kind)
    if joint_errors is not None:
        refined = dataclasses.replace(refined, joint_errors=_identified_errors(model, refinement))
    for f in refinement.unidentified:
        warnings.warn(f"refinement: {f.name} is not determined by the data ({f.reason})", PincalWarning, stacklevel=2)
    if not fit.converged:
        warnings.warn(
            f"refinement did not converge in {fit.iterations} iterations "
            f"(residual RMS {fit.rms * 1e3:.4g} mm)", PincalWarning, stacklevel=2,
        )
    return dataclasses.replace(refined, refinement=refinement)


def _identified_errors(model: AxisModel, refinement: Refinement) -> JointErrors:
    """The fitted joint error model with each coefficient's standard deviation (``inf`` and held at 0
    where the data do not determine it)."""
    std = dict(zip(refinement.free_names, refinement.free_std))
    names = model.errors.names
    fixed = tuple(n for n in names if n not in std)
    return JointErrors(model.errors, model.error_coef.copy(), np.array([std.get(n, np.inf) for n in names]), fixed)
