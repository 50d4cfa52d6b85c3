"""``joint_errors.json``: the joint error model identified with the geometry, for any program to apply.

A URDF cannot hold an error that depends on the configuration, so a result
identified with joint errors (``robot.joint_errors``) writes them beside
``calibrated.urdf``: the terms, the payload, the units, per joint its
compliance and harmonics with their standard deviations, and the formula.
The geometry in the URDF was identified jointly with these terms: positions
computed from the URDF alone miss by the terms' size.

Reading it back checks every field; a file edited into nonsense is refused
with the field at fault (``JointErrorsFileError``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..errors import PincalError
from ..robot.joint_errors import (
    MOMENTS,
    JointErrorBasis,
    JointErrors,
    JointErrorTerms,
    Payload,
    parse_joint_errors,
)
from ..robot.model import Robot

__all__ = ["FORMAT", "JOINT_ERRORS_JSON", "JointErrorsFileError", "joint_errors_dict", "joint_errors_notes",
           "read_joint_errors", "write_joint_errors"]

JOINT_ERRORS_JSON = "joint_errors.json"
FORMAT, VERSION = "pincal joint errors", 1

FORMULA = (
    "theta_j = q_j + (offset_j: in calibrated.urdf) + c_j * tau_j(q) + sum_k (a_jk * sin(k * q_j) + "
    "b_jk * cos(k * q_j)); q: the readings [rad] (after any coupling of report.json); tau: the gravity torques "
    "[Nm] of the nominal URDF's inertials plus the payload (pinocchio.computeGeneralizedGravity), at q; "
    "inertia-free form: c_j * tau_j(q) = sum over gravity_terms [body, moment, coefficient] of coefficient * "
    "Y[j, body, moment](q), Y the nominal URDF's joint torque regressor at rest "
    "(pinocchio.computeJointTorqueRegressor(model, data, q, 0, 0), columns m, m*x, m*y, m*z of the body that "
    "joint 'body' moves)"
)


class JointErrorsFileError(PincalError):
    """``joint_errors.json`` is unreadable or not a joint error model of this robot."""

    def __init__(self, path: str | Path, reason: str):
        self.path, self.reason = Path(path), reason
        super().__init__(f"{path}: {reason}")


def _finite(v) -> float | None:
    return float(v) if v is not None and math.isfinite(float(v)) else None


def joint_errors_notes(errors: JointErrors | None) -> tuple[str, ...]:
    """The calibrated URDF's note on joint errors: none for rigid joints."""
    if errors is None:
        return ()
    return (f"Joint errors: this geometry was identified jointly with the joint error terms {errors.terms} of "
            f"{JOINT_ERRORS_JSON} beside this file: positions need them (the model angle of each joint is its "
            "reading plus those terms; the URDF alone misses by their size).",)


def joint_errors_dict(errors: JointErrors, nominal: str) -> dict:
    """The file's content (plain JSON types; a standard deviation the data do not give is ``null``).

    ``nominal``: the URDF whose inertials give the torques, as the report names it."""
    basis, names = errors.basis, errors.basis.robot.joint_names
    std = errors.std if errors.std is not None else np.full(basis.size, np.nan)
    joints = {n: {"compliance_rad_per_Nm": None, "compliance_std": None, "harmonics": [], "harmonics_std": [],
                  "gravity_terms": []} for n in names}
    for (kind, j, k), c, s in zip(basis.kinds, errors.coef, std):
        entry = joints[names[j]]
        if kind == "compliance":
            entry["compliance_rad_per_Nm"], entry["compliance_std"] = float(c), _finite(s)
        elif kind == "gravity":
            body, moment = divmod(k, 4)
            entry["gravity_terms"].append([names[body], MOMENTS[moment], float(c), _finite(s)])
        else:
            if not entry["harmonics"] or entry["harmonics"][-1][0] != k:
                entry["harmonics"].append([k, 0.0, 0.0])
                entry["harmonics_std"].append([k, None, None])
            col = 1 if kind == "harmonic sin" else 2
            entry["harmonics"][-1][col], entry["harmonics_std"][-1][col] = float(c), _finite(s)
    payload = basis.payload
    return {
        "format": FORMAT, "version": VERSION,
        "about": "joint errors identified jointly with the geometry of calibrated.urdf: positions need them "
                 "(the URDF alone is the geometry of a model whose joints turn by theta below)",
        "terms": str(basis.terms),
        "compliance_form": {"inertials": "inertials", "free": "inertia-free", None: None}[basis.terms.compliance],
        "harmonics_order": basis.terms.harmonics,
        "payload": None if payload is None else {
            "mass_kg": payload.mass, "tip_frame": basis.robot.tip_frame,
            "point_in_tip_m": None if payload.point is None else list(payload.point),
            "point_in_last_link_m": None if basis.point_in_last is None else basis.point_in_last.tolist()},
        "gravity_from": nominal, "gravity_m_s2": np.asarray(basis.robot.model.gravity.linear).tolist(),
        "units": {"readings": "rad", "compliance_rad_per_Nm": "rad/Nm", "harmonics": "rad", "torque": "Nm",
                  "gravity_terms": "rad per unit of the regressor column"},
        "formula": FORMULA,
        "joints": joints,
        "not_determined": list(errors.fixed),
        "without_torque": list(basis.without_torque),
    }


