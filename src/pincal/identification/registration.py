"""A robot model registered to measured points: where the device sees its root frame, and where
each target sits on the last link.

Where every reading of a row is known, a model of the chain (the nominal robot's, or any
``SerialChain``) puts target t's point ``p_t`` (last joint frame) at ``F(q) p_t`` in its root frame;
the device measured ``m = R F(q) p_t + c``. The registration is the rigid motion ``(R, c)`` and the
points ``p_t`` that minimise ``Σ w |m - R F(q) p_t - c|²`` (``w = 1/σ²`` with per-point
uncertainties, else 1): alternately the rigid fit given the points (weighted Kabsch) and the
points given the rigid motion (linear least squares), then Gauss–Newton on all of them together.

Used to start a calibration of a campaign without sweeps (the nominal model, registered), and to
measure the nominal model on points it did not see (the "before" figure of a validation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import IdentificationError
from ..geometry.kinematics import SerialChain
from ..geometry.spatial import kabsch, rotation_about, skew

__all__ = ["Registration", "register_chain"]

#: Alternations of the rigid fit and the points' least squares before Gauss–Newton takes over.
_ALTERNATIONS = 30
#: Gauss–Newton iterations at most; it stops when the step moves no point by more than this [m].
_NEWTON_ITERATIONS = 30
_STEP_TOLERANCE = 1e-13


@dataclass(frozen=True, eq=False)
class Registration:
    """A chain registered to measured points.

    Attributes:
        base_in_device: (4, 4) placement of the chain's root frame in the device frame.
        points_in_last: (T, 3) each target's point in the last joint frame [m].
        residuals: (N, 3) measured minus predicted, per row used [m] (device frame).
        rms: RMS residual per coordinate [m] (unweighted).
    """

    base_in_device: np.ndarray
    points_in_last: np.ndarray
    residuals: np.ndarray
    rms: float

    def predict_device(self, chain: SerialChain, q: np.ndarray, target: np.ndarray | int = 0) -> np.ndarray:
        """(N, 3) the points of ``target`` (an index, or one per row) at model angles ``q`` (N, n)
        [rad], in the device frame [m], by ``chain`` (the chain registered)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        target = np.broadcast_to(np.asarray(target), (len(q),))
        out = np.empty((len(q), 3))
        for t in np.unique(target):
            mine = target == t
            out[mine] = chain.points(q[mine], self.points_in_last[int(t)])
        pose = self.base_in_device
        return out @ pose[:3, :3].T + pose[:3, 3]


def register_chain(chain: SerialChain, q: np.ndarray, target: np.ndarray, points: np.ndarray,
                   n_targets: int, weights: np.ndarray | None = None,
                   start_points: np.ndarray | None = None) -> Registration:
    """Register ``chain`` to the measured ``points``.

    Args:
        chain: The model (root frame).
        q: (N, n) model angles of the rows [rad], all known.
        target: (N,) target index of each row, 0..n_targets-1.
        points: (N, 3) measured points (device frame) [m].
        n_targets: T, the number of targets.
        weights: (N,) row weights (1/σ²), or ``None`` for equal ones.
        start_points: (T, 3) start of the points in the last joint frame [m]; default: its origin.

    Raises:
        IdentificationError: a target has no row, or the rows' points do not fix a rigid motion
            (fewer than 3, or all on one line).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    target = np.asarray(target, dtype=int)
    points = np.asarray(points, dtype=float)
    w = np.ones(len(q)) if weights is None else np.asarray(weights, dtype=float)
    counts = np.bincount(target, minlength=n_targets)
    if (counts == 0).any():
        raise IdentificationError(f"target {int(np.argmin(counts))} has no row with every reading known")
    frames = chain.joint_frames(q)[:, -1]  # (N, 4, 4): the last joint frame in the root frame
    rot, shift = frames[:, :3, :3], frames[:, :3, 3]
    p = np.zeros((n_targets, 3)) if start_points is None else np.array(start_points, dtype=float)
    for _ in range(_ALTERNATIONS):
        r_dev, c_dev = _rigid(np.einsum("nij,nj->ni", rot, p[target]) + shift, points, w)
        p = _points(rot, shift, target, r_dev.T @ (points - c_dev).T, w, n_targets)
    r_dev, c_dev, p = _newton(rot, shift, target, points, w, r_dev, c_dev, p)
    base = np.eye(4)
    base[:3, :3], base[:3, 3] = r_dev, c_dev
    predicted = (np.einsum("nij,nj->ni", rot, p[target]) + shift) @ r_dev.T + c_dev
    residuals = points - predicted
    return Registration(base, p, residuals, float(np.sqrt(np.mean(residuals**2))))


def _rigid(source: np.ndarray, target: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, c) minimising Σ w |R s + c - t|² over the rows (N, 3) of ``source`` and ``target``."""
    total = w.sum()
    s_mean, t_mean = w @ source / total, w @ target / total
    s, t = source - s_mean, target - t_mean
    _, values, _ = np.linalg.svd((s * np.sqrt(w)[:, None]).T @ (s * np.sqrt(w)[:, None]))
    if len(source) < 3 or values[1] <= 1e-12 * max(values[0], 1e-300):
        raise IdentificationError("the measured points lie on a line (or are fewer than 3): they do not fix "
                                  "where the device sees the robot")
    r = kabsch(s * w[:, None], t)
    return r, t_mean - r @ s_mean


