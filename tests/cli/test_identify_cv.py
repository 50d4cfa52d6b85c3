"""``pincal identify --cv K``: the cross-validation printed and in report.json, each fold calibrated
as the main run; K that cannot make folds refused in one line, nothing written."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

from helpers import robot
from helpers.validation import joint_error_campaign
from pincal.cli import main
from pincal.measurements import read_measurements, write_measurements
from pincal.pipeline import calibrate
from pincal.simulation import CampaignPlan
from pincal.validation import cross_validate


def test_cv_is_printed_and_written_as_the_folds_of_the_same_calibration(kr5_files, tmp_path, capsys):
    meas_path, _ = kr5_files
    out = tmp_path / "out"
    assert main(["identify", str(meas_path), "--robot", "kr5", "--out", str(out), "--cv", "4", "--noise", "0.01"]) == 0
    printed = capsys.readouterr().out
    cv = json.loads((out / "report.json").read_text())["cross_validation"]
    assert cv["k"] == 4 and len(cv["folds"]) == 4 and not cv["unmodelled_errors"] and cv["note"] is None
    assert abs(cv["ratio"] - 1) < 0.1
    # The same numbers as the folds of the calibration identify ran, with its options.
    nominal = robot("kr5")
    meas = read_measurements(meas_path, nominal)
    run = functools.partial(calibrate, robot=nominal, noise=1e-5)
    expected = cross_validate(meas, run, 4, main=run(meas))
    assert cv["rms_m"] == pytest.approx(expected.rms, rel=1e-12)
    assert cv["predicted_rms_m"] == pytest.approx(expected.predicted_rms, rel=1e-12)
    assert [f["noise_sigma_m"] for f in cv["folds"]] == pytest.approx([1e-5 / np.sqrt(3)] * 4)  # stated ±0.01 mm
    assert cv["main_predicted_rms_m"] == pytest.approx(expected.main_predicted_rms, rel=1e-12)
    assert "cross-validation: 4 folds by configuration" in printed
    assert f"{'all':<6}{cv['rows']:>8}" in printed and f"{cv['rms_m'] * 1e3:.4f}" in printed
    assert "main run's predicted error at these configurations" in printed


def test_an_unmodelled_joint_error_is_said(tmp_path, capsys):
    _, meas = joint_error_campaign("kr5", CampaignPlan(noise=1e-5, lock=(0.4, -0.8, 0.9, 0.7, -0.6, 1.2)),
                                   amplitude=np.deg2rad(0.03))
    path = tmp_path / "meas.csv"
    write_measurements(meas, path)
    assert main(["identify", str(path), "--robot", "kr5", "--out", str(tmp_path / "out"), "--cv", "5"]) == 0
    printed = capsys.readouterr().out
    cv = json.loads((tmp_path / "out" / "report.json").read_text())["cross_validation"]
    assert cv["unmodelled_errors"] and cv["ratio"] > 1.3
    assert "NOTE: the cross-validated error is" in printed and "the data hold errors the model does not" in printed


def test_without_the_refinement_there_is_no_prediction_to_compare(kr5_files, tmp_path, capsys):
    meas_path, _ = kr5_files
    out = tmp_path / "out"
    assert main(["identify", str(meas_path), "--robot", "kr5", "--out", str(out), "--cv", "3", "--no-refine"]) == 0
    cv = json.loads((out / "report.json").read_text())["cross_validation"]
    assert cv["predicted_rms_m"] is None and cv["ratio"] is None and cv["rms_m"] > 0
    assert not cv["unmodelled_errors"]


@pytest.mark.parametrize("k, says", [("1", "2 or more"), ("1000", "at most that many folds")])
def test_k_that_cannot_make_folds_is_refused_in_one_line(kr5_files, tmp_path, capsys, k, says):
    meas_path, _ = kr5_files
    out = tmp_path / "out"
    assert main(["identify", str(meas_path), "--robot", "kr5", "--out", str(out), "--cv", k]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0] and "Traceback" not in err[0]
    assert list(tmp_path.iterdir()) == []
