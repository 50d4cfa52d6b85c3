"""Least-squares refinement of the whole kinematic model on every point, and its uncertainty.

The circle point analysis fits each sweep alone. ``refine`` fits one model
of the whole robot to every measured row at once (sweep, pose and base rows
alike), started from the circle point result, and reports how well the data
determine it: the covariance of the fitted parameters, the standard deviation
of every DH parameter, and the predicted position error of the calibrated
robot over its workspace.

The model (product of exponentials on the zero-reading axes, device frame):

    x(q) = T_1(q_1) T_2(q_2) … T_n(q_n) p

where ``T_i(θ)`` turns by ``θ`` right-handed about joint i's axis at zero
readings (the line through ``c_i`` along ``ω_i``) and ``p`` is the measured
point at zero readings. A sweep or pose row has the 3 residuals
``x(q) - x_measured``; a base row has 1, its signed distance ``n · (x - c_B)``
to the base plane (normal ``n`` through ``c_B``): the in-plane position of a
base point is unknown and carries no information. Every residual has the same
variance σ² (device noise per coordinate), so the fit is unweighted.

Parameters (4n + 6), local coordinates about the current model, in this order:

- per joint i: ``axis tilt u``, ``axis tilt v`` [rad], a rotation of the
  axis by ``t_u u_i + t_v v_i`` about its anchor ``c_i``; ``axis shift u``,
  ``axis shift v`` [m], a move of the anchor by ``s_u u_i + s_v v_i``. The
  basis ``(u_i, v_i, ω_i)`` is right-handed, ``u_i`` from
  ``perpendicular_basis(ω_i)``;
- ``point: x, y, z`` [m], the measured point at zero readings (device frame);
- ``base plane: tilt u, tilt v`` [rad] about its anchor, ``offset`` [m] along
  its normal.

A line has four degrees of freedom, so this parameterisation has no gauge of
its own: the freedoms a per-link SE(3) parameterisation would have to fix
(each link frame's position along and rotation about its own joint axis, and
the base frame's position in the plane and heading, which no measurement
sees) are not parameters here. They are listed in ``Refinement.fixed`` as
``gauge`` and ``convention`` entries, with what fixes them. The joint zero
offsets are not separate parameters either: they are where the axes and the
point sit at zero readings, and come out as the DH θ's.

Directions the data do not determine (e.g. the tilt of the base plane about
the line of collinear base points) are found from the information matrix
``JᵀJ`` at the start (Jacobi-scaled, pivoted QR), held at their start values,
and listed in ``fixed`` as ``unidentified``; every reported quantity they
move gets an infinite standard deviation instead of an arbitrary value.

The solver is Levenberg–Marquardt (Marquardt's scaling, Nielsen's damping
update) on the normal equations ``JᵀJ δ = -Jᵀr``; it stops when the
Gauss–Newton step left is below ``STEP_TOLERANCE`` standard deviations. The
Jacobian is analytic (a loop over joints, none over points); tests check it
against finite differences. A million-row file never forms its Jacobian:

- a sweep (all joints but one locked) is reduced once to sufficient
  statistics: its points and Jacobian rows are affine in
  ``(1, cos q_j, sin q_j)``, so each iteration evaluates the model at three
  virtual readings per sweep, whatever the number of rows;
- other point rows (poses) are accumulated in chunks of ``CHUNK_ROWS``; with
  more than one chunk of them, a warm start on one evenly spread chunk comes
  first, so that the passes over all of them are few (two, typically).

The covariance ``σ² (JᵀJ)⁻¹`` gives the standard deviation of every DH
parameter (central differences of the map axes → DH parameters, the one
``identify.assemble`` applies) and the predicted position error of the
calibrated point in the identified base frame B, the frame in which the
calibrated robot is compared with the truth (``identify.truth_points``).
"""

from __future__ import annotations

import dataclasses
import functools
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import qr

from .dh import extract_chain
from .errors import IdentificationError, PincalWarning
from .identify import Calibration, assemble
from .kinematics import rotation_about
from .lines import Line, Plane
from .measurements import BASE, POSE, Measurements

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


