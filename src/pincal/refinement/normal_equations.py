"""The normal equations of the joint refinement over every row, without forming the Jacobian.

- A sweep (all joints but one locked) is reduced once to sufficient
  statistics (:class:`SweepStatistics`): its points and Jacobian rows are
  affine in ``(1, cos q_j, sin q_j)``, so each evaluation needs the model at
  three virtual readings per sweep, whatever the number of rows;
- other point rows (poses) are accumulated in chunks of ``CHUNK_ROWS``;
- a row of a points-only sweep has one more unknown, its swept joint's
  angle. It is eliminated (variable projection): at each model the angle
  that brings the model's point nearest the measured one is found in closed
  form, and the row's Jacobian is projected normal to the point's path
  (``J ← (I - t tᵀ/|t|²) J``, ``t = ∂x/∂q_j``), so that the normal
  equations are those of the model parameters with every such angle
  optimised out: the Schur complement of the joint problem;
- a base row has one residual, its signed distance to the base plane;
- with joint errors (``AxisModel.errors``) a sweep's locked joints move too (their
  compliance sees the swept one's torque): every point row is a general one, its
  error columns evaluated once; every row must then have its readings.

With a per-point uncertainty (``Measurements.sigma``), each row's residuals and Jacobian are
scaled by ``σ_ref / σ_i`` (``σ_ref`` the RMS of the stated σ's, so that the weights are
dimensionless and ``σ_ref² (JᵀWJ)⁻¹`` is the covariance ``(Jᵀ diag(σ⁻²) J)⁻¹``); a sweep's
sufficient statistics are the weighted moments. Residuals are reported unweighted.

The information ``JᵀJ`` is kept per group of rows (base, each sweep, poses)
for the planning and the weakest-link analysis.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import IdentificationError
from ..measurements import BASE, POSE, Measurements
from ..util.arrays import distinct
from ..util.parallel import map_blocks
from .model import AxisModel

__all__ = ["CHUNK_ROWS", "NormalEquations", "Problem", "SweepStatistics", "group_names", "row_weights"]

#: Rows per chunk when accumulating the normal equations (and of the solver's warm start).
CHUNK_ROWS = 65536
#: Rows evaluated at a time within a chunk: their (p, 3, rows) Jacobian and temporaries stay
#: near the cache (about 2x faster than whole chunks; the sums are the same to rounding).
_CACHE_ROWS = 8192


def group_names(joint_names: tuple[str, ...]) -> tuple[str, ...]:
    """Row groups: ``base``, one per sweep, ``pose``."""
    return ("base", *joint_names, "pose")


def _affine_coefficients(values: np.ndarray) -> np.ndarray:
    """Coefficients (3, ...) on (1, cos, sin) of a function affine in them,
    from its values (3, ...) at angles 0, π/2, π."""
    c0 = 0.5 * (values[0] + values[2])
    return np.stack([c0, 0.5 * (values[0] - values[2]), values[1] - c0])


@dataclass(frozen=True, eq=False)
class SweepStatistics:
    """A sweep's rows reduced to sufficient statistics.

    With every joint but j locked, the measured point ``x(q_j)`` and every row
    of its Jacobian are affine in ``φ = (1, cos q_j, sin q_j)`` (each is linear
    in the rotation ``R_j(q_j)``), so the sweep's normal equations need only
    the model at three virtual readings and the moments of ``φ`` and of the
    residuals about a reference model, whatever the number of rows.
    """

    group: int
    target: int              # the target measured on these rows
    rows: np.ndarray         # (K,) row indices in the measurements
    virtual: np.ndarray      # (3, n) readings: the lock, q_j at 0, π/2, π [rad]
    phi: np.ndarray          # (K, 3) (1, cos q_j, sin q_j)
    moment: np.ndarray       # (3, 3) Σ φ φᵀ
    reference: np.ndarray    # (3, 3) the reference model's x on φ [m]
    errors: np.ndarray       # (K, 3) measured minus reference prediction [m]
    errors_moment: np.ndarray  # (3, 3) Σ φ eᵀ [m]
    errors_square: float     # Σ |e|² [m²]
    weight: np.ndarray | None = None  # (K,) row weights (σ_ref/σ_i)², or None for equal ones; the moments are weighted

    @classmethod
    def build(cls, joint: int, target: int, rows: np.ndarray, meas: Measurements,
              reference: AxisModel, weight: np.ndarray | None = None) -> SweepStatistics:
        q = meas.q[rows, joint]
        phi = np.empty((len(q), 3))
        phi[:, 0] = 1.0
        np.cos(q, out=phi[:, 1])
        np.sin(q, out=phi[:, 2])
        virtual = np.tile(meas.q[rows[0]], (3, 1))
        virtual[:, joint] = (0.0, 0.5 * np.pi, np.pi)
        coef = _affine_coefficients(reference.predict(virtual, target))
        errors = meas.points[rows] - phi @ coef
        if weight is None:
            return cls(joint + 1, target, rows, virtual, phi, phi.T @ phi, coef, errors, phi.T @ errors,
                       float(np.sum(errors**2)))
        wphi = phi * weight[:, None]
        return cls(joint + 1, target, rows, virtual, phi, wphi.T @ phi, coef, errors, wphi.T @ errors,
                   float(weight @ np.sum(errors**2, axis=1)), weight)

    def residuals(self, coef: np.ndarray) -> np.ndarray:
        """(K, 3) measured minus model, the model's x on φ being ``coef`` (3, 3) [m]."""
        return self.errors - self.phi @ (coef - self.reference)


