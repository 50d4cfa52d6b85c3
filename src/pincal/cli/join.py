"""``pincal join``: a joint log and a device's point export, or a ROS bag, joined into a measurement file."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..errors import PincalError
from ..util.output import FILE, Output
from .options import (
    add_robot,
    couplings_of,
    load_nominal,
    robot_inputs,
)

#: The options that only a bag join takes, as the command line spells them.
_BAG_OPTIONS = ("--joint-topic", "--point-topic", "--target-topic", "--base-topic", "--stamp-tolerance",
                "--max-speed", "--drop-moving")
#: The defaults of the bag options (``measurements.bag_join``'s, in the command line's units).
_JOINT_TOPIC, _STAMP_TOLERANCE, _MAX_SPEED_DEG = "/joint_states", 0.1, 0.05


def _add_bag(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group(
        "ROS bag", "instead of JOINTS.csv POINTS.txt: a rosbag2 folder or a ROS 1 .bag file (needs pincal[ros]); "
        "sensor_msgs/JointState and geometry_msgs/PointStamped, SI units, paired by header stamp")
    g.add_argument("--bag", type=Path, metavar="PATH", help="the bag to join")
    g.add_argument("--joint-topic", metavar="TOPIC",
                   help="the JointState topic (default /joint_states); its names must cover the chain")
    g.add_argument("--point-topic", metavar="TOPIC", help="the PointStamped topic of the measured points (one target)")
    g.add_argument("--target-topic", action="append", default=[], metavar="TOPIC[=NAME]",
                   help="instead of --point-topic, one PointStamped topic per target (as a tracker driver "
                   "publishes each reflector): the target is named after the topic's last name, or NAME (repeatable)")
    g.add_argument("--base-topic", metavar="TOPIC", help="a PointStamped topic of points measured on the base plane")
    g.add_argument("--stamp-tolerance", type=float, metavar="S",
                   help="a point needs a joint state within this time before and after its stamp [s] (default 0.1)")
    g.add_argument("--max-speed", type=float, metavar="DEG/S",
                   help="a joint turning faster within the stamp tolerance of a point: taken in motion [deg/s] "
                   "(default 0.05)")
    g.add_argument("--drop-moving", action="store_true",
                   help="leave points taken in motion out (counted, and listed in the file) instead of refusing them")


def add_parser(sub) -> None:
    p = sub.add_parser("join", help="join a joint log and a device's point export, or a ROS bag, into a "
                       "measurement file",
                       description="Pair each row of the joint log (sweep[,target][,name],<chain joints>) with a "
                       "point of the tracker or camera export (name x y z; ';', tab, ',' or spaces), in order or by "
                       "name, and write a measurement file (spec v2) that declares the units; values are copied "
                       "as written. The robot's nominal model registered to the points proves the pairing and the "
                       "units: a wrong angle unit, a point missing or extra, a mirrored device frame are refused. "
                       "Or, with --bag, pair each point of a ROS bag with the joint state at its stamp "
                       "(interpolated), refuse points taken in motion, and label sweeps (one joint changing between "
                       "consecutive rest positions) and poses; the nominal model proves it too: joint states in "
                       "degrees and a mirrored device frame are refused.")
    p.add_argument("joints", type=Path, nargs="?", metavar="JOINTS.csv", help="joint log: one row per measured point")
    p.add_argument("points", type=Path, nargs="?", metavar="POINTS.txt", help="point export: one point per line")
    p.add_argument("--out", required=True, type=Path, metavar="MEAS.csv", help="measurement file to write")
    p.add_argument("--length-unit", choices=("m", "mm"), help="unit of the points (default m; a bag is in m)")
    p.add_argument("--angle-unit", choices=("rad", "deg"), help="unit of the joint values (default rad; a bag: rad)")
    p.add_argument("--coupling", action="append", default=[], metavar="'J += K * I'",
                   help="the controller's coupling, written as a '# coupling:' directive (repeatable)")
    _add_bag(p)
    add_robot(p)
    p.add_argument("--force", action="store_true", help="replace an existing output")


def _check_inputs(args) -> None:
    """Either JOINTS.csv POINTS.txt or --bag with its topics; the other's options refused, by name."""
    if args.bag is None:
        if args.joints is None or args.points is None:
            raise PincalError("give JOINTS.csv and POINTS.txt, or --bag PATH with its topics")
        given = [o for o in _BAG_OPTIONS if getattr(args, o[2:].replace("-", "_")) not in (None, [], False)]
        if given:
            raise PincalError(f"{given[0]}: an option of a bag join; give --bag PATH")
        return
    if args.joints is not None:
        raise PincalError(f"{args.joints}: with --bag, give no JOINTS.csv or POINTS.txt")
    for option, unit, si in (("--length-unit", args.length_unit, "m"), ("--angle-unit", args.angle_unit, "rad")):
        if unit not in (None, si):
            raise PincalError(f"{option} {unit}: a ROS bag holds SI values ({si})")
    if (args.point_topic is None) == (not args.target_topic):
        raise PincalError("--bag: give --point-topic TOPIC (one target) or --target-topic TOPIC per target")
    for option, value in (("--stamp-tolerance", args.stamp_tolerance), ("--max-speed", args.max_speed)):
        if value is not None and not value > 0:
            raise PincalError(f"{option} {value:g}: must be positive")


