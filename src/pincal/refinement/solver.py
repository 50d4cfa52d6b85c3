"""Solving the refinement: which parameters the data determine, Levenberg–Marquardt, the fit's statistics.

The model's parameters have no gauge of their own: the freedoms a per-link
SE(3) parameterisation would have to fix (each link frame's position along
and rotation about its own joint axis, and the base frame's position in the
plane and heading, which no measurement sees) are not parameters here. They
are listed as ``gauge`` and ``convention`` :class:`FixedParameter` entries,
with what fixes them.

Directions the data do not determine (e.g. the tilt of the base plane about
the line of collinear base points) are found from the information matrix
``JᵀJ`` at the start (Jacobi-scaled, pivoted QR), held at their start values,
and listed as ``unidentified``.

The solver is Levenberg–Marquardt (Marquardt's scaling, Nielsen's damping
update) on the normal equations ``JᵀJ δ = -Jᵀr``; it stops when the
Gauss–Newton step left is below ``STEP_TOLERANCE`` standard deviations.
With more than one chunk of pose rows, a warm start on one evenly spread
chunk comes first, so that the passes over all of them are few (two,
typically).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import IdentificationError
from ..geometry.spatial import perpendicular_basis
from ..measurements import Measurements
from ..util.noise import noise_sigma
from .linalg import jacobi_scaled, pivoted_qr
from .memory import check_refinement_memory
from .model import AxisModel, parameter_names
from .normal_equations import CHUNK_ROWS, NormalEquations, Problem, group_names

__all__ = ["FixedParameter", "MAX_ITERATIONS", "ModelFit", "RANK_TOLERANCE", "STEP_TOLERANCE", "fit_model"]

#: the largest is not determined by the data.
RANK_TOLERANCE = 1e-7
#: Convergence: the Gauss–Newton step left is below this many standard deviations.
STEP_TOLERANCE = 1e-2
#: ... or it would change the residuals by less than this RMS [m] (noise-free data).
_RESIDUAL_FLOOR = 1e-14
#: Levenberg–Marquardt iterations at most. Well spread campaigns converge in under 10; poses in
#: a small corner of the reach leave some combinations of parameters weakly determined and the
#: cost curved along them, and the damped steps creep (a real grid of 170 poses: 113-126).
MAX_ITERATIONS = 200


@dataclass(frozen=True)
class FixedParameter:
    """A parameter the refinement does not fit, and why.

    Attributes:
        name: What it is (``"joint_a3: position along axis"``).
        kind: ``"gauge"`` (no measurement can see it; not a parameter of the
            model), ``"convention"`` (set by a documented convention) or
            ``"unidentified"`` (these data do not determine it; held at the
            start value, and whatever it moves is reported with infinite
            standard deviation).
        reason: In words.
    """

    name: str
    kind: str
    reason: str



def unidentified(information: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Parameters to hold fixed because the data do not determine them.

    A pivoted QR of a square root of the Jacobi-scaled information puts the
    determined parameters first; those after the numerical rank (singular
    values below ``RANK_TOLERANCE`` of the largest) are fixed.

    Returns:
        (indices of the fixed parameters, the null directions (p,) in
        parameter units, unit norm).
    """
    scaled, d = jacobi_scaled(information)
    values, vectors = np.linalg.eigh(scaled)
    top = max(values[-1], np.finfo(float).tiny)
    root = np.sqrt(np.clip(values, 0.0, None))[:, None] * vectors.T
    r, piv = pivoted_qr(root)  # numpy's: SciPy's would cost 0.2 s of import to every command
    rank = int(np.sum(np.abs(np.diag(r)) > RANK_TOLERANCE * np.sqrt(top)))
    null = []
    for k in range(len(values) - rank):  # eigh sorts ascending
        raw = vectors[:, k] / d
        null.append(raw / np.linalg.norm(raw))
    return np.sort(piv[rank:]), null


