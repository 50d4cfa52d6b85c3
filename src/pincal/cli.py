"""The ``pincal`` command line: simulate, join, identify, demo, plan, view.

Exit status: 0 on success; 2 on bad input (measurement file, URDF, options,
existing output), with one line on stderr and no output left behind.

(One module, past 400 lines: the options shared by the subcommands (robot,
plan, campaign variants) and every handler read best beside each other, as
one page of the user's interface; the work itself is in the library.)
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import warnings
from pathlib import Path
from typing import TextIO

# One BLAS thread unless the environment says otherwise (read when numpy loads, so set before it):
# the command's linear algebra is on matrices of about 30 columns, where OpenBLAS's threads cost
# more than they save, and on a busy machine far more (a 30 x 30 eigh: 0.1 ms alone, 20 ms with
# two threads on two busy cores). No effect where numpy was imported first (a library caller).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from . import __version__
from .errors import PincalError, PincalWarning

__all__ = ["main"]

EXIT_BAD_INPUT = 2


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _add_robot(parser: argparse.ArgumentParser, required: bool = True) -> None:
    group = parser.add_mutually_exclusive_group(required=required)
    group.add_argument("--robot", metavar="NAME", help="kr5, ur3, ur5, ur10, panda, xarm7, z1, so100, ... (any case)")
    group.add_argument("--urdf", metavar="PATH", type=Path, help="nominal URDF of the robot, or a xacro file (*.xacro)")
    group.add_argument("--dh", metavar="TABLE.csv", type=Path,
                       help="the robot's DH table (joint,d,theta,a,alpha[,lower,upper]; see --dh-convention)")
    _add_dh_convention(parser)
    parser.add_argument("--package-dir", metavar="DIR", action="append", default=[],
                        help="folder of ROS packages, or a package, for $(find pkg) and package:// "
                        "(repeatable; searched before ROS_PACKAGE_PATH)")
    parser.add_argument("--tip", metavar="LINK", help="tip link of the chain (default: the arm's last link)")


def _add_dh_convention(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dh-convention", choices=("classic", "modified"), default="classic",
                        help="classic DH, Rz(θ) Tz(d) Tx(a) Rx(α) (default), or modified (Craig), "
                        "columns joint,alpha,a,theta,d: Rx(α) Tx(a) Rz(θ) Tz(d)")


def _add_plan(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--points", type=int, default=36, help="points per sweep (default 36)")
    parser.add_argument("--arc", type=float, metavar="DEG", help="arc of every sweep [deg] (default: widest the limits allow)")
    parser.add_argument(
        "--lock", default="zero", metavar="zero|random|DEG,...",
        help="readings of the locked joints: zero, random (valid, seeded) or one value per joint [deg]",
    )
    parser.add_argument("--noise", type=float, default=0.01, metavar="MM", help="device noise per coordinate [mm] (default 0.01)")
    parser.add_argument("--noise-kind", choices=("uniform", "gaussian"), default="uniform",
                        help="uniform ±noise (as in the paper; default) or Gaussian σ = noise")
    parser.add_argument("--base-points", type=int, default=36, help="points on the base plane (default 36)")
    parser.add_argument("--poses", type=int, default=0, help="extra points at random configurations (default 0)")
    parser.add_argument("--fixture", type=_floats, metavar="X,Y,Z", default=(50.0, 30.0, 80.0),
                        help="measured point in the tip frame [mm] (default 50,30,80)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")


def _add_campaign(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("campaign", "turn the plan into configurations to drive: inside the limits, "
                                  "free of self-collision and above the floor, in execution order")
    g.add_argument("--write-joints", type=Path, metavar="JOINTS.csv",
                   help="write the campaign's joint readings (the layout `pincal join` reads), in execution order")
    g.add_argument("--angle-unit", choices=("rad", "deg"), default="rad", help="unit of --write-joints (default rad)")
    g.add_argument("--floor", type=float, default=0.0, metavar="Z",
                   help="floor height in the robot root frame [m] (default 0: the base plane)")
    g.add_argument("--margin", type=float, default=2.0, metavar="DEG", help="distance kept from every joint limit [deg] (default 2)")
    g.add_argument("--fixture-radius", type=float, default=50.0, metavar="MM",
                   help="ball around the measured point kept above the floor [mm] (default 50)")
    g.add_argument("--check-step", type=float, default=3.0, metavar="DEG",
                   help="spacing of the configurations checked along every move [deg] (default 3)")
    g.add_argument("--target-rms", type=float, metavar="MM", help="also say how many poses reach this predicted RMS error [mm]")
    g.add_argument("--no-pose-table", dest="pose_table", action="store_false",
                   help="skip the predictions with 0/10/30/100 added poses (faster)")
    g.add_argument("--program", choices=("urscript",), help="also write a robot program visiting the campaign (UR arms)")
    g.add_argument("--program-out", type=Path, metavar="PROG.script", help="the program file (with --program)")
    g.add_argument("--dwell", type=float, default=1.0, metavar="S", help="wait before each measurement [s] (default 1)")
    g.add_argument("--force", action="store_true", help="replace existing output files")


def _add_variants(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group(
        "campaign variants", "what real campaigns bring (spec v2; JOINT: a chain joint's URDF name or its 1-based index)")
    g.add_argument("--targets", type=int, default=1, metavar="N",
                   help="N targets on the fixture (a triangle of side 60 mm around --fixture for 3), "
                   "named smr1..smrN, each measured at every configuration (default 1)")
    g.add_argument("--points-only", metavar="JOINT[,JOINT...]|all",
                   help="record these joints' sweeps without the swept joint's reading (empty cells)")
    g.add_argument("--base", choices=("plane", "device", "none"), default="plane",
                   help="plane: base-plane rows (default); device: no base rows, the device frame is the robot's "
                   "root frame ('# base: device'); none: no base rows, the device anywhere")
    g.add_argument("--no-sweep", metavar="JOINT[,JOINT...]",
                   help="joints without a sweep, identified from the poses (needs --poses N)")
    g.add_argument("--coupling", action="append", default=[], metavar="'J += K * I'",
                   help="write controller readings with this coupling (the model angle of J is its reading + K x "
                   "the reading of I) and the '# coupling:' directive (repeatable)")
    g.add_argument("--stream", action="store_true",
                   help="record each sweep as a 100 Hz stream: 2 s dwells at both ends, 0.2 deg overshoots, "
                   "ramps; the joint crosses the arc in --points / 100 s")
    g.add_argument("--units", default="m,rad", metavar="m|mm,rad|deg",
                   help="units of the file written (default m,rad; anything else writes spec v2 with '# units:')")


def _joint_list(text: str | None, robot, option: str) -> tuple[int, ...]:
    """0-based chain indices of ``text``: joint names or 1-based indices, comma-separated, or ``all``."""
    if text is None:
        return ()
    if text.strip() == "all":
        return tuple(range(robot.n_joints))
    out = []
    for item in (v.strip() for v in text.split(",")):
        if item in robot.joint_names:
            out.append(robot.joint_names.index(item))
        elif item.isdigit() and 1 <= int(item) <= robot.n_joints:
            out.append(int(item) - 1)
        else:
            raise PincalError(f"{option}: {item!r} is neither a chain joint ({', '.join(robot.joint_names)}) "
                              f"nor an index 1..{robot.n_joints}")
    return tuple(sorted(set(out)))


def _variant_plan(args, robot, plan):
    """``plan`` with the campaign variants of ``pincal simulate``'s options, and the file's units."""
    import dataclasses

    from .measurements import parse_coupling

    units = tuple(v.strip() for v in args.units.split(","))
    if len(units) != 2 or units[0] not in ("m", "mm") or units[1] not in ("rad", "deg"):
        raise PincalError(f"--units: expected m|mm,rad|deg (e.g. mm,deg), got {args.units!r}")
    no_sweep = _joint_list(args.no_sweep, robot, "--no-sweep")
    if no_sweep and args.poses <= 0:
        raise PincalError("--no-sweep: a joint without a sweep is identified from poses; give --poses N (N > 0)")
    try:
        couplings = [parse_coupling(text, robot.joint_names) for text in args.coupling]
        plan = dataclasses.replace(
            plan, targets=args.targets, points_only=_joint_list(args.points_only, robot, "--points-only"),
            base=args.base, no_sweep=no_sweep, stream=args.stream,
            coupling=tuple((c.joint, c.factor, c.source) for c in couplings),
        )
        plan.check(robot.joint_names)
    except ValueError as e:
        raise PincalError(f"campaign variant: {e}") from None
    return plan, units


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pincal",
        description="Kinematic calibration of serial revolute robots by circle point analysis "
        "with dual-vector line geometry, on Pinocchio.",
    )
    parser.add_argument("--version", action="version", version=f"pincal {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("simulate", help="simulate a perturbed robot and write its measurement file",
                       description="Perturb the nominal robot (every chain joint placement moved by a random SE(3)), "
                       "measure one sweep per joint, base-plane points and optional poses from a device placed "
                       "anywhere, and write the measurement CSV (spec v1; v2 for the campaign variants and units other than SI).")
    _add_robot(p)
    p.add_argument("--out", required=True, type=Path, metavar="MEAS.csv", help="measurement file to write")
    _add_plan(p)
    p.add_argument("--perturb-mm", type=float, default=1.0, help="joint placement translation error per axis [mm] (default 1)")
    p.add_argument("--perturb-deg", type=float, default=0.1, help="joint placement rotation error per axis [deg] (default 0.1)")
    p.add_argument("--truth", type=Path, metavar="DIR", help="also write the truth: DIR/truth.urdf and DIR/perturbation.json")
    _add_variants(p)
    p.add_argument("--force", action="store_true", help="replace existing outputs")

    p = sub.add_parser("join", help="join a joint log and a device's point export into a measurement file",
                       description="Pair each row of the joint log (sweep[,target][,name],<chain joints>) with a "
                       "point of the tracker or camera export (name x y z; ';', tab, ',' or spaces), in order or by "
                       "name, and write a measurement file (spec v2) that declares the units; values are copied "
                       "as written.")
    p.add_argument("joints", type=Path, metavar="JOINTS.csv", help="joint log: one row per measured point")
    p.add_argument("points", type=Path, metavar="POINTS.txt", help="point export: one point per line")
    p.add_argument("--out", required=True, type=Path, metavar="MEAS.csv", help="measurement file to write")
    p.add_argument("--length-unit", choices=("m", "mm"), default="m", help="unit of the points (default m)")
    p.add_argument("--angle-unit", choices=("rad", "deg"), default="rad", help="unit of the joint values (default rad)")
    p.add_argument("--coupling", action="append", default=[], metavar="'J += K * I'",
                   help="the controller's coupling, written as a '# coupling:' directive (repeatable)")
    _add_robot(p)
    p.add_argument("--force", action="store_true", help="replace an existing output")

    p = sub.add_parser("identify", help="identify the kinematics from a measurement file",
                       description="Fit the sweeps' circles, take their axes as dual-vector lines, walk the chain to "
                       "DH frames, refine the whole model on all points, and write DIR/dh.csv, DIR/report.json and "
                       "DIR/calibrated.urdf (and DIR/nominal.urdf, the URDF built from --dh).")
    p.add_argument("measurements", type=Path, metavar="MEAS.csv", help="measurement file (spec v1 or v2)")
    _add_robot(p)
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output directory (must not exist unless --force)")
    p.add_argument("--method", choices=("sweep", "geometric", "algebraic"), default="sweep",
                   help="circle fit: sweep (uses the joint readings; default), geometric, or algebraic (the paper's)")
    p.add_argument("--no-refine", action="store_true", help="the paper's method alone: no joint refinement")
    p.add_argument("--fixture", type=Path, metavar="FIXTURE.csv",
                   help="designed positions of the measured targets in the tip link frame (CSV target,x,y,z; "
                   "'# units: length=mm' allowed): with 3 or more targets, identify the tip frame and write it "
                   "into calibrated.urdf (default: the tip frame stays nominal relative to the measured point)"),
    p.add_argument("--noise", type=float, metavar="MM", help="device noise [mm] for the uncertainty (default: from the residuals)")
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
    p.add_argument("--heading-point", type=_floats, metavar="X,Y,Z",
                   help="measured reference point [m, device frame]: the base x axis points at it "
                   "(default: the nominal robot's heading at zero readings)")
    p.add_argument("--plots", action="store_true", help="also write the figures as PNG files")
    p.add_argument("--force", action="store_true", help="replace an existing output directory")

    p = sub.add_parser("demo", help="the KUKA KR5 case of the paper's Table 2, end to end",
                       description="Simulate the KR5 (as specified, and perturbed) at ±0.01 mm and ±0.1 mm, identify it "
                       "and print specification / truth / identified side by side.")
    p.add_argument("--points", type=int, default=360, help="points per sweep (default 360)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--out", type=Path, metavar="DIR", help="also write the perturbed case's outputs here")
    p.add_argument("--force", action="store_true", help="replace an existing --out directory")

    p = sub.add_parser("plan", help="predict the accuracy a measurement plan will reach",
                       description="Before measuring: from the plan and the device noise, predict the calibrated "
                       "robot's position error and name the weakest sweep. With --write-joints (or --program): the "
                       "configurations to drive, inside the limits, free of self-collision and above the floor, "
                       "in execution order, and the accuracy of that campaign.")
    _add_robot(p)
    _add_plan(p)
    _add_campaign(p)

    p = sub.add_parser("view", help="show nominal and calibrated robots side by side in meshcat",
                       description="Both robots in one meshcat scene (127.0.0.1 only), or a self-contained HTML page.")
    p.add_argument("nominal", type=Path, metavar="NOMINAL.urdf", nargs="?", help="nominal URDF (or give --dh)")
    p.add_argument("calibrated", type=Path, metavar="CALIBRATED.urdf")
    p.add_argument("--q", type=_floats, metavar="DEG,...", help="joint readings to show [deg] (default zero)")
    p.add_argument("--offset", type=float, default=0.0, metavar="M", help="shift the nominal robot along y [m] (default 0: overlaid)")
    p.add_argument("--html", type=Path, metavar="OUT.html", help="write a static page instead of serving")
    p.add_argument("--animate", action="store_true", help="sweep each joint in turn")
    p.add_argument("--measurements", type=Path, metavar="MEAS.csv",
                   help="also identify this file against the nominal robot and show its points, circles, axes and DH frames")
    p.add_argument("--open", action="store_true", help="open the live page in a web browser")
    p.add_argument("--dh", metavar="TABLE.csv", type=Path, help="the nominal robot's DH table instead of NOMINAL.urdf")
    _add_dh_convention(p)
    return parser


def _load(args):
    """The nominal robot of whichever of --robot, --urdf, --dh was given; a DH
    table's URDF goes to ``args.work_dir/nominal.urdf``."""
    if getattr(args, "dh", None) is not None:
        from .dh_table import load_robot_from_dh

        return load_robot_from_dh(args.dh, args.dh_convention, out_urdf=args.work_dir / "nominal.urdf",
                                  tip=getattr(args, "tip", None))
    from .robots import load_robot

    return load_robot(args.robot if args.robot else args.urdf, tip=args.tip, package_dirs=args.package_dir)


