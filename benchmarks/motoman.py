"""A real campaign of poses: the Yaskawa Motoman right arm measured by a Leica laser tracker.

The sample ``/work/shared/samples/motoman-leica-grid/`` (``--sample DIR``; its README): 212 poses on a
6 x 6 x 6 grid in a small part of the workspace, one reflector, a per-point ``sigma`` (3-18 µm), the
torso axis E parked at 3.1e-5 rad, the nominal model as a classic DH table. As its README does:
calibrate on four poses of every five, predict the fifth (every 5th row, 42 held out), in the device
frame; the RMS of the distances. Beside the README's reference fit (nominal 0.249 mm, geometric
calibration 0.070 mm held out, 0.069 mm on the training rows), nothing tuned to it:

- (a) the nominal model registered to the training rows (``registration.register_chain``: the rigid
  motion and the reflector's point fitted, the nominal kinematics kept);
- (b) ``pipeline.calibrate`` as ``pincal identify --dh dh_classic.csv`` runs it: rows weighted by
  the file's sigma, E found parked and held, outliers tested;
- (c) the same, the sigma column left out (every point weighed the same);
- (d), (e) (b) with joint errors (``--joint-errors``): compliance (inertia-free: a DH table has no
  inertials), and compliance with the first harmonic of each joint; (f) what ``--joint-errors auto``
  chooses on the training rows (5-fold cross-validation).

The file is read by ``read_measurements``, its sigma column with it.

Run: ``python benchmarks/motoman.py [--sample DIR] [--out FILE]`` (seconds); the stored output is
``benchmarks/results/motoman.txt``.
"""

from __future__ import annotations

import os

# One BLAS thread, as the pincal command sets it (pincal.cli): the refinement's matrices are small.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import functools  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from pincal.errors import PincalWarning  # noqa: E402
from pincal.identification.registration import register_chain  # noqa: E402
from pincal.measurements import read_measurements  # noqa: E402
from pincal.pipeline import calibrate  # noqa: E402
from pincal.robot.dh_table import load_robot_from_dh  # noqa: E402
from pincal.robot.joint_errors import parse_joint_errors  # noqa: E402
from pincal.util.output import atomic_file  # noqa: E402
from pincal.validation.model_choice import choose_joint_errors, model_choice_table  # noqa: E402

SAMPLE = Path("/work/shared/samples/motoman-leica-grid")
#: The README's reference fit [m]: nominal (registration and point fitted), calibrated held out, training rows.
REFERENCE = {"nominal": 0.249e-3, "held_out": 0.070e-3, "training": 0.069e-3}


def _rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def _calibrate(train, robot, terms="none"):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PincalWarning)
        start = time.perf_counter()
        cal = calibrate(train, robot, joint_errors=parse_joint_errors(terms))
        elapsed = time.perf_counter() - start
    return cal, elapsed, [str(w.message) for w in caught]


@functools.cache
def _auto_choice(train, robot):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PincalWarning)
        return choose_joint_errors(train, lambda t: functools.partial(calibrate, robot=robot, joint_errors=t), 5)


def _auto(train, robot) -> str:
    """The terms ``--joint-errors auto`` keeps on ``train`` (the choice made once)."""
    return str(_auto_choice(train, robot).best.terms)


def run(sample: Path) -> list[str]:
    with tempfile.TemporaryDirectory() as folder:
        robot = load_robot_from_dh(sample / "dh_classic.csv", out_urdf=Path(folder) / "nominal.urdf")
        meas = read_measurements(sample / "measurements.csv", robot)
    held = np.arange(len(meas)) % 5 == 4
    train, test = meas.subset(~held), meas.subset(held)
    rows = train.pose_rows()
    reg = register_chain(robot.chain(), train.q[rows], train.target[rows], train.points[rows], train.n_targets,
                         weights=1.0 / train.sigma[rows] ** 2)
    nominal = (_rms(reg.predict_device(robot.chain(), train.q), train.points),
               _rms(reg.predict_device(robot.chain(), test.q), test.points))
    lines = [
        "pincal on a real campaign of poses (benchmarks/motoman.py): Yaskawa Motoman right arm, Leica tracker",
        f"sample: {sample} ({len(meas)} poses, one reflector, sigma {meas.sigma.min() * 1e6:.0f}-"
        f"{meas.sigma.max() * 1e6:.0f} um); nominal: its dh_classic.csv (--dh)",
        f"split: every 5th row held out ({int(held.sum())} rows), the other {int((~held).sum())} calibrated; "
        "errors: RMS of the distances to the measured points, device frame",
        "",
        f"{'':<44}{'training':>10}{'held out':>10}   reference (README)",
        f"{'(a) nominal model, registered (weighted)':<44}{nominal[0] * 1e3:>10.4f}{nominal[1] * 1e3:>10.4f}"
        f"   {REFERENCE['nominal'] * 1e3:.3f} held out",
    ]
    notes = []
    for label, rows_of, terms in (("(b) pincal, weighted by the file's sigma", train, "none"),
                                  ("(c) pincal, unweighted (sigma left out)", dataclasses.replace(train, sigma=None),
                                   "none"),
                                  ("(d) (b) with compliance (inertia-free)", train, "compliance"),
                                  ("(e) (b) with compliance,harmonics", train, "compliance,harmonics"),
                                  ("(f) (b) with --joint-errors auto: " + _auto(train, robot), train, "auto")):
        cal, elapsed, caught = _calibrate(rows_of, robot, _auto(train, robot) if terms == "auto" else terms)
        fit = cal.refinement.fit
        errors = (_rms(cal.predict_device(train.q, train.target), train.points),
                  _rms(cal.predict_device(test.q, test.target), test.points))
        lines.append(f"{label:<44}{errors[0] * 1e3:>10.4f}{errors[1] * 1e3:>10.4f}   "
                     f"{REFERENCE['training'] * 1e3:.3f} / {REFERENCE['held_out'] * 1e3:.3f}")
        predicted = cal.refinement.predicted_position_error(test.q).rms
        factor = "" if fit.variance_factor is None else (
            f"variance factor chi^2/dof {fit.variance_factor:.1f} (the stated sigmas are "
            f"{np.sqrt(fit.variance_factor):.1f} x too small for these residuals); ")
        notes.append(
            f"  {label[:3]} {'converged' if fit.converged else 'NOT converged'} in {fit.iterations} iterations "
            f"({elapsed:.2f} s in process); parked: {', '.join(p.name for p in cal.parked) or 'none'}; "
            f"{int(fit.free.sum())} free parameters, unidentified: {len(cal.refinement.unidentified)}; "
            f"rejected rows: {len(cal.rejected_lines)}; {factor}predicted RMS at the held-out configurations "
            f"{predicted * 1e3:.4f} mm (sigma {fit.sigma_source})"
            + (f"; warnings: {len(caught)}" if caught else ""))
    return lines + ["", "notes:", *notes, "", model_choice_table(_auto_choice(train, robot))]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sample", type=Path, default=SAMPLE, help=f"the sample folder (default {SAMPLE})")
    parser.add_argument("--out", type=Path, help="also write the output here")
    args = parser.parse_args(argv)
    if not (args.sample / "measurements.csv").exists():
        print(f"motoman.py: no {args.sample / 'measurements.csv'}", file=sys.stderr)
        return 2
    text = "\n".join(run(args.sample)) + "\n"
    print(text, end="")
    if args.out:
        with atomic_file(args.out) as tmp:
            tmp.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
