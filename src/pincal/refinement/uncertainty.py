"""Uncertainty of a fitted axis model: standard deviations of DH parameters and predicted position errors.

The information ``JᵀJ`` of an ``AxisModel``'s parameters (per group of rows:
base, each sweep, poses) and the noise σ per coordinate give the covariance
``σ² (JᵀJ)⁻¹`` of the free parameters. From it follow the standard deviation
of every DH parameter (central differences of the map axes → DH parameters,
the one ``calibration.calibration_from_axes`` applies) and the predicted
position error of the calibrated point in the identified base frame B, the
frame in which the calibrated robot is compared with the truth
(``simulation.truth_points``); without base information (no base rows, no
registered device) B is a convention and the error is predicted in the device
frame, where the data place the model. With per-point σ's the information is
``JᵀWJ`` (``refinement.normal_equations``) and σ their RMS: the covariance is
``(Jᵀ diag(σ_i⁻²) J)⁻¹``. A joint parked for the campaign is held at its
reading in the default workspace sample.
Anything a parameter the data do not determine (not free) moves gets an
infinite standard deviation instead of an arbitrary value. What a group of
rows is worth is the predicted error with half its information
(``SweepImpact``).

Shared by the refinement (after the fit) and ``plan`` (before measuring).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..geometry.dh import DHChain, as_arrays
from ..geometry.spatial import wrap_angle
from ..identification.calibration import dh_frames_of
from .linalg import jacobi_scaled
from .model import AxisModel

if TYPE_CHECKING:
    from ..identification.calibration import Calibration
    from .solver import ModelFit

__all__ = ["ErrorPrediction", "SweepImpact", "Uncertainty"]

#: Central-difference step for the DH and base-frame maps [rad] or [m].
_STEP = 1e-6
#: A derived quantity moving less than this per unit of an unidentified
#: direction does not depend on it.
_SENSITIVITY_TOLERANCE = 1e-6
#: Workspace sample for predictions when none is given.
_WORKSPACE_SAMPLES = 1000
#: Monte Carlo draws for the expected maximum error.
_MAX_DRAWS = 400

_DH_FIELDS = ("b", "theta", "a", "alpha", "beta")


@dataclass(frozen=True, eq=False)
class ErrorPrediction:
    """Predicted position error of the calibrated model, from the covariance.

    Attributes:
        rms: Predicted RMS position error over the configurations [m].
        expected_max: Expected largest error over the configurations [m]
            (Monte Carlo on the linearised model).
        per_pose: (N,) predicted RMS error at each configuration [m].
    """

    rms: float
    expected_max: float
    per_pose: np.ndarray


@dataclass(frozen=True)
class SweepImpact:
    """What a group of rows is worth: the predicted RMS error with half its information.

    Attributes:
        group: ``"base"``, a joint name (its sweep) or ``"pose"``.
        rows: Rows in the group.
        rms_halved: Predicted RMS position error [m] with half the group's
            information (half its points, or √2 times its noise).
        increase: ``rms_halved`` over the predicted RMS with all of it, minus 1.
    """

    group: str
    rows: int
    rms_halved: float
    increase: float


def _dh_vectors(models: list[AxisModel], convention: Convention) -> tuple[np.ndarray, np.ndarray]:
    """((K, 5n+2) DH parameters b, θ, a, α, β (n each) and base tilt (2), stacked; (K, 4, 4) root
    frames) of K ``models``, extracted together (``calibration.dh_frames_of``)."""
    arrays = as_arrays([(m.axes(), m.plane(), m.point) for m in models])
    chains, roots = dh_frames_of(*arrays, list(convention.kinds), convention.base_frame, convention.nominal,
                                 convention.heading_point)
    k = len(models)
    return np.concatenate([chains.params.reshape(k, -1), chains.base_tilt], axis=1), roots


@dataclass(frozen=True, eq=False)
class Convention:
    """The DH conventions a calibration applies to its axes (``calibration.dh_frames``).

    Attributes:
        kinds: (n - 1,) pair kinds, ``"dh"`` or ``"hayati"``.
        base_frame: ``Measurements.base_frame``.
        nominal: The nominal robot's DH chain (its heading angle and b_1).
        heading_point: (3,) the measured heading point (device frame), taken as exact, or ``None``.
    """

    kinds: tuple[str, ...]
    base_frame: str
    nominal: DHChain
    heading_point: np.ndarray | None = None


def _is_angle_mask(n: int) -> np.ndarray:
    mask = np.ones(5 * n + 2, dtype=bool)
    mask[:n] = False           # b
    mask[2 * n: 3 * n] = False  # a
    return mask


def _derived_jacobians(model: AxisModel, convention: Convention, directions: np.ndarray, q: np.ndarray):
    """Derivatives along each of ``directions`` (k, p) of the DH vector and
    of the measured point at readings ``q`` (N, n) in the identified base frame B
    (without base information, ``base_frame == "none"``: in the device frame).

    The DH vector and B (which moves with the plane, axis 1 and the heading
    convention) by central differences; the device-frame point analytically:
    ``x_B = R_Bᵀ (x - t_B)``, so ``∂x_B = ∂R_Bᵀ (x - t_B) + R_Bᵀ (∂x - ∂t_B)``.

    Returns: (∂DH (5n+2, k) [m or rad per unit], ∂x_B (N, 3, k) [m per unit]).
    """
    n = model.n_joints
    angle = _is_angle_mask(n)
    k = len(directions)
    # Every model at once: the base one, then +step and -step along each direction.
    models = [model] + [model.retract(sign * _STEP * d) for d in directions for sign in (1.0, -1.0)]
    dh, bases = _dh_vectors(models, convention)
    diff = dh[1::2] - dh[2::2]                      # (k, 5n+2)
    diff[:, angle] = wrap_angle(diff[:, angle])
    d_dh = diff.T / (2 * _STEP)
    d_base = (bases[1::2] - bases[2::2]) / (2 * _STEP)
    if len(q) == 0 or k == 0:
        return d_dh, np.zeros((len(q), 3, k))
    base = bases[0]
    x, jac = model.columns(q, axes=False)[:2]              # (3, N), (p, 3, N)
    d_dev = np.einsum("kp,pcn->knc", directions, jac)       # (k, N, 3)
    if convention.base_frame == "none":
        return d_dh, np.moveaxis(d_dev, 0, -1)
    rel = x.T - base[:3, 3]
    d_x = rel @ d_base[:, :3, :3] + (d_dev - d_base[:, None, :3, 3]) @ base[:3, :3]
    return d_dh, np.moveaxis(d_x, 0, -1)


@dataclass(frozen=True, eq=False)
class Uncertainty:
    """Covariance of a model's parameters and what follows from it (shared by the refinement and plan)."""

    model: AxisModel
    convention: Convention
    names: tuple[str, ...]    # (p,) ``parameter_names``
    free: np.ndarray          # (p,) bool
    known: np.ndarray         # (p,) bool: set by a convention (no null direction)
    information: np.ndarray   # (G, p, p) Σ JᵀJ per group (no 1/σ²)
    group_names: tuple[str, ...]
    group_rows: np.ndarray    # (G,) rows per group
    sigma: float              # [m]
    lower: np.ndarray         # (n,) joint limits [rad]
    upper: np.ndarray         # (n,)
    evaluation: np.ndarray | None = None  # (N, n) default configurations for predictions [rad]

    @classmethod
    def of(cls, fit: ModelFit, cal: Calibration, evaluation: np.ndarray | None = None) -> Uncertainty:
        """The uncertainty of ``fit`` under the DH conventions of ``cal`` (made from
        ``fit.model``): its pair kinds, and its heading convention (the nominal
        robot's, or the measured heading point's, taken as exact).

        ``evaluation``: (N, n) default configurations for predictions [rad]; by default
        uniform inside the limits, a joint parked for the campaign at its reading.
        """
        convention = Convention(tuple(cal.identified.params.kind[:-1]), cal.measurements.base_frame,
                                cal.nominal, cal.heading_point)
        lower = np.array(cal.robot.lower, dtype=float)
        upper = np.array(cal.robot.upper, dtype=float)
        for parked in cal.parked:
            lower[parked.joint] = upper[parked.joint] = parked.reading
        return cls(
            fit.model, convention, fit.parameter_names, fit.free, fit.known,
            fit.information, fit.group_names, fit.group_rows, fit.sigma, lower, upper, evaluation,
        )

    @functools.cached_property
    def covariance(self) -> np.ndarray:
        """(p_free, p_free) covariance of the free parameters [rad², rad·m, m²]."""
        return _covariance(self.information.sum(axis=0), self.free, self.sigma)

    @functools.cached_property
    def null_directions(self) -> np.ndarray:
        """(k, p) one direction per unidentified parameter: it moved, the free ones compensating."""
        total = self.information.sum(axis=0)
        f = np.flatnonzero(self.free)
        out = []
        for k in np.flatnonzero(~self.free & ~self.known):
            d = np.zeros(len(self.free))
            d[k] = 1.0
            if len(f):
                d[f] = -np.linalg.lstsq(total[np.ix_(f, f)], total[f, k], rcond=None)[0]
            out.append(d)
        return np.array(out).reshape(-1, len(self.free))

    def _free_directions(self) -> np.ndarray:
        return np.eye(len(self.free))[self.free]

    def workspace(self, q: np.ndarray | None) -> np.ndarray:
        """``q`` (N, n), or 1000 uniform configurations inside the limits (seed 0) [rad]."""
        if q is not None:
            return np.atleast_2d(np.asarray(q, dtype=float))
        if self.evaluation is not None:
            return self.evaluation
        rng = np.random.default_rng(0)
        return rng.uniform(self.lower, self.upper, (_WORKSPACE_SAMPLES, len(self.lower)))

    def _derivatives(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(∂DH/∂free, ∂DH/∂null, ∂x_B/∂free (N, 3, p_free), ∂x_B/∂null (N, 3, k)) at ``q``."""
        free = self._free_directions()
        both = np.vstack([free, self.null_directions])
        d_dh, d_x = _derived_jacobians(self.model, self.convention, both, q)
        k = len(free)
        return d_dh[:, :k], d_dh[:, k:], d_x[:, :, :k], d_x[:, :, k:]

    @functools.cached_property
    def _default_derivatives(self):
        return self._derivatives(self.workspace(None))

    def derivatives(self, q: np.ndarray | None):
        return self._default_derivatives if q is None else self._derivatives(self.workspace(q))

    def dh_std(self) -> np.ndarray:
        """(5n+2,) std of b, θ, a, α, β (n each), base tilt (2) [m, rad]; inf where unidentified."""
        d_free, d_null, _, _ = self._default_derivatives
        var = np.einsum("ij,jk,ik->i", d_free, self.covariance, d_free)
        std = np.sqrt(np.clip(var, 0.0, None))
        if d_null.size:
            std[np.abs(d_null).max(axis=1) > _SENSITIVITY_TOLERANCE] = np.inf
        return std

    def parameter_std(self) -> dict[str, np.ndarray]:
        """Std per DH field, (n + 1,) each, row 0 the base tilt (γ as alpha, δ as beta)."""
        n = self.model.n_joints
        std = self.dh_std()
        out = {}
        for k, field in enumerate(_DH_FIELDS):
            out[field] = np.concatenate([[0.0], std[k * n: (k + 1) * n]])
        out["alpha"][0], out["beta"][0] = std[5 * n], std[5 * n + 1]
        return out

    def predict_error(self, q: np.ndarray | None = None) -> ErrorPrediction:
        if q is None:
            return self._default_prediction
        _, _, x_free, x_null = self.derivatives(q)
        return _error_from(x_free, x_null, self.covariance)

    @functools.cached_property
    def _default_prediction(self) -> ErrorPrediction:
        _, _, x_free, x_null = self._default_derivatives
        return _error_from(x_free, x_null, self.covariance)

    def impacts(self, q: np.ndarray | None = None) -> tuple[SweepImpact, ...]:
        _, _, x_free, x_null = self.derivatives(q)
        rms_all = _error_from(x_free, x_null, self.covariance, draws=0).rms
        total = self.information.sum(axis=0)
        out = []
        for g, name in enumerate(self.group_names):
            if self.group_rows[g] == 0:
                continue
            cov = _covariance(total - 0.5 * self.information[g], self.free, self.sigma)
            rms = _error_from(x_free, x_null, cov, draws=0).rms
            increase = rms / rms_all - 1.0 if 0 < rms_all < np.inf else 0.0
            out.append(SweepImpact(name, int(self.group_rows[g]), rms, increase))
        return tuple(out)


def _covariance(total: np.ndarray, free: np.ndarray, sigma: float) -> np.ndarray:
    f = np.flatnonzero(free)
    scaled, d = jacobi_scaled(total[np.ix_(f, f)])
    return sigma**2 * np.linalg.inv(scaled) / np.outer(d, d)


def _error_from(d_free, d_null, covariance, draws: int = _MAX_DRAWS) -> ErrorPrediction:
    """Predicted error from the base-frame point Jacobians (N, 3, p_free) and (N, 3, k)."""
    n_conf = d_free.shape[0]
    if d_null.size and np.abs(d_null).max() > _SENSITIVITY_TOLERANCE:
        return ErrorPrediction(np.inf, np.inf, np.full(n_conf, np.inf))
    values, vectors = np.linalg.eigh(0.5 * (covariance + covariance.T))
    root = vectors * np.sqrt(np.clip(values, 0.0, None))  # root @ root.T = covariance
    # Component-major (3, N, p) as one (3N, p) matrix: one matrix product, not N small ones, and
    # the squared norms are three contiguous squares added.
    by_component = np.ascontiguousarray(np.moveaxis(d_free, 1, 0)).reshape(-1, d_free.shape[-1])
    mapped = (by_component @ root).reshape(3, n_conf, -1)  # (3, N, p_free)
    per_pose = np.sqrt(_squared_norms(mapped).sum(axis=1))
    rms = float(np.sqrt(np.mean(per_pose**2)))
    expected_max = float(per_pose.max())
    if draws:
        z = np.random.default_rng(0).standard_normal((root.shape[1], draws))
        drawn = (mapped.reshape(3 * n_conf, -1) @ z).reshape(3, n_conf, draws)
        expected_max = float(np.sqrt(_squared_norms(drawn).max(axis=0)).mean())  # max over poses, per draw
    return ErrorPrediction(rms, expected_max, per_pose)


def _squared_norms(v: np.ndarray) -> np.ndarray:
    """(N, ...) squared length of component-major vectors ``v`` (3, N, ...)."""
    out = v[0] * v[0]
    out += v[1] * v[1]
    out += v[2] * v[2]
    return out
