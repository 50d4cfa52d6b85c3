"""Errors of the joints beyond the rigid geometry: compliance under gravity, and gear and encoder harmonics.

The model angle of chain joint j is its reading plus the encoder offset
(the DH θ, geometry) plus

    Δ_j(q) = c_j τ_j(q) + Σ_{k=1..K} (a_jk sin(k q_j) + b_jk cos(k q_j))

- ``compliance``: ``τ(q)`` [Nm] is the gravity torque of the nominal URDF's
  inertials plus a payload (Pinocchio's ``computeGeneralizedGravity``), ``c_j``
  [rad/Nm] the joint's compliance. A URDF without inertials (a DH table, a
  hand-written file) takes the *inertia-free* form (``compliance:free``):
  gravity torque is linear in the links' unknown first mass moments,
  ``τ_j(q) = Σ_b Y_jb(q) π_b`` with ``Y`` Pinocchio's joint torque regressor at
  rest (``computeJointTorqueRegressor(model, data, q, 0, 0)``) and ``π_b =
  (m, m c_x, m c_y, m c_z)`` of the body moved by joint b (any payload
  included), so ``c_j τ_j(q) = Σ_b Y_jb(q) (c_j π_b)``: a sum of sines and
  cosines of the cumulative joint angles with unknown coefficients. The
  columns ``Y_jb,k`` kept are those independent over 256 configurations
  drawn in the joint limits (seed 0, pivoted QR): the basis depends on the
  robot alone, not on a campaign.
- ``harmonics[:K]`` (K = 1 by default): the once- to K-per-turn errors of a
  joint's gear and encoder, ``a_jk``, ``b_jk`` [rad].

Every term is linear in its coefficient; a column's values ``∂Δ_j/∂β`` depend
on the readings alone (the nominal robot's gravity, not the identified one's:
the difference is second order). Joints whose torque never varies (a
vertical first axis) get no compliance column.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .dh_table import embedded_table
from .model import Robot

__all__ = [
    "AUTO_CANDIDATES", "MOMENTS", "JointErrorBasis", "JointErrorTerms", "JointErrors", "Payload",
    "check_payload", "column_name", "error_basis", "gravity_torques", "has_inertials", "parse_joint_errors",
]

#: Configurations that decide which inertia-free columns are independent, and their seed.
_BASIS_DRAWS, _BASIS_SEED = 256, 0
#: Relative size below which a column counts as zero or dependent.
_BASIS_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Payload:
    """A point mass carried by the last link.

    Attributes:
        mass: [kg], > 0.
        point: (3,) where it sits in the tip frame [m], or ``None``: at the
            (first) measured point.
    """

    mass: float
    point: tuple[float, float, float] | None = None

    @classmethod
    def parse(cls, text: str) -> Payload:
        """``KG`` or ``KG@X,Y,Z`` (the point in the tip frame [m]).

        Raises:
            ValueError: not a number, a mass not above zero or not finite, a point not three numbers.
        """
        mass_text, _, point_text = text.partition("@")
        try:
            mass = float(mass_text)
            point = None if not point_text else tuple(float(v) for v in point_text.split(","))
        except ValueError:
            raise ValueError(f"{text!r} is not KG or KG@X,Y,Z (numbers; the point in the tip frame [m])") from None
        if not np.isfinite(mass) or mass <= 0:
            raise ValueError(f"{text!r}: the mass must be a positive number of kilograms")
        if point is not None and (len(point) != 3 or not np.all(np.isfinite(point))):
            raise ValueError(f"{text!r}: the point must be three finite numbers X,Y,Z [m]")
        return cls(mass, point)

    def __str__(self) -> str:
        at = "the measured point" if self.point is None else f"({', '.join(f'{v:g}' for v in self.point)}) m"
        return f"{self.mass:g} kg at {at}"


@dataclass(frozen=True)
class JointErrorTerms:
    """Which joint error terms a model has.

    Attributes:
        compliance: ``None``, ``"inertials"`` (the URDF's, plus the payload) or ``"free"``
            (the inertia-free form).
        harmonics: K, the highest harmonic of each joint's angle (0: none).
    """

    compliance: str | None = None
    harmonics: int = 0

    @property
    def none(self) -> bool:
        return self.compliance is None and self.harmonics == 0

    def __str__(self) -> str:
        parts = []
        if self.compliance is not None:
            parts.append("compliance" if self.compliance == "inertials" else "compliance:free")
        if self.harmonics:
            parts.append("harmonics" if self.harmonics == 1 else f"harmonics:{self.harmonics}")
        return ",".join(parts) or "none"


#: What ``auto`` tries, simplest first.
AUTO_CANDIDATES = (
    JointErrorTerms(), JointErrorTerms("inertials"), JointErrorTerms(None, 1), JointErrorTerms("inertials", 1),
)


def parse_joint_errors(text: str) -> JointErrorTerms | str:
    """``--joint-errors`` as terms, or ``"auto"``: ``none``, ``compliance``, ``compliance:free``,
    ``harmonics[:K]`` (1 ≤ K ≤ 8), comma-separated, or ``auto``.

    Raises:
        ValueError: an unknown term (named with the known ones), a term twice, K out of range.
    """
    words = [w.strip() for w in text.split(",")]
    if words == ["auto"]:
        return "auto"
    if words == ["none"]:
        return JointErrorTerms()
    compliance, harmonics = None, 0
    for w in words:
        m = re.fullmatch(r"harmonics(?::(\d+))?", w)
        if w in ("compliance", "compliance:free"):
            if compliance is not None:
                raise ValueError(f"{text!r}: compliance given twice")
            compliance = "inertials" if w == "compliance" else "free"
        elif m:
            k = int(m.group(1) or 1)
            if harmonics or not 1 <= k <= 8:
                raise ValueError(f"{text!r}: harmonics given twice, or K not in 1..8")
            harmonics = k
        else:
            raise ValueError(f"unknown joint error term {w!r} in {text!r}: the terms are none, compliance, "
                             "compliance:free, harmonics[:K], comma-separated, or auto")
    return JointErrorTerms(compliance, harmonics)


def has_inertials(robot: Robot) -> bool:
    """Whether the URDF gives the chain's links masses (beyond the first joint). A URDF built from a
    DH table has none: its small inertials are placeholders (``Robot.placeholder_inertials``; read back
    from a file, its embedded table says so)."""
    if robot.placeholder_inertials or embedded_table(robot.urdf_path) is not None:
        return False
    return any(robot.model.inertias[j].mass > 0 for j in robot.joint_ids[1:])


def _payload_model(robot: Robot, payload: Payload | None, point_in_last: np.ndarray | None) -> pin.Model:
    """The nominal model with the payload on the last chain joint's body."""
    model = robot.model.copy()
    if payload is None:
        return model
    if payload.point is None:
        if point_in_last is None:
            raise ValueError("a payload at the measured point needs the measured point")
        lever = np.asarray(point_in_last, dtype=float)
    else:
        lever = robot.tip_placement().act(np.asarray(payload.point, dtype=float))
    last = robot.joint_ids[-1]
    model.inertias[last] = model.inertias[last] + pin.Inertia(payload.mass, lever, np.zeros((3, 3)))
    return model


def gravity_torques(robot: Robot, q: np.ndarray, payload: Payload | None = None,
                    point_in_last: np.ndarray | None = None) -> np.ndarray:
    """(N, n) the chain joints' gravity torques [Nm] at readings ``q`` (N, n) [rad]: the nominal
    URDF's inertials plus ``payload`` (``point_in_last`` (3,) [m] places one at the measured point)."""
    model = _payload_model(robot, payload, point_in_last)
    data = model.createData()
    idx_v = np.array([model.joints[j].idx_v for j in robot.joint_ids])
    q = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.empty((len(q), robot.n_joints))
    for i, row in enumerate(q):
        out[i] = pin.computeGeneralizedGravity(model, data, robot.full_configuration(row))[idx_v]
    return out


def _regressor_rows(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(N, n, n, 4) ``Y[j, b, k]``: joint j's gravity torque per unit of body b's mass (k = 0) and
    first mass moments (k = 1..3, in its joint frame) at readings ``q`` (N, n) [Nm/kg, N/kg]."""
    model, data = robot.model, robot.model.createData()
    idx_v = np.array([model.joints[j].idx_v for j in robot.joint_ids])
    cols = np.array([[10 * (b - 1) + k for k in range(4)] for b in robot.joint_ids])  # (n, 4)
    zero = np.zeros(model.nv)
    out = np.empty((len(q), robot.n_joints, robot.n_joints, 4))
    for i, row in enumerate(np.atleast_2d(q)):
        y = pin.computeJointTorqueRegressor(model, data, robot.full_configuration(row), zero, zero)
        out[i] = y[idx_v][:, cols]
    return out


def _draws(robot: Robot) -> np.ndarray:
    rng = np.random.default_rng(_BASIS_SEED)
    lower = np.maximum(robot.lower, -np.pi)
    upper = np.minimum(robot.upper, np.pi)
    return rng.uniform(lower, upper, size=(_BASIS_DRAWS, robot.n_joints))


@dataclass(frozen=True, eq=False)
class JointErrorBasis:
    """The columns of a joint error model: ``Δ(q) = Σ_m β_m column_m(q)`` on joint ``owner[m]``.

    Attributes:
        robot: The nominal robot the torques come from.
        terms: The terms chosen.
        payload: With ``compliance``: the payload, or ``None``.
        point_in_last: (3,) the measured point in the last joint frame [m] (a payload there).
        kinds: (m,) per column ``("compliance", j, 0)``, ``("harmonic sin"|"harmonic cos", j, k)``
            or ``("gravity", j, 4 b + k)`` (inertia-free: body b's k-th regressor column).
        without_torque: Joints given no compliance column: their torque never varies.
    """

    robot: Robot
    terms: JointErrorTerms
    payload: Payload | None
    point_in_last: np.ndarray | None
    kinds: tuple[tuple[str, int, int], ...]
    without_torque: tuple[str, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "kinds", tuple(tuple(k) for k in self.kinds))
        if self.point_in_last is not None:
            object.__setattr__(self, "point_in_last", np.asarray(self.point_in_last, dtype=float))

    @property
    def names(self) -> tuple[str, ...]:
        """(m,) ``"joint: compliance"``, ``"joint: harmonic 2 sin"``, ``"joint: gravity <body> m·x"``."""
        return tuple(column_name(self.robot.joint_names, kind) for kind in self.kinds)

    @property
    def owner(self) -> np.ndarray:
        """(m,) the chain joint each column moves."""
        return np.array([k[1] for k in self.kinds], dtype=int)

    @property
    def size(self) -> int:
        return len(self.kinds)

    def evaluate(self, q: np.ndarray) -> np.ndarray:
        """(N, m) each column's value at readings ``q`` (N, n) [rad]: τ_j [Nm], sin/cos, Y [Nm/kg ...]."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        out = np.empty((len(q), self.size))
        kinds = [k[0] for k in self.kinds]
        torque = gravity_torques(self.robot, q, self.payload, self.point_in_last) if "compliance" in kinds else None
        regressor = _regressor_rows(self.robot, q).reshape(len(q), self.robot.n_joints, -1) \
            if "gravity" in kinds else None
        for m, (kind, j, k) in enumerate(self.kinds):
            if kind == "compliance":
                out[:, m] = torque[:, j]
            elif kind == "gravity":
                out[:, m] = regressor[:, j, k]
            else:
                out[:, m] = (np.sin if kind == "harmonic sin" else np.cos)(k * q[:, j])
        return out

    def delta(self, q: np.ndarray, coef: np.ndarray, values: np.ndarray | None = None) -> np.ndarray:
        """(N, n) ``Δ(q)`` [rad] with coefficients ``coef`` (m,) (``values``: ``evaluate(q)`` if known)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        values = self.evaluate(q) if values is None else values
        out = np.zeros((len(q), self.robot.n_joints))
        for m, j in enumerate(self.owner):
            out[:, j] += values[:, m] * coef[m]
        return out


def error_basis(robot: Robot, terms: JointErrorTerms, payload: Payload | None = None,
                point_in_last: np.ndarray | None = None, parked: tuple[int, ...] = ()) -> JointErrorBasis:
    """The columns of ``terms`` on ``robot``.

    ``compliance`` on a URDF without inertials takes the inertia-free form. A joint ``parked`` at
    one reading for the whole campaign gets no harmonics: at one reading they are a constant, its
    zero offset (its compliance stays: its torque still varies with the others).

    Raises:
        ValueError: a payload ``terms`` cannot take (``check_payload``), a payload at the measured point
            without one given.
    """
    names = robot.joint_names
    check_payload(robot, terms, payload)
    compliance = terms.compliance
    if compliance == "inertials" and not has_inertials(robot):
        compliance = "free"
    terms = dataclasses.replace(terms, compliance=compliance)
    kinds, still = [], []
    if compliance == "inertials":
        torque = gravity_torques(robot, _draws(robot), payload, point_in_last)
        spread = np.ptp(torque, axis=0)
        for j in range(robot.n_joints):
            if spread[j] > _BASIS_TOLERANCE * max(float(spread.max()), 1e-300):
                kinds.append(("compliance", j, 0))
            else:
                still.append(names[j])
    elif compliance == "free":
        kinds = _free_columns(robot)
    for j in (j for j in range(robot.n_joints) if j not in parked):
        for k in range(1, terms.harmonics + 1):
            kinds += [("harmonic sin", j, k), ("harmonic cos", j, k)]
    return JointErrorBasis(robot, terms, payload, point_in_last, kinds, tuple(still))


def check_payload(robot: Robot, terms: JointErrorTerms, payload: Payload | None) -> None:
    """Refuse a payload ``terms`` on ``robot`` cannot take: only compliance on the URDF's inertials takes one.

    Raises:
        ValueError: a payload without compliance, or with it on a URDF without inertials.
    """
    if payload is None:
        return
    if terms.compliance == "inertials" and not has_inertials(robot):
        raise ValueError(f"--payload: {robot.source_path.name} has no inertials to combine it with (leave "
                         "--payload out: the inertia-free compliance takes any payload as unknown mass moments)")
    if terms.compliance != "inertials":
        raise ValueError(f"--payload is used by compliance with the URDF's inertials alone, not by --joint-errors "
                         f"{terms}")


def column_name(joint_names: tuple[str, ...], kind: tuple[str, int, int]) -> str:
    """``"joint: compliance"``, ``"joint: harmonic K sin"`` or ``"joint: gravity BODY m·x"``."""
    what, j, k = kind
    if what == "compliance":
        return f"{joint_names[j]}: compliance"
    if what == "gravity":
        body, moment = divmod(k, 4)
        return f"{joint_names[j]}: gravity {joint_names[body]} {MOMENTS[moment]}"
    return f"{joint_names[j]}: harmonic {k} {what.split()[1]}"


#: The first mass moments of a body, in the order of Pinocchio's dynamic parameters.
MOMENTS = ("m", "m·x", "m·y", "m·z")


def _free_columns(robot: Robot) -> list:
    """The inertia-free columns: per joint, its regressor columns independent over the draws."""
    y = _regressor_rows(robot, _draws(robot)).reshape(_BASIS_DRAWS, robot.n_joints, -1)
    kinds = []
    scale = float(np.abs(y).max()) or 1.0
    for j in range(robot.n_joints):
        rows = y[:, j, :]
        keep: list[int] = []
        basis = np.zeros((_BASIS_DRAWS, 0))
        for col in np.argsort(-np.linalg.norm(rows, axis=0), kind="stable"):
            v = rows[:, col]
            rest = v - basis @ (basis.T @ v) if basis.shape[1] else v
            if np.linalg.norm(rest) > _BASIS_TOLERANCE * scale * np.sqrt(_BASIS_DRAWS) * 1e3:
                basis = np.column_stack([basis, rest / np.linalg.norm(rest)])
                keep.append(int(col))
        kinds += [("gravity", j, col) for col in sorted(keep)]
    return kinds


@dataclass(frozen=True, eq=False)
class JointErrors:
    """A joint error model with its coefficients: readings to model angles.

    Attributes:
        basis: Its columns.
        coef: (m,) the coefficients [rad/Nm, rad, ...] (0 where not identified).
        std: (m,) their standard deviations (``inf`` where not identified), or ``None`` (given, not fitted).
        fixed: Columns the data did not determine, held at 0 (names).
    """

    basis: JointErrorBasis
    coef: np.ndarray
    std: np.ndarray | None = None
    fixed: tuple[str, ...] = ()

    @property
    def terms(self) -> JointErrorTerms:
        return self.basis.terms

    def delta(self, q: np.ndarray) -> np.ndarray:
        """(N, n) the angle added to readings ``q`` (N, n) [rad]."""
        return self.basis.delta(q, self.coef)

    def model_angles(self, q: np.ndarray) -> np.ndarray:
        """(N, n) the model's joint angles at readings ``q`` (N, n) [rad]: ``q + Δ(q)``."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        return q + self.delta(q)
