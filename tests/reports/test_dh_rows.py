"""The DH rows people read (``dh.csv``, the printed table): a robot from its DH table in the table's
own signs and zeros (the table file is the oracle), and what the measurements do not fix marked."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from helpers import DATA, robot
from pincal.cli import main
from pincal.pipeline import calibrate
from pincal.reports.dh_rows import calibration_rows
from pincal.robot.dh_table import load_robot_from_dh, read_dh_table
from pincal.simulation import CampaignPlan, perturb_robot, simulate

TABLES = [("kr5_classic_mm_deg.csv", "classic"), ("irb140_classic_mm_deg.csv", "classic"),
          ("kr5_modified.csv", "modified"), ("ur5_modified.csv", "modified")]


def classic_rows(path, convention):
    """{parameter: (n,)} the table's rows as classic rows (a modified row i+1 holds classic α_i, a_i)."""
    t = read_dh_table(path, convention)
    if convention == "classic":
        return {"b": t.d, "theta": t.theta, "a": t.a, "alpha": t.alpha}
    return {"b": t.d, "theta": t.theta, "a": np.append(t.a[1:], 0.0), "alpha": np.append(t.alpha[1:], 0.0)}


@pytest.mark.parametrize("table, convention", TABLES)
def test_a_table_robots_rows_are_in_the_tables_signs_and_zeros(tmp_path, table, convention):
    nominal = load_robot_from_dh(DATA / "dh" / table, convention, out_urdf=tmp_path / "nominal.urdf")
    real, _ = perturb_robot(nominal, 1e-3, np.deg2rad(0.1), seed=3)
    cal = calibrate(simulate(real, CampaignPlan(noise=1e-5), seed=4).measurements, nominal)
    rows, expected = calibration_rows(cal), classic_rows(DATA / "dh" / table, convention)
    assert rows.signs == f"the signs and zeros of the DH table {table}"
    for p, values in expected.items():  # every row but the measured point's
        np.testing.assert_allclose(rows.nominal[p][:-1], values[:-1], rtol=0, atol=1e-9, err_msg=p)
        change = rows.identified[p][:-1] - values[:-1]
        assert np.abs(change).max() < (3e-3 if p in ("b", "a") else np.deg2rad(0.5)), (p, change)


def _dh_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return [dict(zip(rows[0], r)) for r in rows[1:]]


def test_identify_dh_prints_and_writes_the_users_signs(tmp_path, capsys):
    """The IRB 140's table (α₁ = −90°, θ₃ = 180°): printed and written as the table says them."""
    table = DATA / "dh" / "irb140_classic_mm_deg.csv"
    meas, out = tmp_path / "meas.csv", tmp_path / "out"
    assert main(["simulate", "--dh", str(table), "--out", str(meas), "--seed", "2"]) == 0
    capsys.readouterr()
    assert main(["identify", str(meas), "--dh", str(table), "--out", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    alpha_1 = printed[printed.index(next(line for line in printed if line.startswith("axis_1"))) + 3]
    assert alpha_1.split()[:3] == ["α", "°", "-90.0000"], alpha_1
    assert "rows in the signs and zeros of the DH table irb140_classic_mm_deg.csv" in printed
    rows = _dh_csv(out / "dh.csv")
    assert "irb140_classic_mm_deg.csv" in rows[0]["note"]
    by_name = {r["row"]: r for r in rows}
    assert float(by_name["axis_1"]["alpha_nominal"]) == pytest.approx(-np.pi / 2, abs=1e-12)
    assert float(by_name["axis_1"]["alpha"]) == pytest.approx(-np.pi / 2, abs=np.deg2rad(0.5))
    assert float(by_name["axis_3"]["theta_nominal"]) == pytest.approx(np.pi, abs=1e-12)
    assert float(by_name["axis_3"]["theta"]) == pytest.approx(np.pi, abs=np.deg2rad(0.5))
    assert by_name["axis_1"]["theta_nominal"] == "0"  # integer-clean, not -0.0 or 6e-17


def test_what_the_measurements_do_not_fix_is_marked_not_shown_as_zero_change(tmp_path, capsys):
    """The KR5: the last row places the measured point (no nominal, its θ a convention) and joint 1's θ is
    the base heading; neither reads as "identified = nominal, Δ 0"."""
    kr5 = robot("kr5")
    real, _ = perturb_robot(kr5, seed=8)
    meas = tmp_path / "meas.csv"
    from pincal.measurements import write_measurements

    write_measurements(simulate(real, CampaignPlan(noise=1e-5), seed=9).measurements, meas)
    assert main(["identify", str(meas), "--robot", "kr5", "--out", str(tmp_path / "out")]) == 0
    printed = capsys.readouterr().out.splitlines()
    start = printed.index(next(line for line in printed if line.startswith("joint_a6")))
    last = [line.split() for line in printed[start:start + 4]]
    marked = [["—", "—"], ["—", "convention"], ["—", "—"], ["—", "convention"]]  # nominal and Δ of b, θ, a, α
    assert [[cells[-4], cells[-2]] for cells in last] == marked
    theta_1 = printed[printed.index(next(line for line in printed if line.startswith("joint_a1"))) + 1].split()
    assert theta_1[-2] == "convention"
    assert any(line.startswith("joint_a6: places the measured point") for line in printed)
    rows = {r["row"]: r for r in _dh_csv(tmp_path / "out" / "dh.csv")}
    point = rows["joint_a6"]
    assert point["kind"] == "point" and point["encoder_offset"] == "0" and "measured point" in point["note"]
    assert all(point[f"{p}_nominal"] == "" for p in ("b", "theta", "a", "alpha", "beta"))
    assert all(point[p] != "" for p in ("b", "theta", "a"))
    assert "heading" in rows["joint_a1"]["note"] and rows["joint_a2"]["note"] == ""
