"""What proving a join against the nominal robot costs (``pincal.measurements.join_check``).

    python benchmarks/join_check.py [--out FILE]

A KR5 perturbed by its manufacturing errors (1 mm, 0.1° a joint), measured
with 36 base points and six sweeps of 36, 360 and 3600 points (252, 2196 and
21636 rows), its joint log (degrees) and tracker export (mm) written as
``pincal join`` reads them. Per size, the best of three runs of
``join_files`` (read, pair, check, write) on the right files, then on files
spoiled three ways (readings in radians declared degrees; the point of row
101 missing and an extra one at point 201, joined by order one row off between;
y and z swapped, a mirrored device frame), each refused by its cause; and
the registration RMS of the right files (the nominal model against its
perturbed robot).
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from pincal.errors import PincalError
from pincal.measurements.join import join_files
from pincal.robot.load import load_robot
from pincal.simulation import CampaignPlan, perturb_robot, simulate

SIZES = (36, 360, 3600)
EXTRA = [1500.0, -300.0, 400.0]


def _write(folder: Path, meas, *, radians: bool = False, points=None) -> tuple[Path, Path]:
    convert = float if radians else math.degrees
    labels = [meas.sweep_name(k) for k in meas.kind.tolist()]
    rows = [",".join([s, *("" if math.isnan(v) else repr(convert(v)) for v in q)])
            for s, q in zip(labels, meas.q.tolist())]
    joints, export = folder / "joints.csv", folder / "points.txt"
    joints.write_text("\n".join([",".join(["sweep", *meas.joint_names]), *rows]) + "\n")
    points = (meas.points * 1000).tolist() if points is None else points
    export.write_text("\n".join(f"P{i + 1};" + ";".join(repr(v) for v in p) for i, p in enumerate(points)) + "\n")
    return joints, export


def _time(joints: Path, export: Path, out: Path, robot, angle_unit: str) -> tuple[float, str]:
    """(best of 3 [s], the outcome: the RMS or the start of the refusal)."""
    best, outcome = math.inf, ""
    for _ in range(3):
        start = time.perf_counter()
        try:
            joined = join_files(joints, export, out, robot, length_unit="mm", angle_unit=angle_unit, force=True)
            outcome = f"written, nominal robot within {joined.nominal_rms * 1e3:.3f} mm RMS"
        except PincalError as exc:
            outcome = "refused: " + str(exc).split(": ", 1)[1][:70]
        best = min(best, time.perf_counter() - start)
    return best, outcome


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="also write the table to this file")
    args = parser.parse_args(argv)
    robot = load_robot("kr5")
    truth, _ = perturb_robot(robot, seed=3)
    lines = [f"pincal join, proved against the nominal KR5: best of 3 runs [s]; {os.cpu_count()} CPUs, "
             f"load {os.getloadavg()[0]:.2f}", f"{'rows':>7}  {'case':<22}{'time':>8}  outcome"]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for points in SIZES:
            meas = simulate(truth, CampaignPlan(points=points, noise=1e-5), seed=4).measurements
            spoiled = (meas.points * 1000).tolist()
            del spoiled[100]
            spoiled.insert(200, EXTRA)
            cases = [("right", {}, "deg"), ("radians declared deg", {"radians": True}, "deg"),
                     ("missing 101, extra 201", {"points": spoiled}, "deg"),
                     ("mirrored (y, z swapped)", {"points": (meas.points[:, [0, 2, 1]] * 1000).tolist()}, "deg")]
            for name, spoil, unit in cases:
                joints, export = _write(folder, meas, **spoil)
                seconds, outcome = _time(joints, export, folder / "meas.csv", robot, unit)
                lines.append(f"{len(meas):>7}  {name:<22}{seconds:>8.3f}  {outcome}")
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n", encoding="utf-8")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
