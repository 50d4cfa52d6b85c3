"""The whole calibration in one call, and its output files.

``calibrate``: gross outliers found and excluded (``outliers``), streamed
sweeps thinned (``sweep_circles``), circle point identification
(``identify.identify``), ill-conditioning warned about
(``conditioning``), then the joint refinement of the whole model
(``refine.refine``). Data flow one way: file -> measurements -> identify ->
refine -> Calibration -> urdf, report, viewer. ``write_outputs`` writes ``dh.csv``, ``report.json``,
``calibrated.urdf`` and optionally the figures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .calibration import Calibration
from .conditioning import check_conditioning
from .identify import identify
from .measurements import POSE, Measurements
from .model_check import check_model
from .outliers import find_outliers, find_pose_outliers
from .report import dh_csv, report_dict, write_json
from .robots import Robot
from .sweep_circles import thin_streams
from .urdf import write_calibrated_urdf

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
    """
    rejected = find_outliers(meas) if reject_outliers else np.zeros(0, dtype=int)
    cal = _identify_without(meas, rejected, robot, method, heading_point)
    if reject_outliers:
        # Only the kept pose rows are tested: predict those alone, not every row.
        pose_rows = np.flatnonzero(meas.kind == POSE)
        pose_rows = pose_rows[~np.isin(pose_rows, rejected)]
        used = meas.subset(pose_rows)
        poses = find_pose_outliers(used, cal.predict_device(np.nan_to_num(used.q), used.target))
        if len(poses):
            rejected = np.union1d(rejected, pose_rows[poses])
            cal = _identify_without(meas, rejected, robot, method, heading_point)
    check_conditioning(cal)
    check_model(cal)
    if joint_refinement:
        from .refine import refine  # lazy: the refinement's imports are not needed without it

        cal = refine(cal, noise=noise, noise_kind=noise_kind)
    return cal


def _identify_without(meas: Measurements, rejected: np.ndarray, robot: Robot, method: str,
                      heading_point: np.ndarray | None) -> Calibration:
    """Circle point analysis of ``meas`` less the ``rejected`` rows (recorded by file line),
    its streamed sweeps thinned (``sweep_circles.thin_streams``)."""
    lines = tuple(int(v) for v in meas.source_lines[rejected])
    kept, thinned = thin_streams(_without(meas, rejected))
    return identify(kept, robot, method=method, heading_point=heading_point, rejected_lines=lines,
                    thinned=thinned)


def _without(meas: Measurements, rows: np.ndarray) -> Measurements:
    if len(rows) == 0:
        return meas
    keep = np.ones(len(meas), dtype=bool)
    keep[rows] = False
    return meas.subset(keep)


def write_outputs(cal: Calibration, directory: str | Path, plots: bool = False, tip=None) -> list[Path]:
    """Write every output of ``cal`` into ``directory``; returns the paths written, in order.

    ``dh.csv``, ``report.json``, ``calibrated.urdf``; the controller exports
    of the calibrated URDF (``exports.write_exports``: ``dh_standard.csv``,
    ``dh_modified.csv``, ``ur_kinematics.yaml`` for UR arms); with ``plots``,
    the PNG figures. ``tip``: the identified tip frame
    (``tip_frame.fit_tip_frame``) to write into the URDF; ``None``: nominal.
    """
    from .exports import write_exports
    from .robots import load_robot

    directory = Path(directory)
    written = [directory / "dh.csv", directory / "report.json", directory / "calibrated.urdf"]
    written[0].write_text(dh_csv(cal), encoding="utf-8")
    write_json(report_dict(cal, tip), written[1])
    write_calibrated_urdf(cal, written[2], tip=tip)
    written += write_exports(load_robot(written[2], tip=cal.robot.tip_frame), directory)
    if plots:
        from .plots import write_figures

        written += write_figures(cal, directory)
    return written
