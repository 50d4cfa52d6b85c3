"""``pincal simulate``: a perturbed robot's measurement file (and its truth)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..errors import PincalError
from ..util.output import FILE, FOLDER, Output
from .options import (
    add_joint_errors,
    add_plan,
    add_robot,
    floats,
    joint_error_options,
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
    _add_joint_errors(p)
    p.add_argument("--force", action="store_true", help="replace existing outputs")


#: What ``--joint-errors`` alone gives the simulated arm: a compliance [rad/Nm] on every joint whose
#: gravity torque varies, and harmonic amplitudes [rad] (both a and b; divided by k for harmonic k).
DEFAULT_COMPLIANCE, DEFAULT_HARMONIC = 2e-5, 2e-4


def _add_joint_errors(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group(
        "joint errors", "an arm whose joints turn by their reading plus compliance under gravity and harmonics "
        "(the model of pincal identify --joint-errors; the torques are the nominal URDF's inertials and --payload)")
    add_joint_errors(g, auto=False, simulated=True)
    g.add_argument("--compliance", metavar="JOINT=C[,JOINT=C...]",
                   help=f"joint compliances [rad/Nm] (the others 0; --joint-errors compliance alone: "
                   f"{DEFAULT_COMPLIANCE:g} on every joint whose torque varies)")
    g.add_argument("--harmonics", metavar="JOINT=A1,B1[,A2,B2...]", action="append", default=[],
                   help=f"a joint's harmonics A_k sin(k q) + B_k cos(k q) [rad] (repeatable, one joint each; "
                   f"--joint-errors harmonics:K alone: {DEFAULT_HARMONIC:g}/k each)")


def _joint_errors(args, robot, plan):
    """The simulated arm's ``JointErrors`` (on the nominal robot's gravity, as identify models it), or ``None``."""
    from ..robot.joint_errors import JointErrors, JointErrorTerms, error_basis, has_inertials
    from ..simulation import targets_in_last

    named, payload = joint_error_options(args)
    compliance = _joint_values(args.compliance, robot, "--compliance") if args.compliance else {}
    harmonics = {}
    for text in args.harmonics:
        harmonics.update(_joint_values(text, robot, "--harmonics", many=True))
    order = max([len(v) // 2 for v in harmonics.values()] + [named.harmonics])
    terms = JointErrorTerms("inertials" if compliance or named.compliance else None, order)
    if named.compliance == "free" or (args.joint_errors != "none" and str(named) != str(terms)):
        raise PincalError(f"--joint-errors {args.joint_errors}: the arm's values give {terms} (--compliance, "
                          "--harmonics); the simulated arm takes compliance on the URDF's inertials")
    if terms.compliance and not has_inertials(robot):
        raise PincalError(f"--compliance: {robot.name} has no inertials (a DH table's are placeholders): "
                          "the simulated arm's gravity torques need the URDF's")
    if terms.none:
        if payload is not None:
            raise PincalError("--payload: the arm has no compliance (give --compliance or --joint-errors compliance)")
        return None
    try:
        basis = error_basis(robot, terms, payload, targets_in_last(robot, plan)[0])
    except ValueError as e:
        raise PincalError(str(e)) from None
    coef = []
    for kind, j, k in basis.kinds:
        name = robot.joint_names[j]
        if kind == "compliance":
            coef.append(compliance.get(name, 0.0) if compliance else DEFAULT_COMPLIANCE)
        elif not harmonics:  # --joint-errors harmonics:K alone
            coef.append(DEFAULT_HARMONIC / k)
        else:
            values = harmonics.get(name, [])
            at = 2 * (k - 1) + (kind == "harmonic cos")
            coef.append(values[at] if at < len(values) else 0.0)
    return JointErrors(basis, np.array(coef))


def _joint_values(text: str, robot, option: str, many: bool = False) -> dict:
    """{joint name: value} (or values, ``many``) of ``JOINT=V[,JOINT=V]`` / ``JOINT=V1,V2,...``."""
    pairs = [text] if many else text.split(",")
    out = {}
    for pair in pairs:
        joint, sep, value = pair.partition("=")
        try:
            name = robot.joint_names[joint_list(joint.strip(), robot, option)[0]]
            values = [float(v) for v in value.split(",")]
        except (ValueError, PincalError, IndexError):
            raise PincalError(f"{option} {text}: expected JOINT={'A1,B1,...' if many else 'C'} with JOINT a chain "
                              "joint (name or 1-based index) and numbers") from None
        if not sep or not np.all(np.isfinite(values)) or (many and len(values) % 2):
            raise PincalError(f"{option} {text}: expected JOINT={'A1,B1,... (pairs)' if many else 'C'}, finite numbers")
        out[name] = values if many else values[0]
    return out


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
    errors = _joint_errors(args, robot, plan)
    campaign = simulate(truth, plan, seed=args.seed, joint_errors=errors)
    if args.truth is not None:
        from ..simulation import write_truth

        write_truth(args.truth, robot, truth, perturbation, campaign, force=args.force, joint_errors=errors)
    write_measurements(campaign.measurements, args.out, units=units)
    commit_outputs()
    print(f"wrote {args.out} ({len(campaign.measurements)} rows)")
    return 0
