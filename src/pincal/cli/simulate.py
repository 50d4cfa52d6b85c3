"""``pincal simulate``: a perturbed robot's measurement file (and its truth)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..errors import PincalError
from ..util.output import FILE, FOLDER, Output
from .options import (
    add_plan,
    add_robot,
    floats,
    joint_list,
    load_nominal,
    robot_inputs,
    sweep_plan,
)


def _add_variants(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group(
        "campaign variants",
        "what real campaigns bring (spec v2; JOINT: a chain joint's URDF name or its 1-based index)")
    g.add_argument("--targets", type=int, default=1, metavar="N",
                   help="N targets on the fixture (a triangle of side 60 mm around --fixture for 3), "
                   "named smr1..smrN, each measured at every configuration (default 1)")
    g.add_argument("--points-only", metavar="JOINT[,JOINT...]|all",
                   help="record these joints' sweeps without the swept joint's reading (empty cells)")
    g.add_argument("--base", choices=("plane", "device", "none"), default="plane",
                   help="plane: base-plane rows (default); device: no base rows, the device frame is the robot's "
                   "root frame ('# base: device'); none: no base rows, the device anywhere")
    g.add_argument("--no-sweep", metavar="JOINT[,JOINT...]|all",
                   help="joints without a sweep, identified from the poses (needs --poses N); 'all': a campaign "
                   "of random poses alone")
    g.add_argument("--park", metavar="JOINT[,JOINT...]",
                   help="joints parked for the whole campaign at their --lock reading (a torso or a track axis): "
                   "no sweep of them, every pose has them at the lock")
    g.add_argument("--sigma", type=floats, metavar="MIN,MAX",
                   help="a per-point uncertainty [mm]: each point's σ drawn uniformly in MIN..MAX, its noise of that "
                   "σ (--noise-kind's shape; --noise unused), written as the file's sigma column (spec v2)")
    g.add_argument("--coupling", action="append", default=[], metavar="'J += K * I'",
                   help="write controller readings with this coupling (the model angle of J is its reading + K x "
                   "the reading of I) and the '# coupling:' directive (repeatable)")
    g.add_argument("--stream", action="store_true",
                   help="record each sweep as a 100 Hz stream: 2 s dwells at both ends, 0.2 deg overshoots, "
                   "ramps; the joint crosses the arc in --points / 100 s")
    g.add_argument("--units", default="m,rad", metavar="m|mm,rad|deg",
                   help="units of the file written (default m,rad; anything else writes spec v2 with '# units:')")


def _variant_plan(args, robot, plan):
    """``plan`` with the campaign variants of ``pincal simulate``'s options, and the file's units."""
    import dataclasses

    from ..measurements import parse_coupling
    from ..simulation import targets_in_last

    units = tuple(v.strip() for v in args.units.split(","))
    if len(units) != 2 or units[0] not in ("m", "mm") or units[1] not in ("rad", "deg"):
        raise PincalError(f"--units: expected m|mm,rad|deg (e.g. mm,deg), got {args.units!r}")
    no_sweep = joint_list(args.no_sweep, robot, "--no-sweep")
    if no_sweep and args.poses <= 0:
        raise PincalError("--no-sweep: a joint without a sweep is identified from poses; give --poses N (N > 0)")
    if args.sigma is not None and not (len(args.sigma) == 2 and 0 < args.sigma[0] <= args.sigma[1] < np.inf):
        raise PincalError(f"--sigma: expected MIN,MAX [mm] with 0 < MIN <= MAX, got {args.sigma}")
    sigma = None if args.sigma is None else (args.sigma[0] * 1e-3, args.sigma[1] * 1e-3)
    try:
        couplings = [parse_coupling(text, robot.joint_names) for text in args.coupling]
        plan = dataclasses.replace(
            plan, targets=args.targets, points_only=joint_list(args.points_only, robot, "--points-only"),
            base=args.base, no_sweep=no_sweep, stream=args.stream, parked=joint_list(args.park, robot, "--park"),
            sigma=sigma,
            coupling=tuple((c.joint, c.factor, c.source) for c in couplings),
        )
        plan.check(robot.joint_names)
        targets_in_last(robot, plan)
    except ValueError as e:
        raise PincalError(f"campaign variant: {e}") from None
    return plan, units


def add_parser(sub) -> None:
    p = sub.add_parser("simulate", help="simulate a perturbed robot and write its measurement file",
                       description="Perturb the nominal robot (every chain joint placement moved by a random SE(3)), "
                       "measure one sweep per joint, base-plane points and optional poses from a device placed "
                       "anywhere, and write the measurement CSV (spec v1; v2 for the campaign variants and units "
                       "other than SI).")
    add_robot(p)
    p.add_argument("--out", required=True, type=Path, metavar="MEAS.csv", help="measurement file to write")
    add_plan(p)
    p.add_argument("--perturb-mm", type=float, default=1.0,
                   help="joint placement translation error per axis [mm] (default 1)")
    p.add_argument("--perturb-deg", type=float, default=0.1,
                   help="joint placement rotation error per axis [deg] (default 0.1)")
    p.add_argument("--truth", type=Path, metavar="DIR",
                   help="also write the truth: DIR/truth.urdf and DIR/perturbation.json")
    _add_variants(p)
    p.add_argument("--force", action="store_true", help="replace existing outputs")


def outputs(args) -> list[Output]:
    truth = [] if args.truth is None else [Output(args.truth, FOLDER, "--truth")]
    return [Output(args.out, FILE, "--out"), *truth]


def inputs(args) -> list:
    return robot_inputs(args)


def _reserve(args, robot) -> None:
    """Refuse now outputs their filesystems cannot take: at least a few bytes a value of every row."""
    from ..util.output import reserve_space

    n = robot.n_joints
    sweep = args.points + (500 if args.stream else 0)  # a stream's dwells and ramps: 5 s at 100 Hz
    rows = (n * sweep + args.poses) * max(1, args.targets) + args.base_points
    size = rows * (3 * n + 40)
    reserve_space(args.out, size)
    if args.truth is not None:
        reserve_space(args.truth, robot.urdf_path.stat().st_size + 512 * n + 2048)


def run(args) -> int:
    from ..measurements import write_measurements
    from ..simulation import perturb_robot, simulate
    from ..util.output import commit_outputs

    robot = load_nominal(args)
    _reserve(args, robot)
    truth, perturbation = perturb_robot(
        robot, args.perturb_mm * 1e-3, np.deg2rad(args.perturb_deg), seed=args.seed
    )
    plan, units = _variant_plan(args, robot, sweep_plan(args, robot))
    campaign = simulate(truth, plan, seed=args.seed)
    if args.truth is not None:
        from ..simulation import write_truth

        write_truth(args.truth, robot, truth, perturbation, campaign, force=args.force)
    write_measurements(campaign.measurements, args.out, units=units)
    commit_outputs()
    print(f"wrote {args.out} ({len(campaign.measurements)} rows)")
    return 0
