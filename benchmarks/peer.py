"""The peer comparison of ``speed.py``: campaigns of poses calibrated by ``pincal identify`` (a command)
and by FIGAROH 1.0.2 (``figaroh_side.py``, a process), on the same files, predicted at the same
held-out configurations.

Per case (robot, targets): the robot perturbed as ``pincal simulate`` does (seed 1), 250 random
configurations measured at ±0.1 mm uniform noise from a device anywhere (no base information),
every target at each; the first 50 configurations are the training file, the other 200 the held-out
file (pincal-measurements v2, written once into ``speed.CACHE``). Each tool calibrates the training
file, its wall time as a process is the best of ``repeat`` runs (the two interleaved, so that the
load of the shared machine falls on both), and its model predicts the held-out rows in the device
frame: the RMS of the distance to the measured points (what a user sees) and to the truth's points
(the noise-free simulation: the calibration's own error). Both processes run with one BLAS thread
(``OPENBLAS_NUM_THREADS=1`` unless the environment sets it), as the pincal command sets it for
itself: on this shared machine two threads cost more than they save, for both. FIGAROH's default estimation
(``structural``) is shown once beside (UR5, one target): it keeps fewer parameters than the data
determine.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CASES = (("kr5", 1), ("kr5", 3), ("ur5", 1), ("ur5", 3), ("panda", 1), ("panda", 3))
TRAIN, HELD = 50, 200
NOISE = 1e-4  # uniform half-width per coordinate [m]
SEED = 1
#: pincal identify must be at least this many times faster than FIGAROH's process, at the same held-out error.
TARGET_RATIO = 10.0
FIGAROH_SIDE = Path(__file__).resolve().parent / "figaroh_side.py"


def case_files(cache: Path, name: str, targets: int) -> tuple[Path, Path, Path]:
    """(training file, held-out file, the held-out rows' true device points (.npy)) of a case, written once."""
    stem = cache / f"peer-{name}-targets{targets}-seed{SEED}"
    train, held, truth = Path(f"{stem}-train.csv"), Path(f"{stem}-held.csv"), Path(f"{stem}-held-truth.npy")
    if train.exists() and held.exists() and truth.exists():
        return train, held, truth
    import dataclasses

    from pincal.measurements import write_measurements
    from pincal.robot.load import load_robot
    from pincal.simulation import CampaignPlan, perturb_robot, simulate

    robot = load_robot(name)
    real, _ = perturb_robot(robot, seed=SEED)
    plan = CampaignPlan(no_sweep=tuple(range(robot.n_joints)), poses=TRAIN + HELD, base="none", noise=NOISE,
                        targets=targets)
    meas = simulate(real, plan, seed=SEED + 1).measurements
    clean = simulate(real, dataclasses.replace(plan, noise=0.0), seed=SEED + 1).measurements  # the same draws
    configuration = np.repeat(np.arange(TRAIN + HELD), targets)
    cache.mkdir(parents=True, exist_ok=True)
    write_measurements(meas.subset(configuration < TRAIN), train)
    write_measurements(meas.subset(configuration >= TRAIN), held)
    np.save(truth, clean.points[configuration >= TRAIN])
    return train, held, truth


def _wall(command: list[str]) -> float:
    """Wall time [s] of ``command``, in the environment of the command (one BLAS thread unless set)."""
    env = dict(os.environ)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    start = time.perf_counter()
    done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    if done.returncode != 0:
        raise RuntimeError(f"{command[:3]} exited {done.returncode}: {done.stderr[-2000:]}")
    return time.perf_counter() - start


def _rms(predicted: np.ndarray, points: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((predicted - points) ** 2, axis=1))))