def _lock(text: str, robot, seed: int) -> np.ndarray:
    if text == "zero":
        return np.clip(np.zeros(robot.n_joints), robot.lower, robot.upper)
    if text == "random":
        rng = np.random.default_rng(seed + 1000)
        return rng.uniform(robot.lower, robot.upper) * 0.8
    values = np.deg2rad(_floats(text))
    if len(values) != robot.n_joints:
        raise PincalError(f"--lock: {len(values)} values for {robot.n_joints} joints")
    return values


def _sweep_plan(args, robot):
    from .simulation import CampaignPlan

    return CampaignPlan(
        points=args.points,
        arc=None if args.arc is None else np.deg2rad(args.arc),
        lock=tuple(_lock(args.lock, robot, args.seed)),
        base_points=args.base_points,
        poses=args.poses,
        noise=args.noise * 1e-3,
        noise_kind=args.noise_kind,
        fixture=tuple(np.asarray(args.fixture) * 1e-3),
    )


def _cmd_simulate(args) -> int:
    from .measurements import write_measurements
    from .output import check_writable
    from .simulation import perturb_robot, simulate

    check_writable(args.out, args.force)
    if args.truth is not None:
        check_writable(args.truth, args.force)
    robot = _load(args)
    truth, perturbation = perturb_robot(
        robot, args.perturb_mm * 1e-3, np.deg2rad(args.perturb_deg), seed=args.seed
    )
    plan, units = _variant_plan(args, robot, _sweep_plan(args, robot))
    campaign = simulate(truth, plan, seed=args.seed)
    if args.truth is not None:
        from .simulation import write_truth

        write_truth(args.truth, robot, truth, perturbation, campaign, force=args.force)
    write_measurements(campaign.measurements, args.out, units=units)
    print(f"wrote {args.out} ({len(campaign.measurements)} rows)")
    return 0


