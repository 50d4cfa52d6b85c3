"""``pincal identify``: the calibration of a measurement file, and its output folder."""

from __future__ import annotations

import functools
import shutil
from pathlib import Path

import numpy as np

from ..errors import PincalError
from ..util.output import FOLDER, Output
from .options import (
    add_joint_errors,
    add_robot,
    couplings_of,
    floats,
    joint_error_options,
    load_nominal,
    robot_inputs,
)


def add_parser(sub) -> None:
    p = sub.add_parser("identify", help="identify the kinematics from a measurement file",
                       description="Fit the sweeps' circles, take their axes as dual-vector lines, walk the chain to "
                       "DH frames, refine the whole model on all points, and write DIR/dh.csv, DIR/report.json and "
                       "DIR/calibrated.urdf (and DIR/nominal.urdf, the URDF built from --dh).")
    p.add_argument("measurements", type=Path, metavar="MEAS.csv", help="measurement file (spec v1 or v2)")
    add_robot(p)
    p.add_argument("--out", required=True, type=Path, metavar="DIR",
                   help="output directory (must not exist unless --force)")
    p.add_argument("--method", choices=("sweep", "geometric", "algebraic"), default="sweep",
                   help="circle fit: sweep (uses the joint readings; default), geometric, or algebraic (the paper's)")
    p.add_argument("--no-refine", action="store_true", help="the paper's method alone: no joint refinement")
    p.add_argument("--fixture", type=Path, metavar="FIXTURE.csv",
                   help="designed positions of the measured targets in the tip link frame (CSV target,x,y,z; "
                   "'# units: length=mm' allowed): with 3 or more targets, identify the tip frame and write it "
                   "into calibrated.urdf (default: the tip frame stays nominal relative to the measured point)"),
    p.add_argument("--noise", type=float, metavar="MM",
                   help="device noise [mm] for the uncertainty (default: from the residuals; a file with a sigma "
                   "column states it per point)")
    p.add_argument("--noise-kind", choices=("uniform", "gaussian"), default="uniform", help="noise model of --noise")
    p.add_argument("--reject-outliers", dest="reject_outliers", action="store_true", default=True,
                   help="find gross errors by a robust residual test and exclude them (default)")
    p.add_argument("--keep-outliers", dest="reject_outliers", action="store_false", help="use every point")
    p.add_argument("--lock-tolerance", type=float, default=2e-4, metavar="RAD",
                   help="largest change of a locked joint's reading within a sweep [rad] (default 2e-4: "
                   "a few encoder counts; raise it to the encoders' jitter)")
    p.add_argument("--limit-tolerance", type=float, default=1e-3, metavar="RAD",
                   help="how far beyond its URDF limit a joint reading may be [rad] (default 1e-3)")
    p.add_argument("--coupling", action="append", default=[], metavar="'J += K * I'",
                   help="the model angle of joint J is its reading + K x the reading of joint I "
                   "(repeatable; as the file's '# coupling:' directive)")
    p.add_argument("--heading-point", type=floats, metavar="X,Y,Z",
                   help="measured reference point [m, device frame]: the base x axis points at it "
                   "(default: the nominal robot's heading at zero readings)")
    p.add_argument("--plots", action="store_true", help="also write the figures as PNG files")
    _add_cross_validation(p)
    add_joint_errors(p)
    p.add_argument("--force", action="store_true", help="replace an existing output directory")


def outputs(args) -> list[Output]:
    return [Output(args.out, FOLDER, "--out")]


def inputs(args) -> list:
    return [args.measurements, args.fixture, *robot_inputs(args)]


def result_bytes(robot, dh: bool = False) -> tuple[int, int]:
    """At least what a result folder of ``robot`` takes [bytes], in all and in its largest file:
    the calibrated URDF is about the nominal one, ``report.json`` about 2 KiB a joint, the
    tables a few hundred bytes a joint (measured: 66 KiB for a 20-joint chain, 770 KiB for 160)."""
    n, urdf = robot.n_joints, robot.urdf_path.stat().st_size
    report = 4096 + 2048 * n
    return (2 if dh else 1) * urdf + report + 700 * n + 8192, max(urdf, report)


def _add_cross_validation(p) -> None:
    p.add_argument("--cv", type=int, metavar="K",
                   help="also cross-validate: K folds by configuration (a joint's only sweep cut into K arcs, "
                   "poses dealt at random), each calibrated as the main run and predicted by that model; "
                   "printed beside the predicted error and written into report.json")


