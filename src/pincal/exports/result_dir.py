"""A result folder read back: the calibrated robot and what places it, from the files ``pincal
identify`` wrote.

``calibrated.urdf`` holds the calibrated chain (encoder offsets included: they are rotations in
the joint origins) and one fixed frame per target on the last chain link (``measured_point``, or
``measured_point_<target>``); ``report.json`` holds where the root frame of that URDF sits in the
device frame (``device_pose_of_base``). Together they predict, from the controller's readings,
every point the device would measure, nothing refitted: what ``pincal validate`` and
``pincal compensate`` need of a result.

``load_nominal`` finds the nominal robot the result was calibrated from (what a controller
without the calibration computes): ``nominal.urdf`` in the folder (a result made from a DH
table), else the URDF ``report.json`` names, else, when that file has moved (another machine),
pincal's robot of the same name whose URDF has the same file name; it must have the calibrated
chain (joint names, axes, limits, tip link). ``CalibrationResult.couplings`` are the report's
couplings: the model angles as functions of the controller's readings.

What ``pincal validate`` needs besides, ``report.json`` holds too (``result_keys.result_keys`` writes it):

- ``nominal_registration``: the NOMINAL chain registered to the training rows (its joint
  placements and axes, where the device saw its root frame, the targets on its last link), so
  that the "before" figure of held-out points needs neither the training file nor the nominal URDF;
- ``prediction_check``: where the calibration put every target at three fixed readings (device
  frame). A result folder whose URDF or report was edited since (one without the other) no
  longer predicts them: it is refused, named, rather than trusted;
- ``base_frame``: how the base was fixed (``plane``, ``device``, ``none``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import PincalError, RobotModelError
from ..geometry.kinematics import SerialChain
from ..measurements.directives import check_couplings, parse_coupling
from ..measurements.value import Coupling
from ..robot.joint_errors import JointErrors
from ..robot.load import load_robot, robot_names
from ..robot.model import Robot
from .urdf import MEASURED_POINT

if TYPE_CHECKING:
    pass

__all__ = ["CALIBRATED_URDF", "NOMINAL_URDF", "REPORT_JSON", "CalibrationResult", "NominalModel",
           "ResultDirectoryError", "load_nominal", "load_result"]

CALIBRATED_URDF = "calibrated.urdf"
REPORT_JSON = "report.json"
#: The nominal URDF ``pincal identify --dh`` writes beside the outputs.
NOMINAL_URDF = "nominal.urdf"
#: How far a prediction of the folder may be from the one ``prediction_check`` records [m]: far
#: above the URDF's round trip (1e-12 m; 1e-9 m with an identified tip frame), far below any edit.
CHECK_TOLERANCE = 1e-7


class ResultDirectoryError(PincalError):
    """A folder is not a readable pincal result.

    Attributes:
        path: The folder, or the file in it that is wrong.
        reason: What is wrong, in words.
    """

    def __init__(self, path: str | Path, reason: str):
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


@dataclass(frozen=True, eq=False)
class NominalModel:
    """The nominal robot registered to the training rows: the "before" model of a validation.

    Attributes:
        chain: The nominal chain (root frame: the nominal URDF's).
        base_in_device: (4, 4) placement of that root frame in the device frame.
        points_in_last: (T, 3) each target's point in the nominal last joint frame [m].
        rows: How many training rows it was registered to.
        rms: RMS position error ``|measured - predicted|`` at those rows [m].
    """

    chain: SerialChain
    base_in_device: np.ndarray
    points_in_last: np.ndarray
    rows: int
    rms: float

    def predict_device(self, q: np.ndarray, target: np.ndarray | int = 0) -> np.ndarray:
        """(N, 3) the point of ``target`` (an index, or one per row (N,)) at the model angles
        ``q`` (N, n) [rad], in the device frame [m]."""
        return _device_points(self.chain, self.base_in_device, self.points_in_last, q, target)


def _device_points(chain: SerialChain, base_in_device: np.ndarray, points_in_last: np.ndarray, q: np.ndarray,
                   target: np.ndarray | int) -> np.ndarray:
    """(N, 3) ``chain``'s point of ``target`` (index or (N,)) at model angles ``q`` (N, n), device frame [m]."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    target = np.broadcast_to(np.asarray(target), (len(q),))
    out = np.empty((len(q), 3))
    for t in np.unique(target):
        mine = target == t
        out[mine] = chain.points(q[mine], points_in_last[int(t)])
    return out @ base_in_device[:3, :3].T + base_in_device[:3, 3]


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """A calibration as its result folder holds it.

    Attributes:
        directory: The folder.
        robot: The calibrated robot (``calibrated.urdf``), its chain ending at the nominal tip link.
        report: ``report.json`` as read.
        base_in_device: (4, 4) placement of the calibrated URDF's root frame in the device frame.
        target_names: (T,) the targets' names; ``("",)`` for one unnamed target.
        points_in_last: (T, 3) each target's point in the last chain joint frame [m] (its frame
            in the URDF).
        nominal: The nominal robot registered to the training rows (``nominal_registration``), or
            ``None`` (a report written before it, or training rows that could not register it:
            ``nominal_note`` says which).
        base_frame: ``"plane"``, ``"device"`` or ``"none"`` (``base_frame``), or ``None`` (a report
            written before it).
        nominal_note: Why ``nominal`` is ``None`` (empty when it is not).
        joint_errors: The joint error model of ``joint_errors.json`` (on the nominal robot's gravity), or
            ``None`` (rigid joints): the chain turns by ``q + Δ(q)``.
    """

    directory: Path
    robot: Robot
    report: dict
    base_in_device: np.ndarray
    target_names: tuple[str, ...]
    points_in_last: np.ndarray
    nominal: NominalModel | None = None
    base_frame: str | None = None
    nominal_note: str = ""
    joint_errors: JointErrors | None = None

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.robot.joint_names

    @property
    def couplings(self) -> tuple[Coupling, ...]:
        """The report's couplings (``J += K * I``): model angle of J = reading(J) + K * reading(I).

        Raises:
            ResultDirectoryError: ``report.json``'s ``couplings`` is not a list of couplings of the chain.
        """
        path = self.directory / REPORT_JSON
        texts = self.report.get("couplings", [])
        if not isinstance(texts, list) or not all(isinstance(t, str) for t in texts):
            raise ResultDirectoryError(path, "'couplings' is not a list of 'J += K * I' texts")
        try:
            out = tuple(parse_coupling(text, self.joint_names) for text in texts)
        except ValueError as exc:
            raise ResultDirectoryError(path, f"'couplings': {exc}") from None
        problem = check_couplings(out, self.joint_names)
        if problem:
            raise ResultDirectoryError(path, f"'couplings': {problem}")
        return out

    def model_angles(self, q: np.ndarray) -> np.ndarray:
        """(N, n) the angles the chain turns by at ``q`` (N, n) [rad]: ``q`` plus the joint errors' ``Δ(q)``."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        return q if self.joint_errors is None else self.joint_errors.model_angles(q)

    def predict(self, q: np.ndarray, target: np.ndarray | int = 0) -> np.ndarray:
        """(N, 3) the point of ``target`` (an index, or one per row (N,)) at ``q`` (N, n) [rad] (the
        measurements' angles, couplings applied), the joint errors applied, in the calibrated root frame [m]."""
        return _device_points(self.robot.chain(), np.eye(4), self.points_in_last, self.model_angles(q), target)

    def predict_device(self, q: np.ndarray, target: np.ndarray | int = 0) -> np.ndarray:
        """(N, 3) as ``predict``, in the device frame [m]."""
        pose = self.base_in_device
        return self.predict(q, target) @ pose[:3, :3].T + pose[:3, 3]


def load_result(directory: str | Path) -> CalibrationResult:
    """Read the result folder ``directory`` that ``pincal identify`` wrote.

    Raises:
        ResultDirectoryError: a file is missing or unreadable, ``report.json`` is not a pincal
            report, or the URDF lacks the frames the report names.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise ResultDirectoryError(directory, "not a folder (give the --out folder of `pincal identify`)")
    report = _read_report(directory / REPORT_JSON)
    urdf = directory / CALIBRATED_URDF
    if not urdf.is_file():
        raise ResultDirectoryError(urdf, "missing: the folder holds no calibrated URDF")
    tip = report.get("tip_frame", {}).get("link") if isinstance(report.get("tip_frame"), dict) else None
    try:
        robot = load_robot(urdf, tip=tip)
    except RobotModelError as exc:
        raise ResultDirectoryError(urdf, exc.reason) from None
    names = _target_names(report, directory / REPORT_JSON)
    points = np.array([_frame_point(robot, urdf, MEASURED_POINT if not t else f"{MEASURED_POINT}_{t}")
                       for t in names])
    base = _matrix(report.get("device_pose_of_base"), directory / REPORT_JSON, "device_pose_of_base")
    offsets = report.get("encoder_offsets_rad")
    if isinstance(offsets, dict) and tuple(offsets) != robot.joint_names:
        raise ResultDirectoryError(directory / REPORT_JSON, f"its joints {list(offsets)} are not the chain of "
                                   f"{CALIBRATED_URDF} {list(robot.joint_names)}")
    result = CalibrationResult(directory, robot, report, base, names, points)
    return _with_validation_keys(_with_joint_errors(result))


def _with_joint_errors(result: CalibrationResult) -> CalibrationResult:
    """``result`` with ``joint_errors.json`` read, on the nominal robot's gravity; refused when the report
    and the folder disagree on whether there is one."""
    from .joint_errors_file import JOINT_ERRORS_JSON, read_joint_errors

    path, entry = result.directory / JOINT_ERRORS_JSON, result.report.get("joint_errors")
    if entry is None and not path.exists():
        return result
    if entry is None:
        raise ResultDirectoryError(path, f"{REPORT_JSON} names no joint errors: the file is not of this result")
    if not path.is_file():
        raise ResultDirectoryError(path, f"missing: {REPORT_JSON} says the geometry was identified with joint "
                                   f"errors ({entry.get('terms') if isinstance(entry, dict) else entry}), and "
                                   "positions need them")
    return replace(result, joint_errors=read_joint_errors(path, load_nominal(result)))


def _read_report(path: Path) -> dict:
    if not path.is_file():
        raise ResultDirectoryError(path, "missing: the folder holds no pincal report")
    try:
        report = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ResultDirectoryError(path, f"cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise ResultDirectoryError(path, f"not JSON (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(report, dict) or not str(report.get("format", "")).startswith("pincal-report"):
        raise ResultDirectoryError(path, "not a pincal report (no 'format': 'pincal-report ...')")
    return report


def _target_names(report: dict, path: Path) -> tuple[str, ...]:
    """The targets in the report's order: ``("",)`` for the one unnamed target."""
    targets = report.get("targets_in_last_link_m")
    if not isinstance(targets, dict) or not targets:
        raise ResultDirectoryError(path, "no 'targets_in_last_link_m': not a calibration report")
    names = tuple(targets)
    return ("",) if names == (MEASURED_POINT,) else names


def _frame_point(robot: Robot, urdf: Path, frame: str) -> np.ndarray:
    """(3,) the origin of fixed frame ``frame`` in the last chain joint frame [m]."""
    model = robot.model
    if not model.existFrame(frame):
        raise ResultDirectoryError(urdf, f"no frame {frame!r}: not the calibrated URDF of this report")
    placement = model.frames[model.getFrameId(frame)].placement
    last = robot.joint_ids[-1]
    parent = model.frames[model.getFrameId(frame)].parentJoint
    if parent != last:
        raise ResultDirectoryError(urdf, f"frame {frame!r} hangs on joint {model.names[parent]!r}, "
                                   f"not on the last chain joint {model.names[last]!r}")
    return np.array(pin.SE3(placement).translation, dtype=float)


def _matrix(value, path: Path, key: str) -> np.ndarray:
    """A rigid (4, 4) placement from its JSON rows."""
    try:
        matrix = np.array(value, dtype=float)
    except (TypeError, ValueError):
        matrix = np.zeros(0)
    if matrix.shape != (4, 4) or not np.isfinite(matrix).all():
        raise ResultDirectoryError(path, f"'{key}' is not a 4 x 4 matrix of numbers")
    rotation = matrix[:3, :3]
    if (not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-9) or abs(np.linalg.det(rotation) - 1) > 1e-9
            or not np.allclose(matrix[3], [0, 0, 0, 1])):
        raise ResultDirectoryError(path, f"'{key}' is not a rigid placement (rotation not orthonormal "
                                   "with determinant 1, or last row not 0 0 0 1)")
    return matrix


def load_nominal(result: CalibrationResult, source: str | Path | None = None) -> Robot:
    """The nominal robot ``result`` was calibrated from, its chain ending at the same tip link.

    Args:
        result: The result read back.
        source: A robot name or URDF to take instead of the folder's own record.

    Without ``source``: ``nominal.urdf`` in the folder (a result made from a DH table), else
    the URDF ``report.json`` names (``urdf``), else, when that file is not there (the folder
    came from another machine), pincal's robot of the report's name (``robot``) if its URDF has
    the recorded file name.

    Raises:
        ResultDirectoryError: no nominal robot can be found, it cannot be loaded, or its chain is
            not the calibrated one (joint names, axes, limits).
    """
    report_path = result.directory / REPORT_JSON
    tip = result.robot.tip_frame
    if source is None:
        source, where = _nominal_source(result)
    else:
        where = Path(source) if Path(source).is_file() else str(source)
    try:
        nominal = load_robot(source, tip=tip)
    except RobotModelError as exc:
        try:
            load_robot(source)
        except RobotModelError:
            raise ResultDirectoryError(where, f"cannot load the nominal robot of {report_path}: {exc.reason}") from None
        raise ResultDirectoryError(where, f"not the nominal robot of {result.directory}: {exc.reason}") from None
    problem = _chain_difference(nominal, result.robot)
    if problem:
        raise ResultDirectoryError(where, f"not the nominal robot of {result.directory}: {problem}")
    return nominal


def _nominal_source(result: CalibrationResult) -> tuple[str | Path, str | Path]:
    """(what to load, what to name in an error) of the result's own record of its nominal robot."""
    folder_copy = result.directory / NOMINAL_URDF
    if folder_copy.is_file():
        return folder_copy, folder_copy
    report_path = result.directory / REPORT_JSON
    recorded = result.report.get("urdf")
    if not isinstance(recorded, str) or not recorded:
        raise ResultDirectoryError(report_path, "no 'urdf' (the nominal URDF) and no nominal.urdf in the folder: "
                                   "give the nominal robot")
    if Path(recorded).is_file():
        return Path(recorded), Path(recorded)
    name = result.report.get("robot")
    if isinstance(name, str) and name.lower() in robot_names():
        try:
            same_file = load_robot(name).urdf_path.name == Path(recorded).name
        except RobotModelError:
            same_file = False
        if same_file:
            return name, report_path
    raise ResultDirectoryError(report_path, f"the nominal URDF it names, {recorded}, is not there and the folder "
                               "holds no nominal.urdf: give the nominal robot")


def _chain_difference(nominal: Robot, calibrated: Robot) -> str | None:
    """How ``nominal``'s chain differs from ``calibrated``'s in what calibration keeps, or None."""
    if nominal.joint_names != calibrated.joint_names:
        return f"its chain {list(nominal.joint_names)} is not the calibrated {list(calibrated.joint_names)}"
    for name, a, b in zip(nominal.joint_names, nominal.chain().axes, calibrated.chain().axes):
        if not np.array_equal(a, b):
            return f"joint {name!r} turns about {a.tolist()}, the calibrated one about {b.tolist()}"
    for name, lo, hi, clo, chi in zip(nominal.joint_names, nominal.lower, nominal.upper, calibrated.lower,
                                      calibrated.upper):
        if abs(lo - clo) > 1e-12 or abs(hi - chi) > 1e-12:
            return f"joint {name!r} has limits [{lo:.6g}, {hi:.6g}] rad, the calibrated one [{clo:.6g}, {chi:.6g}]"
    return None


# --------------------------------------------------------------------------- what validation reads back


def _with_validation_keys(result: CalibrationResult) -> CalibrationResult:
    """``result`` with what ``result_keys`` wrote read back, and its prediction check passed."""
    report, path = result.report, result.directory / REPORT_JSON
    base_frame = report.get("base_frame")
    if base_frame is not None and base_frame not in ("plane", "device", "none"):
        raise ResultDirectoryError(path, f"'base_frame' is {base_frame!r}, not plane, device or none")
    nominal, note = _nominal_model(report.get("nominal_registration"), result, path)
    if "prediction_check" in report:
        _check_predictions(result, report["prediction_check"], path)
    return replace(result, nominal=nominal, base_frame=base_frame, nominal_note=note)


def _nominal_model(entry, result: CalibrationResult, path: Path) -> tuple[NominalModel | None, str]:
    """The ``nominal_registration`` entry as a model, or (None, why not)."""
    if entry is None:
        return None, "report.json has no 'nominal_registration' (written before pincal validate existed)"
    if not isinstance(entry, dict):
        raise ResultDirectoryError(path, "'nominal_registration' is not an object")
    if "unavailable" in entry:
        return None, f"no nominal registration: {entry['unavailable']}"
    key = "nominal_registration"
    n = len(result.joint_names)
    try:
        placements = np.array(entry["joint_placements"], dtype=float)
        axes = np.array(entry["joint_axes"], dtype=float)
        targets = entry["targets_in_last_link_m"]
        points = np.array([targets[name or MEASURED_POINT] for name in result.target_names], dtype=float)
        rows, rms = int(entry["rows"]), float(entry["position_error_rms_m"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ResultDirectoryError(path, f"'{key}' is incomplete or not numbers ({type(exc).__name__}: {exc})") \
            from None
    if placements.shape != (n, 4, 4) or axes.shape != (n, 3) or points.shape != (len(result.target_names), 3):
        raise ResultDirectoryError(path, f"'{key}': expected {n} joint placements (4 x 4), {n} axes and a point "
                                   "per target")
    for k, placement in enumerate(placements):
        _matrix(placement.tolist(), path, f"{key}: joint_placements[{k}]")
    if not (np.isfinite(axes).all() and np.isfinite(points).all() and np.allclose(np.linalg.norm(axes, axis=1), 1)):
        raise ResultDirectoryError(path, f"'{key}': its joint axes are not unit vectors, or its points not finite")
    base = _matrix(entry.get("device_pose_of_base"), path, f"{key}: device_pose_of_base")
    return NominalModel(SerialChain(placements, axes), base, points, rows, rms), ""


def _check_predictions(result: CalibrationResult, entry, path: Path) -> None:
    """Refuse a folder whose URDF and report no longer predict what the calibration predicted."""
    try:
        readings = np.array(entry["readings_rad"], dtype=float)
        recorded = {name: np.array(v, dtype=float) for name, v in entry["device_points_m"].items()}
    except (KeyError, TypeError, ValueError, AttributeError):
        raise ResultDirectoryError(path, "'prediction_check' is incomplete or not numbers") from None
    names = [name or MEASURED_POINT for name in result.target_names]
    if sorted(recorded) != sorted(names) or readings.ndim != 2 or readings.shape[1] != len(result.joint_names):
        raise ResultDirectoryError(path, f"'prediction_check' is not of this result's targets ({', '.join(names)}) "
                                   "and chain")
    for t, name in enumerate(names):
        if recorded[name].shape != (len(readings), 3):
            raise ResultDirectoryError(path, f"'prediction_check': target {name!r} has not one point per reading")
        off = float(np.max(np.linalg.norm(result.predict_device(readings, t) - recorded[name], axis=1)))
        files = f"{CALIBRATED_URDF}, joint_errors.json and {REPORT_JSON}" if result.joint_errors is not None \
            else f"{CALIBRATED_URDF} and {REPORT_JSON}"
        if not off <= CHECK_TOLERANCE:
            raise ResultDirectoryError(
                result.directory, f"{files} disagree: at the readings of "
                f"'prediction_check' they put {name!r} {off * 1e3:.4g} mm from where the calibration predicted it "
                "(one was edited, or they come from different runs): run pincal identify again")
