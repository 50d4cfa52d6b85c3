"""FIGAROH's side of the peer comparison in ``speed.py``: one campaign of poses calibrated by FIGAROH
1.0.2 (``pip install figaroh``), run as its own process, as a user of FIGAROH would run it.

    python benchmarks/figaroh_side.py TRAIN.csv HELD.csv --urdf ROBOT.urdf --tool LINK \
        [--package-dir DIR] [--method excitation|structural] --out OUT.json

Reads pincal measurement files of ``pose`` rows (a ``target`` column or not; metres, radians; every
target measured at every configuration), with the csv module: consecutive rows with the same
readings are one configuration, one FIGAROH sample with one marker per target. Then, with FIGAROH's
own API (``figaroh.calibration.base_calibration.BaseCalibration``, as its examples subclass it):

- the data file FIGAROH reads (``x1, y1, z1, ...`` per marker and the joint columns) and its unified
  configuration: ``full_params`` (6 placement errors per joint), unknown base frame (the device is
  anywhere) and unknown marker positions (``known_baseframe`` / ``known_tipframe`` False), position
  measured (``measurable_dof`` x, y, z);
- ``estimation: {method: excitation, excitation_k: 1e12}``: every joint parameter, exact dependencies
  on the measured postures dropped, none removed for a weak excitation, the rest estimated freely:
  the maximum-likelihood fit of the model, the one pincal makes (FIGAROH's default, ``structural``,
  keeps only the parameters its random-configuration regressor finds, fewer than the data determine:
  ``speed.py`` shows it once, with its larger held-out error);
- the cost: measured minus ``calc_updated_fkm`` (world-frame positions, unweighted);
- ``solve()`` (Levenberg–Marquardt, FIGAROH's outlier rounds at its default threshold), then the
  held-out configurations predicted by ``calc_updated_fkm`` with the solution.

Writes OUT.json: the predicted device points of HELD.csv's rows (their order), the parameters
estimated and the times inside the process (imports, calibration). The caller times the process.
"""

from __future__ import annotations

import time

START = time.perf_counter()

import argparse  # noqa: E402
import contextlib  # noqa: E402
import csv  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import yaml  # noqa: E402
from figaroh.calibration.base_calibration import BaseCalibration  # noqa: E402
from figaroh.calibration.calibration_tools import calc_updated_fkm  # noqa: E402
from figaroh.tools.robot import load_robot  # noqa: E402

IMPORTED = time.perf_counter()


def read_poses(path: Path) -> tuple[list[str], list[str], np.ndarray, np.ndarray, list[tuple[int, int]]]:
    """(joint names, target names, (K, n) readings, (K, T, 3) points, file rows as (configuration,
    target)) of a pincal file of pose rows; rows with the same readings in a row are one configuration."""
    lines = [line for line in Path(path).read_text(encoding="utf-8").splitlines() if line and line[0] != "#"]
    rows = list(csv.reader(lines))
    header, rows = rows[0], rows[1:]
    named = header[1] == "target"
    first, x = (2 if named else 1), header.index("x")
    joints = header[first:x]
    targets = sorted({r[1] for r in rows}) if named else ["point"]
    configurations, points, order = [], [], []
    for r in rows:
        if r[0] != "pose":
            raise ValueError(f"{path}: a {r[0]!r} row: this side reads pose rows only")
        q = [float(v) for v in r[first:x]]
        if not configurations or q != configurations[-1]:
            configurations.append(q)
            points.append([[np.nan] * 3 for _ in targets])
        t = targets.index(r[1]) if named else 0
        points[-1][t] = [float(v) for v in r[x:x + 3]]
        order.append((len(configurations) - 1, t))
    return joints, targets, np.array(configurations), np.array(points), order


class PointCalibration(BaseCalibration):
    """Position of markers on the last link, measured in the device frame: measured minus predicted."""

    def cost_function(self, var: np.ndarray) -> np.ndarray:
        estimated = calc_updated_fkm(self.model, self.data, var, self.q_measured, self.calib_config)
        return self.PEE_measured - estimated


