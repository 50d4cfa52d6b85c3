"""Joint error benchmark: joint compliance under a payload, identified with the geometry from poses.

For the UR5 and the KR5 (URDF inertials) and each seed:

1. perturb the nominal robot (``perturb_robot``, every joint placement by up to ±1 mm, ±0.1°): the
   truth's geometry; draw the compliances of joints 2-4 uniformly in 1.5-3e-5 rad/Nm (the others 0);
2. simulate 80 random poses (no sweep, no base information, ±0.02 mm uniform noise) of that arm
   carrying 2 kg at the measured point: its joints turn by ``q + c τ(q)``, ``τ`` the gravity torque
   of the truth's own geometry, inertials and payload;
3. calibrate the file twice through ``pipeline.calibrate``: rigid joints (geometry alone), and with
   ``compliance`` and the payload (the fit's torques are the nominal robot's, at the start's point);
4. at 500 held-out configurations in the joint limits, in the device frame: the RMS position error
   of each fit against the truth, and pincal's predicted RMS of the compliance fit (its covariance);
   the compliance z-scores ``(fitted - truth) / std`` of every fitted compliance (joints 2-6);
5. ``--joint-errors auto`` on both campaigns of the seed, the compliant truth's and the rigid one's
   (the control: the same truth geometry, poses and noise, rigid joints), as ``pincal identify
   --joint-errors auto --payload 2`` runs it (``choose_joint_errors``, ``AUTO_FOLDS`` folds, the payload
   to the candidates with compliance, no ``--noise``): the candidate chosen and each one's
   cross-validated RMS. A wrong pick: anything but ``none`` on the rigid arm, anything but
   ``compliance`` on the compliant one.

Run: ``python benchmarks/joint_errors.py [--seeds N] [--jobs J] [--out FILE]`` (about 1.5 min for 20
seeds on two cores); the stored output is ``benchmarks/results/joint_errors.txt``.
``benchmarks/accuracy.py`` prints the same tables.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pincal.cli.identify import AUTO_FOLDS
from pincal.errors import PincalWarning
from pincal.pipeline import calibrate
from pincal.robot.joint_errors import AUTO_CANDIDATES, JointErrors, JointErrorTerms, Payload, error_basis
from pincal.robot.load import load_robot
from pincal.simulation import CampaignPlan, perturb_robot, simulate
from pincal.simulation.simulate import targets_in_last
from pincal.util.output import atomic_file
from pincal.validation.model_choice import choose_joint_errors

ROBOTS = ("ur5", "kr5")
POSES = 80
NOISE = 2e-5  # uniform half-width per coordinate [m]
HELD_OUT = 500
PAYLOAD = Payload(2.0)  # [kg] at the measured point
COMPLIANCE = (1.5e-5, 3e-5)  # [rad/Nm] range of the compliant joints'
COMPLIANT = (1, 2, 3)  # joints 2-4 (0-based)
TERMS = JointErrorTerms("inertials")

_ROBOTS: dict = {}


def _robot(name):
    if name not in _ROBOTS:
        _ROBOTS[name] = load_robot(name)
    return _ROBOTS[name]


@dataclass(frozen=True)
class Pick:
    """``--joint-errors auto`` on one campaign: the candidate chosen, and per candidate of
    ``AUTO_CANDIDATES`` (in order) its cross-validated RMS and standard error [m] (``nan``: it failed)."""

    chosen: str  # str(terms)
    rms: tuple[float, ...]
    se: tuple[float, ...]
    failed: tuple[str, ...]  # why, or ""


@dataclass(frozen=True)
class Seed:
    """One seed: held-out RMS errors [m] and the fitted compliances' z-scores."""

    fitted: float  # compliance fit, measured against the truth
    predicted: float  # compliance fit, pincal's prediction
    rigid: float  # geometry alone, measured
    names: tuple[str, ...]  # the fitted compliance columns
    truth: tuple[float, ...]  # their true values [rad/Nm]
    std: tuple[float, ...]  # their stated standard deviations [rad/Nm]
    z: tuple[float, ...]  # (fitted - truth) / std
    converged: bool
    control: float  # the same poses and noise of the rigid truth, fitted rigid: measured / predicted RMS
    auto_rigid: Pick  # --joint-errors auto on the rigid truth's campaign (the control's)
    auto_compliant: Pick  # on the compliant truth's campaign