def structural_fixed(joint_names: tuple[str, ...], base_frame: str = "plane") -> list[FixedParameter]:
    """The gauges and conventions of the model, for a base frame of kind ``base_frame``
    (``Measurements.base_frame``)."""
    out = []
    for j in joint_names:
        out.append(FixedParameter(
            f"{j}: position along axis", "gauge",
            "a link frame slid along its own joint axis (its downstream placement compensating) "
            "leaves every measured point unchanged; the axis line is the parameter (DH convention places the frame)",
        ))
        out.append(FixedParameter(
            f"{j}: rotation about axis", "gauge",
            "a link frame turned about its own joint axis (its downstream placement compensating) "
            "leaves every measured point unchanged; the joint zero is where the axes and point sit at zero readings",
        ))
    if base_frame == "device":
        out.append(FixedParameter(
            "base frame: the device frame", "convention",
            "the device was registered to the robot base (base: device): the root frame of the result is "
            "the device frame; base tilt, height and heading are all identified",
        ))
    else:
        out.append(FixedParameter(
            "base frame: position in the base plane", "convention",
            "the measurements see the plane, not a point on it: the base origin is where axis 1 meets the plane",
        ))
        out.append(FixedParameter(
            "base frame: heading", "convention",
            "no measurement sees a direction in the base plane: x_B makes the nominal robot's angle with the arm",
        ))
        out.append(FixedParameter(
            f"{joint_names[0]}: zero offset", "convention",
            "fixed by the base heading convention",
        ))
    if base_frame == "none":
        for what in ("tilt u", "tilt v", "offset"):
            out.append(FixedParameter(
                f"base plane: {what}", "convention",
                "no base rows and no registered device: the base tilt and the height of frame 1 on axis 1 "
                "keep their nominal values",
            ))
    out.append(FixedParameter(
        f"{joint_names[-1]}: zero offset", "convention",
        "relative to the measured point, whose azimuth on the fixture is unknown",
    ))
    return out


def describe_unidentified(model: AxisModel, names, k: int, null_vectors) -> str:
    """Why parameter ``k`` is fixed, from the null directions it takes part in."""
    p = model.n_params
    for vec in null_vectors:
        big = np.abs(vec) > 0.1 * np.abs(vec).max()
        if not big[k]:
            continue
        support = set(np.flatnonzero(big))
        if support <= {p - 3, p - 2}:
            u, v = perpendicular_basis(model.plane_normal)
            axis = vec[p - 3] * u + vec[p - 2] * v
            axis /= np.linalg.norm(axis)
            return (
                "the base points do not determine the base plane's tilt about the device-frame direction "
                f"({axis[0]:.3f}, {axis[1]:.3f}, {axis[2]:.3f}): they lie (nearly) on a line along it; "
                "held at its start value"
            )
        partners = sorted(support - {k})
        if partners:
            return ("the data cannot tell it apart from " + ", ".join(names[j] for j in partners)
                    + "; held at its start value")
    return "the data do not constrain it; held at its start value"


@dataclass(frozen=True, eq=False)
class Solution:
    model: AxisModel
    normal: NormalEquations
    iterations: int
    converged: bool


def levenberg_marquardt(
    problem: Problem, model: AxisModel, start: NormalEquations, free: np.ndarray, max_iterations: int, chunk: int,
) -> Solution:
    """Levenberg–Marquardt with Marquardt's (Jacobi) scaling on the free parameters.

    Converged when the undamped Gauss–Newton step left is below
    ``STEP_TOLERANCE`` standard deviations (``δᵀ JᵀJ δ ≤ tol² σ̂²``, σ̂ from
    the residuals) or would change the residuals by less than
    ``_RESIDUAL_FLOOR`` RMS; that step is then not taken, so the returned
    model is the one the normal equations (and covariance) belong to.
    """
    f = np.flatnonzero(free)
    dof = max(problem.n_residuals - len(f) - problem.n_eliminated, 1)
    floor = problem.n_residuals * _RESIDUAL_FLOOR**2
    normal, iterations, converged = start, 0, False
    lam, nu = 1e-6, 2.0  # damping relative to the scaled diagonal; Nielsen's update
    while iterations < max_iterations:
        scaled, d = jacobi_scaled(normal.total[np.ix_(f, f)])
        g = normal.gradient[f] / d
        try:
            gauss_newton = np.linalg.solve(scaled, -g)
        except np.linalg.LinAlgError:
            gauss_newton = np.linalg.lstsq(scaled, -g, rcond=None)[0]
        if float(-g @ gauss_newton) <= STEP_TOLERANCE**2 * normal.cost / dof + floor:
            converged = True
            break
        iterations += 1
        while True:
            step_s = np.linalg.solve(scaled + lam * np.eye(len(f)), -g)
            step = np.zeros(model.n_params)
            step[f] = step_s / d
            candidate = model.retract(step)
            new = problem.normal_equations(candidate, chunk)
            # Cost Σr² of the linear model: cost + 2 gᵀδ + δᵀ A δ.
            predicted = -(2.0 * g @ step_s + step_s @ scaled @ step_s)
            gain = (normal.cost - new.cost) / predicted if predicted > 0 else -1.0
            if gain > 0:
                model, normal = candidate, new
                lam *= max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3)
                nu = 2.0
                break
            lam *= nu
            nu *= 2.0
            if lam > 1e16:
                return Solution(model, normal, iterations, False)
    return Solution(model, normal, iterations, converged)