def config_file(folder: Path, joints: list[str], targets: list[str], tool: str, data: Path, samples: int,
                method: str = "excitation") -> Path:
    """FIGAROH's unified configuration of this calibration (``method``: its estimation method)."""
    estimation = {"method": "excitation", "excitation_k": 1e12} if method == "excitation" else {"method": method}
    config = {
        "robot": {"name": "robot", "properties": {"joints": {"active_joints": list(joints)}}},
        "tasks": {"calibration": {
            "enabled": True,
            "parameters": {"calibration_level": "full_params", "include_non_geometric": False,
                           "estimation": estimation},
            "kinematics": {"base_frame": "universe", "tool_frame": tool},
            "measurements": {
                "markers": [{"name": t, "measurable_dof": [True, True, True, False, False, False]} for t in targets],
                "poses": {"base_pose": [0.0] * 6, "tool_pose": [0.0] * 6},
            },
            "data": {"source_file": str(data), "number_of_samples": samples},
        }},
    }
    path = folder / "figaroh_config.yaml"
    path.write_text(yaml.safe_dump(config), encoding="utf-8")
    return path


def calibrate(train: Path, urdf: str, tool: str, package_dir: str | None, folder: Path, method: str):
    """FIGAROH's calibration of ``train``: (the calibrator, the solution vector)."""
    joints, targets, q, points, _ = read_poses(train)
    data = folder / "figaroh_data.csv"
    columns = list(joints) + [f"{c}{k + 1}" for k in range(len(targets)) for c in "xyz"]
    with open(data, "w", encoding="utf-8") as f:
        f.write(",".join(columns) + "\n")
        for qi, pi in zip(q, points):
            f.write(",".join(repr(float(v)) for v in [*qi, *pi.ravel()]) + "\n")
    robot = load_robot(urdf, package_dirs=package_dir, load_by_urdf=True)
    calib = PointCalibration(robot, str(config_file(folder, joints, targets, tool, data, len(q), method)))
    calib.calib_config["known_baseframe"] = False
    calib.calib_config["known_tipframe"] = False
    calib.initialize()
    calib.solve(enable_logging=False)
    return calib, calib.LM_result.x


def predict(calib, var: np.ndarray, held: Path) -> np.ndarray:
    """(N, 3) the device points of ``held``'s rows, in file order, by the calibrated model."""
    _, _, q, _, order = read_poses(held)
    cfg = dict(calib.calib_config, NbSample=len(q))
    full = np.tile(calib.robot.q0, (len(q), 1))
    full[:, cfg["config_idx"]] = q
    flat = calc_updated_fkm(calib.model, calib.data, var, full, cfg)
    per = flat.reshape(cfg["NbMarkers"], 3, len(q))  # marker, coordinate, sample
    return np.array([per[t, :, k] for k, t in order])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("train", type=Path)
    parser.add_argument("held", type=Path)
    parser.add_argument("--urdf", required=True)
    parser.add_argument("--tool", required=True, help="the last chain link (the markers' frame)")
    parser.add_argument("--package-dir")
    parser.add_argument("--method", default="excitation", help="FIGAROH's estimation method (default excitation, "
                        "every identifiable parameter; structural is FIGAROH's own default)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder, contextlib.redirect_stdout(io.StringIO()), \
            warnings.catch_warnings():
        warnings.simplefilter("ignore")
        calib, var = calibrate(args.train, args.urdf, args.tool, args.package_dir, Path(folder), args.method)
        calibrated = time.perf_counter()
        predicted = predict(calib, var, args.held)
    args.out.write_text(json.dumps({
        "predicted": predicted.tolist(), "parameters": list(calib.calib_config["param_name"]),
        "status": calib.STATUS, "imports_s": IMPORTED - START, "calibration_s": calibrated - IMPORTED,
    }), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
