"""``pincal validate``, in process through ``main(argv)``: held-out points against an independent
computation (Pinocchio on the truth URDF and the written result), the training file against the
refinement's residuals, the outputs and their rules."""

from __future__ import annotations

import csv
import json
from unittest import mock

import numpy as np
import pinocchio as pin
import pytest

from helpers import robot, urdf_measured_points
from pincal.cli import main
from pincal.measurements import read_measurements
from pincal.pipeline import calibrate


@pytest.fixture(scope="module")
def kr5_result(kr5_files, tmp_path_factory):
    """The result folder of ``kr5_files``' measurements, and a noise-free held-out file of the same
    truth and device (same seed, other locks: the device pose and the perturbation are the same)."""
    meas, truth = kr5_files
    folder = tmp_path_factory.mktemp("kr5_result")
    assert main(["identify", str(meas), "--robot", "kr5", "--out", str(folder / "result")]) == 0
    held = folder / "held.csv"
    assert main(["simulate", "--robot", "kr5", "--out", str(held), "--truth", str(folder / "held_truth"),
                 "--noise", "0", "--lock", "20,-40,60,80,-30,45", "--points", "12", "--seed", "3"]) == 0
    return folder / "result", held, folder / "held_truth", meas


def _rows(path):
    """(q (N, 6), points (N, 3)) of the sweep and pose rows of a v1 file, read with the csv module."""
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(line for line in f if not line.startswith("#"))][1:]
    arm = [r for r in rows if r[0] != "base"]
    return np.array([[float(v) for v in r[1:7]] for r in arm]), np.array([[float(v) for v in r[7:10]] for r in arm])


def _stats(errors):
    return {"n": len(errors), "rms_m": np.sqrt(np.mean(errors**2)), "mean_m": np.mean(errors),
            "p95_m": np.percentile(errors, 95), "max_m": np.max(errors)}


def _assert_stats(written, errors):
    for key, value in _stats(errors).items():
        assert written[key] == pytest.approx(value, abs=1e-9), key


def test_held_out_errors_are_those_of_an_independent_computation(kr5_result, tmp_path, capsys):
    result, held, truth, _ = kr5_result
    out = tmp_path / "v.json"
    assert main(["validate", str(result), str(held), "--json", str(out)]) == 0
    written = json.loads(out.read_text())
    q, points = _rows(held)
    names = robot("kr5").joint_names
    # The truth: Pinocchio on the truth URDF, seen from the device of perturbation.json (noise-free file).
    device_in_root = np.array(json.loads((truth / "perturbation.json").read_text())["device_pose_in_root"])
    true_root = urdf_measured_points(truth / "truth.urdf", names, q)
    true_device = (true_root - device_in_root[:3, 3]) @ device_in_root[:3, :3]
    np.testing.assert_allclose(points, true_device, atol=1e-12)  # the file holds the truth
    # The calibrated robot: Pinocchio on the written URDF, placed by the report's device pose.
    report = json.loads((result / "report.json").read_text())
    base = np.array(report["device_pose_of_base"])
    calibrated = urdf_measured_points(result / "calibrated.urdf", names, q) @ base[:3, :3].T + base[:3, 3]
    errors = np.linalg.norm(true_device - calibrated, axis=1)
    _assert_stats(written["calibrated"], errors)
    _assert_stats(written["calibrated"]["per_target"]["measured_point"], errors)
    # The nominal robot: Pinocchio on the nominal URDF, placed by the registration report.json keeps.
    reg = report["nominal_registration"]
    nominal = robot("kr5")
    model, data = nominal.model, nominal.model.createData()
    point = np.array(reg["targets_in_last_link_m"]["measured_point"])
    root = []
    for qi in q:
        pin.forwardKinematics(model, data, nominal.full_configuration(qi))
        root.append(data.oMi[nominal.joint_ids[-1]].act(point))
    pose = np.array(reg["device_pose_of_base"])
    before = np.array(root) @ pose[:3, :3].T + pose[:3, 3]
    _assert_stats(written["nominal"], np.linalg.norm(true_device - before, axis=1))
    ratio = written["nominal"]["rms_m"] / written["calibrated"]["rms_m"]
    assert written["ratio_rms"]["overall"] == pytest.approx(ratio)
    assert written["nominal"]["rms_m"] > 20 * written["calibrated"]["rms_m"]  # the calibration did its work
    printed = capsys.readouterr().out
    assert f"{written['calibrated']['rms_m'] * 1e3:.4f}" in printed and "nominal / calibrated" in printed


def test_the_training_file_gives_the_refinements_residuals(kr5_result, tmp_path):
    result, _, _, meas_path = kr5_result
    out = tmp_path / "v.json"
    assert main(["validate", str(result), str(meas_path), "--json", str(out)]) == 0
    written = json.loads(out.read_text())
    nominal = robot("kr5")
    cal = calibrate(read_measurements(meas_path, nominal), nominal)  # what identify ran
    arm = cal.measurements.kind != -1
    _assert_stats(written["calibrated"], np.linalg.norm(cal.refinement.fit.residuals[arm], axis=1))
    report = json.loads((result / "report.json").read_text())
    # The nominal figure on its own training rows is the registration's fit.
    assert written["nominal"]["rms_m"] == pytest.approx(report["nominal_registration"]["position_error_rms_m"],
                                                        rel=1e-9)
    assert report["nominal_registration"]["rows"] == written["nominal"]["n"] == int(arm.sum())
    # Base rows: their distance to the identified plane, the refinement's base residuals.
    _assert_stats(written["base_plane"], np.linalg.norm(cal.refinement.fit.residuals[~arm], axis=1))


def test_plots_and_json_are_written_once_and_need_force(kr5_result, tmp_path, capsys):
    from PIL import Image

    result, held, _, _ = kr5_result
    out, figures = tmp_path / "v.json", tmp_path / "figures"
    assert main(["validate", str(result), str(held), "--json", str(out), "--plots", str(figures)]) == 0
    with Image.open(figures / "heldout_errors.png") as img:
        assert img.format == "PNG" and img.size[0] >= 600
    assert f"wrote {figures / 'heldout_errors.png'}, {out}" in capsys.readouterr().out
    before = out.read_text()
    for args in (["--json", str(out)], ["--plots", str(figures)]):
        assert main(["validate", str(result), str(held), *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--force" in err[0]
    assert out.read_text() == before
    assert main(["validate", str(result), str(held), "--json", str(out), "--plots", str(figures), "--force"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figures", "v.json"]  # nothing staged is left


def test_plots_without_matplotlib_are_refused_with_the_install_hint(kr5_result, tmp_path, capsys):
    result, held, _, _ = kr5_result
    with mock.patch("importlib.util.find_spec", return_value=None):
        status = main(["validate", str(result), str(held), "--plots", str(tmp_path / "f"), "--json",
                       str(tmp_path / "v.json")])
    assert status == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'pincal[plots]'" in err[0]
    assert list(tmp_path.iterdir()) == []


def test_json_inside_the_plots_folder_is_refused(kr5_result, tmp_path, capsys):
    """The --plots folder is written (and replaced) as a whole: a --json file inside it would be lost."""
    result, held, _, _ = kr5_result
    figures = tmp_path / "figures"
    assert main(["validate", str(result), str(held), "--plots", str(figures), "--json", str(figures / "v.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--plots and --json" in err[0] and "overlap" in err[0]
    assert list(tmp_path.iterdir()) == []
