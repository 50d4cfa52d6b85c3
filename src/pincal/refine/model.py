"""The model the joint refinement fits: a product of exponentials on the zero-reading axes.

A revolute chain is its joint axes at zero readings, the measured point and
the base plane, all in the device frame. The measured point at readings q is

    x(q) = T_1(q_1) T_2(q_2) … T_n(q_n) p

where ``T_i(θ)`` turns by ``θ`` right-handed about joint i's axis at zero
readings (the line through ``c_i`` along ``ω_i``) and ``p`` is the measured
point at zero readings. A base point ``x`` is seen through its signed
distance ``n · (x - c_B)`` to the base plane (unit normal ``n`` through ``c_B``).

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
its own. The joint zero offsets are not parameters either: they are where the
axes and the point sit at zero readings, and come out as the DH θ's. The
Jacobians are analytic (a loop over joints, none over points); tests check
them against finite differences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..calibration import Calibration
from ..geometry import cross_columns, perpendicular_basis, rotation_about, skew, turn_columns
from ..identify import undo_readings
from ..lines import Line, Plane

__all__ = ["AxisModel", "parameter_names"]


def _apply(rot: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """(3, N) rotations ``rot`` (3, 3, N) applied to the constant vector ``vec`` (3,)."""
    return rot[:, 0] * vec[0] + rot[:, 1] * vec[1] + rot[:, 2] * vec[2]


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
            rot, shift = undo_readings(cal.axes[:j], cal.locks[j])
            anchors.append(axis.project(rot @ np.asarray(circle.center, dtype=float) + shift))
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
        cos, sin = np.cos(q.T), np.sin(q.T)
        y = np.repeat(self.point[:, None], len(q), axis=1)  # (3, N)
        for i in range(self.n_joints - 1, -1, -1):
            c = self.anchors[i][:, None]
            y = turn_columns(self.directions[i], cos[i], sin[i], y - c) + c
        return y.T.copy()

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
        x, jac = self.columns(q)
        return x.T.copy(), np.transpose(jac, (2, 1, 0))

    def columns(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
            skew_w = skew(w)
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
            jac[4 * i], jac[4 * i + 1] = cross_columns(jac[4 * i + 2], arm), cross_columns(jac[4 * i + 3], arm)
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
