"""What the subcommands share: the robot options, the plan options, and their values."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..errors import PincalError

__all__ = ["add_dh_convention", "add_joint_errors", "add_plan", "add_robot", "add_xacro", "couplings_of", "floats",
           "joint_error_options", "joint_list",
           "load_nominal", "lock_readings", "robot_inputs", "sweep_plan", "xacro_options"]


def floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def add_robot(parser: argparse.ArgumentParser, required: bool = True) -> None:
    group = parser.add_mutually_exclusive_group(required=required)
    group.add_argument("--robot", metavar="NAME", help="kr5, ur3, ur5, ur10, panda, xarm7, z1, so100, ... (any case)")
    group.add_argument("--urdf", metavar="PATH", type=Path, help="nominal URDF of the robot, or a xacro file (*.xacro)")
    group.add_argument("--dh", metavar="TABLE.csv", type=Path,
                       help="the robot's DH table (joint,d,theta,a,alpha[,lower,upper]; see --dh-convention)")
    add_dh_convention(parser)
    parser.add_argument("--package-dir", metavar="DIR", action="append", default=[],
                        help="folder of ROS packages, or a package, for $(find pkg) and package:// "
                        "(repeatable; searched before ROS_PACKAGE_PATH)")
    parser.add_argument("--tip", metavar="LINK", help="tip link of the chain (default: the arm's last link)")
    add_xacro(parser)


def add_xacro(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--allow-xacro", action="store_true",
                        help="run xacro on a --urdf *.xacro file: xacro evaluates the Python in its ${...} and "
                        "reads any file it names, so pincal expands one only when asked")
    parser.add_argument("--xacro-arg", metavar="NAME:=VALUE", action="append", default=[],
                        help="an argument of the xacro file, $(arg NAME) (repeatable; with --allow-xacro)")


def add_dh_convention(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dh-convention", choices=("classic", "modified"), default="classic",
                        help="classic DH, Rz(θ) Tz(d) Tx(a) Rx(α) (default), or modified (Craig), "
                        "columns joint,alpha,a,theta,d: Rx(α) Tx(a) Rz(θ) Tz(d)")


def add_plan(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--points", type=int, default=36, help="points per sweep (default 36)")
    parser.add_argument("--arc", type=float, metavar="DEG",
                        help="arc of every sweep [deg] (default: widest the limits allow)")
    parser.add_argument(
        "--lock", default="zero", metavar="zero|random|DEG,...",
        help="readings of the locked joints: zero, random (valid, seeded) or one value per joint [deg]",
    )
    parser.add_argument("--noise", type=float, default=0.01, metavar="MM",
                        help="device noise per coordinate [mm] (default 0.01)")
    parser.add_argument("--noise-kind", choices=("uniform", "gaussian"), default="uniform",
                        help="uniform ±noise (as in the paper; default) or Gaussian σ = noise")
    parser.add_argument("--base-points", type=int, default=36, help="points on the base plane (default 36)")
    parser.add_argument("--poses", type=int, default=0, help="extra points at random configurations (default 0)")
    parser.add_argument("--fixture", type=floats, metavar="X,Y,Z", default=(50.0, 30.0, 80.0),
                        help="measured point in the tip frame [mm] (default 50,30,80)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")


def joint_list(text: str | None, robot, option: str) -> tuple[int, ...]:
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


def robot_inputs(args) -> list[Path | None]:
    """The files and folders the robot options read (``--urdf``, ``--dh``, ``--package-dir``)."""
    return [getattr(args, "urdf", None), getattr(args, "dh", None), *getattr(args, "package_dir", [])]


def xacro_options(args) -> dict:
    """``load_robot``'s keywords for --allow-xacro and --xacro-arg (absent attributes: not given)."""
    from ..robot.xacro import parse_xacro_args

    texts = getattr(args, "xacro_arg", None) or []
    allow = bool(getattr(args, "allow_xacro", False))
    if texts and not allow:
        raise PincalError("--xacro-arg: the arguments of a xacro file; it is expanded only with --allow-xacro")
    try:
        return {"allow_xacro": allow, "xacro_args": parse_xacro_args(texts)}
    except ValueError as e:
        raise PincalError(f"--xacro-arg: {e}") from None


