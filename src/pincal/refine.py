"""Least-squares refinement of the whole kinematic model on every point.

The circle point analysis fits each sweep alone. ``refine`` fits one model
of the whole robot (``axis_model.AxisModel``: the zero-reading axes, the
measured point and the base plane) to every measured row at once (sweep,
pose and base rows alike), started from the circle point result, and reports
how well the data determine it (``uncertainty``): the covariance of the
fitted parameters, the standard deviation of every DH parameter, and the
predicted position error of the calibrated robot over its workspace.

A sweep or pose row has the 3 residuals ``x(q) - x_measured``; a base row
has 1, its signed distance ``n · (x - c_B)`` to the base plane: the in-plane
position of a base point is unknown and carries no information. Every
residual has the same variance σ² (device noise per coordinate), so the fit
is unweighted.

The model's parameters have no gauge of their own: the freedoms a per-link
SE(3) parameterisation would have to fix (each link frame's position along
and rotation about its own joint axis, and the base frame's position in the
plane and heading, which no measurement sees) are not parameters here. They
are listed in ``Refinement.fixed`` as ``gauge`` and ``convention`` entries,
with what fixes them.

Directions the data do not determine (e.g. the tilt of the base plane about
the line of collinear base points) are found from the information matrix
``JᵀJ`` at the start (Jacobi-scaled, pivoted QR), held at their start values,
and listed in ``fixed`` as ``unidentified``; every reported quantity they
move gets an infinite standard deviation instead of an arbitrary value.

The solver is Levenberg–Marquardt (Marquardt's scaling, Nielsen's damping
update) on the normal equations ``JᵀJ δ = -Jᵀr``; it stops when the
Gauss–Newton step left is below ``STEP_TOLERANCE`` standard deviations.
A million-row file never forms its Jacobian:

- a sweep (all joints but one locked) is reduced once to sufficient
  statistics: its points and Jacobian rows are affine in
  ``(1, cos q_j, sin q_j)``, so each iteration evaluates the model at three
  virtual readings per sweep, whatever the number of rows;
- other point rows (poses) are accumulated in chunks of ``CHUNK_ROWS``; with
  more than one chunk of them, a warm start on one evenly spread chunk comes
  first, so that the passes over all of them are few (two, typically).
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import qr

from .axis_model import AxisModel, parameter_names, perpendicular_basis
from .errors import IdentificationError, PincalWarning
from .identify import Calibration, assemble
from .measurements import BASE, POSE, Measurements
from .uncertainty import ErrorPrediction, SweepImpact, _scaled, _std_table, _Uncertainty

# AxisModel, parameter_names, perpendicular_basis (axis_model) and
# ErrorPrediction, SweepImpact (uncertainty) are re-exported.
__all__ = [
    "AxisModel",
    "CHUNK_ROWS",
    "ErrorPrediction",
    "FixedParameter",
    "NOISE_KINDS",
    "Refinement",
    "SweepImpact",
    "noise_sigma",
    "parameter_names",
    "perpendicular_basis",
    "refine",
]

#: Rows per chunk when accumulating the normal equations.
CHUNK_ROWS = 65536
#: Device noise models: ``uniform`` (±half-width) or ``gaussian`` (σ).
NOISE_KINDS = ("uniform", "gaussian")
#: A direction whose Jacobi-scaled singular value is below this fraction of
#: the largest is not determined by the data.
RANK_TOLERANCE = 1e-7
#: Convergence: the Gauss–Newton step left is below this many standard deviations.
STEP_TOLERANCE = 1e-2
#: ... or it would change the residuals by less than this RMS [m] (noise-free data).
_RESIDUAL_FLOOR = 1e-14


def noise_sigma(noise: float, noise_kind: str = "uniform") -> float:
    """σ per coordinate [m] of device noise ``noise`` [m]: a half-width
    (uniform, σ = noise/√3) or σ itself (gaussian)."""
    if noise_kind == "uniform":
        return float(noise) / np.sqrt(3.0)
    if noise_kind == "gaussian":
        return float(noise)
    raise ValueError(f"unknown noise kind {noise_kind!r}; use one of {NOISE_KINDS}")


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


def _group_names(joint_names: tuple[str, ...]) -> tuple[str, ...]:
    """Row groups: ``base``, one per sweep, ``pose``."""
    return ("base", *joint_names, "pose")


def _affine_coefficients(values: np.ndarray) -> np.ndarray:
    """Coefficients (3, ...) on (1, cos, sin) of a function affine in them,
    from its values (3, ...) at angles 0, π/2, π."""
    c0 = 0.5 * (values[0] + values[2])
    return np.stack([c0, 0.5 * (values[0] - values[2]), values[1] - c0])


@dataclass(frozen=True, eq=False)
class _Sweep:
    """A sweep's rows reduced to sufficient statistics.

    With every joint but j locked, the measured point ``x(q_j)`` and every row
    of its Jacobian are affine in ``φ = (1, cos q_j, sin q_j)`` (each is linear
    in the rotation ``R_j(q_j)``), so the sweep's normal equations need only
    the model at three virtual readings and the moments of ``φ`` and of the
    residuals about a reference model, whatever the number of rows.
    """

    group: int
    rows: np.ndarray         # (K,) row indices in the measurements
    virtual: np.ndarray      # (3, n) readings: the lock, q_j at 0, π/2, π [rad]
    phi: np.ndarray          # (K, 3) (1, cos q_j, sin q_j)
    moment: np.ndarray       # (3, 3) Σ φ φᵀ
    reference: np.ndarray    # (3, 3) the reference model's x on φ [m]
    errors: np.ndarray       # (K, 3) measured minus reference prediction [m]
    errors_moment: np.ndarray  # (3, 3) Σ φ eᵀ [m]
    errors_square: float     # Σ |e|² [m²]

    @classmethod
    def build(cls, joint: int, rows: np.ndarray, meas: Measurements, reference: AxisModel) -> "_Sweep":
        q = meas.q[rows, joint]
        phi = np.column_stack([np.ones_like(q), np.cos(q), np.sin(q)])
        virtual = np.tile(meas.q[rows[0]], (3, 1))
        virtual[:, joint] = (0.0, 0.5 * np.pi, np.pi)
        coef = _affine_coefficients(reference.predict(virtual))
        errors = meas.points[rows] - phi @ coef
        return cls(joint + 1, rows, virtual, phi, phi.T @ phi, coef, errors, phi.T @ errors, float(np.sum(errors**2)))

    def residuals(self, coef: np.ndarray) -> np.ndarray:
        """(K, 3) measured minus model, the model's x on φ being ``coef`` (3, 3) [m]."""
        return self.errors - self.phi @ (coef - self.reference)