def _run_bag(args, robot) -> int:
    import numpy as np

    from ..measurements.bag_join import join_bag_file, target_name
    from ..util.output import commit_outputs, reserve_space

    if args.point_topic is not None:
        topics, targets = [args.point_topic], None
    else:
        pairs = [t.partition("=") for t in args.target_topic]
        topics = [topic for topic, _, _ in pairs]
        targets = [name if eq else target_name(topic) for topic, eq, name in pairs]
    reserve_space(args.out, 4096)  # a small campaign's file; a bag's size says little of its points
    tolerance = _STAMP_TOLERANCE if args.stamp_tolerance is None else args.stamp_tolerance
    max_speed = _MAX_SPEED_DEG if args.max_speed is None else args.max_speed
    joined = join_bag_file(
        args.bag, args.out, robot, joint_topic=args.joint_topic or _JOINT_TOPIC, point_topics=topics, targets=targets,
        base_topic=args.base_topic, tolerance=tolerance, max_speed=float(np.deg2rad(max_speed)),
        drop_moving=args.drop_moving, force=args.force, couplings=couplings_of(args, robot),
    )
    commit_outputs()
    held = ", ".join(f"{label} {count}" for label, count in joined.held())
    print(f"wrote {args.out} ({len(joined)} rows: {held}; joined by stamp, device frame {joined.frame!r}"
          f"{_registered(joined.nominal_rms)})")
    if joined.ignored_joints:
        print(f"note: joints not in the chain ignored: {', '.join(joined.ignored_joints)}")
    if joined.dropped:
        print(f"dropped {len(joined.dropped)} points taken while the robot moved (--drop-moving; listed in the file)")
    return 0


def _registered(rms: float | None) -> str:
    """"; the nominal robot registers ... within X mm RMS" for ``rms`` [m], or "" when not checked."""
    return "" if rms is None else f"; the nominal robot registers to the points within {rms * 1e3:.3g} mm RMS"


def outputs(args) -> list[Output]:
    return [Output(args.out, FILE, "--out")]


def inputs(args) -> list:
    return [args.bag, *robot_inputs(args)] if args.bag is not None else [args.joints, args.points,
                                                                         *robot_inputs(args)]


def run(args) -> int:
    from ..measurements.join import join_files
    from ..util.output import commit_outputs, reserve_space

    _check_inputs(args)
    robot = load_nominal(args)
    if args.bag is not None:
        return _run_bag(args, robot)
    # The file copies the exports' numbers as written: at least half their size.
    sizes = [os.stat(p).st_size for p in (args.joints, args.points) if os.path.isfile(p)]
    reserve_space(args.out, sum(sizes) // 2)
    joined = join_files(args.joints, args.points, args.out, robot, length_unit=args.length_unit or "m",
                        angle_unit=args.angle_unit or "rad", force=args.force, couplings=couplings_of(args, robot))
    commit_outputs()
    print(f"wrote {args.out} ({len(joined)} rows, joined by {'name' if joined.by_name else 'order'}"
          f"{_registered(joined.nominal_rms)})")
    return 0
