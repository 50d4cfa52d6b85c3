"""What ``simulate`` writes for the campaign variants (spec v2): a triangle of targets, points-only sweeps,
the base measured by the device or not at all, streams, controller couplings.

How well each variant calibrates is tested in tests/test_campaign_variants.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import _robot, _truth
from pincal.measurements import read_measurements, write_measurements
from pincal.simulation import TARGET_SIDE, CampaignPlan, StreamProfile, simulate, stream_readings


def test_targets_are_a_triangle_each_measured_at_every_configuration():
    robot = _robot("kr5")
    campaign = simulate(_truth("kr5", 0), CampaignPlan(targets=3, noise=0.0), seed=3)
    meas = campaign.measurements
    assert meas.targets == ("smr1", "smr2", "smr3") == campaign.target_names
    assert np.allclose(campaign.points_in_last[0], campaign.point_in_last)
    sides = np.linalg.norm(campaign.points_in_last - np.roll(campaign.points_in_last, 1, axis=0), axis=1)
    assert np.allclose(sides, TARGET_SIDE, atol=1e-12)
    rows = meas.kind >= 0
    assert (np.bincount(meas.target[rows]) == rows.sum() // 3).all()
    # every configuration holds the three targets in turn, and each point is its target's FK
    q = meas.q[rows]
    assert (q[0::3] == q[1::3]).all() and (q[0::3] == q[2::3]).all()
    dev = np.linalg.inv(campaign.device_in_root)
    for t in range(3):
        sel = rows & (meas.target == t)
        fk = _truth("kr5", 0).chain().points(meas.q[sel], campaign.points_in_last[t])
        assert np.allclose(fk @ dev[:3, :3].T + dev[:3, 3], meas.points[sel], atol=1e-12)
    assert meas.version == 2 and robot.n_joints == meas.n_sweeps


def test_points_only_device_base_and_no_sweep_rows(tmp_path):
    robot = _robot("kr5")
    plan = CampaignPlan(points_only=(0, 4), base="device", no_sweep=(2,), poses=5, noise=0.0)
    campaign = simulate(_truth("kr5", 0), plan, seed=3)
    meas = campaign.measurements
    assert np.array_equal(campaign.device_in_root, np.eye(4))
    assert meas.base_frame == "device" and not (meas.kind == -1).any()
    assert sorted(set(meas.kind[meas.kind >= 0])) == [0, 1, 3, 4, 5]
    assert meas.n_sweeps == 5
    for s in range(meas.n_sweeps):
        j = meas.sweep_joint(s)
        assert meas.points_only(s) == (j in (0, 4))
        rows = meas.rows_of_sweep(s)
        others = np.delete(meas.q[rows], j, axis=1)
        assert np.isfinite(others).all()
    write_measurements(meas, tmp_path / "m.csv")
    text = (tmp_path / "m.csv").read_text()
    assert text.startswith("# pincal-measurements v2\n") and "# base: device\n" in text
    back = read_measurements(tmp_path / "m.csv", robot)
    assert np.array_equal(np.isnan(back.q), np.isnan(meas.q))
    assert np.array_equal(back.sweep, meas.sweep) and back.base_frame == "device"
    with pytest.raises(ValueError, match="poses"):
        simulate(_truth("kr5", 0), CampaignPlan(no_sweep=(1,)))


def test_stream_dwells_repeat_overshoots_and_stays_inside_limits():
    profile = StreamProfile()
    angles = stream_readings(-1.0, 2.0, 360, profile)
    assert len(angles) == pytest.approx((2 * profile.settle + 2 * profile.dwell + 3.6) * profile.rate, abs=2)
    assert angles.min() == pytest.approx(-1.0 - np.deg2rad(0.2), abs=1e-12)
    assert angles.max() == pytest.approx(2.0 + np.deg2rad(0.2), abs=1e-12)
    assert (angles == -1.0).sum() >= 200 and (angles == 2.0).sum() >= 200
    robot = _robot("kr5")
    campaign = simulate(_truth("kr5", 0), CampaignPlan(stream=True, points=36), seed=2)
    meas = campaign.measurements
    rows = meas.kind >= 0
    assert (meas.q[rows] >= robot.lower - 1e-12).all() and (meas.q[rows] <= robot.upper + 1e-12).all()
    # where the joint stands still the rows repeat: the same reading and the same measured point
    same = np.flatnonzero((meas.q[1:] == meas.q[:-1]).all(axis=1))
    assert len(same) >= 6 * 2 * 199
    assert np.array_equal(meas.points[same], meas.points[same + 1])


def test_coupling_writes_controller_readings(tmp_path):
    robot = _robot("kr5")
    plan = CampaignPlan(coupling=((2, 1.0, 1),), noise=0.0)
    meas = simulate(_truth("kr5", 0), plan, seed=4).measurements
    write_measurements(meas, tmp_path / "m.csv", units=("mm", "deg"))
    lines = (tmp_path / "m.csv").read_text().splitlines()
    assert "# coupling: joint_a3 += 1.0 * joint_a2" in lines and "# units: length=mm angle=deg" in lines
    header = lines.index(next(v for v in lines if v.startswith("sweep,")))
    cells = np.array([[float(c) for c in v.split(",")[1:7]] for v in lines[header + 1:] if v.startswith("joint_a2,")])
    model = meas.q[meas.kind == 1]
    assert np.allclose(np.deg2rad(cells[:, 2]), model[:, 2] - model[:, 1], atol=1e-12)
    back = read_measurements(tmp_path / "m.csv", robot)
    assert np.allclose(back.q, meas.q, atol=1e-12, equal_nan=True)
