"""What the output guarantees and the chain limit cost: memory of long chains, time of the outputs.

1. Memory: ``pincal identify`` on chains of ``--joints`` (default 20, 40, 80, 160) random DH
   joints (a perturbed chain, 12 points a sweep, 12 base points, simulated by ``pincal
   simulate``), each a fresh process: its peak RSS (``wait4``) beside
   ``refinement.memory.refinement_bytes`` (the estimate the chain limit uses) and twice the
   (n + 2, p, p) information array, and the limit for 1000 joints on this machine.
2. Outputs: on the KR5 result folder (6 files), the time ``claim_outputs`` + staging + marker +
   ``commit_outputs`` take in process, against writing the same files with a plain temporary
   folder and one rename (best of ``--repeat``), and a ``--force`` replacement (the old result
   checked against its marker first).

Run: ``python benchmarks/limits.py [--joints 20,40,80,160] [--repeat 20] [--out FILE]``
(a few minutes: the 160-joint chain alone takes about a minute and a half).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from pincal.refinement.memory import information_bytes, memory_limit, refinement_bytes


def chain_urdf(n: int, seed: int = 0) -> str:
    """A revolute chain of ``n`` random classic DH rows (d, a up to 0.06 m, any twist), axis z."""
    rng = np.random.default_rng(seed)
    links, joints = ["<link name='link_0'/>"], []
    for i in range(n):
        d, theta, a, alpha = rng.uniform(-0.06, 0.06), rng.uniform(-np.pi, np.pi), rng.uniform(0.02, 0.1), \
            rng.choice([-1, 1]) * rng.uniform(0.3, 2.8)
        m = pin.SE3(pin.utils.rotate("z", theta), np.array([0, 0, d])) * pin.SE3(pin.utils.rotate("x", alpha),
                                                                                  np.array([a, 0, 0]))
        xyz = " ".join(repr(float(v)) for v in m.translation)
        rpy = " ".join(repr(float(v)) for v in pin.rpy.matrixToRpy(m.rotation))
        links.append(f"<link name='link_{i + 1}'/>")
        joints.append(f"<joint name='j{i + 1}' type='revolute'><parent link='link_{i}'/><child link='link_{i + 1}'/>"
                      f"<origin xyz='{xyz}' rpy='{rpy}'/>"
                      "<axis xyz='0 0 1'/><limit lower='-3.1' upper='3.1' effort='1' velocity='1'/></joint>")
    return "<?xml version='1.0'?>\n<robot name='chain'>\n" + "\n".join(links + joints) + "\n</robot>\n"


def _peak(command: list[str]) -> tuple[float, int]:
    """(wall time [s], peak RSS [bytes]) of ``command`` run to its end."""
    start = time.perf_counter()
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode()
    proc.stderr.close()
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(command)}: exit {proc.returncode}: {err}")
    return time.perf_counter() - start, usage.ru_maxrss * 1024


def memory_table(joints: list[int], folder: Path) -> list[str]:
    pincal = [sys.executable, "-m", "pincal.cli"]
    _, baseline = _peak([*pincal, "plan", "--robot", "kr5", "--points", "8"])
    lines = ["chain memory: `pincal identify` (circle point analysis + refinement) on random DH chains, 12 points a "
             "sweep, 12 base points; peak RSS of the process (imports, robot and data included)",
             f"baseline: `pincal plan --robot kr5 --points 8` peaks at {baseline / 2**20:.0f} MiB",
             "", "joints   params   2 x info MiB   estimate MiB   peak RSS MiB   peak - baseline   time s",
             "-" * 86]
    for n in joints:
        urdf, meas, out = folder / f"c{n}.urdf", folder / f"m{n}.csv", folder / f"r{n}"
        urdf.write_text(chain_urdf(n))
        _peak([*pincal, "simulate", "--urdf", str(urdf), "--out", str(meas), "--points", "12", "--base-points", "12",
               "--force"])
        seconds, peak = _peak([*pincal, "identify", str(meas), "--urdf", str(urdf), "--out", str(out)])
        p = 4 * n + 6
        lines.append(f"{n:6d} {p:8d} {2 * information_bytes(n) / 2**20:14.1f} {refinement_bytes(n) / 2**20:14.1f} "
                     f"{peak / 2**20:14.1f} {(peak - baseline) / 2**20:17.1f} {seconds:8.1f}")
    lines += ["", f"1000 joints: the estimate is {refinement_bytes(1000) / 2**30:.0f} GiB (two (1002, 4006, 4006) "
              f"arrays: {2 * information_bytes(1000) / 2**30:.0f} GiB); this machine's limit "
              f"{memory_limit() / 2**30:.1f} GiB: refused"]
    return lines


def _best(function, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def outputs_table(folder: Path, repeat: int) -> list[str]:
    from pincal.measurements import write_measurements
    from pincal.pipeline import calibrate, write_outputs
    from pincal.robot.load import load_robot
    from pincal.simulation import CampaignPlan, perturb_robot, simulate

    robot = load_robot("kr5")
    meas = simulate(perturb_robot(robot, seed=1)[0], CampaignPlan(), seed=2).measurements
    write_measurements(meas, folder / "meas.csv")
    cal = calibrate(meas, robot)
    reference = folder / "reference"
    write_outputs(cal, reference)
    files = {p.name: p.read_bytes() for p in reference.iterdir() if not p.name.startswith(".")}

    def plain():
        tmp = Path(tempfile.mkdtemp(prefix=".plain.", dir=folder))
        for name, data in files.items():
            (tmp / name).write_bytes(data)
        os.replace(tmp, folder / "plain")
        shutil.rmtree(folder / "plain")

    def guarded():
        from pincal.util.output import staged_directory

        with staged_directory(folder / "guarded") as tmp:
            for name, data in files.items():
                (tmp / name).write_bytes(data)
        shutil.rmtree(folder / "guarded")

    def replacing():
        from pincal.util.output import staged_directory

        with staged_directory(reference, force=True) as tmp:
            for name, data in files.items():
                (tmp / name).write_bytes(data)

    t_plain, t_guarded, t_force = (_best(f, repeat) for f in (plain, guarded, replacing))
    total = sum(len(d) for d in files.values())
    return [f"outputs: the KR5 result folder ({len(files)} files, {total / 1024:.1f} KiB), in process, "
            f"best of {repeat}",
            f"plain temporary folder + rename: {t_plain * 1e3:.2f} ms",
            f"claimed, staged, marker, no-replace rename (staged_directory): {t_guarded * 1e3:.2f} ms "
            f"(+{(t_guarded - t_plain) * 1e3:.2f} ms)",
            f"--force over the previous result (its marker checked, two renames, old removed): {t_force * 1e3:.2f} ms"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--joints", default="20,40,80,160")
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="limits-benchmark-") as folder:
        lines = [f"pincal limits benchmark (benchmarks/limits.py); machine: {os.cpu_count()} CPUs, "
                 f"{memory_limit() / 2**30:.1f} GiB RAM, load average {load:.1f} at the start", ""]
        lines += outputs_table(Path(folder), args.repeat) + [""]
        lines += memory_table([int(v) for v in args.joints.split(",")], Path(folder))
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out is not None:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