def write_joint_errors(errors: JointErrors, path: str | Path, nominal: str) -> Path:
    """Write ``joint_errors_dict`` to ``path``."""
    path = Path(path)
    path.write_text(json.dumps(joint_errors_dict(errors, nominal), indent=2, allow_nan=False) + "\n",
                    encoding="utf-8")
    return path


def read_joint_errors(path: str | Path, robot: Robot) -> JointErrors:
    """The joint error model of ``path`` on ``robot`` (the nominal robot whose gravity it names).

    Raises:
        JointErrorsFileError: not JSON, not this format, a field missing or of the wrong type, a joint
            not of the chain, a number not finite, a harmonic order beyond the terms'.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise JointErrorsFileError(path, f"not readable JSON ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT or data.get("version") != VERSION:
        raise JointErrorsFileError(path, f"not a {FORMAT!r} file of version {VERSION}")
    try:
        terms = _terms(data)
        payload = _payload(data.get("payload"))
        kinds, coef = _columns(data, robot, terms)
    except (KeyError, TypeError, ValueError) as exc:
        raise JointErrorsFileError(path, f"{exc}" if isinstance(exc, ValueError) else
                                   f"a field is missing or of the wrong type ({type(exc).__name__}: {exc})") from None
    point = None if payload is None else (data["payload"].get("point_in_last_link_m"))
    if payload is not None and payload.point is None and point is None:
        raise JointErrorsFileError(path, "'payload': at the measured point, but no 'point_in_last_link_m'")
    basis = JointErrorBasis(robot, terms, payload, None if point is None else _vector(point, "point_in_last_link_m"),
                            kinds)
    return JointErrors(basis, np.array(coef, dtype=float))


def _terms(data: dict) -> JointErrorTerms:
    terms = parse_joint_errors(str(data["terms"]))
    if terms == "auto":
        raise ValueError("'terms' is auto: a file holds the model chosen")
    form = data.get("compliance_form")
    if terms.compliance is not None:
        if form not in ("inertials", "inertia-free"):
            raise ValueError(f"'compliance_form' is {form!r}, not inertials or inertia-free")
        terms = JointErrorTerms("inertials" if form == "inertials" else "free", terms.harmonics)
    return terms


def _payload(entry) -> Payload | None:
    if entry is None:
        return None
    point = entry.get("point_in_tip_m")
    mass = float(entry["mass_kg"])
    text = f"{mass!r}" if point is None else f"{mass!r}@{','.join(repr(float(v)) for v in point)}"
    return Payload.parse(text)


def _vector(value, key: str) -> np.ndarray:
    v = np.array(value, dtype=float)
    if v.shape != (3,) or not np.isfinite(v).all():
        raise ValueError(f"'{key}' is not three finite numbers")
    return v


def _number(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{what} is not a finite number ({value!r})")
    return float(value)


def _columns(data: dict, robot: Robot, terms: JointErrorTerms) -> tuple[list, list]:
    """The columns and coefficients the file's ``joints`` give, in the order identify writes them."""
    joints, names = data["joints"], robot.joint_names
    if not isinstance(joints, dict) or set(joints) - set(names):
        extra = sorted(set(joints) - set(names)) if isinstance(joints, dict) else joints
        raise ValueError(f"'joints' names {extra}, not joints of the chain {list(names)}")
    kinds, coef = [], []
    for j, name in enumerate(names):
        entry = joints.get(name, {})
        c = entry.get("compliance_rad_per_Nm")
        if c is not None:
            if terms.compliance != "inertials":
                raise ValueError(f"'{name}': a compliance, but the terms are {terms}")
            kinds.append(("compliance", j, 0))
            coef.append(_number(c, f"'{name}': compliance_rad_per_Nm"))
        for body, moment, value, *_ in entry.get("gravity_terms", []):
            if terms.compliance != "free" or body not in names or moment not in MOMENTS:
                raise ValueError(f"'{name}': gravity term [{body!r}, {moment!r}] is not of the terms {terms} "
                                 "and this chain")
            kinds.append(("gravity", j, 4 * names.index(body) + MOMENTS.index(moment)))
            coef.append(_number(value, f"'{name}': gravity term"))
    for j, name in enumerate(names):  # the harmonics after every compliance column, as identify orders them
        for k, a, b in joints.get(name, {}).get("harmonics", []):
            if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= terms.harmonics:
                raise ValueError(f"'{name}': harmonic order {k!r} is not 1..{terms.harmonics} (the terms {terms})")
            kinds += [("harmonic sin", j, k), ("harmonic cos", j, k)]
            coef += [_number(a, f"'{name}': harmonic {k} a"), _number(b, f"'{name}': harmonic {k} b")]
    return kinds, coef