def run(args) -> int:
    from ..identification.tip_frame import fit_tip_frame, nominal_tip_note, read_fixture, tip_note, tip_urdf_edit
    from ..measurements import read_measurements
    from ..pipeline import write_outputs
    from ..reports.report import calibration_table
    from ..util.output import commit_outputs, reserve_space, staged_directory

    if args.cv is not None and args.cv < 2:
        raise PincalError(f"--cv: K is the number of folds, 2 or more (got {args.cv})")
    robot = load_nominal(args)
    if not args.no_refine:
        from ..refinement.memory import check_refinement_memory

        check_refinement_memory(robot.n_joints)
    terms, payload = joint_error_options(args, robot)
    if args.no_refine and (terms == "auto" or not terms.none or payload is not None):
        raise PincalError("--joint-errors and --payload are identified by the refinement: leave --no-refine out")
    reserve_space(args.out, *result_bytes(robot, args.dh is not None))
    couplings = couplings_of(args, robot)
    fixture = None if args.fixture is None else read_fixture(args.fixture)
    try:
        meas = read_measurements(args.measurements, robot, lock_tolerance=args.lock_tolerance,
                                 limit_tolerance=args.limit_tolerance, couplings=couplings)
    except ValueError as e:  # an option's value (read_measurements refuses before reading)
        raise PincalError(f"--coupling, --lock-tolerance or --limit-tolerance: {e}") from None
    _check_noise(args, meas)
    cal, cv, choice = _calibrations(args, robot, meas, terms, payload)
    tip = None if fixture is None else fit_tip_frame(cal, fixture)
    if cal.rejected_lines:
        lines = ", ".join(str(v) for v in cal.rejected_lines)
        print(f"rejected {len(cal.rejected_lines)} outlier(s) at {args.measurements} lines {lines}")
    with staged_directory(args.out, args.force) as tmp:
        names = [p.name for p in write_outputs(cal, tmp, plots=args.plots, tip=tip, cross_validation=cv,
                                               joint_error_choice=_choice_dict(choice))]
        if args.dh is not None:
            shutil.copyfile(robot.urdf_path, tmp / "nominal.urdf")
            names.append("nominal.urdf")
    commit_outputs()
    std = cal.refinement.parameter_std() if cal.refinement is not None else None
    print(calibration_table(cal, std=std))
    if tip is None:
        print(nominal_tip_note(robot, cal.points_in_last))
    else:
        print(tip_note(tip, tip_urdf_edit(robot, cal.chain.placements[-1], {}, tip.tip_in_last)))
    _print_results(cal, cv, choice)
    print(f"wrote {args.out}/: {', '.join(names)}")
    return 0


def _print_results(cal, cv, choice) -> None:
    """The notes, the refinement's summary, the joint error model (and its choice), the cross-validation."""
    from ..reports.report import calibration_notes, refinement_summary

    for note in calibration_notes(cal):
        print(note)
    if cal.refinement is not None:
        print(refinement_summary(cal.refinement))
    if choice is not None:
        from ..validation.model_choice import model_choice_table

        print(model_choice_table(choice))
    if cal.joint_errors is not None:
        from ..reports.joint_error_table import joint_errors_summary

        print(joint_errors_summary(cal.joint_errors))
    if cv is not None:
        from ..validation import cross_validation_table

        print(cross_validation_table(cv))


#: Folds of ``--joint-errors auto`` without ``--cv K``.
AUTO_FOLDS = 5


def _calibrations(args, robot, meas, terms, payload):
    """(the calibration, its cross-validation or ``None``, the joint error choice or ``None``) of ``meas``;
    ``terms`` ``"auto"``: every candidate cross-validated, the one chosen kept."""
    from ..pipeline import calibrate

    run_with = functools.partial(
        _run_with, payload=payload, calibrate=functools.partial(
            calibrate, robot=robot, method=args.method, joint_refinement=not args.no_refine,
            noise=None if args.noise is None else args.noise * 1e-3, noise_kind=args.noise_kind,
            reject_outliers=args.reject_outliers,
            heading_point=None if args.heading_point is None else np.array(args.heading_point),
            lock_tolerance=args.lock_tolerance))
    if terms != "auto":
        cal = run_with(terms)(meas)
        return cal, None if args.cv is None else _cross_validate(meas, run_with(terms), args.cv, cal), None
    from ..validation.model_choice import choose_joint_errors

    choice = choose_joint_errors(meas, run_with, args.cv or AUTO_FOLDS)
    return choice.best.main, choice.best.cross_validation if args.cv else None, choice


def _run_with(terms, *, calibrate, payload):
    """The main run's calibration with the joint error ``terms`` (the payload where they take one)."""
    return functools.partial(calibrate, joint_errors=terms, payload=payload if terms.compliance else None)


def _choice_dict(choice):
    if choice is None:
        return None
    from ..validation.model_choice import model_choice_dict

    return model_choice_dict(choice)


def _cross_validate(meas, run_calibration, k: int, main):
    """``--cv K``: the folds calibrated by ``run_calibration``, the main run's own call."""
    from ..validation import cross_validate

    return cross_validate(meas, run_calibration, k, main=main)


def _check_noise(args, meas) -> None:
    """Refuse ``--noise`` for a file that states its uncertainty per point (nothing overridden silently)."""
    if args.noise is not None and meas.sigma is not None:
        raise PincalError(f"--noise: {args.measurements} states a sigma per point; its points are weighted by "
                          "them and --noise does not apply")
