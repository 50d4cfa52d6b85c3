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
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import PincalError, RobotModelError
from ..measurements.directives import check_couplings, parse_coupling
from ..measurements.value import Coupling
from ..robot.load import load_robot, robot_names
from ..robot.model import Robot
from .urdf import MEASURED_POINT

__all__ = ["CALIBRATED_URDF", "NOMINAL_URDF", "REPORT_JSON", "CalibrationResult", "ResultDirectoryError",
           "load_nominal", "load_result"]

CALIBRATED_URDF = "calibrated.urdf"
REPORT_JSON = "report.json"
#: The nominal URDF ``pincal identify --dh`` writes beside the outputs.
NOMINAL_URDF = "nominal.urdf"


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
    """

    directory: Path
    robot: Robot
    report: dict
    base_in_device: np.ndarray
    target_names: tuple[str, ...]
    points_in_last: np.ndarray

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

    def predict(self, q: np.ndarray, target: np.ndarray | int = 0) -> np.ndarray:
        """(N, 3) the point of ``target`` (an index, or one per row (N,)) at the model angles
        ``q`` (N, n) [rad], in the calibrated root frame [m]."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        target = np.broadcast_to(np.asarray(target), (len(q),))
        chain = self.robot.chain()
        out = np.empty((len(q), 3))
        for t in np.unique(target):
            mine = target == t
            out[mine] = chain.points(q[mine], self.points_in_last[int(t)])
        return out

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
    return CalibrationResult(directory, robot, report, base, names, points)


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
