"""Accuracy benchmark: nominal model, the paper's method, pincal, and pincal's own prediction.

For each robot (kr5, ur5, panda), device noise (uniform ±0.01 and ±0.1 mm),
sweep arcs (the widest the limits allow, and 90°), locks of the other joints
(zero, and a random valid configuration) and seed:

1. perturb the nominal robot (every joint placement by up to ±1 mm, ±0.1°
   per axis): the truth;
2. simulate one campaign of the truth;
3. measure the position error of the measured point at 1000 held-out random
   configurations, in the base frame (each model in its own, under the same
   conventions: ``identify.truth_points``), of
   (a) the nominal model,
   (b) the paper's method as written: algebraic circle fits, no refinement,
   (c) pincal by default: joint-aware circle fits, then the joint refinement,
   (d) pincal's predicted error, from the refinement's covariance and the
       stated device noise;
4. report per case the RMS and max over poses (averaged over seeds: RMS as
   the root of the mean square, max as the mean), (b)/(c), and (c)/(d).

A supplement shows two things the grid does not: the KR5 with the default
12 base points (the planner's weakest link on that robot), and a fixture
only 2 cm off the last axis (small circles near the wrist).

Campaign variants (spec v2; KR5, ±0.1 mm, full arcs, locks at zero,
``--variant-seeds`` seeds), each through ``pipeline.calibrate`` as ``pincal
identify`` runs it (outliers, stream thinning, circle point analysis,
refinement; (b) is the same without refinement, algebraic circles): sweeps
recorded as points only (all joints; joints 3-6), three targets (errors of
smr1; the others and the last link's orientation in a note), one joint
without a sweep and 30 poses instead (joint 2; joint 4; and the full
campaign with the same 30 poses), streamed sweeps (100 Hz, 2 s dwells, 0.2°
overshoots) at 36 and 360 points a sweep, and 360 evenly spaced points.

Campaigns of poses alone (``--pose-seeds`` seeds, default 40): 50 random
configurations, no sweep, ±0.1 mm uniform noise, the KR5, UR5 and Panda with one
and three targets, without base information and with a device registered to the
base; the KR5 also with joint 1 parked, and with a per-point uncertainty (each
point's Gaussian σ drawn in 0.02-0.2 mm, stated in the file, weighted by 1/σ²,
beside the same points fitted unweighted). Errors in the device frame (the model
with its own registration against the truth's points), at 1000 held-out
configurations (a parked joint at its reading); (a) is the nominal model
registered to the same points (``registration.register_chain``); each case's
mean of the per-seed ratios measured/predicted is printed beside the root mean
square one.

Joint errors last (``--joint-error-seeds`` seeds, default 20; ``benchmarks/joint_errors.py``):
the UR5 and KR5 compliant under a 2 kg payload, 80 poses, the compliance fit against its
prediction and against the rigid fit, the compliance z-scores, and ``--joint-errors auto``'s
choice on the compliant and the rigid campaign of every seed.

Run: ``python benchmarks/accuracy.py [--seeds N] [--variant-seeds N] [--jobs J] [--out FILE]``
(several minutes); the stored output is ``benchmarks/results/accuracy.txt``.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from accuracy_tables import aggregate as _aggregate
from accuracy_tables import errors as _errors
from accuracy_tables import mm as _mm
from accuracy_tables import own_ratio as _own_ratio
from accuracy_tables import ratio as _ratio
from joint_errors import joint_error_lines
from pincal.errors import PincalWarning
from pincal.identification.circle_point import identify
from pincal.identification.registration import register_chain
from pincal.pipeline import calibrate
from pincal.refinement import refine
from pincal.robot.load import load_robot
from pincal.simulation import CampaignPlan, perturb_robot, simulate, truth_points
from pincal.util.output import atomic_file

ROBOTS = ("kr5", "ur5", "panda")
NOISES = (1e-5, 1e-4)  # uniform half-width per coordinate [m]
ARCS = (None, np.deg2rad(90.0))
LOCKS = ("zero", "random")
HELD_OUT = 1000
#: The grid's plan: 36 points a sweep and as many on the base plane (the
#: planner's advice for the KR5, whose 12 default base points are its weakest link).
PLAN = CampaignPlan(points=36, base_points=36)
SMALL_FIXTURE = (0.02, 0.0, 0.03)  # [m] in the tip frame: 2 cm off the last axis

_ROBOTS: dict = {}


def _robot(name):
    if name not in _ROBOTS:
        _ROBOTS[name] = load_robot(name)
    return _ROBOTS[name]


@dataclasses.dataclass(frozen=True)
class Case:
    robot: str
    noise: float
    arc: float | None
    lock: str
    plan: CampaignPlan = PLAN
    label: str = ""
    pipeline: bool = False  # a campaign variant: through pipeline.calibrate


@dataclasses.dataclass(frozen=True)
class Run:
    """Errors of one seed [m]: (rms, max) of nominal, paper, pincal, predicted."""

    nominal: tuple[float, float]
    paper: tuple[float, float]
    pincal: tuple[float, float]
    predicted: tuple[float, float]
    converged: bool
    iterations: int
    targets: tuple[float, ...] = ()  # RMS error of every target [m] (several targets)
    orientation: float = 0.0  # RMS over poses of the last link's orientation error [rad] (three targets)
    rejected: int = 0  # rows rejected as gross outliers


def run_case(case: Case, seed: int) -> Run:
    if isinstance(case, PoseCase):
        return run_pose_case(case, seed)
    if case.pipeline:
        return run_variant(case, seed)
    nominal = _robot(case.robot)
    rng = np.random.default_rng(seed)
    truth, _ = perturb_robot(nominal, seed=seed)
    lock = None
    if case.lock == "random":
        lock = tuple(rng.uniform(nominal.lower, nominal.upper))
    plan = dataclasses.replace(case.plan, noise=case.noise, noise_kind="uniform", arc=case.arc, lock=lock)
    campaign = simulate(truth, plan, seed=10_000 + seed)
    meas, point = campaign.measurements, campaign.point_in_last
    q = rng.uniform(nominal.lower, nominal.upper, (HELD_OUT, nominal.n_joints))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PincalWarning)
        paper = identify(meas, nominal, method="algebraic")
        ours = refine(identify(meas, nominal, method="sweep"), noise=case.noise, noise_kind="uniform")
    ref = ours.refinement
    predicted = ref.predicted_position_error(q)
    return Run(
        nominal=_errors(truth_points(nominal, point, ours, q), truth_points(truth, point, ours, q)),
        paper=_errors(paper.predict(q), truth_points(truth, point, paper, q)),
        pincal=_errors(ours.predict(q), truth_points(truth, point, ours, q)),
        predicted=(predicted.rms, predicted.expected_max),
        converged=ref.fit.converged,
        iterations=ref.fit.iterations,
    )


def _kabsch_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle [rad] of the rotation best mapping point set ``a`` (T, 3) onto ``b``."""
    a, b = a - a.mean(axis=0), b - b.mean(axis=0)
    u, _, vt = np.linalg.svd(b.T @ a)
    rot = u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt
    skew = rot - rot.T
    return float(np.arctan2(0.5 * np.linalg.norm([skew[2, 1], skew[0, 2], skew[1, 0]]), 0.5 * (np.trace(rot) - 1)))


