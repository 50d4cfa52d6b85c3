"""``pincal identify`` on campaigns of poses alone: simulated ones calibrated end to end, and the
corpus the reader accepts but the calibration refuses (``tests/data/bad_campaigns``, made by
``tests/data/make_bad_campaigns.py``): exit 2, one line naming the file and the cause, nothing written."""

from __future__ import annotations

import json

import numpy as np
import pytest

from helpers import DATA, robot, urdf_measured_points
from pincal.cli import main

CORPUS = DATA / "bad_campaigns"
CASES = json.loads((CORPUS / "cases.json").read_text())


def test_every_bad_campaign_has_a_case():
    assert {p.name for p in CORPUS.glob("poses_*.csv")} == set(CASES) and len(CASES) >= 4


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_campaign_exits_2_with_one_line(name, tmp_path, capsys):
    options, word = CASES[name]
    options = [str(CORPUS / v) if v.endswith(".csv") else v for v in options]
    path = CORPUS / name
    out = tmp_path / "out"
    before = path.read_bytes()
    status = main(["identify", str(path), "--robot", "kr5", "--out", str(out), *options])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2
    errors = [line for line in err if not line.startswith("pincal: warning:")]
    assert len(errors) == 1 and str(path) in errors[0] and word in errors[0], err
    assert not out.exists() and list(tmp_path.iterdir()) == []
    assert path.read_bytes() == before