def _plan(nominal) -> CampaignPlan:
    lock = tuple(np.clip(np.full(nominal.n_joints, 0.3), nominal.lower, nominal.upper))
    return CampaignPlan(no_sweep=tuple(range(nominal.n_joints)), poses=POSES, base="none", noise=NOISE, lock=lock)


def _truth_errors(truth, plan: CampaignPlan, rng: np.random.Generator) -> JointErrors:
    """The real arm's compliance: its own gravity (geometry, inertials, payload at its point), joints
    2-4 compliant by a draw in ``COMPLIANCE``, the others rigid."""
    basis = error_basis(truth, TERMS, PAYLOAD, targets_in_last(truth, plan)[0])
    drawn = dict(zip(COMPLIANT, rng.uniform(*COMPLIANCE, len(COMPLIANT))))
    return JointErrors(basis, np.array([drawn.get(j, 0.0) for _, j, _ in basis.kinds]))


def _rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def _auto(meas, nominal) -> Pick:
    """``pincal identify MEAS --joint-errors auto --payload 2`` (no other option): the CLI's
    calibration defaults, ``AUTO_FOLDS`` folds of seed 0, the payload to the candidates with compliance.
    The rows are numbered as the file's lines would be: the folds then leave out the rows a main run
    rejected as outliers, as from a file (a simulated campaign's rows all say line 0)."""
    meas = dataclasses.replace(meas, source_lines=np.arange(1, len(meas) + 1))
    def run_with(terms):
        return functools.partial(calibrate, robot=nominal, joint_errors=terms,
                                 payload=PAYLOAD if terms.compliance else None)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PincalWarning)
        choice = choose_joint_errors(meas, run_with, AUTO_FOLDS)
    return Pick(str(choice.best.terms), tuple(c.rms for c in choice.candidates),
                tuple(c.se for c in choice.candidates), tuple(c.failed for c in choice.candidates))


def run_seed(name: str, seed: int) -> Seed:
    """One seed of one robot (see the module docstring)."""
    nominal = _robot(name)
    rng = np.random.default_rng(seed)
    truth, _ = perturb_robot(nominal, seed=seed)
    plan = _plan(nominal)
    errors = _truth_errors(truth, plan, rng)
    campaign = simulate(truth, plan, seed=30_000 + seed, joint_errors=errors)
    meas = campaign.measurements
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PincalWarning)
        rigid = calibrate(meas, nominal, noise=NOISE)
        ours = calibrate(meas, nominal, noise=NOISE, joint_errors=TERMS, payload=PAYLOAD)
        rigid_meas = simulate(truth, plan, seed=30_000 + seed).measurements
        control = calibrate(rigid_meas, nominal, noise=NOISE)
    q = rng.uniform(nominal.lower, nominal.upper, (HELD_OUT, nominal.n_joints))
    dev = campaign.device_in_root
    rigid_points = (truth.chain().points(q, campaign.points_in_last[0]) - dev[:3, 3]) @ dev[:3, :3]
    truth_points = (truth.chain().points(errors.model_angles(q), campaign.points_in_last[0]) - dev[:3, 3]) @ dev[:3, :3]
    fit = ours.joint_errors
    true = dict(zip(errors.basis.names, errors.coef))
    cols = [m for m, kind in enumerate(fit.basis.kinds) if kind[0] == "compliance"]
    values = np.array([true.get(fit.basis.names[m], 0.0) for m in cols])
    return Seed(
        fitted=_rms(ours.predict_device(q), truth_points),
        predicted=ours.refinement.predicted_position_error(q).rms,
        rigid=_rms(rigid.predict_device(q), truth_points),
        names=tuple(fit.basis.names[m] for m in cols), truth=tuple(values), std=tuple(fit.std[cols]),
        z=tuple((fit.coef[cols] - values) / fit.std[cols]), converged=ours.refinement.fit.converged,
        control=_rms(control.predict_device(q), rigid_points) / control.refinement.predicted_position_error(q).rms,
        auto_rigid=_auto(rigid_meas, nominal), auto_compliant=_auto(meas, nominal),
    )