def run_variant(case: Case, seed: int) -> Run:
    """One seed of a campaign variant, through ``pipeline.calibrate`` (outliers, thinning)."""
    nominal = _robot(case.robot)
    rng = np.random.default_rng(seed)
    truth, _ = perturb_robot(nominal, seed=seed)
    plan = dataclasses.replace(case.plan, noise=case.noise, noise_kind="uniform", arc=case.arc)
    campaign = simulate(truth, plan, seed=10_000 + seed)
    meas, points = campaign.measurements, campaign.points_in_last
    q = rng.uniform(nominal.lower, nominal.upper, (HELD_OUT, nominal.n_joints))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PincalWarning)
        paper = calibrate(meas, nominal, method="algebraic", joint_refinement=False)
        ours = calibrate(meas, nominal, noise=case.noise, noise_kind="uniform")
    ref = ours.refinement
    predicted = ref.predicted_position_error(q)
    truths = [truth_points(truth, p, ours, q) for p in points]
    targets = tuple(_errors(ours.predict(q, t), truths[t])[0] for t in range(len(points)))
    orientation = 0.0
    if len(points) >= 3:
        ident = np.stack([ours.predict(q, t) for t in range(len(points))], axis=1)
        angles = [_kabsch_angle(i, t) for i, t in zip(ident, np.stack(truths, axis=1))]
        orientation = float(np.sqrt(np.mean(np.square(angles))))
    return Run(
        nominal=_errors(truth_points(nominal, points[0], ours, q), truths[0]),
        paper=_errors(paper.predict(q), truth_points(truth, points[0], paper, q)),
        pincal=_errors(ours.predict(q), truths[0]),
        predicted=(predicted.rms, predicted.expected_max),
        converged=ref.fit.converged,
        iterations=ref.fit.iterations,
        targets=targets,
        orientation=orientation,
        rejected=len(ours.rejected_lines),
    )