def noise_sigma(noise: float, noise_kind: str = "uniform") -> float:
    """σ per coordinate [m] of device noise ``noise`` [m]: a half-width
    (uniform, σ = noise/√3) or σ itself (gaussian)."""
    if noise_kind == "uniform":
        return float(noise) / np.sqrt(3.0)
    if noise_kind == "gaussian":
        return float(noise)
    raise ValueError(f"unknown noise kind {noise_kind!r}; use one of {NOISE_KINDS}")


def perpendicular_basis(direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u, v): unit vectors with ``(u, v, direction)`` right-handed orthonormal."""
    d = np.asarray(direction, dtype=float)
    helper = np.eye(3)[np.argmin(np.abs(d))]
    u = np.cross(helper, d)
    u /= np.linalg.norm(u)
    return u, np.cross(d, u)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` for (3,) or (N, 3) arrays, broadcast."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _apply(rot: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """(3, N) rotations ``rot`` (3, 3, N) applied to the constant vector ``vec`` (3,)."""
    return rot[:, 0] * vec[0] + rot[:, 1] * vec[1] + rot[:, 2] * vec[2]


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` for component-major (3, N) arrays."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _turn(axis: np.ndarray, cos: np.ndarray, sin: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """(N, 3) vectors ``vec`` (N, 3) turned about the unit ``axis`` (3,) by angles given as cos, sin (N,)."""
    along = (vec @ axis)[:, None] * axis
    return (vec - along) * cos[:, None] + _cross(axis, vec) * sin[:, None] + along


@dataclass(frozen=True, eq=False)
class AxisModel:
    """A revolute chain as its joint axes at zero readings, the measured point and the base plane.

    All in the device frame. See the module docstring for the model and its
    local parameters (``retract``, ``point_jacobian``).

    Attributes:
        directions: (n, 3) unit axis directions, oriented as the joints turn.
        anchors: (n, 3) a point on each axis [m]: the axis tilts about it.
        point: (3,) measured point at zero readings [m].
        plane_normal: (3,) unit normal of the base plane, towards the robot.
        plane_anchor: (3,) a point on the base plane [m]: the plane tilts about it.
    """

    directions: np.ndarray
    anchors: np.ndarray
    point: np.ndarray
    plane_normal: np.ndarray
    plane_anchor: np.ndarray

    @classmethod
    def from_calibration(cls, cal: Calibration) -> "AxisModel":
        """The model of a calibration: its zero-reading axes, point and base plane.

        Anchors: on each axis, the centre of its sweep's circle carried back
        to zero readings (where the data hold the axis best); on the plane,
        the point nearest the base points' centroid.
        """
        point = np.array(cal.identified.frames[-1][:3, 3], dtype=float)
        directions = np.array([a.direction for a in cal.axes], dtype=float)
        anchors = []
        for j, (axis, circle) in enumerate(zip(cal.axes, cal.circles)):
            centre = np.asarray(circle.center, dtype=float)
            for i in range(j):
                if cal.locks[j][i] != 0.0:
                    rot = rotation_about(cal.axes[i].direction, -cal.locks[j][i])
                    foot = cal.axes[i].point
                    centre = rot @ (centre - foot) + foot
            anchors.append(axis.project(centre))
        anchors = np.array(anchors)
        plane = cal.base_plane
        base = cal.measurements.points[cal.measurements.base_rows()]
        centroid = base.mean(axis=0) if len(base) else plane.offset * plane.normal
        anchor = centroid - plane.signed_distance(centroid) * plane.normal
        return cls(directions, anchors, point, np.array(plane.normal, dtype=float), anchor)

    @property
    def n_joints(self) -> int:
        return len(self.directions)

    @property
    def n_params(self) -> int:
        return 4 * self.n_joints + 6

    def axes(self) -> list[Line]:
        """The zero-reading axes as lines (device frame)."""
        return [Line.through(c, d) for c, d in zip(self.anchors, self.directions)]

    def plane(self) -> Plane:
        """The base plane (device frame), normal towards the robot."""
        return Plane(self.plane_normal.copy(), float(self.plane_normal @ self.plane_anchor))

    def bases(self) -> np.ndarray:
        """(n + 1, 2, 3) the (u, v) basis of each axis, then of the plane normal."""
        dirs = list(self.directions) + [self.plane_normal]
        return np.array([perpendicular_basis(d) for d in dirs])

    def retract(self, delta: np.ndarray) -> "AxisModel":
        """The model moved by the local parameters ``delta`` (4n + 6,) [rad, m]."""
        delta = np.asarray(delta, dtype=float)
        n = self.n_joints
        basis = self.bases()
        directions, anchors = self.directions.copy(), self.anchors.copy()
        for i in range(n):
            tu, tv, su, sv = delta[4 * i: 4 * i + 4]
            u, v = basis[i]
            w = tu * u + tv * v
            angle = np.linalg.norm(w)
            if angle > 0:
                directions[i] = rotation_about(w / angle, angle) @ directions[i]
            directions[i] /= np.linalg.norm(directions[i])
            anchors[i] = anchors[i] + su * u + sv * v
        point = self.point + delta[4 * n: 4 * n + 3]
        tu, tv, offset = delta[4 * n + 3:]
        u, v = basis[n]
        w = tu * u + tv * v
        angle = np.linalg.norm(w)
        normal = rotation_about(w / angle, angle) @ self.plane_normal if angle > 0 else self.plane_normal.copy()
        normal /= np.linalg.norm(normal)
        return AxisModel(directions, anchors, point, normal, self.plane_anchor + offset * self.plane_normal)

    def predict(self, q: np.ndarray) -> np.ndarray:
        """(N, 3) measured point at readings ``q`` (N, n) [rad], device frame [m]."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        cos, sin = np.cos(q), np.sin(q)
        y = np.broadcast_to(self.point, (len(q), 3))
        for i in range(self.n_joints - 1, -1, -1):
            c = self.anchors[i]
            y = _turn(self.directions[i], cos[:, i], sin[:, i], y - c) + c
        return np.array(y)

    def point_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured point and its Jacobian at readings ``q`` (N, n) [rad].

        Returns:
            (x (N, 3) [m], J (N, 3, 4n + 6) = ∂x/∂delta [m/rad, 1]); the
            plane columns are zero.

        Axis i moved by the small rigid motion ``ε(y) = w × (y - c_i) + s``
        changes ``T_i`` into ``ε ∘ T_i - R_i ε`` to first order; carried to
        the current configuration, ``∂x = (G_{<i} - G_{≤i}) w × (x - a_i) +
        (G_{<i} - G_{≤i}) s``, with ``G_{<i}`` the rotation of the joints
        before i and ``a_i`` the anchor where those joints have moved it.
        """
        x, jac = self._columns(q)
        return x.T.copy(), np.transpose(jac, (2, 1, 0))

    def _columns(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """As ``point_jacobian``, component-major for speed: x (3, N), J (4n + 6, 3, N).

        Rotations are (3, 3, N) arrays, so that every operation runs on
        contiguous rows of N numbers.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n_rows, n = len(q), self.n_joints
        cos, sin = np.cos(q.T), np.sin(q.T)
        basis = self.bases()
        jac = np.zeros((self.n_params, 3, n_rows))
        rot, shift = None, None  # G_{<i} (3, 3, N) and the translation (3, N)
        moved = []
        for i in range(n):
            w, c = self.directions[i], self.anchors[i]
            u, v = basis[i]
            ci, si = cos[i], sin[i]
            if rot is None:
                big_u, big_v, anchor = u[:, None], v[:, None], np.repeat(c[:, None], n_rows, axis=1)
            else:
                big_u, big_v, anchor = _apply(rot, u), _apply(rot, v), _apply(rot, c) + shift
            # (G_{<i} - G_{≤i}) u and v, with R_i u = cos u + sin v, R_i v = cos v - sin u.
            d_u = (1.0 - ci) * big_u - si * big_v
            d_v = (1.0 - ci) * big_v + si * big_u
            jac[4 * i + 2], jac[4 * i + 3] = d_u, d_v
            moved.append(anchor)
            # G_{≤i} = G_{<i} R_i, R_i = cos I + (1 - cos) w wᵀ + sin [w]×.
            skew_w = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
            if rot is None:
                rot = (np.eye(3)[:, :, None] * ci + np.outer(w, w)[:, :, None] * (1.0 - ci)
                       + skew_w[:, :, None] * si)
            else:
                rot_w = _apply(rot, w)
                rot_k = np.stack([_apply(rot, skew_w[:, b]) for b in range(3)], axis=1)
                rot = rot * ci + (rot_w * (1.0 - ci))[:, None, :] * w[None, :, None] + rot_k * si
            shift = anchor - _apply(rot, c)
        x = _apply(rot, self.point) + shift
        for i, anchor in enumerate(moved):
            arm = x - anchor
            jac[4 * i], jac[4 * i + 1] = _cross_rows(jac[4 * i + 2], arm), _cross_rows(jac[4 * i + 3], arm)
        jac[4 * n: 4 * n + 3] = np.moveaxis(rot, 1, 0)
        return x, jac

    def base_jacobian(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances (M,) [m] of base ``points`` (M, 3) to the plane, and
        their Jacobian (M, 3) with respect to the plane's parameters (tilt u,
        tilt v, offset), the last 3 of the model's; the others do not enter."""
        d = np.asarray(points, dtype=float) - self.plane_anchor
        u, v = perpendicular_basis(self.plane_normal)
        # Tilt by t about e turns n into n + t e × n: u × n = -v, v × n = u.
        jac = np.column_stack([-(d @ v), d @ u, -np.ones(len(d))])
        return d @ self.plane_normal, jac