def _couplings(args, robot) -> list:
    """The ``--coupling`` options, parsed against the robot's chain."""
    from .measurements import parse_coupling

    try:
        return [parse_coupling(text, robot.joint_names) for text in args.coupling]
    except ValueError as e:
        raise PincalError(f"--coupling: {e}") from None


def _cmd_join(args) -> int:
    from .measurements.join import join_files
    from .output import check_writable

    check_writable(args.out, args.force)
    robot = _load(args)
    joined = join_files(args.joints, args.points, args.out, robot, length_unit=args.length_unit,
                        angle_unit=args.angle_unit, force=args.force, couplings=_couplings(args, robot))
    print(f"wrote {args.out} ({len(joined)} rows, joined by {'name' if joined.by_name else 'order'})")
    return 0


def _cmd_identify(args) -> int:
    from .measurements import read_measurements
    from .output import check_writable, staged_directory
    from .pipeline import calibrate, write_outputs
    from .report import calibration_notes, refinement_summary, table2
    from .tip_frame import fit_tip_frame, nominal_tip_note, read_fixture, tip_note, tip_urdf_edit

    check_writable(args.out, args.force)
    robot = _load(args)
    couplings = _couplings(args, robot)
    fixture = None if args.fixture is None else read_fixture(args.fixture)
    try:
        meas = read_measurements(args.measurements, robot, lock_tolerance=args.lock_tolerance,
                                 limit_tolerance=args.limit_tolerance, couplings=couplings)
    except ValueError as e:  # an option's value (read_measurements refuses before reading)
        raise PincalError(f"--coupling, --lock-tolerance or --limit-tolerance: {e}") from None
    cal = calibrate(
        meas, robot, method=args.method, joint_refinement=not args.no_refine,
        noise=None if args.noise is None else args.noise * 1e-3, noise_kind=args.noise_kind,
        reject_outliers=args.reject_outliers,
        heading_point=None if args.heading_point is None else np.array(args.heading_point),
    )
    tip = None if fixture is None else fit_tip_frame(cal, fixture)
    if cal.rejected_lines:
        lines = ", ".join(str(v) for v in cal.rejected_lines)
        print(f"rejected {len(cal.rejected_lines)} outlier(s) at {args.measurements} lines {lines}")
    with staged_directory(args.out, args.force) as tmp:
        names = [p.name for p in write_outputs(cal, tmp, plots=args.plots, tip=tip)]
        if args.dh is not None:
            shutil.copyfile(robot.urdf_path, tmp / "nominal.urdf")
            names.append("nominal.urdf")
    std = cal.refinement.parameter_std() if cal.refinement is not None else None
    print(table2(robot.joint_names, {"nominal": cal.nominal, "identified": cal.identified}, reference="nominal", std=std))
    if tip is None:
        print(nominal_tip_note(robot, cal.points_in_last))
    else:
        print(tip_note(tip, tip_urdf_edit(robot, cal.chain.placements[-1], {}, tip.tip_in_last)))
    for note in calibration_notes(cal):
        print(note)
    if cal.refinement is not None:
        print(refinement_summary(cal.refinement))
    print(f"wrote {args.out}/: {', '.join(names)}")
    return 0


