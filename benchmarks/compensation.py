"""Compensation benchmark: a program compensated for the calibration, executed on the hidden truth.

For the KR5 and the UR5, device noise uniform ±0.01 and ±0.1 mm, and seeds:

1. perturb the nominal robot (every joint placement by up to ±1 mm, ±0.1° per axis): the truth;
   simulate its campaign (36 points a sweep, 36 base points) and calibrate it as ``pincal
   identify`` does, into a result folder;
2. the calibration's held-out error: the measured point at 1000 random configurations inside
   the limits, calibrated model against the truth, in the device frame (registration included);
3. 200 targets: the measured point's pose (``--tcp measured_point``) where the nominal model
   puts it at 200 random seeds (inside 0.9 of the limits, 10° clear of singular configurations),
   in the device frame, each row with its seed: a table for ``pincal compensate --frame device``;
4. executed through the nominal controller: its inverse kinematics, from the same seed, of each
   target of the compensated table (read back from the file) and, uncompensated, of the table
   as written; the truth's measured point at those readings against the target.

Reported per case (RMS and max over targets and seeds): the compensated and uncompensated
errors, the held-out error, their ratio, the targets refused, and the time per target.

Run: ``python benchmarks/compensation.py [--seeds N] [--targets N] [--out FILE]`` (a few minutes);
the stored output is ``benchmarks/results/compensation.txt``.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import tempfile
import time
from contextlib import redirect_stdout
from io import StringIO
from pathlib import Path

import numpy as np
import pinocchio as pin

from pincal.cli import main as pincal
from pincal.compensation import Arm, LinearJointMap, read_targets, singularity_distance, solve_ik
from pincal.compensation.model import tool_placements
from pincal.exports.result_dir import load_result
from pincal.pipeline import calibrate, write_outputs
from pincal.robot.load import load_robot
from pincal.simulation import CampaignPlan, perturb_robot, simulate
from pincal.util.output import atomic_file

ROBOTS = ("kr5", "ur5")
NOISES = (1e-5, 1e-4)


def _targets_csv(path: Path, nominal: Arm, tcp: np.ndarray, base_in_device: np.ndarray, seeds: np.ndarray) -> None:
    """The table: each seed's TCP pose, device frame, mm; the seed in degrees."""
    names = nominal.robot.joint_names
    lines = ["# units: length=mm angle=deg", ",".join(["name", "x", "y", "z", "qw", "qx", "qy", "qz", *names])]
    for k, q in enumerate(seeds):
        pose = base_in_device @ nominal.tcp_pose(q, tcp)
        quat = pin.Quaternion(pose[:3, :3])
        values = [*(pose[:3, 3] * 1e3), quat.w, quat.x, quat.y, quat.z, *np.rad2deg(q)]
        lines.append(",".join([f"t{k}", *(repr(float(v)) for v in values)]))
    path.write_text("\n".join(lines) + "\n")


def _execute(nominal: Arm, tcp: np.ndarray, base_in_device: np.ndarray, table: Path, seeds: np.ndarray) -> np.ndarray:
    """(N, n) the readings the nominal controller takes for the table's targets, from ``seeds``."""
    program = read_targets(table, nominal.robot.joint_names)
    root = np.linalg.inv(base_in_device)
    return np.array([solve_ik(nominal, root @ t.pose, tcp, s).readings for t, s in zip(program.targets, seeds)])


