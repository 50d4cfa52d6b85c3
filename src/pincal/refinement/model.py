"""The model the joint refinement fits: a product of exponentials on the zero-reading axes.

A revolute chain is its joint axes at zero readings, the measured points
(one per target) and the base plane, all in the device frame. Target t's
point at readings q is

    x(q) = T_1(q_1) T_2(q_2) … T_n(q_n) p_t

where ``T_i(θ)`` turns by ``θ`` right-handed about joint i's axis at zero
readings (the line through ``c_i`` along ``ω_i``) and ``p_t`` is the point
at zero readings. A base point ``x`` is seen through its signed
distance ``n · (x - c_B)`` to the base plane (unit normal ``n`` through ``c_B``).

Parameters (4n + 3T + m + 3), local coordinates about the current model, in this order:

- per joint i: ``axis tilt u``, ``axis tilt v`` [rad], a rotation of the
  axis by ``t_u u_i + t_v v_i`` about its anchor ``c_i``; ``axis shift u``,
  ``axis shift v`` [m], a move of the anchor by ``s_u u_i + s_v v_i``. The
  basis ``(u_i, v_i, ω_i)`` is right-handed, ``u_i`` from
  ``perpendicular_basis(ω_i)``;
- per target t: ``point: x, y, z`` [m], its point at zero readings (device frame);
- with a joint error model (``robot.joint_errors``), its m coefficients: the
  model angle of joint i is then ``q_i + Δ_i(q)``, ``Δ = Σ_m β_m column_m(q)``
  on the joint owning column m (their values depend on the readings alone);
- ``base plane: tilt u, tilt v`` [rad] about its anchor, ``offset`` [m] along
  its normal.

A line has four degrees of freedom, so this parameterisation has no gauge of
its own. The joint zero offsets are not parameters either: they are where the
axes and the point sit at zero readings, and come out as the DH θ's. The
Jacobians are analytic (a loop over joints, none over points); tests check
them against finite differences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry.kinematics import undo_readings
from ..geometry.lines import Line, Plane
from ..geometry.spatial import cross3, norm3, perpendicular_basis, turn_columns
from ..identification.calibration import Calibration
from ..robot.joint_errors import JointErrorBasis
from ..util.arrays import distinct

__all__ = ["AxisModel", "parameter_names"]


def _cross_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """``out = a × b`` column by column, (..., 3, N) each (the components on axis -2)."""
    np.multiply(a[..., 1, :], b[..., 2, :], out=out[..., 0, :])
    out[..., 0, :] -= a[..., 2, :] * b[..., 1, :]
    np.multiply(a[..., 2, :], b[..., 0, :], out=out[..., 1, :])
    out[..., 1, :] -= a[..., 0, :] * b[..., 2, :]
    np.multiply(a[..., 0, :], b[..., 1, :], out=out[..., 2, :])
    out[..., 2, :] -= a[..., 1, :] * b[..., 0, :]


@dataclass(frozen=True, eq=False)
class AxisModel:
    """A revolute chain as its joint axes at zero readings, the measured point and the base plane.

    All in the device frame. See the module docstring for the model and its
    local parameters (``retract``, ``point_jacobian``).

    Attributes:
        directions: (n, 3) unit axis directions, oriented as the joints turn.
        anchors: (n, 3) a point on each axis [m]: the axis tilts about it.
        points: (T, 3) each target's point at zero readings [m].
        plane_normal: (3,) unit normal of the base plane, towards the robot.
        plane_anchor: (3,) a point on the base plane [m]: the plane tilts about it.
        errors: The joint error model's columns, or ``None`` (rigid joints).
        error_coef: (m,) its coefficients (``errors.names`` order), or ``None``.
    """

    directions: np.ndarray
    anchors: np.ndarray
    points: np.ndarray
    plane_normal: np.ndarray
    plane_anchor: np.ndarray
    errors: JointErrorBasis | None = None
    error_coef: np.ndarray | None = None

    @classmethod
    def from_calibration(cls, cal: Calibration, errors: JointErrorBasis | None = None) -> AxisModel:
        """The model of a calibration: its zero-reading axes, points and base plane.

        Anchors: on each axis, the centre of its first sweep's first circle
        carried back to zero readings (where the data hold the axis best;
        a joint without a sweep: its axis's point nearest the origin); on
        the plane, the point nearest the base points' centroid. With ``errors``, their
        coefficients start at zero.
        """
        n = cal.robot.n_joints
        points = cal.predict_device(np.zeros((cal.points_in_last.shape[0], n)), np.arange(len(cal.points_in_last)))
        directions = np.array([a.direction for a in cal.axes], dtype=float)
        anchors = []
        for j, axis in enumerate(cal.axes):
            first = next((s for s in cal.sweeps if s.joint == j), None)
            if first is None:
                anchors.append(axis.point)
                continue
            rot, shift = undo_readings(cal.axes[:j], first.lock)
            anchors.append(axis.project(rot @ np.asarray(first.circles[0].center, dtype=float) + shift))
        anchors = np.array(anchors)
        plane = cal.base_plane
        base = cal.measurements.points[cal.measurements.base_rows()]
        centroid = base.mean(axis=0) if len(base) else plane.offset * plane.normal
        anchor = centroid - plane.signed_distance(centroid) * plane.normal
        coef = None if errors is None else np.zeros(errors.size)
        return cls(directions, anchors, points, np.array(plane.normal, dtype=float), anchor, errors, coef)

    @property
    def n_joints(self) -> int:
        return len(self.directions)

    @property
    def n_targets(self) -> int:
        return len(self.points)

    @property
    def n_errors(self) -> int:
        """m, the joint error coefficients (0 for rigid joints)."""
        return 0 if self.errors is None else self.errors.size

    @property
    def n_params(self) -> int:
        return 4 * self.n_joints + 3 * self.n_targets + self.n_errors + 3

    @property
    def error_columns(self) -> slice:
        """The parameter indices of the joint error coefficients."""
        start = 4 * self.n_joints + 3 * self.n_targets
        return slice(start, start + self.n_errors)

    def model_angles(self, q: np.ndarray, values: np.ndarray | None = None) -> np.ndarray:
        """(N, n) the model's joint angles at readings ``q`` (N, n) [rad]: ``q + Δ(q)``
        (``values``: the error columns at ``q``, ``errors.evaluate(q)``, if known)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if self.errors is None:
            return q
        return q + self.errors.delta(q, self.error_coef, values)

    @property
    def point(self) -> np.ndarray:
        """(3,) the first target's point at zero readings [m] (DH frame n+1 sits on it)."""
        return self.points[0]

    def point_columns(self, target: int) -> slice:
        """The parameter indices of target ``target``'s point."""
        start = 4 * self.n_joints + 3 * target
        return slice(start, start + 3)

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

    def retract(self, delta: np.ndarray) -> AxisModel:
        """The model moved by the local parameters ``delta`` (4n + 3T + m + 3,) [rad, m, ...]."""
        delta = np.asarray(delta, dtype=float)
        n = self.n_joints
        directions, anchors = self.directions.copy(), self.anchors.copy()
        for i in np.flatnonzero(delta[:4 * n].reshape(n, 4).any(axis=1)):  # the axes that move
            tu, tv, su, sv = delta[4 * i: 4 * i + 4]
            u, v = perpendicular_basis(directions[i])
            direction = _turned(directions[i], tu * u + tv * v)
            directions[i] = direction / norm3(direction)
            anchors[i] = anchors[i] + su * u + sv * v
        points = self.points + delta[4 * n: 4 * n + 3 * self.n_targets].reshape(-1, 3)
        tu, tv, offset = delta[-3:]
        if tu or tv:
            u, v = perpendicular_basis(self.plane_normal)
            normal = _turned(self.plane_normal, tu * u + tv * v)
            normal /= norm3(normal)
        else:
            normal = self.plane_normal.copy()
        coef = None if self.errors is None else self.error_coef + delta[self.error_columns]
        return AxisModel(directions, anchors, points, normal, self.plane_anchor + offset * self.plane_normal,
                         self.errors, coef)

    def predict(self, q: np.ndarray, target: np.ndarray | int = 0) -> np.ndarray:
        """(N, 3) the point of ``target`` (an index, or one per row (N,)) at readings
        ``q`` (N, n) [rad], device frame [m]."""
        q = self.model_angles(q)
        cos, sin = np.cos(q.T), np.sin(q.T)
        y = self.points[np.broadcast_to(np.asarray(target), (len(q),))].T.copy()  # (3, N)
        for i in range(self.n_joints - 1, -1, -1):
            c = self.anchors[i][:, None]
            y = turn_columns(self.directions[i], cos[i], sin[i], y - c) + c
        return y.T.copy()

    def point_jacobian(self, q: np.ndarray, target: np.ndarray | int = 0) -> tuple[np.ndarray, np.ndarray]:
        """A target's point and its Jacobian at readings ``q`` (N, n) [rad].

        Returns:
            (x (N, 3) [m], J (N, 3, 4n + 3T + m + 3) = ∂x/∂delta [m/rad, 1]); the
            plane columns and the other targets' are zero.

        Axis i moved by the small rigid motion ``ε(y) = w × (y - c_i) + s``
        changes ``T_i`` into ``ε ∘ T_i - R_i ε`` to first order; carried to
        the current configuration, ``∂x = (G_{<i} - G_{≤i}) w × (x - a_i) +
        (G_{<i} - G_{≤i}) s``, with ``G_{<i}`` the rotation of the joints
        before i and ``a_i`` the anchor where those joints have moved it.
        """
        x, jac = self.columns(q, target)[:2]
        return x.T.copy(), np.transpose(jac, (2, 1, 0))

    # Reads better whole: one pass down the chain on (3, N) rows, each step's turned basis feeding the
    # next; split, the halves would pass a dozen half-built arrays between them.
    def columns(self, q: np.ndarray, target: np.ndarray | int = 0, axes: bool = True,
                values: np.ndarray | None = None):
        """As ``point_jacobian``, component-major for speed: x (3, N), J (4n + 3T + m + 3, 3, N),
        and each joint's axis where the joints before it have moved it: directions
        and anchors, (n, 3, N) each (``None`` with ``axes=False``, which saves their copy).
        With joint errors, ``q`` are readings (``values``: the error columns there, if known), the
        chain turns by the model angles, and column m of the errors is ``t_j(x) value_m`` with
        ``t_j = ω_j × (x - a_j)`` the twist of its joint j.

        Every operation runs on contiguous rows of N numbers. No rotation is
        formed but the last: with ``B_i = (u_i, v_i, ω_i)`` axis i's basis and
        ``U, V, W`` its columns turned by ``G_{<i}``, ``G_{≤i} = (U', V', W) B_iᵀ``
        (``U' = cos U + sin V``, ``V' = cos V - sin U``), so axis i + 1's
        turned basis is ``(U', V', W) B_iᵀ B_{i+1}`` (a constant 3 × 3 matrix
        on the right), its moved anchor ``a_{i+1} = a_i + (U', V', W) B_iᵀ
        (c_{i+1} - c_i)``, and ``(G_{<i} - G_{≤i}) (u, v) = (U - U', V - V')``.
        """
        readings = np.atleast_2d(np.asarray(q, dtype=float))
        if self.errors is not None:
            values = self.errors.evaluate(readings) if values is None else values
            axes_asked, axes = axes, True
        q = self.model_angles(readings, values)
        target = np.broadcast_to(np.asarray(target), (len(q),))
        n_rows, n = len(q), self.n_joints
        cos, sin = np.cos(q.T), np.sin(q.T)
        frames = np.transpose(self.bases()[:n], (0, 2, 1))  # (n, 2, 3) -> (n, 3, 2): columns u, v
        frames = np.concatenate([frames, self.directions[:, :, None]], axis=2)  # (n, 3, 3): B_i
        jac = np.empty((self.n_params, 3, n_rows))
        jac[4 * n:] = 0.0
        moved = np.empty((n, 3, n_rows))  # a_i
        moved_directions = np.empty((n, 3, n_rows)) if axes else None
        # turned[k]: U', V', W of the current joint (k = 0, 1, 2), each (3, N); its columns times a
        # constant 3-vector (or 3 x 3 matrix) is one matrix product on the (3, 3N) view.
        turned = np.empty((3, 3, n_rows))
        flat = turned.reshape(3, -1)
        big = np.repeat(frames[0].T[:, :, None], n_rows, axis=2)  # (3, 3, N): U, V, W of axis 1
        moved[0] = self.anchors[0][:, None]
        for i in range(n):
            big_u, big_v = big[0], big[1]
            ci, si = cos[i], sin[i]
            np.multiply(big_u, ci, out=turned[0])
            turned[0] += si * big_v
            np.multiply(big_v, ci, out=turned[1])
            turned[1] -= si * big_u
            turned[2] = big[2]
            np.subtract(big_u, turned[0], out=jac[4 * i + 2])
            np.subtract(big_v, turned[1], out=jac[4 * i + 3])
            if axes:
                moved_directions[i] = big[2]
            if i + 1 < n:
                change = frames[i].T @ frames[i + 1]  # B_iᵀ B_{i+1}: big[b] = Σ_k change[k, b] turned[k]
                step = frames[i].T @ (self.anchors[i + 1] - self.anchors[i])
                np.matmul(change.T, flat, out=big.reshape(3, -1))
                np.add(moved[i], (step @ flat).reshape(3, n_rows), out=moved[i + 1])
        last = frames[n - 1]
        arm0 = last.T @ (self.points - self.anchors[n - 1]).T  # (3, T): B_nᵀ (p_t - c_n)
        if self.n_targets == 1:
            x = moved[n - 1] + (arm0[:, 0] @ flat).reshape(3, n_rows)
            # ∂x/∂p = G_{≤n}: its column a is (U', V', W) B_nᵀ e_a
            np.matmul(last, flat, out=jac[4 * n: 4 * n + 3].reshape(3, -1))
        else:
            k = arm0[:, target]  # (3, N)
            x = moved[n - 1] + turned[0] * k[0]
            x += turned[1] * k[1]
            x += turned[2] * k[2]
            point = (last @ flat).reshape(3, 3, n_rows)
            for t in distinct(target):
                mine = target == t
                jac[self.point_columns(int(t))][:, :, mine] = point[:, :, mine]
        arms = x - moved  # (n, 3, N)
        tilt_u, tilt_v = jac[0:4 * n:4], jac[1:4 * n:4]  # (n, 3, N) views: the tilt columns
        _cross_into(jac[2:4 * n:4], arms, tilt_u)
        _cross_into(jac[3:4 * n:4], arms, tilt_v)
        if self.errors is not None:
            twists = np.empty((n, 3, n_rows))
            _cross_into(moved_directions, arms, twists)
            for m, j in enumerate(self.errors.owner):
                np.multiply(twists[j], values[:, m], out=jac[self.error_columns.start + m])
            if not axes_asked:
                return x, jac, None, None
        if not axes:
            return x, jac, None, None
        return x, jac, moved_directions, moved

    def base_jacobian(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances (M,) [m] of base ``points`` (M, 3) to the plane, and
        their Jacobian (M, 3) with respect to the plane's parameters (tilt u,
        tilt v, offset), the last 3 of the model's; the others do not enter."""
        d = np.asarray(points, dtype=float) - self.plane_anchor
        u, v = perpendicular_basis(self.plane_normal)
        # Tilt by t about e turns n into n + t e × n: u × n = -v, v × n = u.
        jac = np.column_stack([-(d @ v), d @ u, -np.ones(len(d))])
        return d @ self.plane_normal, jac


def parameter_names(joint_names: tuple[str, ...], target_names: tuple[str, ...] = ("",),
                    error_names: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The 4n + 3T + m + 3 names of ``AxisModel``'s local parameters, in order (``error_names``: the
    joint error model's, ``JointErrorBasis.names``)."""
    names = []
    for j in joint_names:
        names += [f"{j}: axis tilt u", f"{j}: axis tilt v", f"{j}: axis shift u", f"{j}: axis shift v"]
    for t in target_names:
        point = f"point {t}" if t else "point"
        names += [f"{point}: x", f"{point}: y", f"{point}: z"]
    names += list(error_names)
    names += ["base plane: tilt u", "base plane: tilt v", "base plane: offset"]
    return tuple(names)


def _turned(v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(3,) ``v`` turned about ``w`` (3,) by ``|w|`` [rad] (Rodrigues), a new array."""
    angle = norm3(w)
    if angle == 0:
        return np.array(v, dtype=float)
    k = w / angle
    c, s = math.cos(angle), math.sin(angle)
    return v * c + cross3(k, v) * s + k * (float(k @ v) * (1.0 - c))
