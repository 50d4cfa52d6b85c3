"""``pincal join``: a joint log and a device's point export joined into a measurement file."""

from __future__ import annotations

from pathlib import Path

from .options import (
    add_robot,
    couplings_of,
    load_nominal,
)


def add_parser(sub) -> None:
    p = sub.add_parser("join", help="join a joint log and a device's point export into a measurement file",
                       description="Pair each row of the joint log (sweep[,target][,name],<chain joints>) with a "
                       "point of the tracker or camera export (name x y z; ';', tab, ',' or spaces), in order or by "
                       "name, and write a measurement file (spec v2) that declares the units; values are copied "
                       "as written. The robot's nominal model registered to the points proves the pairing and the "
                       "units: a wrong angle unit, a point missing or extra, a mirrored device frame are refused.")
    p.add_argument("joints", type=Path, metavar="JOINTS.csv", help="joint log: one row per measured point")
    p.add_argument("points", type=Path, metavar="POINTS.txt", help="point export: one point per line")
    p.add_argument("--out", required=True, type=Path, metavar="MEAS.csv", help="measurement file to write")
    p.add_argument("--length-unit", choices=("m", "mm"), default="m", help="unit of the points (default m)")
    p.add_argument("--angle-unit", choices=("rad", "deg"), default="rad", help="unit of the joint values (default rad)")
    p.add_argument("--coupling", action="append", default=[], metavar="'J += K * I'",
                   help="the controller's coupling, written as a '# coupling:' directive (repeatable)")
    add_robot(p)
    p.add_argument("--force", action="store_true", help="replace an existing output")


def run(args) -> int:
    from ..measurements.join import join_files
    from ..util.output import check_writable

    check_writable(args.out, args.force)
    robot = load_nominal(args)
    joined = join_files(args.joints, args.points, args.out, robot, length_unit=args.length_unit,
                        angle_unit=args.angle_unit, force=args.force, couplings=couplings_of(args, robot))
    fit = "" if joined.nominal_rms is None else \
        f"; the nominal robot registers to the points within {joined.nominal_rms * 1e3:.3g} mm RMS"
    print(f"wrote {args.out} ({len(joined)} rows, joined by {'name' if joined.by_name else 'order'}{fit})")
    return 0
