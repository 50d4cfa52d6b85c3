"""``pincal compensate``: a program's targets rewritten for the calibrated robot, for a controller that
keeps its nominal kinematics."""

from __future__ import annotations

from contextlib import ExitStack
from pathlib import Path

import numpy as np

from ..errors import PincalError
from ..util.output import FILE, Output


def add_parser(sub) -> None:
    p = sub.add_parser(
        "compensate", help="rewrite a program's targets so that the nominal controller reaches them",
        description="For each target of TARGETS (a CSV table, a URScript program or a KUKA KRL .src with its "
        ".dat), find the readings at which the calibrated robot of RESULT_DIR puts the TCP there, and write "
        "the target that makes the nominal controller command them: the program with only its targets "
        "changed, or the table with the readings, the targets for a nominal controller and the corrections.")
    p.add_argument("result", type=Path, metavar="RESULT_DIR", help="the --out folder of `pincal identify`")
    p.add_argument("targets", type=Path, metavar="TARGETS", help="targets: .csv, .script (URScript) or .src (KRL)")
    p.add_argument("--out", required=True, type=Path, metavar="OUT",
                   help="the compensated file, in the input's format (KRL: OUT.src, and OUT.dat beside it)")
    p.add_argument("--frame", choices=("root", "device"), default="root",
                   help="the targets' frame: root (the robot's base; URScript and KRL: the URDF's base frame "
                   "when it has one, the controller's) or device (the measuring device's, by the result's "
                   "registration); the output is in the same frame")
    p.add_argument("--tcp", metavar="FRAME",
                   help="the TCP: a frame of calibrated.urdf on the last link (default: tool0 for URScript and "
                   "KRL when the URDF has it, else the tip link; measured_point, or measured_point_<target>, "
                   "aims a measured point)")
    p.add_argument("--format", choices=("csv", "urscript", "krl"),
                   help="the format of TARGETS (default: from its name's ending)")
    p.add_argument("--skip-unreachable", action="store_true",
                   help="leave targets that cannot be compensated as written, and list them (default: refuse)")
    p.add_argument("--margin", type=float, metavar="DEG",
                   help="distance kept from every joint limit [deg] (default 2, as pincal plan)")
    p.add_argument("--singular", type=float, metavar="DEG",
                   help="closest distance in joint space to a singular configuration [deg] (default 2)")
    p.add_argument("--nominal", metavar="NAME|URDF",
                   help="the nominal robot (default: the one report.json names, or the folder's nominal.urdf)")
    p.add_argument("--force", action="store_true", help="replace an existing output file")


def _dat_of(targets: Path, given: str | None) -> Path | None:
    """The ``.dat`` beside a KRL ``.src`` of targets (read with it, written beside ``--out``), or None."""
    krl = given == "krl" or (given is None and targets.suffix.lower() == ".src")
    return next((d for d in (targets.with_suffix(".dat"), targets.with_suffix(".DAT")) if krl and d.is_file()), None)


def outputs(args) -> list[Output]:
    out = [Output(args.out, FILE, "--out")]
    if _dat_of(args.targets, args.format) is not None and args.out.suffix.lower() == ".src":
        out.append(Output(args.out.with_suffix(".DAT" if args.out.suffix == ".SRC" else ".dat"), FILE, "--out"))
    return out


def inputs(args) -> list:
    nominal = Path(args.nominal) if args.nominal is not None and Path(args.nominal).exists() else None
    return [args.result, args.targets, _dat_of(args.targets, args.format), nominal]


def run(args) -> int:
    from ..compensation import LIMIT_MARGIN, SINGULARITY_MARGIN, compensate, output_paths, program_texts, provenance
    from ..compensation.programs import read_targets
    from ..exports.result_dir import load_result
    from ..util.output import atomic_file, check_writable, commit_outputs

    for name, value in (("--margin", args.margin), ("--singular", args.singular)):
        if value is not None and not (np.isfinite(value) and value >= 0):
            raise PincalError(f"{name}: expected a distance >= 0 in degrees, got {value!r}")
    result = load_result(args.result)
    program = read_targets(args.targets, result.joint_names, args.format)
    try:
        outputs = output_paths(program, args.out)
    except ValueError as exc:
        raise PincalError(f"--out {exc}") from None
    for path in outputs:
        check_writable(path, args.force)
    table = compensate(
        result, program, tcp=args.tcp, frame=args.frame, nominal=args.nominal,
        margin=LIMIT_MARGIN if args.margin is None else np.deg2rad(args.margin),
        singular=SINGULARITY_MARGIN if args.singular is None else np.deg2rad(args.singular),
        skip_unreachable=args.skip_unreachable,
    )
    texts = program_texts(table, provenance(result, table))
    for path in outputs:
        path.parent.mkdir(parents=True, exist_ok=True)
    with ExitStack() as stack:
        for path, text in zip(outputs, texts):
            tmp = stack.enter_context(atomic_file(path))
            with open(tmp, "w", encoding=program.encoding, newline="") as f:
                f.write(text)
    commit_outputs()
    for line in table.summary():
        print(line)
    print(f"wrote {', '.join(str(p) for p in outputs)}")
    return 0
