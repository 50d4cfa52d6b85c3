"""The whole calibration in one call, and its output files.

``calibrate``: streamed sweeps thinned (``sweep_circles``), gross outliers
found and excluded (``outliers``; pose rows by the refined model's
residuals), circle point identification (``identify.identify``),
ill-conditioning and implausible models warned about (``conditioning``,
``model_check``), then the joint refinement of the whole model
(``refine.refine``). Data flow one way: file -> measurements -> identify ->
refine -> Calibration -> urdf, report, viewer. ``write_outputs`` writes
every output file.
"""

from __future__ import annotations

import functools
import warnings
from pathlib import Path

import numpy as np

from .exports.urdf import write_calibrated_urdf
from .identification.calibration import Calibration
from .identification.circle_point import identify
from .identification.conditioning import check_conditioning
from .identification.model_check import check_model
from .identification.outliers import find_outliers, find_pose_outliers
from .identification.sweep_circles import thin_streams
from .measurements import LOCK_TOLERANCE, POSE, Measurements
from .reports.report import dh_csv, report_dict, write_json
from .robot.joint_errors import JointErrorTerms, Payload, error_basis
from .robot.model import Robot

__all__ = ["calibrate", "write_outputs"]


def calibrate(
    meas: Measurements,
    robot: Robot,
    method: str = "sweep",
    joint_refinement: bool = True,
    noise: float | None = None,
    noise_kind: str = "uniform",
    reject_outliers: bool = True,
    heading_point: np.ndarray | None = None,
    lock_tolerance: float = LOCK_TOLERANCE,
    joint_errors: JointErrorTerms | None = None,
    payload: Payload | None = None,
) -> Calibration:
    """Identify ``robot`` from ``meas``.

    Args:
        meas: The measurements (device frame).
        robot: The nominal robot.
        method: Circle fit (``circle.METHODS``).
        joint_refinement: Refine the whole model on every point (default);
            ``False`` gives the paper's circle point analysis alone.
        noise: Device noise per coordinate [m] (half-width if uniform, σ if
            Gaussian) for the uncertainty; ``None`` estimates it from the residuals.
        noise_kind: ``"uniform"`` or ``"gaussian"``.
        reject_outliers: Exclude the points the robust residual test flags.
        heading_point: (3,) measured reference point for the base heading
            [m, device frame] (``identify.identify``); default: nominal heading.
        lock_tolerance: A joint whose angle stays this close [rad] on every row was parked
            for the campaign (``parked.find_parked``): held, its axis nominal.
        joint_errors: Joint error terms identified with the geometry by the refinement
            (``robot.joint_errors``); ``None`` or none: rigid joints.
        payload: With compliance on the URDF's inertials: the payload the arm carried.

    Raises:
        ValueError: ``joint_errors`` without the refinement, or a payload it cannot take
            (``joint_errors.error_basis``).
    """
    # Streams thinned first: hundreds of dwell points would make the moving ones look like outliers.
    meas, thinned = thin_streams(meas)
    rejected = find_outliers(meas) if reject_outliers else np.zeros(0, dtype=int)
    identify_without = functools.partial(_identify_without, meas, robot=robot, method=method,
                                         heading_point=heading_point, thinned=thinned,
                                         lock_tolerance=lock_tolerance)
    if not joint_refinement:
        if (joint_errors is not None and not joint_errors.none) or payload is not None:
            raise ValueError("joint errors (and a payload) are identified by the refinement: they need it")
        return _circle_point_only(meas, rejected, identify_without, reject_outliers)
    from .refinement import refine  # lazy: the refinement's imports are not needed without it

    cal = identify_without(rejected)
    basis = None if joint_errors is None or joint_errors.none else \
        error_basis(robot, joint_errors, payload, cal.points_in_last[0], tuple(p.joint for p in cal.parked))
    return _refined(meas, cal, rejected, identify_without, reject_outliers,
                    functools.partial(refine, joint_errors=basis, noise=noise, noise_kind=noise_kind))


def _refined(meas: Measurements, cal: Calibration, rejected: np.ndarray, identify_without, reject_outliers: bool,
             refine) -> Calibration:
    """The refinement of the start ``cal`` (``refine``: ``Calibration -> Calibration``), pose rows the refined
    model finds gross outliers excluded and the whole run again without them."""
    with warnings.catch_warnings(record=True) as caught:  # shown once, by the refinement kept
        warnings.simplefilter("always")
        refined = refine(cal)
    if reject_outliers:
        # Pose rows against the refined model, from the residuals it has anyway (no extra pass over
        # them; and a joint the circles could not give is right there, not at its nominal guess).
        used = refined.measurements
        poses = find_pose_outliers(used, used.points - refined.refinement.fit.residuals)
        if len(poses):
            kept = np.setdiff1d(np.arange(len(meas)), rejected)  # the rows of ``used`` in ``meas``
            cal = identify_without(np.union1d(rejected, kept[poses]))
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                refined = refine(cal)
    _check(cal)
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return refined


def _circle_point_only(meas: Measurements, rejected: np.ndarray, identify_without, reject_outliers: bool
                       ) -> Calibration:
    """The paper's circle point analysis alone, pose rows tested against its model."""
    cal = identify_without(rejected)
    if reject_outliers:
        pose_rows = np.flatnonzero(meas.kind == POSE)
        pose_rows = pose_rows[~np.isin(pose_rows, rejected)]
        used = meas.subset(pose_rows)
        poses = find_pose_outliers(used, cal.predict_device(np.nan_to_num(used.q), used.target))
        if len(poses):
            cal = identify_without(np.union1d(rejected, pose_rows[poses]))
    _check(cal)
    return cal