def run_case(cache: Path, name: str, targets: int, repeat: int, launch: str, method: str = "excitation") -> dict:
    """Both tools on one case: times [s], held-out RMS [m] against the measured and the true points."""
    from pincal.exports.result_dir import load_result
    from pincal.measurements import read_measurements
    from pincal.robot.load import load_robot

    robot = load_robot(name)
    train, held, truth_file = case_files(cache, name, targets)
    held_meas = read_measurements(held, robot)
    truth = np.load(truth_file)
    package = robot.package_dirs[0] if robot.package_dirs else ""
    with tempfile.TemporaryDirectory() as folder:
        out, peer_json = Path(folder) / "out", Path(folder) / "figaroh.json"
        ours = [sys.executable, "-c", launch, "identify", str(train), "--robot", name, "--out", str(out), "--force"]
        theirs = [sys.executable, str(FIGAROH_SIDE), str(train), str(held), "--urdf", str(robot.urdf_path),
                  "--tool", robot.model.frames[robot.model.getFrameId(robot.tip_frame)].name, "--method", method,
                  "--out", str(peer_json), *(["--package-dir", package] if package else [])]
        pincal_s, figaroh_s = float("inf"), float("inf")
        for _ in range(repeat):
            pincal_s = min(pincal_s, _wall(ours))
            figaroh_s = min(figaroh_s, _wall(theirs))
        result = load_result(out)
        mine = np.vstack([result.predict_device(held_meas.q[i:i + 1], int(held_meas.target[i]))
                          for i in range(len(held_meas))])
        peer = json.loads(peer_json.read_text())
        free = len(result.report["refinement"]["free_parameters"])
    theirs_points = np.array(peer["predicted"])
    return {
        "robot": name, "targets": targets, "method": method, "pincal_s": pincal_s, "figaroh_s": figaroh_s,
        "pincal_measured": _rms(mine, held_meas.points), "pincal_truth": _rms(mine, truth),
        "figaroh_measured": _rms(theirs_points, held_meas.points), "figaroh_truth": _rms(theirs_points, truth),
        "figaroh_parameters": len(peer["parameters"]), "figaroh_imports_s": peer["imports_s"],
        "figaroh_calibration_s": peer["calibration_s"], "pincal_parameters": free,
    }


def report(results: list[dict], structural: dict | None) -> list[str]:
    """The peer section of speed.txt."""
    lines = [
        "",
        f"peer: campaigns of poses ({TRAIN} configurations, ±{NOISE * 1e3:g} mm uniform, a device anywhere, no base "
        f"rows; {HELD} held-out configurations), `pincal identify` as a command against FIGAROH 1.0.2 as a process "
        "(benchmarks/figaroh_side.py: full_params, estimation excitation with no removal = every identifiable "
        "parameter, the maximum-likelihood fit); best of the runs, the two interleaved.",
        "held-out RMS: distance of each tool's prediction to the measured held-out points / to the truth's points.",
        f"{'robot':<6}{'T':>2} | {'pincal s':>8} {'measured':>9} {'truth':>8} {'par':>4} | {'FIGAROH s':>9} "
        f"{'(import':>8} {'fit)':>6} {'measured':>9} {'truth':>8} {'par':>4} | {'ratio':>6}",
        "-" * 103,
    ]
    for r in results:
        lines.append(
            f"{r['robot']:<6}{r['targets']:>2} | {r['pincal_s']:>8.3f} {r['pincal_measured'] * 1e3:>9.4f} "
            f"{r['pincal_truth'] * 1e3:>8.4f} {r['pincal_parameters']:>4} | {r['figaroh_s']:>9.2f} "
            f"{r['figaroh_imports_s']:>8.2f} "
            f"{r['figaroh_calibration_s']:>6.2f} {r['figaroh_measured'] * 1e3:>9.4f} {r['figaroh_truth'] * 1e3:>8.4f} "
            f"{r['figaroh_parameters']:>4} | {r['figaroh_s'] / r['pincal_s']:>6.1f}"
        )
    if structural is not None:
        lines.append(
            f"FIGAROH's default estimation (structural) on {structural['robot']}, {structural['targets']} target: "
            f"{structural['figaroh_parameters']} parameters, held-out RMS "
            f"{structural['figaroh_measured'] * 1e3:.4f} mm measured, {structural['figaroh_truth'] * 1e3:.4f} mm truth "
            f"({structural['figaroh_s']:.2f} s)"
        )
    ratios = [r["figaroh_s"] / r["pincal_s"] for r in results]
    diff = max(abs(r["pincal_measured"] / r["figaroh_measured"] - 1) for r in results)
    worse = max(r["pincal_truth"] / r["figaroh_truth"] for r in results)
    lines += [
        f"  {'met   ' if min(ratios) >= TARGET_RATIO else 'MISSED'}  pincal identify ≥ {TARGET_RATIO:g} × faster than "
        f"FIGAROH's process, every case{'':<10} min {min(ratios):.1f} ×, median {np.median(ratios):.1f} ×",
        f"  {'met   ' if diff < 0.01 else 'MISSED'}  the same held-out error (measured points){'':<21} largest "
        f"difference {diff * 100:.3f} %; against the truth pincal/FIGAROH at most {worse:.4f}",
    ]
    return lines
