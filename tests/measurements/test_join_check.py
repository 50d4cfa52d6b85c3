"""``pincal join`` proves the units and the pairing against the nominal robot before writing.

The exports are written here from a simulated campaign of a KR5 perturbed by its manufacturing
errors (1 mm, 0.1°: the nominal model registers to its points within about 1 mm), then spoiled as a
user would: readings in radians declared degrees, a point missing and one extra, a mirrored
device frame, another robot's points.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import robot
from pincal.cli import main
from pincal.measurements.join_check import NOMINAL_RMS, register
from pincal.simulation import CampaignPlan, perturb_robot, simulate

EXTRA = [1500.0, -300.0, 400.0]  # [mm] a point of something else


@pytest.fixture(scope="module")
def campaign():
    """A KR5 campaign: 6 base points, 6 sweeps of 10, 4 poses (SI, in memory)."""
    truth, _ = perturb_robot(robot("kr5"), seed=3)
    plan = CampaignPlan(points=10, base_points=6, poses=4, lock=tuple(np.radians([10, -80, 100, 20, 40, -30])))
    return simulate(truth, plan, seed=3).measurements


def write(tmp_path, meas, *, radians=False, points=None):
    """(joints.csv, points.txt) of ``meas``: readings in degrees (or radians), points in mm (or ``points``)."""
    convert = float if radians else math.degrees
    labels = [meas.sweep_name(k) for k in meas.kind.tolist()]
    rows = [",".join([s, *("" if math.isnan(v) else repr(convert(v)) for v in q)])
            for s, q in zip(labels, meas.q.tolist())]
    joints = tmp_path / "joints.csv"
    joints.write_text("\n".join([",".join(["sweep", *meas.joint_names]), *rows]) + "\n")
    points = (meas.points * 1000).tolist() if points is None else points
    export = tmp_path / "points.txt"
    export.write_text("\n".join(["Point;X;Y;Z"] + [f"P{i + 1};" + ";".join(repr(v) for v in p) + ";;;"
                                                   for i, p in enumerate(points)]) + "\n")
    return joints, export


def join(joints, export, out, capsys):
    """(exit status, stderr lines) of the join in mm and degrees."""
    status = main(["join", str(joints), str(export), "--out", str(out), "--robot", "kr5",
                   "--length-unit", "mm", "--angle-unit", "deg"])
    return status, capsys.readouterr().err.strip().splitlines()


def test_the_nominal_robot_registers_to_a_right_join_within_its_errors(campaign, tmp_path, capsys):
    joints, export = write(tmp_path, campaign)
    status, err = join(joints, export, tmp_path / "meas.csv", capsys)
    assert status == 0 and err == [] and (tmp_path / "meas.csv").is_file()
    kr5 = robot("kr5")  # the oracle of the registration: the nominal model's own forward kinematics
    rows = ~np.isnan(campaign.q).any(axis=1)
    frames = kr5.chain().joint_frames(campaign.q[rows])[:, -1]
    fit = register(frames, np.zeros(rows.sum(), dtype=int), 1, campaign.points[rows])
    assert fit.rms < NOMINAL_RMS / 5 and not fit.mirrored


def test_readings_in_radians_declared_degrees_are_named(campaign, tmp_path, capsys):
    joints, export = write(tmp_path, campaign, radians=True)
    status, err = join(joints, export, tmp_path / "meas.csv", capsys)
    assert status == 2 and len(err) == 1
    first = 2 + int(np.flatnonzero(campaign.kind != campaign.kind[0])[0])  # the first row with readings
    assert f"{joints}:{first}: " in err[0] and "they are radians: pass --angle-unit rad" in err[0], err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["joints.csv", "points.txt"]


@pytest.mark.parametrize("missing, extra", [(20, 50), (50, 20), (30, None), (None, 40)])
def test_a_point_missing_or_extra_is_named_by_its_row(campaign, tmp_path, capsys, missing, extra):
    points = (campaign.points * 1000).tolist()
    if missing is not None:
        del points[missing]
    if extra is not None:
        points.insert(extra, EXTRA)
    joints, export = write(tmp_path, campaign, points=points)
    status, err = join(joints, export, tmp_path / "meas.csv", capsys)
    assert status == 2 and len(err) == 1, err
    if missing is not None and (extra is None or missing < extra):
        assert f"{joints}:{missing + 2}: row {missing + 1} has no point" in err[0], err[0]
    else:
        assert f"{export}:{extra + 2}: point {extra + 1} ('P{extra + 1}') has no row" in err[0], err[0]
    if missing is not None and extra is not None:
        assert (f"point {extra + 1}" if missing < extra else f"row {missing + 1}") in err[0]
    assert not (tmp_path / "meas.csv").exists()


def test_a_missing_point_among_rows_without_readings_names_them_all(campaign, tmp_path, capsys):
    points = (campaign.points * 1000).tolist()
    del points[3]  # a base point: nothing tells which of the base rows lost it
    points.insert(60, EXTRA)
    joints, export = write(tmp_path, campaign, points=points)
    status, err = join(joints, export, tmp_path / "meas.csv", capsys)
    assert status == 2 and f"{joints}:2: one of rows 1-7" in err[0] and "has no point" in err[0], err


def test_a_mirrored_device_frame_is_named(campaign, tmp_path, capsys):
    points = (campaign.points[:, [0, 2, 1]] * 1000).tolist()  # y and z swapped: a left-handed frame
    joints, export = write(tmp_path, campaign, points=points)
    status, err = join(joints, export, tmp_path / "meas.csv", capsys)
    assert status == 2 and len(err) == 1
    assert f"{export}:2: " in err[0] and "reflection (determinant -1" in err[0] and "mirrored" in err[0], err[0]
    assert not (tmp_path / "meas.csv").exists()


def test_a_large_residual_with_no_known_cause_warns_and_writes(campaign, tmp_path, capsys):
    """Another arm's points (the KR5's joints 30 mm and 2° off): one warning with the RMS, the file written."""
    other, _ = perturb_robot(robot("kr5"), 0.03, np.deg2rad(2.0), seed=5)
    plan = CampaignPlan(points=10, base_points=6, poses=4, lock=tuple(np.radians([10, -80, 100, 20, 40, -30])))
    far = simulate(other, plan, seed=3).measurements
    joints, export = write(tmp_path, campaign, points=(far.points * 1000).tolist())
    status, err = join(joints, export, tmp_path / "meas.csv", capsys)
    assert status == 0 and (tmp_path / "meas.csv").is_file()
    assert len(err) == 1 and err[0].startswith(f"pincal: warning: {export}: the nominal robot registered")
    rms = float(err[0].split("is off by ")[1].split(" mm RMS")[0])
    assert rms > NOMINAL_RMS * 1e3 and "no known cause" in err[0]