def _points(rot: np.ndarray, shift: np.ndarray, target: np.ndarray, seen: np.ndarray, w: np.ndarray,
            n_targets: int) -> np.ndarray:
    """(T, 3) the points p_t minimising Σ w |A p_t + b - y|², ``seen`` the (3, N) rows y in the
    root frame: A orthonormal, so p_t is the weighted mean of Aᵀ (y - b) over its rows."""
    local = np.einsum("nji,nj->ni", rot, seen.T - shift)  # Aᵀ (y - b)
    out = np.empty((n_targets, 3))
    for t in range(n_targets):
        mine = target == t
        out[t] = w[mine] @ local[mine] / w[mine].sum()
    return out


def _newton(rot, shift, target, points, w, r_dev, c_dev, p):
    """Gauss–Newton on (rotation, shift, points) together from the alternation's result.

    Moving ``R`` to ``exp([ω]) R``, ``c`` by ``δc`` and ``p_t`` by ``δp_t`` moves a predicted
    point ``R x + c`` (``x = A p_t + b``) by ``-[R x]× ω + δc + R A δp_t`` to first order.
    """
    n_targets = len(p)
    for _ in range(_NEWTON_ITERATIONS):
        x = np.einsum("nij,nj->ni", rot, p[target]) + shift
        seen = x @ r_dev.T
        residual = points - seen - c_dev
        jac = np.zeros((len(x), 3, 6 + 3 * n_targets))
        jac[:, :, :3] = -np.array([skew(v) for v in seen])
        jac[:, :, 3:6] = np.eye(3)
        cols = 6 + 3 * target
        ra = np.einsum("ij,njk->nik", r_dev, rot)  # R A (N, 3, 3)
        for k in range(3):
            jac[np.arange(len(x)), :, cols + k] = ra[:, :, k]
        flat = jac * np.sqrt(w)[:, None, None]
        lhs = np.einsum("nip,niq->pq", flat, flat)
        rhs = np.einsum("nip,ni->p", flat, residual * np.sqrt(w)[:, None])
        step = np.linalg.lstsq(lhs, rhs, rcond=None)[0]
        omega, dc, dp = step[:3], step[3:6], step[6:].reshape(n_targets, 3)
        angle = np.linalg.norm(omega)
        turn = np.eye(3) if angle == 0 else rotation_about(omega / angle, angle)
        r_dev, c_dev, p = turn @ r_dev, c_dev + dc, p + dp
        if np.linalg.norm(jac.reshape(-1, jac.shape[-1]) @ step, ord=np.inf) < _STEP_TOLERANCE:
            break
    return r_dev, c_dev, p

