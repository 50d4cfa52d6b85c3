"""Cross-validation benchmark: the held-out error against its prediction, rigid and unmodelled.

For each robot (kr5, ur5, panda), campaign (one sweep per joint with random locks, 36 points a
sweep, 36 base points; the same with 30 poses), arm (rigid: a perturbed robot; joint error: the
same robot whose every joint turns by ``q + e_j sin(q + φ_j)`` when it reads ``q``, |e_j| up to
0.03°, a once-per-turn error the model lacks), noise σ (from the residuals, or stated: the
device's ±0.01 mm uniform) and seed: ``validation.cross_validate`` with 5 folds of
``pipeline.calibrate`` (as ``pincal identify --cv 5`` runs it), and

- ratio: the cross-validated RMS over the RMS the folds' models predicted (noise and model error,
  device frame): near 1 when the model describes the data; > 1.3 prints the note;
- note: seeds whose ratio passed 1.3;
- cv, pred: the cross-validated and predicted RMS [mm] (root mean square over seeds);
- model, main: the cross-validated error less the device noise, and the main run's predicted error
  at the same configurations (base frame, noise-free) [mm].

Then the time of the main calibration and of the 5 folds, on the 6 x 36 campaign and on one with
10^5 pose rows besides (best of ``--repeat``).

Run: ``python benchmarks/cross_validation.py [--seeds N] [--jobs J] [--out FILE]`` (a few minutes);
the stored output is ``benchmarks/results/cross_validation.txt``.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import itertools
import os
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from pincal.errors import PincalWarning
from pincal.measurements import BASE
from pincal.pipeline import calibrate
from pincal.robot.load import load_robot
from pincal.simulation import CampaignPlan, perturb_robot, simulate
from pincal.util.noise import sample_noise
from pincal.util.output import atomic_file
from pincal.validation import cross_validate

ROBOTS = ("kr5", "ur5", "panda")
POSES = (0, 30)
ARMS = ("rigid", "joint error")
SIGMAS = ("residuals", "stated")
NOISE = 1e-5  # uniform half-width per coordinate [m]
AMPLITUDE = np.deg2rad(0.03)  # largest once-per-turn joint error [rad]
K = 5


@dataclasses.dataclass(frozen=True)
class Case:
    robot: str
    poses: int
    arm: str
    sigma: str


def _campaign(case: Case, seed: int):
    """(nominal, measurements) of one seed: a perturbed truth, random locks, the arm's error."""
    nominal = load_robot(case.robot)
    rng = np.random.default_rng(seed)
    truth, _ = perturb_robot(nominal, seed=seed)
    lock = tuple(rng.uniform(nominal.lower, nominal.upper) * 0.8)
    plan = CampaignPlan(noise=NOISE, poses=case.poses, lock=lock)
    campaign = simulate(truth, plan, seed=10_000 + seed)
    meas = campaign.measurements
    if case.arm == "rigid":
        return nominal, meas
    e, phase = rng.uniform(-AMPLITUDE, AMPLITUDE, nominal.n_joints), rng.uniform(-np.pi, np.pi, nominal.n_joints)
    arm = np.flatnonzero(meas.kind != BASE)
    q = meas.q[arm] + e * np.sin(meas.q[arm] + phase)
    device = campaign.device_in_root
    points = np.array(meas.points)
    points[arm] = (truth.chain().points(q, campaign.point_in_last) - device[:3, 3]) @ device[:3, :3]
    points[arm] += sample_noise(rng, (len(arm), 3), NOISE, "uniform")
    return nominal, dataclasses.replace(meas, points=points)


def run_case(case: Case, seed: int) -> tuple[float, float, float, float, float]:
    """(ratio, cv rms, predicted rms, cv model error, main predicted) of one seed [m]."""
    nominal, meas = _campaign(case, seed)
    run = functools.partial(calibrate, robot=nominal, noise=NOISE if case.sigma == "stated" else None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PincalWarning)
        main = run(meas)
        cv = cross_validate(meas, run, K, main=main)
    return cv.ratio, cv.rms, cv.predicted_rms, cv.model_error_rms, cv.main_predicted_rms


def _run(args):
    return run_case(*args)


def _rms(values) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def grid_lines(seeds: int, jobs: int) -> list[str]:
    cases = [Case(*c) for c in itertools.product(ROBOTS, POSES, ARMS, SIGMAS)]
    work = [(c, s) for c in cases for s in range(seeds)]
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            out = list(pool.map(_run, work, chunksize=4))
    else:
        out = [_run(w) for w in work]
    lines = [f"{'robot':<7}{'poses':>6}{'arm':>13}{'sigma':>11}{'ratio mean':>12}{'min':>7}{'max':>7}{'note':>6}"
             f"{'cv':>9}{'pred':>9}{'model':>9}{'main':>9}"]
    for i, c in enumerate(cases):
        runs = np.array(out[i * seeds:(i + 1) * seeds])
        ratio = runs[:, 0]
        lines.append(f"{c.robot:<7}{c.poses:>6}{c.arm:>13}{c.sigma:>11}{ratio.mean():>12.3f}{ratio.min():>7.2f}"
                     f"{ratio.max():>7.2f}{int((ratio > 1.3).sum()):>4}/{seeds:<2}"
                     + "".join(f"{_rms(runs[:, k]) * 1e3:>9.4f}" for k in range(1, 5)))
    return lines


def timing_lines(repeat: int) -> list[str]:
    lines = []
    for poses in (0, 100_000):
        case = Case("kr5", poses, "rigid", "residuals")
        nominal, meas = _campaign(case, 0)
        run = functools.partial(calibrate, robot=nominal)
        best_main, best_cv = np.inf, np.inf
        for _ in range(repeat):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", PincalWarning)
                t = time.perf_counter()
                main = run(meas)
                t_main = time.perf_counter() - t
                t = time.perf_counter()
                cross_validate(meas, run, K, main=main)
                t_cv = time.perf_counter() - t
            best_main, best_cv = min(best_main, t_main), min(best_cv, t_cv)
        lines.append(f"kr5, 6 sweeps of 36 points, {poses} poses ({len(meas)} rows): main calibration "
                     f"{best_main:.3f} s, {K}-fold cross-validation {best_cv:.3f} s ({best_cv / best_main:.1f} x)")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds per case (default 10)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument("--repeat", type=int, default=3, help="timing runs, best kept (default 3)")
    parser.add_argument("--out", type=Path, help="also write the output here")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    lines = [
        "pincal cross-validation benchmark (benchmarks/cross_validation.py)",
        f"{K} folds (validation.cross_validate of pipeline.calibrate); 36 points a sweep, 36 base points, random "
        f"locks; uniform noise ±{NOISE * 1e3:g} mm; {args.seeds} seeds a case (truth, locks, device, noise); joint "
        f"error: q + e sin(q + φ) per joint, |e| <= {np.rad2deg(AMPLITUDE):g} deg",
        "ratio: cross-validated RMS over predicted RMS (mean, min, max over seeds); note: seeds over 1.3; "
        "cv, pred, model, main: RMS over seeds [mm] of the cross-validated error, its prediction, the "
        "cross-validated error less the device noise, and the main run's predicted error there (base frame)",
        "",
        *grid_lines(args.seeds, args.jobs),
        "",
        *timing_lines(args.repeat),
        "",
        f"({time.perf_counter() - start:.0f} s; {os.cpu_count()} CPUs, load average "
        f"{' '.join(f'{v:.2f}' for v in os.getloadavg())})",
    ]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        with atomic_file(args.out) as tmp:
            tmp.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
