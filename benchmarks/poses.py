"""Pose plans benchmark: what poses chosen for observability buy over random ones of the same count.

For the KR5, UR5 and Panda, two campaigns: sweeps (12 points a sweep over 90°
arcs about the lock ``pincal plan`` picks, cleared of collisions and the
floor as ``plan_campaign`` clears them) with poses beside them, and poses
alone (``--no-sweep all``). For each seed, ``--candidates`` random free
configurations are drawn (inside the limits less 2°, free of self-collision
and the floor); from the same candidates, 10, 30 and 100 poses are chosen
greedily D-optimal (``planning.select_poses``) and taken in the order drawn
(random); the predicted RMS position error of the calibrated robot at ±0.1 mm
uniform noise (``planning.predict_campaign``, 1000 random configurations,
base frame) is reported for both, averaged over seeds (root mean square),
with their ratio.

Then, for the campaigns with sweeps and 30 poses, the error calibrations
actually reach: ``--truths`` perturbed truths measured at the chosen
configurations (36 base points, the device anywhere, ±0.1 mm), each
calibrated by ``pipeline.calibrate``, errors at 1000 held-out configurations
(``truth_points``), beside the prediction. (Campaigns of poses alone are
calibrated by another part of pincal; their measured figures are not here.)

Timings: drawing the candidates and choosing 100 poses.

Run: ``python benchmarks/poses.py [--seeds N] [--truths N] [--candidates K] [--out FILE]``
(several minutes); the stored output is ``benchmarks/results/poses.txt``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
import warnings

import numpy as np

from pincal.errors import PincalWarning
from pincal.measurements import BASE, POSE, Measurements
from pincal.pipeline import calibrate
from pincal.planning import plan_default_campaign, predict_campaign, select_poses
from pincal.planning.collision import build_collision_checker
from pincal.planning.poses import free_candidates
from pincal.robot.load import load_robot
from pincal.simulation import CampaignPlan, perturb_robot, random_device_in_root, truth_points
from pincal.util.output import atomic_file

ROBOTS = ("kr5", "ur5", "panda")
COUNTS = (10, 30, 100)
NOISE = 1e-4  # ±0.1 mm uniform
FIXTURE = np.array([0.05, 0.03, 0.08])
MARGIN = np.deg2rad(2.0)


def _sweeps(robot, checker):
    """(rows (M, n), kind (M,), the campaign) of the sweeps plan would write, and its plan."""
    plan = CampaignPlan(points=12, arc=np.deg2rad(90.0), noise=NOISE, fixture=tuple(FIXTURE))
    campaign, choice = plan_default_campaign(robot, plan, checker, MARGIN, np.deg2rad(6.0))
    return campaign.q, campaign.kind, campaign.lock, dataclasses.replace(plan, lock=choice.lock)


def _predicted(robot, sweeps, poses, plan) -> float:
    q = poses if sweeps is None else np.vstack([sweeps[0], poses])
    kind = np.full(len(poses), POSE) if sweeps is None else np.concatenate([sweeps[1], np.full(len(poses), POSE)])
    return predict_campaign(robot, q, kind, plan, NOISE, seed=1).predicted_rms


def _measured(nominal, q, kind, truths: int) -> float:
    """RMS error over ``truths`` calibrations of perturbed truths measured at (q, kind) [m]."""
    q_eval = np.random.default_rng(99).uniform(nominal.lower, nominal.upper, (1000, nominal.n_joints))
    errors = []
    for seed in range(truths):
        truth, _ = perturb_robot(nominal, seed=100 + seed)
        rng = np.random.default_rng(200 + seed)
        point_in_last = truth.tip_placement().act(FIXTURE)
        radius, angle = rng.uniform(0.25, 0.6, 36), rng.uniform(-np.pi, np.pi, 36)
        base = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(36)])
        root = np.vstack([base, truth.chain().points(q, point_in_last)])
        device = random_device_in_root(rng)
        points = (root - device[:3, 3]) @ device[:3, :3] + rng.uniform(-NOISE, NOISE, root.shape)
        meas = Measurements(truth.joint_names, np.concatenate([np.full(36, BASE), kind]),
                            np.vstack([np.full((36, nominal.n_joints), np.nan), q]), points,
                            np.zeros(len(points), dtype=int))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PincalWarning)
            cal = calibrate(meas, nominal, noise=NOISE, reject_outliers=False)
        errors.append(np.mean(np.sum((cal.predict(q_eval) - truth_points(truth, point_in_last, cal, q_eval)) ** 2, 1)))
    return float(np.sqrt(np.mean(errors)))


# Reads better whole: one robot's table rows, the loops over seeds, campaigns and counts printing as they go.
def run_robot(name: str, seeds: int, truths: int, k: int, out: list[str]) -> None:
    robot = load_robot(name)
    checker = build_collision_checker(robot, 0.0, FIXTURE, 0.05)
    sweeps_q, sweeps_kind, lock, plan = _sweeps(robot, checker)
    point = robot.tip_placement().act(FIXTURE)[None]
    results = {}  # (campaign, count, criterion) -> [rms per seed]
    times = {"candidates": [], "select": []}
    chosen30 = {}
    for seed in range(seeds):
        t0 = time.perf_counter()
        pool = free_candidates(robot, checker, k, np.random.default_rng(seed), MARGIN, lock)
        times["candidates"].append(time.perf_counter() - t0)
        for campaign, prior in (("sweeps + poses", (sweeps_q, sweeps_kind)), ("poses alone", None)):
            for criterion in ("d-optimal", "random"):
                t0 = time.perf_counter()
                sel = select_poses(robot, pool, max(COUNTS), point, prior=None if prior is None else prior[0],
                                   criterion=criterion)
                if criterion == "d-optimal":
                    times["select"].append(time.perf_counter() - t0)
                for count in COUNTS:
                    rms = _predicted(robot, prior, sel.q[:count], plan)
                    results.setdefault((campaign, count, criterion), []).append(rms)
                if seed == 0 and prior is not None:
                    chosen30[criterion] = sel.q[:30]
    for campaign in ("sweeps + poses", "poses alone"):
        for count in COUNTS:
            d = np.array(results[campaign, count, "d-optimal"])
            r = np.array(results[campaign, count, "random"])
            line = f"{name:6} {campaign:15} {count:5} | "
            if np.isfinite(d).all() and np.isfinite(r).all():
                line += (f"{np.sqrt(np.mean(r**2)) * 1e3:9.4f} {np.sqrt(np.mean(d**2)) * 1e3:9.4f} | "
                         f"{np.mean(d / r):6.3f} {np.max(d / r):6.3f} {int(np.sum(d < r)):3}/{len(d)}")
            else:
                line += (f"not determined by {count} poses ({3 * count} coordinates for "
                         f"{4 * robot.n_joints + 3} parameters)" if not np.isfinite(d).any() else
                         f"not determined in {int(np.sum(~np.isfinite(d)))} D-optimal, "
                         f"{int(np.sum(~np.isfinite(r)))} random of {len(d)} seeds")
            print(line, flush=True)
            out.append(line)
    sweeps_rows = len(sweeps_q)
    note = (f"  {name}: lock ({', '.join(f'{v:.4g}' for v in np.rad2deg(lock))}) deg, {sweeps_rows} sweep rows; "
            f"{k} candidates drawn in {np.median(times['candidates']):.2f} s, 100 poses chosen in "
            f"{np.median(times['select']):.2f} s (median over seeds)")
    for criterion in ("d-optimal", "random"):
        q = np.vstack([sweeps_q, chosen30[criterion]])
        kind = np.concatenate([sweeps_kind, np.full(30, POSE)])
        predicted = _predicted(robot, (sweeps_q, sweeps_kind), chosen30[criterion], plan)
        measured = _measured(robot, q, kind, truths)
        note += (f"\n  {name} sweeps + 30 {criterion} poses (seed 0): measured {measured * 1e3:.4f} mm RMS over "
                 f"{truths} truths, predicted {predicted * 1e3:.4f} mm (ratio {measured / predicted:.3f})")
    print(note, flush=True)
    out.append(note)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="candidate draws a case (default 5)")
    parser.add_argument("--truths", type=int, default=10, help="calibrations a measured case (default 10)")
    parser.add_argument("--candidates", type=int, default=500, help="candidates a draw (default 500)")
    parser.add_argument("--robots", default=",".join(ROBOTS))
    parser.add_argument("--out", help="also write the table to this file")
    args = parser.parse_args(argv)
    head = [
        "pincal pose plans benchmark (benchmarks/poses.py)",
        f"{os.cpu_count()} CPUs, load average {', '.join(f'{v:.2f}' for v in os.getloadavg())}; "
        f"python {sys.version.split()[0]}, numpy {np.__version__}",
        f"±{NOISE * 1e3:g} mm uniform; {args.candidates} random free candidates a seed, {args.seeds} seeds; "
        "predicted RMS error of the calibrated robot at 1000 random configurations (base frame), root mean square "
        "over seeds; D/R: each seed's D-optimal over random RMS, mean and max; wins: seeds where D-optimal is lower.",
        "sweeps: 12 points a sweep over 90 deg about pincal plan's lock, cleared of collisions; 36 base points.",
        "",
        "robot  campaign        poses |  random mm  D-opt mm |   D/R mean max  wins",
        "-" * 78,
    ]
    print("\n".join(head), flush=True)
    out = list(head)
    for name in args.robots.split(","):
        run_robot(name, args.seeds, args.truths, args.candidates, out)
    if args.out:
        with atomic_file(args.out) as tmp:
            tmp.write_text("\n".join(out) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