def parameter_names(joint_names: tuple[str, ...]) -> tuple[str, ...]:
    """The 4n + 6 names of ``AxisModel``'s local parameters, in order."""
    names = []
    for j in joint_names:
        names += [f"{j}: axis tilt u", f"{j}: axis tilt v", f"{j}: axis shift u", f"{j}: axis shift v"]
    names += ["point: x", "point: y", "point: z", "base plane: tilt u", "base plane: tilt v", "base plane: offset"]
    return tuple(names)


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


def _scaled(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Jacobi scaling: (D⁻¹ A D⁻¹, D) with D = √diag(A) (1 where zero)."""
    d = np.sqrt(np.clip(np.diag(matrix), 0.0, None))
    d[d == 0] = 1.0
    return matrix / np.outer(d, d), d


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


def _dh_vector(model: AxisModel, kinds: tuple[str, ...], heading_angle: float) -> tuple[np.ndarray, np.ndarray]:
    """(DH parameters b, θ, a, α, β (n each) and base tilt (2), stacked; base frame B (4, 4)) of ``model``."""
    chain = extract_chain(model.axes(), model.plane(), model.point, list(kinds), heading_angle=heading_angle)
    p = chain.params
    return np.concatenate([p.b, p.theta, p.a, p.alpha, p.beta, p.base_tilt]), chain.base


def _is_angle_mask(n: int) -> np.ndarray:
    mask = np.ones(5 * n + 2, dtype=bool)
    mask[:n] = False           # b
    mask[2 * n: 3 * n] = False  # a
    return mask


def _wrap(x: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * x))


def _derived_jacobians(model: AxisModel, kinds, heading_angle: float, directions: np.ndarray, q: np.ndarray):
    """Derivatives along each of ``directions`` (k, p) of the DH vector and
    of the measured point at readings ``q`` (N, n) in the identified base frame B.

    The DH vector and B (which moves with the plane, axis 1 and the heading
    convention) by central differences; the device-frame point analytically:
    ``x_B = R_Bᵀ (x - t_B)``, so ``∂x_B = ∂R_Bᵀ (x - t_B) + R_Bᵀ (∂x - ∂t_B)``.

    Returns: (∂DH (5n+2, k) [m or rad per unit], ∂x_B (N, 3, k) [m per unit]).
    """
    n = model.n_joints
    angle = _is_angle_mask(n)
    d_dh = np.empty((5 * n + 2, len(directions)))
    d_base = np.empty((len(directions), 4, 4))
    for k, direction in enumerate(directions):
        dh_p, base_p = _dh_vector(model.retract(_STEP * direction), kinds, heading_angle)
        dh_m, base_m = _dh_vector(model.retract(-_STEP * direction), kinds, heading_angle)
        diff = dh_p - dh_m
        diff[angle] = _wrap(diff[angle])
        d_dh[:, k] = diff / (2 * _STEP)
        d_base[k] = (base_p - base_m) / (2 * _STEP)
    if len(q) == 0 or len(directions) == 0:
        return d_dh, np.zeros((len(q), 3, len(directions)))
    _, base = _dh_vector(model, kinds, heading_angle)
    x, jac = model._columns(q)                              # (3, N), (p, 3, N)
    d_dev = np.einsum("kp,pcn->knc", directions, jac)       # (k, N, 3)
    rel = x.T - base[:3, 3]
    d_x = rel @ d_base[:, :3, :3] + (d_dev - d_base[:, None, :3, 3]) @ base[:3, :3]
    return d_dh, np.moveaxis(d_x, 0, -1)


@dataclass(frozen=True, eq=False)
class _Uncertainty:
    """Covariance of a model's parameters and what follows from it (shared by refine and plan)."""

    model: AxisModel
    kinds: tuple[str, ...]
    heading_angle: float
    names: tuple[str, ...]
    free: np.ndarray          # (p,) bool
    information: np.ndarray   # (G, p, p) Σ JᵀJ per group (no 1/σ²)
    group_names: tuple[str, ...]
    group_rows: np.ndarray    # (G,) rows per group
    sigma: float              # [m]
    lower: np.ndarray
    upper: np.ndarray
    evaluation: np.ndarray | None = None  # (N, n) default configurations for predictions [rad]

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
        for k in np.flatnonzero(~self.free):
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
        d_dh, d_x = _derived_jacobians(self.model, self.kinds, self.heading_angle, both, q)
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
        _, _, x_free, x_null = self.derivatives(q)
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
    scaled, d = _scaled(total[np.ix_(f, f)])
    return sigma**2 * np.linalg.inv(scaled) / np.outer(d, d)


def _error_from(d_free, d_null, covariance, draws: int = _MAX_DRAWS) -> ErrorPrediction:
    """Predicted error from the base-frame point Jacobians (N, 3, p_free) and (N, 3, k)."""
    n_conf = d_free.shape[0]
    if d_null.size and np.abs(d_null).max() > _SENSITIVITY_TOLERANCE:
        return ErrorPrediction(np.inf, np.inf, np.full(n_conf, np.inf))
    values, vectors = np.linalg.eigh(0.5 * (covariance + covariance.T))
    root = vectors * np.sqrt(np.clip(values, 0.0, None))  # root @ root.T = covariance
    mapped = d_free @ root                                 # (N, 3, p_free)
    per_pose = np.sqrt(np.sum(mapped**2, axis=(1, 2)))
    rms = float(np.sqrt(np.mean(per_pose**2)))
    expected_max = float(per_pose.max())
    if draws:
        z = np.random.default_rng(0).standard_normal((root.shape[1], draws))
        errors = np.linalg.norm(mapped @ z, axis=1)        # (N, draws)
        expected_max = float(errors.max(axis=0).mean())
    return ErrorPrediction(rms, expected_max, per_pose)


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


def _std_table(std: dict[str, np.ndarray], joint_names: tuple[str, ...]) -> list[str]:
    """Rows of standard deviations per DH parameter, mm and degrees (base tilt: α = γ, β = δ)."""
    def fmt(v, scale):
        return f"{v * scale:>10.4g}" if np.isfinite(v) else f"{'inf':>10}"

    rows = ("base tilt", *joint_names)
    width = max(len(r) for r in rows) + 2
    lines = [f"{'std of':<{width}}{'b [mm]':>10}{'θ [deg]':>10}{'a [mm]':>10}{'α [deg]':>10}{'β [deg]':>10}"]
    for k, row in enumerate(rows):
        lines.append(
            f"{row:<{width}}" + fmt(std["b"][k], 1e3) + fmt(std["theta"][k], 180 / np.pi) + fmt(std["a"][k], 1e3)
            + fmt(std["alpha"][k], 180 / np.pi) + fmt(std["beta"][k], 180 / np.pi)
        )
    return lines


#: Convergence: the Gauss–Newton step left is below this many standard deviations.
STEP_TOLERANCE = 1e-2
#: ... or it would change the residuals by less than this RMS [m] (noise-free data).
_RESIDUAL_FLOOR = 1e-14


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