@dataclass(frozen=True, eq=False)
class _Normal:
    """Normal equations at one model: per-group information, gradient, cost."""

    information: np.ndarray  # (G, p, p) Σ JᵀJ per group
    gradient: np.ndarray     # (p,) Jᵀ r
    cost: float              # Σ r² [m²]
    general_residuals: np.ndarray  # (M, 3) model minus measured, general point rows [m]

    @property
    def general_cost(self) -> float:
        """The general point rows' part of ``cost`` [m²]."""
        return float(np.sum(self.general_residuals**2))

    @property
    def total(self) -> np.ndarray:
        return self.information.sum(axis=0)


@dataclass(frozen=True, eq=False)
class _Problem:
    """Every row of a campaign, arranged for the normal equations.

    Sweep rows whose locked readings are those of their sweep's first row
    become sufficient statistics (``_Sweep``); other point rows (poses, and
    any sweep row with other locks) are evaluated row by row, in chunks.
    """

    n_joints: int
    n_rows: int
    sweeps: tuple[_Sweep, ...]
    q: np.ndarray            # (M, n) general point rows' readings [rad]
    points: np.ndarray       # (M, 3) their measured points [m]
    group: np.ndarray        # (M,) their group
    rows: np.ndarray         # (M,) their row indices
    base: np.ndarray         # (B, 3) measured base points [m]
    base_rows: np.ndarray    # (B,)

    @classmethod
    def build(cls, meas: Measurements, reference: AxisModel) -> "_Problem":
        kind = np.asarray(meas.kind)
        n = meas.n_joints
        sweeps, general = [], []
        for j in range(n):
            rows = np.flatnonzero(kind == j)
            if len(rows) == 0:
                continue
            others = np.arange(n) != j
            locked = np.all(meas.q[rows][:, others] == meas.q[rows[0], others], axis=1)
            if locked.sum() >= 3:
                sweeps.append(_Sweep.build(j, rows[locked], meas, reference))
                general.append(rows[~locked])
            else:
                general.append(rows)
        general.append(np.flatnonzero(kind == POSE))
        rows = np.concatenate(general).astype(int)
        group = np.where(kind[rows] == POSE, n + 1, kind[rows] + 1)
        base_rows = np.flatnonzero(kind == BASE)
        return cls(n, len(meas), tuple(sweeps), meas.q[rows], meas.points[rows], group, rows,
                   meas.points[base_rows], base_rows)

    def subsample(self, count: int) -> "_Problem":
        """The same problem with ``count`` of the general point rows, evenly spread (a warm start)."""
        keep = np.unique(np.linspace(0, len(self.q) - 1, count).astype(int))
        return dataclasses.replace(
            self, q=self.q[keep], points=self.points[keep], group=self.group[keep], rows=self.rows[keep],
        )

    @property
    def n_residuals(self) -> int:
        return 3 * (sum(len(s.rows) for s in self.sweeps) + len(self.q)) + len(self.base)

    def group_rows(self) -> np.ndarray:
        """(G,) rows per group."""
        counts = np.bincount(self.group, minlength=self.n_joints + 2)
        counts[0] = len(self.base)
        for s in self.sweeps:
            counts[s.group] += len(s.rows)
        return counts

    def normal_equations(self, model: AxisModel, chunk: int = CHUNK_ROWS) -> _Normal:
        """``JᵀJ`` per group, ``Jᵀr`` and ``Σr²`` over every row at ``model``."""
        p = model.n_params
        info = np.zeros((self.n_joints + 2, p, p))
        grad = np.zeros(p)
        cost = 0.0
        if self.sweeps:
            x, jac = model._columns(np.vstack([s.virtual for s in self.sweeps]))
            for k, s in enumerate(self.sweeps):
                cols = slice(3 * k, 3 * k + 3)
                coef = _affine_coefficients(x[:, cols].T)                                # (3, 3)
                rows = _affine_coefficients(np.transpose(jac[:, :, cols], (2, 0, 1)))  # (3, p, 3)
                delta = coef - s.reference
                moved = s.moment @ delta - s.errors_moment                        # Σ φ rᵀ, r = model - measured
                cost += max(float(np.sum(delta * (s.moment @ delta)) - 2.0 * np.sum(delta * s.errors_moment)
                                  + s.errors_square), 0.0)
                grad += np.einsum("apk,ak->p", rows, moved)
                info[s.group] += np.einsum("ab,apk,bqk->pq", s.moment, rows, rows)
        general = np.empty((len(self.q), 3))
        for start in range(0, len(self.q), chunk):
            stop = min(start + chunk, len(self.q))
            x, jac = model._columns(self.q[start:stop])
            res = x - self.points[start:stop].T
            general[start:stop] = res.T
            cost += float(np.sum(res * res))
            grad += jac.reshape(p, -1) @ res.ravel()
            groups = self.group[start:stop]
            edges = np.flatnonzero(np.diff(groups)) + 1
            for lo, hi in zip(np.r_[0, edges], np.r_[edges, len(groups)]):
                block = jac[:, :, lo:hi].reshape(p, -1)
                info[groups[lo]] += block @ block.T
        if len(self.base):
            res, jac = model.base_jacobian(self.base)
            cost += float(res @ res)
            grad[-3:] += jac.T @ res
            info[0, -3:, -3:] += jac.T @ jac
        return _Normal(info, grad, cost, general)

    def residuals(self, model: AxisModel, normal: _Normal) -> np.ndarray:
        """(N, 3) measured minus model per row in file order at ``model`` (where
        ``normal`` was evaluated); a base row's is its offset from the plane
        along the normal [m]."""
        out = np.zeros((self.n_rows, 3))
        if self.sweeps:
            x = model.predict(np.vstack([s.virtual for s in self.sweeps]))
            for k, s in enumerate(self.sweeps):
                out[s.rows] = s.residuals(_affine_coefficients(x[3 * k: 3 * k + 3]))
        out[self.rows] = -normal.general_residuals
        if len(self.base):
            dist, _ = model.base_jacobian(self.base)
            out[self.base_rows] = dist[:, None] * model.plane_normal
        return out