def variant_cases() -> list[Case]:
    """The campaign variants: KR5, ±0.1 mm, full arcs, locks at zero."""
    n = _robot("kr5").n_joints
    variants = [
        (PLAN, "full campaign (as the grid)"),
        (dataclasses.replace(PLAN, points_only=tuple(range(n))), "points only: every sweep"),
        (dataclasses.replace(PLAN, points_only=tuple(range(2, n))), "points only: joints 3-6"),
        (dataclasses.replace(PLAN, targets=3), "three targets (smr1 shown)"),
        (dataclasses.replace(PLAN, poses=30), "full campaign + 30 poses"),
        (dataclasses.replace(PLAN, no_sweep=(1,), poses=30), "no sweep of joint 2, 30 poses"),
        (dataclasses.replace(PLAN, no_sweep=(3,), poses=30), "no sweep of joint 4, 30 poses"),
        (dataclasses.replace(PLAN, stream=True), "stream, 36 points a sweep"),
        (dataclasses.replace(PLAN, points=360, stream=True), "stream, 360 points a sweep"),
        (dataclasses.replace(PLAN, points=360), "360 evenly spaced points a sweep"),
    ]
    return [Case("kr5", 1e-4, None, "zero", plan, label, pipeline=True) for plan, label in variants]


def _variant_notes(results: dict) -> list[str]:
    lines = []
    for case, runs in results.items():
        if case.plan.targets > 1:
            per = np.sqrt(np.mean(np.square([r.targets for r in runs]), axis=0))
            angle = np.sqrt(np.mean(np.square([r.orientation for r in runs])))
            lines.append(f"  {case.label}: RMS per target " + ", ".join(f"{v * 1e3:.4f}" for v in per)
                         + f" mm; last link orientation RMS {np.rad2deg(angle):.4f} deg (Kabsch on the three targets)")
        rejected = [r.rejected for r in runs]
        if any(rejected):
            lines.append(f"  {case.label}: rows rejected as gross outliers, mean {np.mean(rejected):.0f} a seed")
    return lines


def _run_all(cases, seeds, jobs):
    tasks = [(c, s) for c in cases for s in range(seeds)]
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            results = list(pool.map(run_case, *zip(*tasks), chunksize=4))
    else:
        results = [run_case(c, s) for c, s in tasks]
    out = {}
    for (c, _), r in zip(tasks, results):
        out.setdefault(c, []).append(r)
    return out


