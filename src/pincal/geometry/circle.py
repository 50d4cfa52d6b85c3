"""Planes and 3D circles fitted to measured points.

Three circle fits, from the paper's to the most informed:

- ``fit_circle_algebraic``: the paper's method. SVD plane of the centred
  points, then the algebraic least-squares circle in that plane (Kasa's
  linear form of the in-plane circle fit Shakarji gives as start value).
- ``fit_circle_geometric``: orthogonal-distance fit of the 3D circle
  (centre, normal, radius), started from the algebraic one.
- ``fit_sweep``: uses the joint readings too. Point k lies at
  ``c + r (cos(s q_k + φ) u + sin(s q_k + φ) v)``; linear in ``c``,
  ``A = r(cos φ u + sin φ v)``, ``B = r(-sin φ u + cos φ v)`` for ``s = 1``,
  then with the constraints (a closed form for ``s = 1``) and, optionally,
  the scale ``s`` (iterative).

Every fit orients its normal by the sweep direction: the joint turns the
point right-handed about ``normal`` as its reading grows. A sweep recorded
as points only (``q`` None) has no direction and no phase: the algebraic and
geometric fits leave its normal's sign as found (``CircleFit.readings`` is
False; the caller orients it, ``CircleFit.flipped``), and the sweep fit,
which needs readings, falls back to the geometric one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .lines import Line, Plane
from .spatial import perpendicular_basis, rotation_about, skew, wrap_angle

__all__ = [
    "CircleFit",
    "fit_circle",
    "fit_circle_algebraic",
    "fit_circle_geometric",
    "fit_plane",
    "fit_sweep",
    "joint_scale",
]

METHODS = ("algebraic", "geometric", "sweep")


@dataclass(frozen=True, eq=False)
class CircleFit:
    """A circle fitted to one sweep.

    Attributes:
        center: (3,) centre [m].
        normal: (3,) unit normal, right-handed with the sweep direction.
        radius: Radius [m].
        zero_direction: (3,) unit vector, centre to where the point sits at
            joint reading 0 (other joints as locked in the sweep); for a
            points-only sweep, towards its first point.
        residuals: (N,) orthogonal distance of each point to the circle [m].
        arc: Arc covered by the joint readings (points only: by the points) [rad].
        scale: Fitted ratio of turned angle to joint reading (1 unless fitted).
        scale_check: (ratio, σ) of turned angle to joint reading estimated
            from the points (``joint_scale``), or ``None`` if not checked.
        method: ``"algebraic"``, ``"geometric"`` or ``"sweep"``.
    """

    center: np.ndarray
    normal: np.ndarray
    radius: float
    zero_direction: np.ndarray
    residuals: np.ndarray
    arc: float
    scale: float
    method: str
    scale_check: tuple[float, float] | None = None
    readings: bool = True

    def flipped(self) -> CircleFit:
        """The same circle with the opposite normal (the other sense of rotation)."""
        return dataclasses.replace(self, normal=-self.normal)

    @property
    def axis(self) -> Line:
        """The joint axis: the line through the centre along the normal."""
        return Line.through(self.center, self.normal)

    @property
    def rms(self) -> float:
        """RMS orthogonal residual [m]."""
        return float(np.sqrt(np.mean(self.residuals**2)))

    @property
    def max_residual(self) -> float:
        """Largest orthogonal residual [m]."""
        return float(np.max(np.abs(self.residuals)))

    def point_at(self, q: np.ndarray) -> np.ndarray:
        """(N, 3) circle points at joint readings ``q`` (N,) [rad]."""
        u = self.zero_direction
        v = np.cross(self.normal, u)
        ang = self.scale * np.asarray(q, dtype=float)[:, None]
        return self.center + self.radius * (np.cos(ang) * u + np.sin(ang) * v)


def fit_plane(points: np.ndarray) -> tuple[Plane, np.ndarray]:
    """Least-squares plane through ``points`` (N, 3) [m] by SVD of the centred points.

    Returns:
        (plane, residuals (N,) signed distances [m]). The normal's sign is
        arbitrary; callers orient it.
    """
    points = np.asarray(points, dtype=float)
    centroid = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centroid, full_matrices=False)
    normal = vt[2]
    plane = Plane(normal, float(normal @ centroid))
    return plane, plane.signed_distance(points)


def _orthogonal_residuals(points, center, normal, radius) -> np.ndarray:
    d = points - center
    h = d @ normal
    perp = d - h[:, None] * normal
    rho = np.sqrt(np.einsum("ij,ij->i", perp, perp))
    return np.hypot(h, rho - radius)


def _orient_and_phase(points, q, center, normal):
    """Flip ``normal`` to the sweep direction; return it with the zero direction.

    Without readings (``q`` None): ``normal`` as given, the zero direction towards the first point.
    """
    u, v = perpendicular_basis(normal)
    d = points - center
    if q is None:
        first = d[0] - (d[0] @ normal) * normal
        return normal, first / np.linalg.norm(first)
    ang = np.arctan2(d @ v, d @ u)
    order = np.argsort(q)
    turn = wrap_angle(np.diff(ang[order])).sum()
    if turn < 0:
        normal, v, ang = -normal, -v, -ang
    phase = np.angle(np.mean(np.exp(1j * (ang - q))))
    return normal, np.cos(phase) * u + np.sin(phase) * v


def _arc(q: np.ndarray | None, points: np.ndarray | None = None, center=None, normal=None) -> float:
    """Arc of a sweep [rad]: of its readings, or (points only) of its points about the centre."""
    if q is not None:
        return float(np.ptp(q))
    u, v = perpendicular_basis(normal)
    d = points - center
    ang = np.sort(np.arctan2(d @ v, d @ u))
    gaps = np.diff(np.append(ang, ang[0] + 2 * np.pi))
    return float(2 * np.pi - gaps.max())  # the circle less its largest empty gap


def fit_circle_algebraic(points: np.ndarray, q: np.ndarray) -> CircleFit:
    """The paper's fit: SVD plane, then the algebraic circle in the plane.

    Args:
        points: (N, 3) measured points [m], N >= 3.
        q: (N,) readings of the swept joint [rad] (orient the normal, set the phase).
    """
    points = np.asarray(points, dtype=float)
    q = None if q is None else np.asarray(q, dtype=float)
    plane, _ = fit_plane(points)
    normal = plane.normal
    u, v = perpendicular_basis(normal)
    centroid = points.mean(axis=0)
    x, y = (points - centroid) @ u, (points - centroid) @ v
    # x² + y² + D x + E y + F = 0, linear least squares.
    design = np.column_stack([x, y, np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(design, -(x * x + y * y), rcond=None)
    cx, cy = -coef[0] / 2, -coef[1] / 2
    radius = float(np.sqrt(max(cx * cx + cy * cy - coef[2], 0.0)))
    center = centroid + cx * u + cy * v
    normal, zero = _orient_and_phase(points, q, center, normal)
    res = _orthogonal_residuals(points, center, normal, radius)
    return CircleFit(center, normal, radius, zero, res, _arc(q, points, center, normal), 1.0, "algebraic",
                     readings=q is not None)


def _local_normal(base: np.ndarray, wx: float, wy: float) -> np.ndarray:
    """``base`` tilted by the small rotation (wx, wy) about its in-plane basis."""
    u, v = perpendicular_basis(base)
    n = base + wx * u + wy * v
    return n / np.linalg.norm(n)


def fit_circle_geometric(points: np.ndarray, q: np.ndarray) -> CircleFit:
    """Orthogonal-distance 3D circle fit, started from the algebraic fit.

    Args:
        points: (N, 3) measured points [m], N >= 3.
        q: (N,) readings of the swept joint [rad].
    """
    points = np.asarray(points, dtype=float)
    q = None if q is None else np.asarray(q, dtype=float)
    start = fit_circle_algebraic(points, q)
    base, c0 = start.normal, start.center
    scale = max(start.radius, 1e-9)

    def residuals(x):
        n = _local_normal(base, x[3], x[4])
        return _orthogonal_residuals(points, c0 + x[:3] * scale, n, x[5] * scale) / scale

    from scipy.optimize import least_squares  # lazy: scipy.optimize takes ~0.3 s to import

    sol = least_squares(residuals, np.array([0, 0, 0, 0, 0, 1.0]), method="lm", xtol=1e-15, ftol=1e-15)
    x = sol.x
    center, normal, radius = c0 + x[:3] * scale, _local_normal(base, x[3], x[4]), float(x[5] * scale)
    normal, zero = _orient_and_phase(points, q, center, normal)
    res = _orthogonal_residuals(points, center, normal, radius)
    return CircleFit(center, normal, radius, zero, res, _arc(q, points, center, normal), 1.0, "geometric",
                     readings=q is not None)


def _sweep_moments(points: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sufficient statistics of ``p = c + cos q A + sin q B``: (G = DᵀD, H = DᵀP), (3, 3) each."""
    design = np.column_stack([np.ones_like(q), np.cos(q), np.sin(q)])
    return design.T @ design, design.T @ points