@dataclass(frozen=True, eq=False)
class ModelFit:
    """What the solver found: the fitted model and the statistics of the fit.

    Attributes:
        model: The fitted axes, point and base plane (device frame).
        parameter_names: (p,) names of the 4n + 6 local parameters.
        free: (p,) bool, fitted parameters; the others are listed in ``fixed``.
        known: (p,) bool, parameters not fitted because a convention sets them
            (the base plane of ``base: device`` or of no base information, the
            axis of a joint parked for the campaign), not because the data miss
            them: no uncertainty flows from them.
        fixed: Parameters not fitted, with why: every gauge and convention
            of the model, and any direction the data do not determine.
        information: (G, p, p) ``JᵀJ`` per group of rows at ``model`` (no 1/σ²; with per-point
            σ's, ``JᵀWJ``, ``W`` the dimensionless weights ``(sigma/σ_i)²``).
        group_names: (G,) ``base``, one per chain joint (its sweep), ``pose``.
        group_rows: (G,) rows per group.
        residuals: (N, 3) measured minus model per row, in file order; a
            base row's is its offset from the base plane along the normal [m].
        rms: RMS residual per coordinate (3 per point row, 1 per base row) [m], unweighted.
        start_rms: The same at the start [m].
        sigma: Noise σ per coordinate [m] for the covariance (with per-point σ's: their RMS).
        sigma_source: ``"stated"`` (from the noise given), ``"stated per point"``
            (``Measurements.sigma``) or ``"residuals"`` (estimated, with the
            degrees-of-freedom correction).
        iterations: Levenberg–Marquardt iterations taken.
        converged: Whether the step fell below the tolerance.
        degrees_of_freedom: Residuals minus free parameters.
        variance_factor: χ²/dof of the stated σ (``noise`` given, or per point): about 1 when
            the stated uncertainties are right; ``None`` when σ is estimated from the residuals.
    """

    model: AxisModel
    parameter_names: tuple[str, ...]
    free: np.ndarray
    fixed: tuple[FixedParameter, ...]
    known: np.ndarray
    information: np.ndarray
    group_names: tuple[str, ...]
    group_rows: np.ndarray
    residuals: np.ndarray
    rms: float
    start_rms: float
    sigma: float
    sigma_source: str
    iterations: int
    converged: bool
    degrees_of_freedom: int
    variance_factor: float | None = None


def fit_model(
    model: AxisModel,
    meas: Measurements,
    *,
    noise: float | None = None,
    noise_kind: str = "uniform",
    max_iterations: int = MAX_ITERATIONS,
    chunk: int = CHUNK_ROWS,
    iterate: bool = True,
    held: dict[int, float] | None = None,
) -> ModelFit:
    """Fit ``model`` to every row of ``meas`` (or, ``iterate=False``, evaluate it there).

    Args:
        model: The start (e.g. the circle point result, ``AxisModel.from_calibration``).
        meas: The rows (device frame); with ``meas.sigma``, each row weighted by ``1/σ_i²``.
        noise: Device noise per coordinate [m] (``noise.noise_sigma``);
            ``None``: σ estimated from the residuals, or stated per point by ``meas.sigma``.
        noise_kind: ``"uniform"`` or ``"gaussian"``.
        max_iterations: Levenberg–Marquardt iterations at most.
        chunk: Point rows per chunk of the normal equations.
        iterate: ``False`` for the information at ``model`` alone (planning).
        held: {chain joint index: reading [rad]} of the joints parked for the whole campaign
            (``identification.parked``): their 4 axis parameters stay at ``model``'s, a convention.

    Raises:
        IdentificationError: the data determine no parameter, or too few
            residuals to estimate the noise.
        ValueError: ``noise`` given for measurements that state a σ per point.
        ChainTooLongError: the chain needs more memory than the machine has (``memory``).
    """
    check_refinement_memory(meas.n_joints, meas.n_targets)  # before any array of that size
    problem = Problem.build(meas, model)
    names = parameter_names(meas.joint_names, meas.targets or ("",), () if model.errors is None else model.errors.names)
    held = dict(held or {})
    known = _known(model, meas.base_frame, held)
    start_cost = None
    if iterate and len(problem.q) > chunk:
        model, start_cost = _warm_start(problem, model, known, max_iterations, chunk)
    start = problem.normal_equations(model, chunk)
    free, fixed = _free_parameters(model, meas, names, start.total, known, held)
    if iterate:
        sol = levenberg_marquardt(problem, model, start, free, max_iterations, chunk)
    else:
        sol = Solution(model, start, 0, True)
    m = problem.n_residuals
    dof = m - int(free.sum()) - problem.n_eliminated
    sigma, source, factor = _noise(problem, sol.normal.cost, m, dof, int(free.sum()), noise, noise_kind)
    start_cost = start.unweighted_cost if start_cost is None else start_cost
    return ModelFit(
        model=sol.model, parameter_names=names, free=free, fixed=tuple(fixed), known=known,
        information=sol.normal.information, group_names=group_names(meas.joint_names),
        group_rows=problem.group_rows(), residuals=problem.residuals(sol.model, sol.normal),
        rms=float(np.sqrt(sol.normal.unweighted_cost / max(m, 1))),
        start_rms=float(np.sqrt(start_cost / max(m, 1))),
        sigma=sigma, sigma_source=source, iterations=sol.iterations, converged=sol.converged,
        degrees_of_freedom=dof, variance_factor=factor,
    )