def _table(results: dict, title: str) -> list[str]:
    head = (
        f"{'robot':<6}{'noise':>8}{'arc':>6}{'lock':>8} |"
        f"{'nominal':>17} |{'(b) paper':>17} |{'(c) pincal':>17} |{'(d) predicted':>17} |"
        f"{'b/c':>6}{'c/d':>7}  conv"
    )
    sub = f"{'':<6}{'[mm]':>8}{'':>6}{'':>8} |" + ("      rms      max |" * 4)
    lines = [title, head, sub, "-" * len(head)]
    for case, runs in results.items():
        cols = [_aggregate(runs, f) for f in ("nominal", "paper", "pincal", "predicted")]
        conv = sum(r.converged for r in runs)
        arc = "full" if case.arc is None else f"{np.rad2deg(case.arc):.0f}"
        lines.append(
            f"{case.robot:<6}{'±' + format(case.noise * 1e3, 'g'):>8}{arc:>6}{case.lock:>8} |"
            + "".join(f"{_mm(rms, 9)}{_mm(mx, 8)} |" for rms, mx in cols)
            + f"{_ratio(cols[1][0] / cols[2][0], 6, 2)}{_ratio(_own_ratio(runs), 7, 3)}  {conv}/{len(runs)}"
            + (f"  {case.label}" if case.label else "")
        )
    return lines


def _summary(results: dict) -> list[str]:
    ratios = {c: _own_ratio(r) for c, r in results.items()}
    gains = {c: _aggregate(r, "paper")[0] / _aggregate(r, "pincal")[0] for c, r in results.items()}
    worst_runs = [
        (r.pincal[0] / r.paper[0]) for runs in results.values() for r in runs
    ]
    values = np.array(list(ratios.values()))
    lines = [
        "summary:",
        f"  c/d (pincal over its prediction), over cases: mean {values.mean():.3f}, "
        f"min {values.min():.3f}, max {values.max():.3f}",
        f"  b/c (paper over pincal), over cases: min {min(gains.values()):.2f}, max {max(gains.values()):.2f}",
    ]
    for arc in ARCS:
        sel = [g for c, g in gains.items() if c.arc == arc]
        name = "full arcs" if arc is None else f"{np.rad2deg(arc):.0f} deg arcs"
        if sel:
            lines.append(f"  b/c on {name}: mean {np.mean(sel):.2f} (min {min(sel):.2f})")
    lines.append(
        f"  single seeds where pincal's RMS exceeds the paper's: {sum(w > 1 for w in worst_runs)} of {len(worst_runs)} "
        f"(worst: {max(worst_runs):.2f} times the paper's)"
    )
    kr5 = [c for c in results if c.robot == "kr5" and c.noise == 1e-4 and c.arc is None]
    for c in kr5:
        rms = _aggregate(results[c], "pincal")[0]
        nom = _aggregate(results[c], "nominal")[0]
        lines.append(
            f"  kr5, ±0.1 mm, full arcs, locks {c.lock}: calibrated RMS {rms * 1e3:.4f} mm (nominal {nom * 1e3:.3f} mm)"
        )
    return lines


@dataclasses.dataclass(frozen=True)
class PoseCase:
    """A campaign of poses alone: 50 random configurations, no sweep, ±0.1 mm."""

    robot: str
    targets: int = 1
    base: str = "none"
    parked: tuple[int, ...] = ()
    sigma: tuple[float, float] | None = None  # per-point σ range [m]: Gaussian noise of each point's σ
    weighted: bool = True  # with ``sigma``: weighted by 1/σ² (else the same points fitted unweighted)
    label: str = ""


POSES = 50
POSE_NOISE = 1e-4


