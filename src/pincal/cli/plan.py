"""``pincal plan``: the accuracy a plan will reach; with --write-joints, the campaign to drive."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..errors import PincalError
from ..util.output import FILE, Output
from .options import (
    add_joint_errors,
    add_plan,
    add_robot,
    joint_error_options,
    joint_list,
    load_nominal,
    robot_inputs,
    sweep_plan,
)


def _add_campaign(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("campaign", "turn the plan into configurations to drive: inside the limits, "
                                  "free of self-collision and above the floor, in execution order")
    g.add_argument("--write-joints", type=Path, metavar="JOINTS.csv",
                   help="write the campaign's joint readings (the layout `pincal join` reads), in execution order")
    g.add_argument("--angle-unit", choices=("rad", "deg"), default="rad", help="unit of --write-joints (default rad)")
    g.add_argument("--floor", type=float, default=0.0, metavar="Z",
                   help="floor height in the robot root frame [m] (default 0: the base plane)")
    g.add_argument("--margin", type=float, default=2.0, metavar="DEG",
                   help="distance kept from every joint limit [deg] (default 2)")
    g.add_argument("--fixture-radius", type=float, default=50.0, metavar="MM",
                   help="ball around the measured point kept above the floor [mm] (default 50)")
    g.add_argument("--check-step", type=float, default=3.0, metavar="DEG",
                   help="spacing of the configurations checked along every move [deg] (default 3)")
    g.add_argument("--target-rms", type=float, metavar="MM",
                   help="also say how many poses reach this predicted RMS error [mm]")
    g.add_argument("--no-pose-table", dest="pose_table", action="store_false",
                   help="skip the predictions with 0/10/30/100 added poses (faster)")
    g.add_argument("--program", choices=("urscript",),
                   help="also write a robot program visiting the campaign (UR arms)")
    g.add_argument("--program-out", type=Path, metavar="PROG.script", help="the program file (with --program)")
    g.add_argument("--dwell", type=float, default=1.0, metavar="S", help="wait before each measurement [s] (default 1)")
    g.add_argument("--force", action="store_true", help="replace existing output files")
    p = parser.add_argument_group("poses", "--poses N: N configurations chosen for observability among random free "
                                  "ones, each greedily the one that adds most to the determinant of the refinement's "
                                  "information (D-optimal), the sweeps' information the prior")
    p.add_argument("--no-sweep", metavar="JOINT[,JOINT...]|all",
                   help="joints without a sweep, identified from the poses (needs --poses N); all: a campaign of "
                   "poses alone")
    p.add_argument("--candidates", type=int, default=500, metavar="K",
                   help="random free configurations the poses are chosen among (default 500)")
    p.add_argument("--pose-choice", choices=("d-optimal", "random"), default="d-optimal",
                   help="d-optimal (default), or random: the candidates in the order drawn (to compare)")


def _campaign(args, robot, plan, checker, errors):
    """The campaign about --lock, or without one about the default rule's lock (``planning.lock``), and the
    line saying which (``None`` for an explicit --lock); plan, with the lock used."""
    import dataclasses

    from ..planning.campaign import plan_campaign
    from ..planning.lock import plan_default_campaign

    margin, step = np.deg2rad(args.margin), np.deg2rad(args.check_step)
    poses = {"candidates": args.candidates, "criterion": args.pose_choice, "errors": errors}
    try:
        if args.lock is not None:
            return plan_campaign(robot, plan, checker, margin, step, args.seed, **poses), None, plan
        campaign, choice = plan_default_campaign(robot, plan, checker, margin, step, args.seed, **poses)
    except ValueError as exc:
        raise PincalError(str(exc)) from None
    return campaign, choice.note(), dataclasses.replace(plan, lock=choice.lock)


def _plan_campaign(args, robot, plan, errors) -> int:
    from ..planning import plan_calibration, predict_campaign
    from ..planning.campaign import write_joints
    from ..planning.collision import build_collision_checker
    from ..planning.urscript import urscript_program
    from ..reports.report import plan_table
    from ..robot.model import is_universal_robot
    from ..util.output import atomic_file, commit_outputs

    for name, value, ok in (("--margin", args.margin, args.margin >= 0),
                            ("--check-step", args.check_step, args.check_step > 0),
                            ("--fixture-radius", args.fixture_radius, args.fixture_radius >= 0),
                            ("--dwell", args.dwell, args.dwell >= 0),
                            ("--candidates", args.candidates, args.candidates > 0)):
        if not ok:
            sign = "positive" if name in ("--check-step", "--candidates") else "non-negative"
            raise PincalError(f"{name} {value:g}: must be {sign}")
    if args.program is not None:
        if args.program_out is None:
            raise PincalError("--program needs --program-out PROG.script")
        if not is_universal_robot(robot.joint_names):
            raise PincalError(f"--program urscript: {robot.name} is not a Universal Robots arm")
    _reserve(args, robot)
    checker = build_collision_checker(robot, args.floor, np.array(plan.fixture), args.fixture_radius * 1e-3)
    campaign, lock_note, plan = _campaign(args, robot, plan, checker, errors)
    result = predict_campaign(robot, campaign.q, campaign.kind, plan, plan.noise, plan.noise_kind, seed=args.seed,
                              errors=errors)
    if args.pose_table or args.target_rms is not None:
        counts = (0, 10, 30, 100) if args.target_rms is None else (0, 5, 10, 20, 30, 50, 100, 200, 500)
        predictions = _pose_predictions(args, robot, campaign, checker, plan, counts, errors)
    program = urscript_program(campaign, dwell=args.dwell) if args.program is not None else None
    if args.write_joints is not None:
        write_joints(args.write_joints, campaign, args.angle_unit)
    if program is not None:
        with atomic_file(args.program_out) as tmp:
            tmp.write_text(program, encoding="utf-8")
    commit_outputs()
    drawn = plan_calibration(robot, plan, plan.noise, noise_kind=plan.noise_kind, seed=args.seed, errors=errors)
    if lock_note is not None:
        print(lock_note)
    print(campaign.summary())
    if checker.removed_pairs:
        print("left out of the checks, in contact at zero readings already (mesh artefacts, the mounting): "
              + "; ".join(f"{a}–{b}" for a, b in checker.removed_pairs))
    print(f"predicted RMS error: {result.predicted_rms * 1e3:.4g} mm for this campaign; "
          f"{drawn.predicted_rms * 1e3:.4g} mm for the plan as drawn, ignoring collisions, floor and margin")
    print("predicted accuracy of this campaign, as written:")
    print(plan_table(result))
    if args.pose_table or args.target_rms is not None:
        from ..planning.pose_table import pose_table

        print(pose_table(predictions, None if args.target_rms is None else args.target_rms * 1e-3))
    for path in (args.write_joints, args.program_out if args.program else None):
        if path is not None:
            print(f"wrote {path}")
    return 0


def outputs(args) -> list[Output]:
    program = args.program_out if args.program is not None else None
    return [Output(path, FILE, option) for path, option in ((args.write_joints, "--write-joints"),
                                                            (program, "--program-out")) if path is not None]


def inputs(args) -> list:
    return robot_inputs(args)


def _reserve(args, robot) -> None:
    """Refuse now files their filesystems cannot take: at least a few bytes a value of every row."""
    from ..util.output import reserve_space

    rows = robot.n_joints * args.points + args.base_points + args.poses
    if args.write_joints is not None:
        reserve_space(args.write_joints, rows * (3 * robot.n_joints + 8))
    if args.program is not None:
        reserve_space(args.program_out, rows * (4 * robot.n_joints + 40))


def add_parser(sub) -> None:
    p = sub.add_parser("plan", help="predict the accuracy a measurement plan will reach",
                       description="Before measuring: from the plan and the device noise, predict the calibrated "
                       "robot's position error and name the weakest sweep. With --write-joints (or --program): the "
                       "configurations to drive, inside the limits, free of self-collision and above the floor, "
                       "in execution order, and the accuracy of that campaign. Without --lock the campaign is planned "
                       "about zero readings or, when they are not free, about the first free pose of a fixed rule "
                       "(joint 2, then 3, ... turned from zero by +30, -30, +60, -60, +90, -90 deg), printed; an "
                       "explicit --lock that is not free is an error.")
    add_robot(p)
    add_plan(p)
    add_joint_errors(p, auto=False)
    _add_campaign(p)
    # No --lock: zero readings, or (with --write-joints / --program) the first free pose of planning.lock's rule.
    p.set_defaults(lock=None)


def _pose_predictions(args, robot, campaign, checker, plan, counts, errors):
    from ..planning.pose_table import pose_predictions

    return pose_predictions(robot, campaign, checker, plan.noise, plan.noise_kind, counts, seed=args.seed,
                            candidates=args.candidates, errors=errors)


def _with_poses(args, robot, plan):
    """``plan`` with --no-sweep; refuses joints without a sweep and no poses to identify them."""
    import dataclasses

    no_sweep = joint_list(args.no_sweep, robot, "--no-sweep")
    if no_sweep and args.poses <= 0:
        raise PincalError("--no-sweep: a joint without a sweep is identified from poses; give --poses N (N > 0)")
    if args.poses < 0:
        raise PincalError(f"--poses {args.poses}: must be 0 or more")
    return dataclasses.replace(plan, no_sweep=no_sweep)


def run(args) -> int:
    from ..planning import plan_calibration
    from ..refinement.memory import check_refinement_memory
    from ..reports.report import plan_table

    robot = load_nominal(args)
    check_refinement_memory(robot.n_joints)
    plan = sweep_plan(argparse.Namespace(**{**vars(args), "lock": args.lock or "zero"}), robot)
    plan = _with_poses(args, robot, plan)
    errors = _joint_errors(args, robot, plan)
    if args.write_joints is None and args.program is None and plan.poses == 0:
        result = plan_calibration(robot, plan, plan.noise, noise_kind=plan.noise_kind, seed=args.seed, errors=errors)
        print(plan_table(result))
        return 0
    return _plan_campaign(args, robot, plan, errors)


def _joint_errors(args, robot, plan):
    """The ``JointErrorBasis`` of --joint-errors and --payload (the payload at the plan's measured point
    unless placed), or ``None`` for rigid joints; ``auto`` refused: it chooses by cross-validating
    measured data, and a plan has none (name the terms: the largest auto tries is compliance,harmonics)."""
    from ..robot.joint_errors import error_basis
    from ..simulation import targets_in_last

    terms, payload = joint_error_options(args, robot)
    if terms == "auto":
        raise PincalError("--joint-errors auto: a plan has no data to choose the terms by; name them (the largest "
                          "auto tries: compliance,harmonics)")
    if terms.none:
        return None
    try:
        basis = error_basis(robot, terms, payload, targets_in_last(robot, plan)[0])
    except ValueError as e:
        raise PincalError(f"--joint-errors {terms}: {e}") from None
    print(f"joint errors planned for: {basis.terms}" + ("" if payload is None else f", payload {payload}")
          + f" ({basis.size} coefficients)")
    return basis
