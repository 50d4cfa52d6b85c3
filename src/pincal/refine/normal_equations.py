"""The normal equations of the joint refinement over every row, without forming the Jacobian.

- A sweep (all joints but one locked) is reduced once to sufficient
  statistics (:class:`SweepStatistics`): its points and Jacobian rows are
  affine in ``(1, cos q_j, sin q_j)``, so each evaluation needs the model at
  three virtual readings per sweep, whatever the number of rows;
- other point rows (poses) are accumulated in chunks of ``CHUNK_ROWS``;
- a base row has one residual, its signed distance to the base plane.

The information ``JᵀJ`` is kept per group of rows (base, each sweep, poses)
for the planning and the weakest-link analysis.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..measurements import BASE, POSE, Measurements
from .model import AxisModel

__all__ = ["CHUNK_ROWS", "NormalEquations", "Problem", "SweepStatistics", "group_names"]

#: Rows per chunk when accumulating the normal equations.
CHUNK_ROWS = 65536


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
    rows: np.ndarray         # (K,) row indices in the measurements
    virtual: np.ndarray      # (3, n) readings: the lock, q_j at 0, π/2, π [rad]
    phi: np.ndarray          # (K, 3) (1, cos q_j, sin q_j)
    moment: np.ndarray       # (3, 3) Σ φ φᵀ
    reference: np.ndarray    # (3, 3) the reference model's x on φ [m]
    errors: np.ndarray       # (K, 3) measured minus reference prediction [m]
    errors_moment: np.ndarray  # (3, 3) Σ φ eᵀ [m]
    errors_square: float     # Σ |e|² [m²]

    @classmethod
    def build(cls, joint: int, rows: np.ndarray, meas: Measurements, reference: AxisModel) -> "SweepStatistics":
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
class NormalEquations:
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
class Problem:
    """Every row of a campaign, arranged for the normal equations.

    Sweep rows whose locked readings are those of their sweep's first row
    become sufficient statistics (``SweepStatistics``); other point rows (poses, and
    any sweep row with other locks) are evaluated row by row, in chunks.
    """

    n_joints: int
    n_rows: int
    sweeps: tuple[SweepStatistics, ...]
    q: np.ndarray            # (M, n) general point rows' readings [rad]
    points: np.ndarray       # (M, 3) their measured points [m]
    group: np.ndarray        # (M,) their group
    rows: np.ndarray         # (M,) their row indices
    base: np.ndarray         # (B, 3) measured base points [m]
    base_rows: np.ndarray    # (B,)

    @classmethod
    def build(cls, meas: Measurements, reference: AxisModel) -> "Problem":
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
                sweeps.append(SweepStatistics.build(j, rows[locked], meas, reference))
                general.append(rows[~locked])
            else:
                general.append(rows)
        general.append(np.flatnonzero(kind == POSE))
        rows = np.concatenate(general).astype(int)
        group = np.where(kind[rows] == POSE, n + 1, kind[rows] + 1)
        base_rows = np.flatnonzero(kind == BASE)
        return cls(n, len(meas), tuple(sweeps), meas.q[rows], meas.points[rows], group, rows,
                   meas.points[base_rows], base_rows)

    def subsample(self, count: int) -> "Problem":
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

    def normal_equations(self, model: AxisModel, chunk: int = CHUNK_ROWS) -> NormalEquations:
        """``JᵀJ`` per group, ``Jᵀr`` and ``Σr²`` over every row at ``model``."""
        p = model.n_params
        info = np.zeros((self.n_joints + 2, p, p))
        grad = np.zeros(p)
        cost = 0.0
        if self.sweeps:
            x, jac = model.columns(np.vstack([s.virtual for s in self.sweeps]))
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
            x, jac = model.columns(self.q[start:stop])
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
        return NormalEquations(info, grad, cost, general)

    def residuals(self, model: AxisModel, normal: NormalEquations) -> np.ndarray:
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