def run_pose_case(case: PoseCase, seed: int) -> Run:
    """One seed of a campaign of poses: errors in the device frame at held-out configurations."""
    nominal = _robot(case.robot)
    n = nominal.n_joints
    rng = np.random.default_rng(seed)
    truth, _ = perturb_robot(nominal, seed=seed)
    lock = tuple(np.clip(np.full(n, 0.3), nominal.lower, nominal.upper))
    plan = CampaignPlan(no_sweep=tuple(range(n)), poses=POSES, base=case.base, targets=case.targets,
                        noise=POSE_NOISE, parked=case.parked, lock=lock, sigma=case.sigma,
                        noise_kind="uniform" if case.sigma is None else "gaussian")
    campaign = simulate(truth, plan, seed=20_000 + seed)
    meas = campaign.measurements
    if not case.weighted:
        meas = dataclasses.replace(meas, sigma=None)
    q = rng.uniform(nominal.lower, nominal.upper, (HELD_OUT, n))
    q[:, list(case.parked)] = np.asarray(lock)[list(case.parked)]
    stated = POSE_NOISE if meas.sigma is None and case.sigma is None else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PincalWarning)
        ours = calibrate(meas, nominal, noise=stated, noise_kind="uniform")
    dev = campaign.device_in_root
    truths = [(truth.chain().points(q, p) - dev[:3, 3]) @ dev[:3, :3] for p in campaign.points_in_last]
    rows = meas.pose_rows()
    registered = register_chain(nominal.chain(), meas.q[rows], meas.target[rows], meas.points[rows], meas.n_targets)
    ref = ours.refinement
    predicted = ref.predicted_position_error(q)
    nominal_error = _errors(registered.predict_device(nominal.chain(), q, 0), truths[0])
    return Run(
        nominal=nominal_error, paper=nominal_error, pincal=_errors(ours.predict_device(q, 0), truths[0]),
        predicted=(predicted.rms, predicted.expected_max), converged=ref.fit.converged,
        iterations=ref.fit.iterations,
        targets=tuple(_errors(ours.predict_device(q, t), truths[t])[0] for t in range(len(truths))),
        rejected=len(ours.rejected_lines),
    )


def pose_cases() -> list[PoseCase]:
    out = [PoseCase(r, t, b) for r in ROBOTS for t in (1, 3) for b in ("none", "device")]
    out.append(PoseCase("kr5", parked=(0,), label="joint 1 parked at 0.3 rad"))
    sigma = (2e-5, 2e-4)
    out.append(PoseCase("kr5", sigma=sigma, label="sigma per point 0.02-0.2 mm (Gaussian), weighted"))
    out.append(PoseCase("kr5", sigma=sigma, weighted=False, label="the same points, unweighted"))
    return out