def _noise(problem: Problem, cost: float, m: int, dof: int, n_free: int, noise: float | None,
           noise_kind: str) -> tuple[float, str, float | None]:
    """(σ per coordinate [m] for the covariance, where it comes from, the variance factor χ²/dof of
    the stated σ (``None`` when σ is estimated from the residuals: 1 by construction)).

    With per-point σ's the weights are ``(σ_ref/σ_i)²`` and σ is ``σ_ref``, so the covariance is
    ``(Jᵀ diag(σ_i⁻²) J)⁻¹``; ``cost`` is the weighted ``Σ w r²`` [m²]."""
    if problem.sigma_ref is not None:
        if noise is not None:
            raise ValueError("the measurements state a sigma per point: noise must be None")
        sigma, source = problem.sigma_ref, "stated per point"
    elif noise is not None:
        sigma, source = noise_sigma(noise, noise_kind), "stated"
    else:
        if dof <= 0:
            raise IdentificationError(f"{m} residuals for {n_free} parameters: cannot estimate the noise")
        return float(np.sqrt(cost / dof)), "residuals", None
    return sigma, source, (float(cost / (dof * sigma**2)) if dof > 0 and sigma > 0 else None)


def _warm_start(problem: Problem, model: AxisModel, known: np.ndarray, max_iterations: int,
                chunk: int) -> tuple[AxisModel, float]:
    """Many pose rows: the model converged on one chunk of them first, so that the passes over
    all of them start next to the optimum (two, typically); and the unweighted cost at ``model``,
    its pose rows' part scaled from the subsample [m²]."""
    sub = problem.subsample(chunk)
    sub_start = sub.normal_equations(model, chunk)
    sub_free = np.ones(model.n_params, dtype=bool)
    sub_free[unidentified(sub_start.total)[0]] = False
    sub_free[known] = False
    warm = levenberg_marquardt(sub, model, sub_start, sub_free, max_iterations, chunk).model
    return warm, sub_start.unweighted_cost + sub_start.general_cost * (len(problem.q) / len(sub.q) - 1.0)


def _known(model: AxisModel, base_frame: str, held: dict[int, float]) -> np.ndarray:
    """(p,) bool, the parameters a convention sets: the base plane's without measured base rows
    (``base: device``: the device's own plane; none: the nominal one), a parked joint's axis."""
    known = np.zeros(model.n_params, dtype=bool)
    if base_frame != "plane":
        known[-3:] = True
    for j in held:
        known[4 * j: 4 * j + 4] = True
    return known


def _free_parameters(model: AxisModel, meas: Measurements, names: tuple[str, ...], information: np.ndarray,
                     known: np.ndarray, held: dict[int, float]) -> tuple[np.ndarray, list[FixedParameter]]:
    """(free (p,) bool, fixed parameters with why): the rank test on ``information``, the
    parameters ``known`` by a convention left out (the base plane's, a parked joint's axis).

    Raises:
        IdentificationError: the data determine none of the parameters.
    """
    if known.any():  # not parameters: drop them before the rank test
        information = information.copy()
        information[known, :] = information[:, known] = 0.0
        information[np.ix_(known, known)] = np.eye(int(known.sum()))
    fixed_idx, null = unidentified(information)
    free = ~known
    free[fixed_idx] = False
    fixed = structural_fixed(meas.joint_names, meas.base_frame)
    for j, reading in sorted(held.items()):
        fixed += [FixedParameter(names[k], "convention", held_reason(reading)) for k in range(4 * j, 4 * j + 4)]
    for k in fixed_idx:
        if not known[k]:
            fixed.append(FixedParameter(names[k], "unidentified", describe_unidentified(model, names, k, null)))
    if not free.any():
        raise IdentificationError("the measurements determine none of the model's parameters")
    return free, fixed


def held_reason(reading: float) -> str:
    """Why a parked joint's axis parameter is not fitted, in words."""
    return (f"held at reading {reading:.6g} rad for the whole campaign: the joint never moved, so the data do "
            "not see its axis; it stays where the start put it (the nominal axis, placed on the data)")