def test_collinear_targets_calibrate_without_the_fixture(tmp_path, capsys):
    """Only the tip frame needs targets off a line: without --fixture the same file calibrates, each target
    on the nominal KR5 that made the file (Pinocchio on the written URDF: the device points, 10 µm noise)."""
    out = tmp_path / "out"
    assert main(["identify", str(CORPUS / "poses_collinear_targets.csv"), "--robot", "kr5", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert set(report["targets_in_last_link_m"]) == {"smr1", "smr2", "smr3"}
    assert "a campaign of poses alone (60 configurations" in capsys.readouterr().out


def test_a_simulated_campaign_of_poses_end_to_end(tmp_path, capsys):
    """simulate --no-sweep all --poses N writes it; identify calibrates it; the calibrated URDF with the
    device pose of report.json gives the truth's points (Pinocchio on both written URDFs)."""
    meas, truth, out = tmp_path / "poses.csv", tmp_path / "truth", tmp_path / "out"
    assert main(["simulate", "--robot", "ur5", "--no-sweep", "all", "--poses", "60", "--targets", "3",
                 "--base", "none", "--noise", "0", "--out", str(meas), "--truth", str(truth)]) == 0
    text = meas.read_text()
    assert "\nbase," not in text and "joint_a1" not in text and text.count("\npose,") == 180
    assert main(["identify", str(meas), "--robot", "ur5", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "a campaign of poses alone (60 configurations, no sweep)" in printed
    assert "start: the nominal model registered" in printed
    report = json.loads((out / "report.json").read_text())
    assert report["sweeps"] == [] and report["parked_joints"] == []
    assert report["weighting"]["per_point_sigma"] is False
    perturbation = json.loads((truth / "perturbation.json").read_text())
    device_in_root = np.array(perturbation["device_pose_in_root"])
    base_in_device = np.array(report["device_pose_of_base"])
    names = robot("ur5").joint_names
    q = np.random.default_rng(3).uniform(-3, 3, (30, 6))
    for target in ("smr1", "smr2", "smr3"):
        ours = urdf_measured_points(out / "calibrated.urdf", names, q, f"measured_point_{target}")
        real = urdf_measured_points(truth / "truth.urdf", names, q, f"measured_point_{target}")
        ours_device = ours @ base_in_device[:3, :3].T + base_in_device[:3, 3]
        real_device = (real - device_in_root[:3, 3]) @ device_in_root[:3, :3]
        assert np.abs(ours_device - real_device).max() < 1e-9


def test_a_parked_joint_is_said_in_every_output(tmp_path, capsys):
    meas, out = tmp_path / "parked.csv", tmp_path / "out"
    assert main(["simulate", "--robot", "kr5", "--no-sweep", "all", "--poses", "50", "--park", "joint_a3",
                 "--lock", "0,0,20,0,0,0", "--base", "none", "--out", str(meas)]) == 0
    q = np.array([[float(v) for v in line.split(",")[1:7]] for line in meas.read_text().splitlines()
                  if line.startswith("pose,")])
    assert np.ptp(q[:, 2]) == 0 and q[0, 2] == pytest.approx(np.radians(20))
    assert main(["identify", str(meas), "--robot", "kr5", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "parked joint joint_a3: held at reading 0.349066 rad for the whole campaign" in printed
    rows = {line.split(",")[0]: line.split(",")[1] for line in (out / "dh.csv").read_text().splitlines()[1:]}
    assert rows["joint_a3"] == "dh held" and rows["joint_a2"] in ("dh", "hayati")
    report = json.loads((out / "report.json").read_text())
    assert [p["joint"] for p in report["parked_joints"]] == ["joint_a3"]
    held = [f for f in report["refinement"]["fixed_parameters"] if f["name"].startswith("joint_a3: axis")]
    assert len(held) == 4 and all(f["kind"] == "convention" and "held at reading" in f["reason"] for f in held)


@pytest.mark.parametrize("units", ["m,rad", "mm,deg"])
def test_simulated_sigmas_are_written_read_and_weigh_the_points(tmp_path, units):
    """--sigma: each point's noise drawn with its own σ, the σ's written as the sigma column, read
    back by identify and used as weights: the variance factor χ²/dof of the stated σ's is then 1."""
    import json

    meas, out = tmp_path / "sigma.csv", tmp_path / "result"
    assert main(["simulate", "--robot", "kr5", "--no-sweep", "all", "--poses", "200", "--sigma", "0.005,0.05",
                 "--noise-kind", "gaussian", "--units", units, "--out", str(meas)]) == 0
    header = next(line for line in meas.read_text().splitlines() if not line.startswith("#"))
    assert header.endswith(",sigma")
    assert main(["identify", str(meas), "--robot", "kr5", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["weighting"]["per_point_sigma"] is True
    # 600 coordinates less 27 parameters: χ²/dof of true σ's is 1 within a few 0.06 (its std √(2/573)).
    assert abs(report["refinement"]["variance_factor"] - 1.0) < 0.25


@pytest.mark.parametrize("option", [["--sigma", "0.02,0.01"], ["--sigma", "0.01"], ["--park", "joint_a9"]])
def test_bad_simulate_options_exit_2(tmp_path, capsys, option):
    assert main(["simulate", "--robot", "kr5", "--no-sweep", "all", "--poses", "20", *option,
                 "--out", str(tmp_path / "m.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and option[0] in err[0]
    assert not (tmp_path / "m.csv").exists()


def test_noise_option_is_refused_for_a_file_with_sigma(tmp_path):
    """--noise would override the σ a file states per point: refused, naming the file (the reader of the
    column lives elsewhere: the value is made in memory here)."""
    import dataclasses
    from types import SimpleNamespace

    from pincal.cli.identify import _check_noise
    from pincal.errors import PincalError
    from pincal.simulation import CampaignPlan, simulate

    meas = simulate(robot("kr5"), CampaignPlan(no_sweep=tuple(range(6)), poses=20, sigma=(1e-5, 2e-5)), seed=1)
    args = SimpleNamespace(noise=0.01, measurements=tmp_path / "sigma.csv")
    with pytest.raises(PincalError, match=r"--noise: .*sigma\.csv states a sigma per point"):
        _check_noise(args, meas.measurements)
    _check_noise(SimpleNamespace(noise=None, measurements=args.measurements), meas.measurements)
    _check_noise(args, dataclasses.replace(meas.measurements, sigma=None))
