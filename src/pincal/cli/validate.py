"""``pincal validate``: a calibration result on held-out points, and the nominal robot beside it."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from ..errors import PincalError
from ..util.output import FILE, FOLDER, Output

#: The figure ``--plots DIR`` writes.
HISTOGRAM_PNG = "heldout_errors.png"


def add_parser(sub) -> None:
    p = sub.add_parser(
        "validate", help="predict held-out points by a calibration result, and by the nominal robot",
        description="Predict every row of a held-out measurement file by the calibrated robot of RESULT_DIR (the "
        "--out folder of pincal identify: its URDF, registration and target points as identified, nothing "
        "refitted) and by the nominal robot registered to the training rows; print, per target and overall, N, "
        "RMS, mean, 95th percentile and max of the position error of each, and their ratio. Base rows are "
        "judged by their distance to the identified base plane; points-only sweep rows are left out (no model "
        "predicts a point without its angle).")
    p.add_argument("result", type=Path, metavar="RESULT_DIR", help="result folder of pincal identify")
    p.add_argument("heldout", type=Path, metavar="HELDOUT.csv",
                   help="held-out measurement file (spec v1 or v2: sweeps, poses, base rows) of the same robot, "
                   "targets and device frame")
    p.add_argument("--json", type=Path, metavar="OUT.json",
                   help="also write the figures as JSON (SI units): {calibrated: {n, rms_m, mean_m, p95_m, max_m, "
                   "per_target: {NAME: {...}}}, nominal: {...}, ...}")
    p.add_argument("--plots", type=Path, metavar="DIR",
                   help=f"also write the two error histograms (DIR/{HISTOGRAM_PNG}; needs matplotlib)")
    p.add_argument("--coupling", action="append", default=[], metavar="'J += K * I'",
                   help="a coupling of the file's readings, as for identify (repeatable): the file's couplings "
                   "must be those the result was calibrated with")
    p.add_argument("--lock-tolerance", type=float, default=2e-4, metavar="RAD",
                   help="largest change of a locked joint's reading within a sweep [rad] (default 2e-4)")
    p.add_argument("--limit-tolerance", type=float, default=1e-3, metavar="RAD",
                   help="how far beyond its URDF limit a joint reading may be [rad] (default 1e-3)")
    p.add_argument("--force", action="store_true", help="replace an existing --json file or --plots folder")


def outputs(args) -> list[Output]:
    out = [] if args.json is None else [Output(args.json, FILE, "--json")]
    return out + ([] if args.plots is None else [Output(args.plots, FOLDER, "--plots")])


def inputs(args) -> list:
    return [args.result, args.heldout]


def run(args) -> int:
    from ..exports.result_dir import load_result
    from ..measurements import read_measurements
    from ..validation import check_heldout_header, validate_result, validation_table

    if args.plots is not None and importlib.util.find_spec("matplotlib") is None:
        raise PincalError("--plots: the figures need matplotlib: pip install 'pincal[plots]'")
    result = load_result(args.result)
    couplings = _couplings(args, result.joint_names)
    check_heldout_header(args.heldout, result.joint_names, f"the result {result.directory}")
    try:
        meas = read_measurements(args.heldout, result.robot, lock_tolerance=args.lock_tolerance,
                                 limit_tolerance=args.limit_tolerance, couplings=couplings)
    except ValueError as e:  # an option's value (read_measurements refuses before reading)
        raise PincalError(f"--coupling, --lock-tolerance or --limit-tolerance: {e}") from None
    validation = validate_result(result, meas)
    print(validation_table(validation))
    written = _write(args, validation)
    if written:
        print(f"wrote {', '.join(written)}")
    return 0


def _couplings(args, joint_names) -> list:
    from ..measurements import parse_coupling

    try:
        return [parse_coupling(text, joint_names) for text in args.coupling]
    except ValueError as e:
        raise PincalError(f"--coupling: {e}") from None


def _write(args, validation) -> list[str]:
    """Write ``--plots`` (a staged folder) and ``--json`` (an atomic file): both, or neither."""
    import contextlib
    import json

    from ..util.output import atomic_file, staged_directory
    from ..validation import validation_dict

    written = []
    with contextlib.ExitStack() as stack:
        if args.plots is not None:
            from ..reports.plots import position_error_histogram

            folder = stack.enter_context(staged_directory(args.plots, args.force))
            nominal = validation.nominal
            position_error_histogram(
                validation.calibrated.errors if nominal is None else nominal.errors, validation.calibrated.errors,
                folder / HISTOGRAM_PNG,
                title=f"Position error at {validation.calibrated.overall.n} held-out rows ({args.heldout.name})")
            written.append(str(args.plots / HISTOGRAM_PNG))
        if args.json is not None:
            args.json.absolute().parent.mkdir(parents=True, exist_ok=True)
            with atomic_file(args.json) as tmp:
                tmp.write_text(json.dumps(validation_dict(validation), indent=2) + "\n", encoding="utf-8")
            written.append(str(args.json))
    return written