def _check(cal: Calibration) -> None:
    """Warn of ill-conditioned data and of a model too far from nominal (circle point result)."""
    check_conditioning(cal)
    check_model(cal)


def _identify_without(meas: Measurements, rejected: np.ndarray, *, robot: Robot, method: str,
                      heading_point: np.ndarray | None, thinned: dict, lock_tolerance: float) -> Calibration:
    """The start of ``meas`` less the ``rejected`` rows (recorded by file line): circle point
    analysis, or without a sweep the nominal model registered to the poses (``pose_start``);
    ``thinned`` records how its streamed sweeps were thinned."""
    from .identification.pose_start import start_from_poses

    lines = tuple(int(v) for v in meas.source_lines[rejected])
    rows = _without(meas, rejected)
    start = identify if rows.n_sweeps else start_from_poses
    return start(rows, robot, method=method, heading_point=heading_point, rejected_lines=lines, thinned=thinned,
                 lock_tolerance=lock_tolerance)


def _without(meas: Measurements, rows: np.ndarray) -> Measurements:
    if len(rows) == 0:
        return meas
    keep = np.ones(len(meas), dtype=bool)
    keep[rows] = False
    return meas.subset(keep)


def write_outputs(cal: Calibration, directory: str | Path, plots: bool = False, tip=None,
                  force: bool = False, cross_validation=None, joint_error_choice: dict | None = None) -> list[Path]:
    """Write every output of ``cal`` as the folder ``directory``; returns the paths written, in order.

    ``dh.csv``, ``report.json``, ``calibrated.urdf``; the controller exports
    of the calibrated URDF (``exports.write_exports``: ``dh_standard.csv``,
    ``dh_modified.csv``, ``ur_kinematics.yaml`` for UR arms); with ``plots``,
    the PNG figures. ``tip``: the identified tip frame
    (``tip_frame.fit_tip_frame``) to write into the URDF; ``None``: nominal.
    ``cross_validation``: a ``validation.CrossValidation`` of this calibration, written into
    ``report.json``; so is ``joint_error_choice`` (``validation.model_choice_dict``). With joint errors,
    ``joint_errors.json`` too (``exports.joint_errors_file``).

    The folder appears complete or not at all, with its marker (``util.output.staged_directory``).
    It may be absent or an empty folder; an existing one is replaced only with ``force``, and
    only if it holds a pincal result and nothing else; never one that is or holds the
    measurement file, the URDF, or the current folder. Inside a staging folder (the CLI's), the
    files are written in place.

    Raises:
        OutputExistsError: ``directory`` is a non-empty folder and not ``force``.
        OutputRefusedError: see ``util.output.claim_outputs``.
    """
    from .util.output import staged_directory

    sources = [None if cal.measurements.source == "<memory>" else cal.measurements.source,
               cal.robot.urdf_path, cal.robot.source_path]
    directory = Path(directory)
    with staged_directory(directory, force, empty_ok=True, inputs=sources, command="pincal.write_outputs") as tmp:
        written = _write_files(cal, tmp, plots, tip, cross_validation, joint_error_choice)
    return [directory / p.relative_to(tmp) for p in written]


def _write_files(cal: Calibration, directory: Path, plots: bool, tip, cross_validation=None,
                 joint_error_choice: dict | None = None) -> list[Path]:
    """Write the outputs of ``cal`` into the folder ``directory``; returns their paths."""
    from .exports import write_exports
    from .robot.load import load_robot

    written = [directory / "dh.csv", directory / "report.json", directory / "calibrated.urdf"]
    written[0].write_text(dh_csv(cal), encoding="utf-8")
    write_json(_report(cal, tip, cross_validation, joint_error_choice), written[1])
    write_calibrated_urdf(cal, written[2], tip=tip)
    if cal.joint_errors is not None:
        from .exports.joint_errors_file import JOINT_ERRORS_JSON, write_joint_errors

        written.append(write_joint_errors(cal.joint_errors, directory / JOINT_ERRORS_JSON,
                                          str(cal.robot.source_path)))
    written += write_exports(load_robot(written[2], tip=cal.robot.tip_frame), directory)
    if plots:
        from .reports.plots import write_figures

        written += write_figures(cal, directory)
    return written


def _report(cal: Calibration, tip, cross_validation, joint_error_choice: dict | None = None) -> dict:
    """``report.json``: the calibration's report, and what ``pincal validate`` reads back of it
    (``validation.validation_report``: the nominal model registered, a prediction check), with the
    cross-validation when there is one."""
    from .validation.nominal import validation_report

    report = {**report_dict(cal, tip), **validation_report(cal, cross_validation)}
    if cal.joint_errors is not None:
        from .exports.joint_errors_file import JOINT_ERRORS_JSON

        report["joint_errors"] = {
            "terms": str(cal.joint_errors.terms), "file": JOINT_ERRORS_JSON,
            "about": "identified jointly with the geometry; calibrated.urdf's positions need them",
            "not_determined": list(cal.joint_errors.fixed),
        }
    if joint_error_choice is not None:
        report["joint_errors_choice"] = joint_error_choice
    return report