def _unidentified(information: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Parameters to hold fixed because the data do not determine them.

    A pivoted QR of a square root of the Jacobi-scaled information puts the
    determined parameters first; those after the numerical rank (singular
    values below ``RANK_TOLERANCE`` of the largest) are fixed.

    Returns:
        (indices of the fixed parameters, the null directions (p,) in
        parameter units, unit norm).
    """
    scaled, d = _scaled(information)
    values, vectors = np.linalg.eigh(scaled)
    top = max(values[-1], np.finfo(float).tiny)
    root = np.sqrt(np.clip(values, 0.0, None))[:, None] * vectors.T
    _, r, piv = qr(root, pivoting=True, mode="economic")
    rank = int(np.sum(np.abs(np.diag(r)) > RANK_TOLERANCE * np.sqrt(top)))
    null = []
    for k in range(len(values) - rank):  # eigh sorts ascending
        raw = vectors[:, k] / d
        null.append(raw / np.linalg.norm(raw))
    return np.sort(piv[rank:]), null


def _structural_fixed(joint_names: tuple[str, ...]) -> list[FixedParameter]:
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
    out.append(FixedParameter(
        f"{joint_names[-1]}: zero offset", "convention",
        "relative to the measured point, whose azimuth on the fixture is unknown",
    ))
    return out


def _describe_unidentified(model: AxisModel, names, k: int, null_vectors) -> str:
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
class _Solution:
    model: AxisModel
    normal: _Normal
    iterations: int
    converged: bool


def _levenberg_marquardt(
    problem: _Problem, model: AxisModel, start: _Normal, free: np.ndarray, max_iterations: int, chunk: int,
) -> _Solution:
    """Levenberg–Marquardt with Marquardt's (Jacobi) scaling on the free parameters.

    Converged when the undamped Gauss–Newton step left is below
    ``STEP_TOLERANCE`` standard deviations (``δᵀ JᵀJ δ ≤ tol² σ̂²``, σ̂ from
    the residuals) or would change the residuals by less than
    ``_RESIDUAL_FLOOR`` RMS; that step is then not taken, so the returned
    model is the one the normal equations (and covariance) belong to.
    """
    f = np.flatnonzero(free)
    dof = max(problem.n_residuals - len(f), 1)
    floor = problem.n_residuals * _RESIDUAL_FLOOR**2
    normal, iterations, converged = start, 0, False
    lam, nu = 1e-6, 2.0  # damping relative to the scaled diagonal; Nielsen's update
    while iterations < max_iterations:
        scaled, d = _scaled(normal.total[np.ix_(f, f)])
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
                return _Solution(model, normal, iterations, False)
    return _Solution(model, normal, iterations, converged)


@dataclass(frozen=True, eq=False)
class Refinement:
    """Result of the joint refinement of the whole model.

    Attributes:
        model: The refined axes, point and base plane (device frame).
        parameter_names: (p,) names of the 4n + 6 local parameters.
        free: (p,) bool, fitted parameters; the others are listed in ``fixed``.
        fixed: Parameters not fitted, with why: every gauge and convention
            of the model, and any direction the data do not determine.
        covariance: (p_free, p_free) covariance of the free parameters, in
            ``free_names`` order [rad², rad·m, m²]: ``σ² (JᵀJ)⁻¹``, the
            covariance of the least-squares estimate for any zero-mean
            noise of variance σ² per coordinate (uniform included).
        residuals: (N, 3) measured minus model per row, in file order; a
            base row's is its offset from the base plane along the normal [m].
        rms: RMS residual per coordinate (3 per point row, 1 per base row) [m].
        start_rms: The same at the circle point start [m].
        sigma: Noise σ per coordinate used for the covariance [m].
        sigma_source: ``"stated"`` (from ``noise``) or ``"residuals"``
            (estimated, with the degrees-of-freedom correction).
        noise_kind: ``"uniform"`` or ``"gaussian"`` (of the stated noise).
        iterations: Levenberg–Marquardt iterations taken.
        converged: Whether the step fell below the tolerance.
        degrees_of_freedom: Residuals minus free parameters.
    """

    model: AxisModel
    parameter_names: tuple[str, ...]
    free: np.ndarray
    fixed: tuple[FixedParameter, ...]
    covariance: np.ndarray
    residuals: np.ndarray
    rms: float
    start_rms: float
    sigma: float
    sigma_source: str
    noise_kind: str
    iterations: int
    converged: bool
    degrees_of_freedom: int
    _uncertainty: _Uncertainty = dataclasses.field(repr=False)

    @property
    def free_names(self) -> tuple[str, ...]:
        return tuple(n for n, f in zip(self.parameter_names, self.free) if f)

    @property
    def free_std(self) -> np.ndarray:
        """(p_free,) standard deviation of each free parameter [rad or m]."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def unidentified(self) -> tuple[FixedParameter, ...]:
        """The parameters these data do not determine (empty for a sound campaign)."""
        return tuple(f for f in self.fixed if f.kind == "unidentified")

    def dh_std(self) -> np.ndarray:
        """(5n + 2,) std of b, θ, a, α, β (n each, as in ``cal.identified.params``)
        then the base tilt (γ, δ) [m, rad]; ``inf`` for what an unidentified
        parameter moves. Propagated from ``covariance`` by central differences
        of the map parameters → DH parameters."""
        return self._uncertainty.dh_std()

    def parameter_std(self) -> dict[str, np.ndarray]:
        """Std of each DH parameter, as ``{"b", "theta", "a", "alpha", "beta"}`` →
        (n + 1,) arrays [m, rad]: row 0 is the base tilt (γ as alpha, δ as
        beta), rows 1..n the joints as in ``cal.identified.params``."""
        return self._uncertainty.parameter_std()

    def predicted_position_error(self, q: np.ndarray | None = None) -> ErrorPrediction:
        """Predicted position error of the calibrated measured point at readings
        ``q`` (N, n) [rad] (default: 1000 uniform configurations inside the
        limits, seed 0), in the identified base frame B, from ``covariance``.

        This is the error against the truth expressed under the same base
        convention (``identify.truth_points``)."""
        return self._uncertainty.predict_error(q)

    def sweep_contributions(self, q: np.ndarray | None = None) -> tuple[SweepImpact, ...]:
        """Per group of rows (base, each sweep, poses), the predicted RMS error
        at ``q`` with half that group's information: the largest increase is
        the weakest link of the campaign."""
        return self._uncertainty.impacts(q)

    def summary(self, q: np.ndarray | None = None) -> str:
        """Printable fit statistics, predicted error and unidentified parameters."""
        pred = self.predicted_position_error(q)
        lines = [
            f"joint refinement: {'converged' if self.converged else 'NOT converged'} in {self.iterations} iterations; "
            f"residual RMS {self.rms * 1e3:.4g} mm (circle point start {self.start_rms * 1e3:.4g} mm); "
            f"noise σ {self.sigma * 1e3:.4g} mm ({self.sigma_source})",
            f"predicted position error over the workspace: RMS {pred.rms * 1e3:.4g} mm, "
            f"expected max {pred.expected_max * 1e3:.4g} mm",
        ]
        lines += [f"UNIDENTIFIED {f.name}: {f.reason}" for f in self.unidentified]
        return "\n".join(lines)

    def table(self, q: np.ndarray | None = None) -> str:
        """Printable summary and the std of every DH parameter (mm, deg)."""
        return "\n".join([self.summary(q), *_std_table(self.parameter_std(), self.joint_names)])

    @property
    def joint_names(self) -> tuple[str, ...]:
        """(n,) chain joint names."""
        return self._uncertainty.group_names[1:-1]

    def weakest(self, q: np.ndarray | None = None) -> SweepImpact:
        """The group of rows whose loss of half its information would raise the error most."""
        return max(self.sweep_contributions(q), key=lambda s: s.increase)

    def to_dict(self, q: np.ndarray | None = None) -> dict:
        """Plain JSON types (SI units) for ``report.json``."""
        pred = self.predicted_position_error(q)
        std = self.parameter_std()
        return {
            "model": "product of exponentials on the zero-reading axes; 4 parameters per axis, "
            "measured point, base plane",
            "converged": bool(self.converged),
            "iterations": int(self.iterations),
            "residual_rms_m": self.rms,
            "start_residual_rms_m": self.start_rms,
            "noise_sigma_m": self.sigma,
            "noise_sigma_source": self.sigma_source,
            "noise_kind": self.noise_kind,
            "degrees_of_freedom": int(self.degrees_of_freedom),
            "free_parameters": [
                {"name": n, "std": _json_float(s)} for n, s in zip(self.free_names, self.free_std)
            ],
            "fixed_parameters": [dataclasses.asdict(f) for f in self.fixed],
            "dh_std": {
                "rows": ["base", *self.joint_names],
                **{k: [_json_float(v) for v in vals] for k, vals in std.items()},
            },
            "predicted_position_error_m": {
                "rms": _json_float(pred.rms),
                "expected_max": _json_float(pred.expected_max),
                "configurations": int(len(pred.per_pose)),
            },
            "sweep_contributions": [
                {"group": s.group, "rows": s.rows, "rms_halved_m": _json_float(s.rms_halved),
                 "increase": _json_float(s.increase)}
                for s in self.sweep_contributions(q)
            ],
        }


def _json_float(v: float) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


@dataclass(frozen=True, eq=False)
class _Fit:
    """The refinement proper, before it is assembled into a Calibration."""

    model: AxisModel
    uncertainty: _Uncertainty
    fixed: tuple[FixedParameter, ...]
    residuals: np.ndarray
    rms: float
    start_rms: float
    sigma: float
    sigma_source: str
    iterations: int
    converged: bool
    degrees_of_freedom: int


def _fit(
    model: AxisModel,
    meas: Measurements,
    noise: float | None,
    noise_kind: str,
    kinds: tuple[str, ...],
    heading_angle: float,
    lower: np.ndarray,
    upper: np.ndarray,
    max_iterations: int = 50,
    chunk: int = CHUNK_ROWS,
    iterate: bool = True,
) -> _Fit:
    """Gauge detection, Levenberg–Marquardt, covariance (shared with ``plan``)."""
    problem = _Problem.build(meas, model)
    names = parameter_names(meas.joint_names)
    warm = iterate and len(problem.q) > chunk
    if warm:
        # Many pose rows: converge on one chunk of them first, so that the
        # passes over all of them start next to the optimum (two, typically).
        sub = problem.subsample(chunk)
        sub_start = sub.normal_equations(model, chunk)
        sub_free = np.ones(model.n_params, dtype=bool)
        sub_free[_unidentified(sub_start.total)[0]] = False
        model = _levenberg_marquardt(sub, model, sub_start, sub_free, max_iterations, chunk).model
        # The cost at the circle point start, its pose rows' part scaled from the subsample.
        start_cost = sub_start.cost + sub_start.general_cost * (len(problem.q) / len(sub.q) - 1.0)
    start = problem.normal_equations(model, chunk)
    if not warm:
        start_cost = start.cost
    fixed_idx, null = _unidentified(start.total)
    free = np.ones(model.n_params, dtype=bool)
    free[fixed_idx] = False
    fixed = _structural_fixed(meas.joint_names)
    for k in fixed_idx:
        fixed.append(FixedParameter(names[k], "unidentified", _describe_unidentified(model, names, k, null)))
    if not free.any():
        raise IdentificationError("the measurements determine none of the model's parameters")
    if iterate:
        sol = _levenberg_marquardt(problem, model, start, free, max_iterations, chunk)
    else:
        sol = _Solution(model, start, 0, True)
    m = problem.n_residuals
    dof = m - int(free.sum())
    if noise is None:
        if dof <= 0:
            raise IdentificationError(f"{m} residuals for {int(free.sum())} parameters: cannot estimate the noise")
        sigma, source = float(np.sqrt(sol.normal.cost / dof)), "residuals"
    else:
        sigma, source = noise_sigma(noise, noise_kind), "stated"
    unc = _Uncertainty(
        sol.model, tuple(kinds), float(heading_angle), names, free, sol.normal.information,
        _group_names(meas.joint_names), problem.group_rows(), sigma,
        np.asarray(lower, dtype=float), np.asarray(upper, dtype=float),
    )
    return _Fit(
        sol.model, unc, tuple(fixed), problem.residuals(sol.model, sol.normal),
        float(np.sqrt(sol.normal.cost / max(m, 1))), float(np.sqrt(start_cost / max(m, 1))),
        sigma, source, sol.iterations, sol.converged, dof,
    )


def refine(
    cal: Calibration,
    noise: float | None = None,
    noise_kind: str = "uniform",
    *,
    max_iterations: int = 50,
    chunk_rows: int = CHUNK_ROWS,
) -> Calibration:
    """Refine the whole model on every row of ``cal.measurements``, started from ``cal``.

    Args:
        cal: A circle point calibration (``identify.identify``).
        noise: Device noise per coordinate [m]: the half-width for uniform
            noise, σ for Gaussian. ``None``: estimate σ from the residuals.
        noise_kind: ``"uniform"`` or ``"gaussian"``.
        max_iterations: Levenberg–Marquardt iterations at most.
        chunk_rows: Point rows per chunk of the normal equations.

    Returns:
        A new Calibration from the refined axes, plane and point (same
        conventions as ``cal``), with ``refinement`` a :class:`Refinement`.

    Warns:
        PincalWarning: a parameter the data do not determine (held fixed and
        listed), or no convergence.
    """
    if noise_kind not in NOISE_KINDS:
        raise ValueError(f"unknown noise kind {noise_kind!r}; use one of {NOISE_KINDS}")
    meas = cal.measurements
    kinds = tuple(cal.identified.params.kind[:-1])
    fit = _fit(
        AxisModel.from_calibration(cal), meas, noise, noise_kind, kinds, cal.nominal.heading_angle,
        cal.robot.lower, cal.robot.upper, max_iterations, chunk_rows,
    )
    model = fit.model
    plane = model.plane()
    base_res = plane.signed_distance(meas.points[meas.base_rows()])
    new = assemble(
        cal.robot, meas, list(cal.circles), cal.locks, model.axes(), plane, base_res, model.point, cal.method,
        heading_point=cal.heading_point,
    )
    # The DH map of the uncertainty must be the one ``assemble`` applied (a
    # heading point is taken as exact: its heading is the one found).
    heading = new.nominal.heading_angle if cal.heading_point is None else new.identified.heading_angle
    unc = dataclasses.replace(
        fit.uncertainty, kinds=tuple(new.identified.params.kind[:-1]), heading_angle=float(heading),
    )
    refinement = Refinement(
        model=model,
        parameter_names=unc.names,
        free=unc.free,
        fixed=fit.fixed,
        covariance=unc.covariance,
        residuals=fit.residuals,
        rms=fit.rms,
        start_rms=fit.start_rms,
        sigma=fit.sigma,
        sigma_source=fit.sigma_source,
        noise_kind=noise_kind,
        iterations=fit.iterations,
        converged=fit.converged,
        degrees_of_freedom=fit.degrees_of_freedom,
        _uncertainty=unc,
    )
    for f in refinement.unidentified:
        warnings.warn(f"refinement: {f.name} is not determined by the data ({f.reason})", PincalWarning, stacklevel=2)
    if not refinement.converged:
        warnings.warn(
            f"refinement did not converge in {refinement.iterations} iterations "
            f"(residual RMS {refinement.rms * 1e3:.4g} mm)", PincalWarning, stacklevel=2,
        )
    return dataclasses.replace(new, refinement=refinement, rejected_lines=cal.rejected_lines)