def _robot_lines(name: str, runs: list[Seed]) -> list[str]:
    fitted, predicted, rigid = (np.array([getattr(r, f) for r in runs]) for f in ("fitted", "predicted", "rigid"))
    ratio, gain = fitted / predicted, rigid / fitted
    z = np.array([r.z for r in runs])
    conv = sum(r.converged for r in runs)
    lines = [f"{name:<5}|{np.sqrt(np.mean(fitted**2)) * 1e3:>9.4f}{np.sqrt(np.mean(predicted**2)) * 1e3:>10.4f} |"
             f"{ratio.mean():>7.3f}{ratio.min():>7.3f}{ratio.max():>7.3f} |{np.sqrt(np.mean(rigid**2)) * 1e3:>8.4f} |"
             f"{gain.mean():>7.1f}{gain.min():>7.1f} |{np.abs(z).max():>7.2f}{np.mean(np.abs(z) <= 3):>8.3f} |"
             f"{conv:>3}/{len(runs)}"]
    control = np.array([r.control for r in runs])
    within = np.mean(np.abs(control - 1) <= 0.1)
    lines.append(f"       control, the rigid truth fitted rigid (same poses, noise): fit/pred mean "
                 f"{control.mean():.3f}, min {control.min():.3f}, max {control.max():.3f} ({within:.2f} of seeds "
                 "within 10 %)")
    std = np.array([r.std for r in runs])
    truth = np.array([r.truth for r in runs])
    for m, column in enumerate(runs[0].names):
        lines.append(f"       {column:<34} truth {truth[:, m].mean() * 1e6:6.2f} (mean)  "
                     f"std {np.median(std[:, m]) * 1e6:7.3f} (median) µrad/Nm  max |z| {np.abs(z[:, m]).max():5.2f}  "
                     f"z mean {z[:, m].mean():+.2f} sd {z[:, m].std():.2f}")
    return lines


def _yes(flag) -> str:
    return "yes" if flag else "NO"


def table(results: dict[str, list[Seed]], seeds: int) -> list[str]:
    """The joint error section: per robot one row, then its compliances one by one."""
    head = (f"{'robot':<5}|{'fit':>9}{'pred':>10} |{'fit/pred mean':>14}{'min':>7}{'max':>7}"
            f" |{'rigid':>8} |{'rig/fit':>7}{'min':>7} |{'max|z|':>7}{'|z|<=3':>8} | conv")
    lines = [f"joint errors: compliance under a {PAYLOAD.mass:g} kg payload at the measured point ({POSES} random "
             f"poses, no sweep, no base, ±{NOISE * 1e3:g} mm uniform; joints 2-4 compliant, "
             f"{COMPLIANCE[0] * 1e6:g}-{COMPLIANCE[1] * 1e6:g} µrad/Nm drawn per seed; {seeds} seeds; "
             f"pipeline.calibrate with --joint-errors compliance --payload {PAYLOAD.mass:g}; rigid: the same file, "
             "geometry alone)",
             f"held-out RMS [mm] at {HELD_OUT} configurations in the limits, device frame (root mean square over "
             "seeds); fit/pred and rig/fit per seed; z = (fitted - truth) / std of joints 2-6's compliances",
             head, "-" * len(head)]
    for name, runs in results.items():
        lines += _robot_lines(name, runs)
    ratios = np.concatenate([[r.fitted / r.predicted for r in runs] for runs in results.values()])
    gains = np.concatenate([[r.rigid / r.fitted for r in runs] for runs in results.values()])
    means = [np.mean([r.fitted / r.predicted for r in runs]) for runs in results.values()]
    lines.append(f"targets: fit/pred mean within 10 % {_yes(all(abs(m - 1) <= 0.1 for m in means))}, every seed "
                 f"{_yes(np.all(np.abs(ratios - 1) <= 0.1))} ({np.mean(np.abs(ratios - 1) <= 0.1):.2f} of seeds; "
                 f"the control's spread is the same: one campaign's error scatters about its expectation); "
                 f"rig/fit >= 5 on every seed {_yes(gains.min() >= 5)}")
    return lines


#: The candidate each arm should get: its truth's model.
RIGHT = {"rigid": "none", "compliant": "compliance"}


def _margin(pick: Pick, right: str) -> float:
    """How far the right candidate's CV RMS is above the lowest, in the lowest's standard errors
    (``choose_joint_errors`` keeps it at 1 or less, when no simpler one is within too)."""
    names = [str(t) for t in AUTO_CANDIDATES]
    best = int(np.nanargmin(pick.rms))
    return (pick.rms[names.index(right)] - pick.rms[best]) / pick.se[best]