def _seeds(nominal: Arm, tcp: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    robot = nominal.robot
    lower, upper = np.maximum(robot.lower, -np.pi) * 0.9, np.minimum(robot.upper, np.pi) * 0.9
    out = []
    while len(out) < count:
        q = rng.uniform(lower, upper)
        if singularity_distance(nominal, q, tcp) >= np.deg2rad(10.0):
            out.append(q)
    return np.array(out)


def run_case(name: str, noise: float, seed: int, count: int, work: Path) -> dict:
    nominal_robot = load_robot(name)
    truth, _ = perturb_robot(nominal_robot, seed=seed)
    campaign = simulate(truth, CampaignPlan(noise=noise), seed=seed + 1)
    folder = work / f"{name}_{seed}_{noise:g}"
    folder.mkdir()
    write_outputs(calibrate(campaign.measurements, nominal_robot), folder)
    result = load_result(folder)
    device_in_root = campaign.device_in_root

    def truth_device(q):
        root = truth.chain().points(q, campaign.point_in_last)
        return (root - device_in_root[:3, 3]) @ device_in_root[:3, :3]

    rng = np.random.default_rng(seed + 7)
    held = rng.uniform(nominal_robot.lower, nominal_robot.upper, (1000, nominal_robot.n_joints))
    held_out = np.linalg.norm(result.predict_device(held) - truth_device(held), axis=1)

    nominal = Arm(nominal_robot, LinearJointMap.of_couplings((), nominal_robot.n_joints))
    calibrated = Arm(result.robot, nominal.joint_map)
    tcp = tool_placements(calibrated, nominal, "measured_point")[1]  # the nominal controller's tool
    seeds = _seeds(nominal, tcp, count, rng)
    table, out = folder / "targets.csv", folder / "compensated.csv"
    _targets_csv(table, nominal, tcp, result.base_in_device, seeds)
    start = time.perf_counter()
    with redirect_stdout(StringIO()) as printed:
        status = pincal(["compensate", str(folder), str(table), "--out", str(out), "--frame", "device",
                         "--tcp", "measured_point", "--skip-unreachable"])
    elapsed = time.perf_counter() - start
    if status != 0:
        raise RuntimeError(f"pincal compensate exited {status}")
    rows = [r for r in csv.reader(out.read_text().splitlines()) if r and not r[0].startswith("#")][1:]
    done = np.array([not row[-1].startswith("skipped") for row in rows])
    skipped = [line for line in printed.getvalue().splitlines() if line.startswith("skipped")]
    wanted = np.array([t.pose[:3, 3] for t in read_targets(table, nominal_robot.joint_names).targets])
    compensated = np.linalg.norm(truth_device(_execute(nominal, tcp, result.base_in_device, out, seeds)) - wanted,
                                 axis=1)
    plain = np.linalg.norm(truth_device(_execute(nominal, tcp, result.base_in_device, table, seeds)) - wanted, axis=1)
    return {"held_out": held_out, "compensated": compensated[done], "plain": plain, "skipped": skipped,
            "seconds": elapsed / count}


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="perturbed truths a case (default 5)")
    parser.add_argument("--targets", type=int, default=200, help="targets a truth (default 200)")
    parser.add_argument("--out", type=Path, help="also write the table to this file")
    args = parser.parse_args(argv)
    lines = [
        "pincal compensation benchmark (benchmarks/compensation.py)",
        f"{args.seeds} seeds a case, {args.targets} targets a seed (the measured point's pose at random seeds, "
        "device frame), executed on the truth through the nominal controller's inverse kinematics from the same "
        "seed; held-out: calibrated model vs truth at 1000 random configurations, device frame. Errors in mm.",
        f"machine: {os.cpu_count()} CPUs, load average {' '.join(f'{v:.2f}' for v in os.getloadavg())}",
        "",
        "robot  noise |  uncompensated   |   compensated    |     held-out     | comp/held  | skipped  ms/target",
        "        [mm] |     rms      max |     rms      max |     rms      max |  rms   max |",
        "-" * 104,
    ]
    notes = []
    with tempfile.TemporaryDirectory() as work:
        for name in ROBOTS:
            for noise in NOISES:
                runs = [run_case(name, noise, seed, args.targets, Path(work)) for seed in range(1, args.seeds + 1)]
                cat = {k: np.concatenate([r[k] for r in runs]) for k in ("held_out", "compensated", "plain")}
                rms = {k: _rms(v) for k, v in cat.items()}
                peak = {k: float(v.max()) for k, v in cat.items()}
                lines.append(
                    f"{name:5} {noise * 1e3:6.2f} | {rms['plain'] * 1e3:7.4f}  {peak['plain'] * 1e3:7.4f} | "
                    f"{rms['compensated'] * 1e3:7.4f}  {peak['compensated'] * 1e3:7.4f} | "
                    f"{rms['held_out'] * 1e3:7.4f}  {peak['held_out'] * 1e3:7.4f} | "
                    f"{rms['compensated'] / rms['held_out']:4.2f}  {peak['compensated'] / peak['held_out']:4.2f} | "
                    f"{sum(len(r['skipped']) for r in runs):4d}/{args.seeds * args.targets:<5d}"
                    f"{np.mean([r['seconds'] for r in runs]) * 1e3:8.2f}")
                print(lines[-1], file=sys.stderr)
                notes += [f"{name} ±{noise * 1e3:g} mm seed {s + 1}: {line}" for s, r in enumerate(runs)
                          for line in r["skipped"]]
    lines += ["", "comp/held: compensated over held-out (rms, max); the compensated errors are over the targets "
              "compensated, the skipped ones (left as written, listed) are:", *notes]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        with atomic_file(args.out) as tmp:
            tmp.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