def load_nominal(args):
    """The nominal robot of whichever of --robot, --urdf, --dh was given; a DH
    table's URDF goes to ``args.work_dir/nominal.urdf``."""
    if getattr(args, "dh", None) is not None:
        from ..robot.dh_table import load_robot_from_dh

        return load_robot_from_dh(args.dh, args.dh_convention, out_urdf=args.work_dir / "nominal.urdf",
                                  tip=getattr(args, "tip", None))
    from ..robot.load import load_robot

    return load_robot(args.robot if args.robot else args.urdf, tip=getattr(args, "tip", None),
                      package_dirs=getattr(args, "package_dir", None) or [], **xacro_options(args))


def lock_readings(text: str, robot, seed: int) -> np.ndarray:
    if text == "zero":
        return np.clip(np.zeros(robot.n_joints), robot.lower, robot.upper)
    if text == "random":
        rng = np.random.default_rng(seed + 1000)
        return rng.uniform(robot.lower, robot.upper) * 0.8
    values = np.deg2rad(floats(text))
    if len(values) != robot.n_joints:
        raise PincalError(f"--lock: {len(values)} values for {robot.n_joints} joints")
    return values


def sweep_plan(args, robot):
    """The plan options' ``CampaignPlan``; a fixture on the last joint's axis is refused (``--fixture``;
    with several targets about it, ``pincal simulate`` checks each)."""
    from ..simulation import CampaignPlan, targets_in_last

    plan = CampaignPlan(
        points=args.points,
        arc=None if args.arc is None else np.deg2rad(args.arc),
        lock=tuple(lock_readings(args.lock, robot, args.seed)),
        base_points=args.base_points,
        poses=args.poses,
        noise=args.noise * 1e-3,
        noise_kind=args.noise_kind,
        fixture=tuple(np.asarray(args.fixture) * 1e-3),
    )
    try:
        if getattr(args, "targets", 1) == 1:
            targets_in_last(robot, plan)
    except ValueError as e:
        raise PincalError(f"--fixture {','.join(f'{v:g}' for v in args.fixture)}: {e}") from None
    return plan


def couplings_of(args, robot) -> list:
    """The ``--coupling`` options, parsed against the robot's chain."""
    from ..measurements import parse_coupling

    try:
        return [parse_coupling(text, robot.joint_names) for text in args.coupling]
    except ValueError as e:
        raise PincalError(f"--coupling: {e}") from None


def add_joint_errors(parser: argparse.ArgumentParser, auto: bool = True, simulated: bool = False) -> None:
    """``--joint-errors TERMS`` and ``--payload KG[@X,Y,Z]`` (``robot.joint_errors``); ``simulated``: of the
    arm ``pincal simulate`` measures."""
    what = "the simulated arm's joint errors" if simulated else "joint errors identified with the geometry"
    parser.add_argument(
        "--joint-errors", default="none", metavar="TERMS",
        help=f"{what}: none (default, rigid joints), compliance (under the "
        "gravity of the URDF's inertials and --payload; inertia-free without inertials), compliance:free, "
        "harmonics[:K] (of each joint's angle, K = 1 by default), comma-separated"
        + (", or auto (each candidate cross-validated, the simplest within the noise of the best kept)" if auto
           else ""))
    parser.add_argument("--payload", metavar="KG[@X,Y,Z]",
                        help="the payload the arm carried, for compliance: KG at the measured point, or at X,Y,Z "
                        "in the tip frame [m]")


def joint_error_options(args, robot=None):
    """(``JointErrorTerms`` or ``"auto"``, ``Payload`` or ``None``) of ``--joint-errors`` and ``--payload``;
    with ``robot``, a payload it cannot take is refused here, before any work.

    Raises:
        PincalError: an unknown term, a mass not above zero, a payload without compliance on inertials.
    """
    from ..robot.joint_errors import JointErrorTerms, Payload, check_payload, parse_joint_errors

    try:
        terms = parse_joint_errors(args.joint_errors)
    except ValueError as e:
        raise PincalError(f"--joint-errors: {e}") from None
    payload = None
    if args.payload is not None:
        try:
            payload = Payload.parse(args.payload)
        except ValueError as e:
            raise PincalError(f"--payload: {e}") from None
    if robot is not None:
        try:
            check_payload(robot, JointErrorTerms("inertials") if terms == "auto" else terms, payload)
        except ValueError as e:
            raise PincalError(str(e)) from None
    return terms, payload