def _pose_table(results: dict, seeds: int) -> list[str]:
    head = (f"{'robot':<6}{'T':>3}{'base':>8} | {'(a) nominal, registered':>23} |{'(c) pincal':>17} |"
            f"{'(d) predicted':>17} |{'c/d mean':>9}{'rms':>7}  conv")
    lines = [f"campaigns of poses alone ({POSES} random configurations, no sweep, ±{POSE_NOISE * 1e3:g} mm uniform "
             f"unless said; {seeds} seeds; pipeline.calibrate; errors in the device frame)", head,
             f"{'':<6}{'':>3}{'':>8} |{'rms':>14}{'max':>9} |" + ("      rms      max |" * 2), "-" * len(head)]
    for case, runs in results.items():
        cols = [_aggregate(runs, f) for f in ("nominal", "pincal", "predicted")]
        mean_ratio = float(np.mean([r.pincal[0] / r.predicted[0] for r in runs]))
        conv = sum(r.converged for r in runs)
        lines.append(f"{case.robot:<6}{case.targets:>3}{case.base:>8} | {_mm(cols[0][0], 13)}{_mm(cols[0][1], 9)} |"
                     + "".join(f"{_mm(rms, 9)}{_mm(mx, 8)} |" for rms, mx in cols[1:])
                     + f"{mean_ratio:>9.3f}{_own_ratio(runs):>7.3f}  {conv}/{len(runs)}"
                     + (f"  {case.label}" if case.label else ""))
    means = [float(np.mean([r.pincal[0] / r.predicted[0] for r in runs])) for runs in results.values()]
    lines.append(f"c/d mean over the cases: {np.mean(means):.3f} (min {min(means):.3f}, max {max(means):.3f})")
    for case, runs in results.items():
        if case.targets > 1:
            per = np.sqrt(np.mean(np.square([r.targets for r in runs]), axis=0))
            lines.append(f"  {case.robot} {case.base}, three targets: RMS per target "
                         + ", ".join(f"{v * 1e3:.4f}" for v in per) + " mm")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=40, help="seeds per case (default 40)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument("--out", type=Path, help="also write the output here")
    parser.add_argument("--variant-seeds", type=int, default=10, help="seeds per campaign variant (default 10)")
    parser.add_argument("--only-variants", action="store_true", help="run the campaign variants alone")
    parser.add_argument("--pose-seeds", type=int, default=40, help="seeds per campaign of poses (default 40)")
    parser.add_argument("--only-poses", action="store_true", help="run the campaigns of poses alone")
    parser.add_argument("--joint-error-seeds", type=int, default=20, help="seeds per joint error case (default 20)")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    pose_lines = _pose_table(_run_all(pose_cases(), args.pose_seeds, args.jobs), args.pose_seeds)
    if args.only_poses:
        print("\n".join(pose_lines + ["", f"({time.perf_counter() - start:.0f} s)"]))
        return 0
    variants = _run_all(variant_cases(), args.variant_seeds, args.jobs)
    variant_lines = _table(variants, f"campaign variants (kr5, ±0.1 mm, full arcs, locks zero; "
                           f"{args.variant_seeds} seeds; pipeline.calibrate)")
    variant_lines += ["notes:"] + _variant_notes(variants)
    if args.only_variants:
        text = "\n".join(variant_lines + ["", f"({time.perf_counter() - start:.0f} s)"]) + "\n"
        print(text, end="")
        return 0
    grid = [Case(r, n, a, lock) for r, n, a, lock in itertools.product(ROBOTS, NOISES, ARCS, LOCKS)]
    results = _run_all(grid, args.seeds, args.jobs)
    default_base = dataclasses.replace(PLAN, base_points=12)
    small = dataclasses.replace(PLAN, fixture=SMALL_FIXTURE)
    extra = [Case("kr5", 1e-4, None, lock, default_base, "12 base points") for lock in LOCKS]
    extra += [Case(r, 1e-4, a, "zero", small, "fixture 2 cm off the last axis") for r in ROBOTS for a in ARCS]
    extras = _run_all(extra, args.seeds, args.jobs)
    lines = [
        "pincal accuracy benchmark (benchmarks/accuracy.py)",
        f"plan: {PLAN.points} points a sweep, {PLAN.base_points} base points, no poses; "
        f"uniform noise per coordinate; {args.seeds} seeds a case (a new perturbed truth, lock, "
        f"device pose and noise each); errors at {HELD_OUT} held-out random configurations, base frame.",
        "rms: root mean square over poses (root of the mean over seeds of its square); max: largest over poses "
        "(mean over seeds). (a) nominal model, (b) paper's method (algebraic circles, no refinement), "
        "(c) pincal default (sweep circles + joint refinement), (d) predicted by pincal from its covariance.",
        "b/c: (b) rms over (c) rms. c/d: each seed's (c) rms over its own (d), root mean square over seeds "
        "(1 for an estimator at the predicted limit). conv: seeds whose refinement converged.",
        "",
    ]
    lines += _table(results, "grid")
    lines += [""] + _summary(results) + [""]
    lines += _table(extras, "supplement (±0.1 mm)")
    lines += [""] + variant_lines
    lines += [""] + pose_lines
    lines += [""] + joint_error_lines(args.joint_error_seeds, args.jobs)
    lines += ["", f"({time.perf_counter() - start:.0f} s)"]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        with atomic_file(args.out) as tmp:
            tmp.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