def _auto_lines(name: str, arm: str, picks: list[Pick]) -> tuple[list[str], int]:
    """One robot and arm's row (picks per candidate, wrong picks, median CV RMS per candidate [mm], the
    right candidate's margin), and its wrong picks."""
    names = [str(t) for t in AUTO_CANDIDATES]
    counts = [sum(p.chosen == n for p in picks) for n in names]
    wrong = sum(p.chosen != RIGHT[arm] for p in picks)
    rms = np.array([p.rms for p in picks]) * 1e3
    margin = np.array([_margin(p, RIGHT[arm]) for p in picks])
    lowest = int(np.sum(margin == 0))
    failed = sum(any(p.failed) for p in picks)
    row = (f"{name:<5} {arm:<10}|" + "".join(f"{c:>6}" for c in counts) + f" |{wrong:>6} |"
           + "".join(f"{np.nanmedian(rms[:, m]):>10.4f}" for m in range(len(names)))
           + f" |{lowest:>7}{np.median(margin):>7.2f}{margin.max():>7.2f} |{failed:>4}")
    return [row], wrong


def auto_table(results: dict[str, list[Seed]], seeds: int) -> list[str]:
    """The ``--joint-errors auto`` section: per robot and arm, how often each candidate was chosen."""
    short = {"none": "none", "compliance": "compl", "harmonics": "harm", "compliance,harmonics": "c+h"}
    names = [short[str(t)] for t in AUTO_CANDIDATES]
    head = (f"{'robot arm':<16}|" + "".join(f"{n:>6}" for n in names) + f" |{'wrong':>6} |"
            + "".join(f"{n:>10}" for n in names) + f" |{'lowest':>7}{'margin':>7}{'max':>7} |fail")
    lines = [f"joint errors, --joint-errors auto on both campaigns of each seed above (the compliant truth's; the "
             f"rigid truth's, the control's: same geometry, poses and noise): choose_joint_errors as pincal identify "
             f"--joint-errors auto --payload {PAYLOAD.mass:g} runs it ({AUTO_FOLDS}-fold cross-validation, "
             "the payload to the candidates with compliance, no --noise; the simplest within one standard error of "
             f"the lowest CV RMS chosen); {seeds} seeds",
             "seeds choosing each candidate | wrong picks (rigid: not none; compliant: not compliance) | median CV "
             "RMS [mm] of each candidate | lowest: seeds where the right candidate's CV RMS was the lowest; margin: "
             "its CV RMS over the lowest, in the lowest's standard errors (chosen at <= 1), median and max | "
             "fail: seeds where a candidate failed",
             head, "-" * len(head)]
    wrong = {}
    for name, runs in results.items():
        for arm in RIGHT:
            rows, wrong[name, arm] = _auto_lines(name, arm, [getattr(r, f"auto_{arm}") for r in runs])
            lines += rows
    rigid = max(w for (_, arm), w in wrong.items() if arm == "rigid")
    compliant = max(w for (_, arm), w in wrong.items() if arm == "compliant")
    lines.append(f"targets: rigid arm none, at most one wrong pick a robot {_yes(rigid <= 1)} (worst {rigid} of "
                 f"{seeds}); compliant arm compliance on every seed {_yes(compliant == 0)} (worst {compliant} of "
                 f"{seeds})")
    return lines


def joint_error_lines(seeds: int, jobs: int = 1) -> list[str]:
    """The tables of ``seeds`` seeds a robot (``jobs`` worker processes): the fits, then ``auto``'s choices."""
    tasks = [(name, s) for name in ROBOTS for s in range(seeds)]
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            runs = list(pool.map(run_seed, *zip(*tasks), chunksize=4))
    else:
        runs = [run_seed(*t) for t in tasks]
    results: dict[str, list[Seed]] = {}
    for (name, _), run in zip(tasks, runs):
        results.setdefault(name, []).append(run)
    return table(results, seeds) + [""] + auto_table(results, seeds)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="seeds per robot (default 20)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument("--out", type=Path, help="also write the output here")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    lines = ["pincal joint error benchmark (benchmarks/joint_errors.py; also the last section of accuracy.py)",
             f"made by: python benchmarks/joint_errors.py --seeds {args.seeds} --jobs {args.jobs}"
             + (f" --out {args.out}" if args.out else ""), ""]
    lines += joint_error_lines(args.seeds, args.jobs)
    text = "\n".join(lines + ["", f"({time.perf_counter() - start:.0f} s)"]) + "\n"
    print(text, end="")
    if args.out:
        with atomic_file(args.out) as tmp:
            tmp.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