def _cmd_demo(args) -> int:
    from .simulation.demo import run_demo

    print(run_demo(points=args.points, seed=args.seed, out=args.out, force=args.force))
    return 0


def _cmd_plan(args) -> int:
    from .refine import plan_calibration
    from .report import plan_table

    robot = _load(args)
    plan = _sweep_plan(args, robot)
    if args.write_joints is None and args.program is None:
        result = plan_calibration(robot, plan, plan.noise, noise_kind=plan.noise_kind, seed=args.seed)
        print(plan_table(result))
        return 0
    return _plan_campaign(args, robot, plan)


def _plan_campaign(args, robot, plan) -> int:
    from .campaign import plan_campaign, pose_predictions, pose_table, write_joints
    from .collision import build_collision_checker
    from .output import atomic_file, check_writable
    from .refine import plan_calibration, predict_campaign
    from .report import plan_table
    from .urscript import is_universal_robot, urscript_program

    for name, value, ok in (("--margin", args.margin, args.margin >= 0), ("--check-step", args.check_step, args.check_step > 0),
                            ("--fixture-radius", args.fixture_radius, args.fixture_radius >= 0),
                            ("--dwell", args.dwell, args.dwell >= 0)):
        if not ok:
            raise PincalError(f"{name} {value:g}: must be {'positive' if name == '--check-step' else 'non-negative'}")
    if args.program is not None:
        if args.program_out is None:
            raise PincalError("--program needs --program-out PROG.script")
        if not is_universal_robot(robot.joint_names):
            raise PincalError(f"--program urscript: {robot.name} is not a Universal Robots arm")
        check_writable(args.program_out, args.force)
    if args.write_joints is not None:
        check_writable(args.write_joints, args.force)
    checker = build_collision_checker(robot, args.floor, np.array(plan.fixture), args.fixture_radius * 1e-3)
    try:
        campaign = plan_campaign(robot, plan, checker, np.deg2rad(args.margin), np.deg2rad(args.check_step), args.seed)
    except ValueError as exc:
        raise PincalError(str(exc)) from None
    result = predict_campaign(robot, campaign.q, campaign.kind, plan, plan.noise, plan.noise_kind, seed=args.seed)
    if args.pose_table or args.target_rms is not None:
        counts = (0, 10, 30, 100) if args.target_rms is None else (0, 5, 10, 20, 30, 50, 100, 200, 500)
        predictions = pose_predictions(robot, campaign, checker, plan.noise, plan.noise_kind, counts, seed=args.seed)
    program = urscript_program(campaign, dwell=args.dwell) if args.program is not None else None
    if args.write_joints is not None:
        write_joints(args.write_joints, campaign, args.angle_unit)
    if program is not None:
        with atomic_file(args.program_out) as tmp:
            tmp.write_text(program, encoding="utf-8")
    drawn = plan_calibration(robot, plan, plan.noise, noise_kind=plan.noise_kind, seed=args.seed)
    print(campaign.summary())
    if checker.removed_pairs:
        print("left out of the checks, in contact at zero readings already (mesh artefacts, the mounting): "
              + "; ".join(f"{a}–{b}" for a, b in checker.removed_pairs))
    print(f"predicted RMS error: {result.predicted_rms * 1e3:.4g} mm for this campaign; "
          f"{drawn.predicted_rms * 1e3:.4g} mm for the plan as drawn, ignoring collisions, floor and margin")
    print("predicted accuracy of this campaign, as written:")
    print(plan_table(result))
    if args.pose_table or args.target_rms is not None:
        print(pose_table(predictions, None if args.target_rms is None else args.target_rms * 1e-3))
    for path in (args.write_joints, args.program_out if args.program else None):
        if path is not None:
            print(f"wrote {path}")
    return 0