@dataclass(frozen=True, eq=False)
class NormalEquations:
    """Normal equations at one model: per-group information, gradient, cost (weighted by the
    rows' ``(σ_ref/σ_i)²`` with per-point uncertainties), and the cost unweighted."""

    information: np.ndarray  # (G, p, p) Σ Jᵀ W J per group
    gradient: np.ndarray     # (p,) Jᵀ W r
    cost: float              # Σ w r² [m²]
    general_residuals: np.ndarray  # (M, 3) model minus measured, general point rows [m], unweighted
    plain_cost: float | None = None  # Σ r² unweighted [m²]; None: ``cost`` (equal weights)

    @property
    def unweighted_cost(self) -> float:
        """Σ r² over every row, unweighted [m²]."""
        return self.cost if self.plain_cost is None else self.plain_cost

    @property
    def general_cost(self) -> float:
        """The general point rows' part of ``unweighted_cost`` [m²]."""
        return float(np.sum(self.general_residuals**2))

    @property
    def total(self) -> np.ndarray:
        return self.information.sum(axis=0)


@dataclass(frozen=True, eq=False)
class Problem:
    """Every row of a campaign, arranged for the normal equations.

    The rows of one sweep and target whose locked readings are those of the
    first row become sufficient statistics (``SweepStatistics``); other point
    rows (poses, points-only sweeps, and any sweep row with other locks) are
    evaluated row by row, in chunks.
    """

    n_joints: int
    n_rows: int
    sweeps: tuple[SweepStatistics, ...]
    q: np.ndarray            # (M, n) general point rows' readings [rad]
    points: np.ndarray       # (M, 3) their measured points [m]
    group: np.ndarray        # (M,) their group
    target: np.ndarray       # (M,) their target
    unknown: np.ndarray      # (M,) the joint whose angle is unknown (points only), or -1
    rows: np.ndarray         # (M,) their row indices
    base: np.ndarray         # (B, 3) measured base points [m]
    base_rows: np.ndarray    # (B,)
    root_weight: np.ndarray | None = None  # (M,) σ_ref/σ_i of the general point rows, or None (equal weights)
    base_root_weight: np.ndarray | None = None  # (B,) the same of the base rows
    sigma_ref: float | None = None  # [m] RMS of the stated per-point σ's, or None (no per-point σ)
    error_values: np.ndarray | None = None  # (M, m) the joint error columns at the general rows' readings

    @classmethod
    def build(cls, meas: Measurements, reference: AxisModel) -> Problem:
        kind = np.asarray(meas.kind)
        n = meas.n_joints
        weight, sigma_ref = row_weights(meas)
        sweeps, general = [], []
        one_target = len(meas.targets) <= 1  # then every row but base rows has target 0
        errors = reference.errors is not None
        for s in range(meas.n_sweeps):
            rows_s = meas.rows_of_sweep(s)
            j = int(kind[rows_s[0]])
            if errors:
                if np.isnan(meas.q[rows_s]).any():
                    raise IdentificationError(
                        f"{meas.source}: the sweep of {meas.joint_names[j]} (line {int(meas.source_lines[rows_s[0]])}) "
                        "has no readings: joint errors depend on every joint's reading (leave --joint-errors out)")
                general.append(rows_s)
                continue
            for t in ((0,) if one_target else distinct(meas.target[rows_s])):
                rows = rows_s if one_target else rows_s[meas.target[rows_s] == t]
                if np.isnan(meas.q[rows[0], j]):  # points only
                    general.append(rows)
                    continue
                q = meas.q[rows]
                differs = q != q[0]  # NaN differs
                differs[:, j] = False
                locked = ~differs.any(axis=1)
                count = int(np.count_nonzero(locked))
                if count >= 3:
                    every = count == len(rows)
                    kept = rows if every else rows[locked]
                    sweeps.append(SweepStatistics.build(j, int(t), kept, meas, reference,
                                                        None if weight is None else weight[kept]))
                    general.append(rows[:0] if every else rows[~locked])
                else:
                    general.append(rows)
        general.append(np.flatnonzero(kind == POSE))
        rows = np.concatenate(general).astype(int)
        # One run of rows (the pose rows of a file, typically): views, not copies of 10^6 rows.
        one_run = len(rows) > 0 and bool((np.diff(rows) == 1).all())  # ascending and adjacent
        at = slice(int(rows[0]), int(rows[-1]) + 1) if one_run else rows
        group = np.where(kind[at] == POSE, n + 1, kind[at] + 1)
        q = meas.q[at]
        unknown = np.full(len(rows), -1)
        if len(rows):
            # Rows with a NaN reading (points only): found by one matrix-vector product, NaN spreading.
            nan = np.flatnonzero(np.isnan(q @ np.ones(n)))
            unknown[nan] = np.argmax(np.isnan(q[nan]), axis=1)
        base_rows = np.flatnonzero(kind == BASE)
        root = None if weight is None else np.sqrt(weight)
        values = reference.errors.evaluate(q) if errors else None
        return cls(n, len(meas), tuple(sweeps), q, meas.points[at], group, meas.target[at], unknown, rows,
                   meas.points[base_rows], base_rows, None if root is None else root[at],
                   None if root is None else root[base_rows], sigma_ref, values)

    def subsample(self, count: int) -> Problem:
        """The same problem with ``count`` of the general point rows, evenly spread (a warm start)."""
        keep = distinct(np.linspace(0, len(self.q) - 1, count).astype(int))
        return dataclasses.replace(
            self, q=self.q[keep], points=self.points[keep], group=self.group[keep], rows=self.rows[keep],
            target=self.target[keep], unknown=self.unknown[keep],
            root_weight=None if self.root_weight is None else self.root_weight[keep],
            error_values=None if self.error_values is None else self.error_values[keep],
        )

    @property
    def n_residuals(self) -> int:
        return 3 * (sum(len(s.rows) for s in self.sweeps) + len(self.q)) + len(self.base)

    @property
    def n_eliminated(self) -> int:
        """Unknown angles eliminated (one per points-only row): degrees of freedom they take."""
        return int(np.count_nonzero(self.unknown >= 0))

    def group_rows(self) -> np.ndarray:
        """(G,) rows per group."""
        counts = np.bincount(self.group, minlength=self.n_joints + 2)
        counts[0] = len(self.base)
        for s in self.sweeps:
            counts[s.group] += len(s.rows)
        return counts

    def _sweep_equations(self, model: AxisModel) -> tuple[float, float, np.ndarray, list[tuple[int, np.ndarray]]]:
        """The sweeps' part at ``model``: (Σ w r², Σ r² [m²], Jᵀ W r (p,), [(group, Jᵀ W J (p, p)), ...]),
        from their sufficient statistics (the model at three virtual readings a sweep)."""
        cost, plain, grad, parts = 0.0, 0.0, np.zeros(model.n_params), []
        if not self.sweeps:
            return cost, plain, grad, parts
        x, jac = model.columns(np.vstack([s.virtual for s in self.sweeps]),
                               np.repeat([s.target for s in self.sweeps], 3))[:2]
        for k, s in enumerate(self.sweeps):
            cols = slice(3 * k, 3 * k + 3)
            coef = _affine_coefficients(x[:, cols].T)                                # (3, 3)
            rows = _affine_coefficients(np.transpose(jac[:, :, cols], (2, 0, 1)))  # (3, p, 3)
            delta = coef - s.reference
            moved = s.moment @ delta - s.errors_moment                        # Σ w φ rᵀ, r = model - measured
            part = max(float(np.sum(delta * (s.moment @ delta)) - 2.0 * np.sum(delta * s.errors_moment)
                             + s.errors_square), 0.0)
            cost += part
            plain += part if s.weight is None else float(np.sum(s.residuals(coef) ** 2))
            grad += np.einsum("apk,ak->p", rows, moved)
            parts.append((s.group, np.einsum("ab,apk,bqk->pq", s.moment, rows, rows)))
        return cost, plain, grad, parts

    def normal_equations(self, model: AxisModel, chunk: int = CHUNK_ROWS) -> NormalEquations:
        """``JᵀWJ`` per group, ``JᵀWr`` and ``Σwr²`` over every row at ``model`` (``W`` the rows'
        weights with per-point uncertainties, else 1), and ``Σr²``."""
        p = model.n_params
        info = np.zeros((self.n_joints + 2, p, p))
        cost, plain, grad, sweep_parts = self._sweep_equations(model)
        for g, part in sweep_parts:
            info[g] += part
        general = np.empty((len(self.q), 3))
        k = p - 3  # the parameters a point row's Jacobian can be non-zero on
        step = max(1, min(chunk, _CACHE_ROWS))

        def block(b: int) -> tuple[float, float, np.ndarray, list[tuple[int, np.ndarray]]]:
            """Block ``b`` of the point rows: (Σwr², Σr², JᵀWr (k,), [(group, JᵀWJ (k, k)), ...])."""
            start, stop = b * step, min((b + 1) * step, len(self.q))
            x, jac = _point_rows(model, self.q[start:stop], self.target[start:stop], self.unknown[start:stop],
                                 self.points[start:stop],
                                 None if self.error_values is None else self.error_values[start:stop])
            res = x - self.points[start:stop].T
            general[start:stop] = res.T
            jac = jac[:k]  # the base plane's columns are zero on point rows
            block_plain = float(np.sum(res * res))
            if self.root_weight is not None:
                weight = self.root_weight[start:stop]
                res, jac = res * weight, jac * weight
            block_cost = block_plain if self.root_weight is None else float(np.sum(res * res))
            gradient = jac.reshape(k, -1) @ res.ravel()
            groups = self.group[start:stop]
            if groups[0] == groups[-1] and (groups == groups[0]).all():  # one group (pose rows): no copy
                flat = jac.reshape(k, -1)
                return block_cost, block_plain, gradient, [(int(groups[0]), flat @ flat.T)]
            edges = np.flatnonzero(np.diff(groups)) + 1
            parts = []
            for lo, hi in zip(np.r_[0, edges], np.r_[edges, len(groups)]):
                flat = jac[:, :, lo:hi].reshape(k, -1)
                parts.append((int(groups[lo]), flat @ flat.T))
            return block_cost, block_plain, gradient, parts

        # Blocks on every core, summed in block order (the same sums whatever the thread count).
        for block_cost, block_plain, gradient, parts in map_blocks(block, -(-len(self.q) // step)):
            cost += block_cost
            plain += block_plain
            grad[:k] += gradient
            for g, part in parts:
                info[g, :k, :k] += part
        if len(self.base):
            res, jac = model.base_jacobian(self.base)
            plain += float(res @ res)
            if self.base_root_weight is not None:
                res, jac = res * self.base_root_weight, jac * self.base_root_weight[:, None]
            cost += float(res @ res)
            grad[-3:] += jac.T @ res
            info[0, -3:, -3:] += jac.T @ jac
        return NormalEquations(info, grad, cost, general, None if self.sigma_ref is None else plain)

    def residuals(self, model: AxisModel, normal: NormalEquations) -> np.ndarray:
        """(N, 3) measured minus model per row in file order at ``model`` (where
        ``normal`` was evaluated); a base row's is its offset from the plane
        along the normal [m]."""
        out = np.zeros((self.n_rows, 3))
        if self.sweeps:
            x = model.predict(np.vstack([s.virtual for s in self.sweeps]),
                              np.repeat([s.target for s in self.sweeps], 3))
            for k, s in enumerate(self.sweeps):
                out[s.rows] = s.residuals(_affine_coefficients(x[3 * k: 3 * k + 3]))
        out[self.rows] = -normal.general_residuals
        if len(self.base):
            dist, _ = model.base_jacobian(self.base)
            out[self.base_rows] = dist[:, None] * model.plane_normal
        return out


def row_weights(meas: Measurements) -> tuple[np.ndarray | None, float | None]:
    """((N,) each row's weight ``(σ_ref/σ_i)²`` and ``σ_ref`` [m], the RMS of the stated σ's), or
    ``(None, None)`` without per-point uncertainties (every row weighs one)."""
    if meas.sigma is None:
        return None, None
    sigma_ref = float(np.sqrt(np.mean(meas.sigma**2)))
    return (sigma_ref / meas.sigma) ** 2, sigma_ref


def _point_rows(model: AxisModel, q: np.ndarray, target: np.ndarray, unknown: np.ndarray,
                measured: np.ndarray, values: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """x (3, M) and J (p, 3, M) of general point rows; each unknown angle optimised out
    (``values``: the joint error columns at ``q``, with joint errors; then no angle is unknown).

    For a row whose joint j's angle is unknown: with the joints before j
    turning axis j to ``(ω', a')``, the model's point sweeps the circle
    ``a' + R_ω'(θ)(x₀ - a')`` about it, ``x₀`` the point at θ = 0; the θ
    nearest the measured ``m`` is the angle from ``x₀ - a'`` to ``m - a'``
    about ω' (both taken normal to ω'). Its Jacobian is then projected
    normal to the path's tangent ``t = ω' × (x - a')``.
    """
    rows = np.flatnonzero(unknown >= 0)
    if len(rows) == 0:
        return model.columns(q, target, axes=False, values=values)[:2]
    q = q.copy()
    q[rows, unknown[rows]] = 0.0
    sub = q[rows]
    x0, _, directions, anchors = model.columns(sub, target[rows])
    j = unknown[rows]
    omega = directions[j, :, np.arange(len(rows))].T  # (3, R)
    anchor = anchors[j, :, np.arange(len(rows))].T
    u, v = x0 - anchor, measured[rows].T - anchor
    u -= np.sum(u * omega, axis=0) * omega
    v -= np.sum(v * omega, axis=0) * omega
    theta = np.arctan2(np.sum(omega * np.cross(u, v, axis=0), axis=0), np.sum(u * v, axis=0))
    q[rows, j] = theta
    x, jac = model.columns(q, target, axes=False)[:2]
    tangent = np.cross(omega, x[:, rows] - anchor, axis=0)
    unit = tangent / np.maximum(np.linalg.norm(tangent, axis=0), 1e-300)
    along = np.einsum("pcr,cr->pr", jac[:, :, rows], unit)
    jac[:, :, rows] -= along[:, None, :] * unit[None, :, :]
    return x, jac