def _sweep_model(x, c0, u0, v0, n0, scale_len):
    """(c, u, v, n, r) of the constrained sweep model for parameters ``x`` (7,)."""
    w = x[3:6]
    angle = np.linalg.norm(w)
    rot = rotation_about(w / angle, angle) if angle > 0 else np.eye(3)
    return c0 + x[:3] * scale_len, rot @ u0, rot @ v0, rot @ n0, x[6] * scale_len


def _constrained_sweep(gram: np.ndarray, lin: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(c, u, v, r) minimising ``tr((M - lin)ᵀ G (M - lin))``, ``M = [c; r u; r v]``, u ⟂ v unit.

    The cost of the constrained fit with ``s = 1`` (``lin = G⁻¹ H``, the linear
    fit). The centre is eliminated (Schur complement ``S`` of ``G``); with
    ``P = [u; v]`` orthonormal rows, the rest is ``r² tr S - 2 r ⟨P, S [A; B]⟩``
    + const, since ``tr(Pᵀ S P) = tr S``: ``P`` is the orthogonal Procrustes
    solution ``U Vᵀ`` of ``S [A; B] = U Σ Vᵀ`` and ``r = (σ₁ + σ₂) / tr S``.
    A closed form: the global minimum, no iteration.
    """
    schur = gram[1:, 1:] - np.outer(gram[1:, 0], gram[0, 1:]) / gram[0, 0]
    left, sv, right = np.linalg.svd(schur @ lin[1:], full_matrices=False)
    frame = left @ right  # rows u, v
    radius = float(sv.sum() / np.trace(schur))
    center = lin[0] - gram[0, 1:] @ (radius * frame - lin[1:]) / gram[0, 0]
    return center, frame[0], frame[1], radius


def fit_sweep(points: np.ndarray, q: np.ndarray, fit_scale: bool = False) -> CircleFit:
    """Circle fit that uses the joint readings: the point at reading q_k is on
    the circle at angle ``s q_k + φ``.

    With ``s = 1`` the least-squares cost depends on the data only through
    ``DᵀD`` and ``DᵀP`` (D = [1, cos q, sin q]), so the constrained fit costs
    one pass over the points whatever their number, and has a closed form
    (``_constrained_sweep``).

    Args:
        points: (N, 3) measured points [m], N >= 3.
        q: (N,) readings of the swept joint [rad].
        fit_scale: Also fit the scale ``s`` (an encoder-scale or gear-ratio
            error shows as ``s != 1``); otherwise ``s = 1``.
    """
    points = np.asarray(points, dtype=float)
    q = np.asarray(q, dtype=float)
    gram, cross = _sweep_moments(points, q)
    lin = np.linalg.solve(gram, cross)
    if not fit_scale:
        center, u, v, radius = _constrained_sweep(gram, lin)
        n = np.cross(u, v)
        res = _orthogonal_residuals(points, center, n, radius)
        return CircleFit(center, n, radius, u, res, _arc(q), 1.0, "sweep")

    c, a, b = lin
    normal = np.cross(a, b)
    normal /= np.linalg.norm(normal)
    radius0 = 0.5 * (np.linalg.norm(a) + np.linalg.norm(b))
    u0 = a / np.linalg.norm(a)
    v0 = np.cross(normal, u0)
    scale_len = max(radius0, 1e-9)
    x0 = np.array([0, 0, 0, 0, 0, 0, radius0 / scale_len, 1.0])

    def residuals(x):
        cc, u, v, _, r = _sweep_model(x[:7], c, u0, v0, normal, scale_len)
        ang = x[7] * q[:, None]
        return ((cc + r * (np.cos(ang) * u + np.sin(ang) * v) - points) / scale_len).ravel()

    from scipy.optimize import least_squares  # lazy: scipy.optimize takes ~0.3 s to import

    sol = least_squares(residuals, x0, method="lm", xtol=1e-15, ftol=1e-15)
    center, u, _, n, radius = _sweep_model(sol.x[:7], c, u0, v0, normal, scale_len)
    res = _orthogonal_residuals(points, center, n, float(radius))
    return CircleFit(center, n, float(radius), u, res, _arc(q), float(sol.x[7]), "sweep")


def joint_scale(points: np.ndarray, q: np.ndarray, fit: CircleFit) -> tuple[float, float]:
    """Ratio of turned angle to joint reading, and its standard deviation.

    One Gauss-Newton step from ``fit`` (which assumes ratio 1) on all the
    sweep model's parameters at once: centre, frame rotation, radius and the
    ratio ``s``. A gear-ratio or encoder-scale error shows as ``s != 1``.

    Args:
        points: (N, 3) measured points [m].
        q: (N,) readings of the swept joint [rad].
        fit: A circle fit of these points.

    Returns:
        (s, σ_s), σ_s from the residuals' scatter (NaN with too few points).
    """
    points = np.asarray(points, dtype=float)
    q = np.asarray(q, dtype=float)
    u, n = fit.zero_direction, fit.normal
    v = np.cross(n, u)
    r = fit.radius
    # Point k's Jacobian (columns: centre (3), small rotation w (3: d(arm) = w × arm),
    # radius (1), scale (1)) is J_k = Σ_m φ_m(q_k) E_m with φ = (1, cos q, sin q,
    # q cos q, q sin q) and constant (3, 8) blocks E_m, so JᵀJ and Jᵀr come from
    # the (5, 5) and (5, 3) moments of φ: no (3N, 8) Jacobian is formed.
    cos, sin = np.cos(q), np.sin(q)
    phi = np.column_stack([np.ones_like(q), cos, sin, q * cos, q * sin])
    model = np.array([fit.center, r * u, r * v, np.zeros(3), np.zeros(3)])  # p = φ · model
    resid = points - phi @ model
    blocks = np.zeros((5, 3, 8))
    blocks[0, :, :3] = np.eye(3)
    blocks[1, :, 3:6], blocks[1, :, 6] = -skew(r * u), u
    blocks[2, :, 3:6], blocks[2, :, 6] = -skew(r * v), v
    blocks[3, :, 7] = r * v
    blocks[4, :, 7] = -r * u
    gram = phi.T @ phi
    normal_matrix = np.einsum("ab,aij,bik->jk", gram, blocks, blocks)
    step = np.linalg.lstsq(normal_matrix, np.einsum("aij,ai->j", blocks, phi.T @ resid), rcond=None)[0]
    dof = 3 * len(q) - 8
    if dof <= 0:
        return 1.0 + float(step[7]), float("nan")
    after = points - phi @ (model + blocks @ step)
    sigma2 = float(np.sum(after**2)) / dof
    cov = np.linalg.pinv(normal_matrix) * sigma2
    return 1.0 + float(step[7]), float(np.sqrt(cov[7, 7]))


def fit_circle(points: np.ndarray, q: np.ndarray | None, method: str = "sweep") -> CircleFit:
    """Fit one sweep with ``method`` in ``METHODS``; ``q`` None for a points-only
    sweep (``"sweep"`` then fits geometrically)."""
    if q is None and method == "sweep":
        method = "geometric"
    if method == "algebraic":
        return fit_circle_algebraic(points, q)
    if method == "geometric":
        return fit_circle_geometric(points, q)
    if method == "sweep":
        return fit_sweep(points, q)
    raise ValueError(f"unknown circle fit {method!r}; use one of {METHODS}")