def _cmd_view(args: argparse.Namespace, out: TextIO | None = None) -> int:
    """``pincal view``; returns the exit status.

    ``args`` attributes (missing optional ones count as not given):
        nominal, calibrated: the two URDF paths.
        q: joint readings [deg] (sequence of n floats), or ``None`` for zero.
        offset: shift of the nominal robot along y [m].
        html: write the static page there instead of serving, or ``None``.
        animate: add the demo motion (each joint swings in turn).
        measurements: a measurement file; it is calibrated against the
            nominal robot as ``pincal identify`` does (outliers, refinement)
            and drawn as the points / circles / axes / frames layers.
        open: open the live page in the default browser.

    Serving blocks until Ctrl-C.
    """
    from .robots import load_robot
    from .viewer import demo_motion, show_side_by_side

    out = sys.stdout if out is None else out
    if (getattr(args, "dh", None) is None) == (args.nominal is None):
        raise PincalError("give the nominal robot as NOMINAL.urdf or as --dh TABLE.csv (one of the two)")
    nominal = _load(args) if getattr(args, "dh", None) is not None else load_robot(args.nominal)
    calibration = None
    measurements = getattr(args, "measurements", None)
    if measurements is not None:
        from .measurements import read_measurements
        from .pipeline import calibrate

        calibration = calibrate(read_measurements(measurements, nominal), nominal)
    q = getattr(args, "q", None)
    if q is not None:
        if len(q) != nominal.n_joints:
            raise PincalError(f"--q: {len(q)} values for {nominal.n_joints} joints")
        q = np.deg2rad(np.asarray(q, dtype=float))
    html = getattr(args, "html", None)
    view = show_side_by_side(
        nominal, args.calibrated, calibration=calibration, q=q,
        offset=float(getattr(args, "offset", 0.0) or 0.0), html=None if html is None else Path(html),
        open=bool(getattr(args, "open", False)) and html is None,
    )
    if getattr(args, "animate", False):
        view.animate(demo_motion(nominal), dt=1 / 30, repetitions=1)
        if html is not None:
            view.save_html(html)  # again, with the animation
    if html is not None:
        out.write(f"wrote {html}\n")
        return 0
    out.write(f"meshcat: {view.url} (127.0.0.1 only; layers: {', '.join(view.layer_names)}); Ctrl-C to stop\n")
    out.flush()
    try:
        view.server.process.wait()
    except KeyboardInterrupt:
        pass
    finally:
        view.close()
    return 0


_COMMANDS = {
    "simulate": _cmd_simulate,
    "join": _cmd_join,
    "identify": _cmd_identify,
    "demo": _cmd_demo,
    "plan": _cmd_plan,
    "view": _cmd_view,
}


def main(argv: list[str] | None = None) -> int:
    """Run ``pincal`` with ``argv`` (default: the process arguments); returns the exit status."""
    args = _build_parser().parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("always", PincalWarning)
        warnings.showwarning = _show_warning
        try:
            with tempfile.TemporaryDirectory(prefix="pincal-") as work:
                args.work_dir = Path(work)
                return _COMMANDS[args.command](args)
        except PincalError as exc:
            print(f"pincal {args.command}: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"pincal: warning: {message}", file=sys.stderr)


def run() -> None:
    """The ``pincal`` console script: ``main()``, then exit without the interpreter's teardown.

    Tearing down numpy, Pinocchio and the command's objects takes about 40 ms
    (an eighth of a small command) and does nothing a finished command needs:
    every output was written and closed. The exit handlers still run and the
    standard streams are flushed (a failed flush exits 120, as Python's does).
    """
    import atexit

    status = main()
    atexit._run_exitfuncs()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):
        os._exit(120)
    os._exit(status)


if __name__ == "__main__":
    run()
