"""Ill-conditioned data give a PincalWarning with the number that makes it so."""

from __future__ import annotations

import warnings

import numpy as np

from helpers import robot
from pincal.errors import PincalWarning
from pincal.identification.conditioning import MIN_ARC_DEG, MIN_POINT_RADIUS, WELL_DETERMINED_POINTS
from pincal.pipeline import calibrate
from pincal.simulation import CampaignPlan, simulate


def _warnings(plan, seed=0):
    nominal = robot("kr5")
    campaign = simulate(nominal, plan, seed=seed)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        calibrate(campaign.measurements, nominal, joint_refinement=False)
    return [str(w.message) for w in caught if issubclass(w.category, PincalWarning)]


def test_good_plan_warns_nothing():
    assert _warnings(CampaignPlan()) == []


def test_short_arc():
    messages = _warnings(CampaignPlan(arc=np.deg2rad(5.0)))
    short = [m for m in messages if "covers" in m]
    assert len(short) == 6
    assert all("5.0 deg" in m and f"< {MIN_ARC_DEG:g} deg" in m for m in short)


def test_few_points():
    messages = _warnings(CampaignPlan(points=5))
    few = [m for m in messages if "points" in m and "has 5 points" in m]
    assert len(few) == 6 and all(f"< {WELL_DETERMINED_POINTS}" in m for m in few)


def test_point_almost_on_last_axis():
    # 2 mm off axis a6 (the tip frame's z is along axis a6 for link_6).
    messages = _warnings(CampaignPlan(fixture=(0.002, 0.0, 0.08)))
    near = [m for m in messages if "radius" in m]
    assert any("'joint_a6'" in m and "2.00 mm" in m for m in near), messages


def test_near_singular_lock():
    """Locks that bring the measured point almost onto axis a4 make that
    sweep's circle tiny: found by a grid over the a5 and a6 locks."""
    nominal = robot("kr5")
    chain = nominal.chain()
    fixture = np.array([0.05, 0.0, 0.08])
    point = nominal.tip_placement().act(fixture)
    a5, a6 = np.meshgrid(np.deg2rad(np.linspace(-130, 130, 521)), np.deg2rad(np.linspace(-180, 180, 361)))
    q = np.zeros((a5.size, 6))
    q[:, 4], q[:, 5] = a5.ravel(), a6.ravel()
    frames = chain.joint_frames(q[:1])[0]
    axis_dir = frames[3, :3, :3] @ chain.axes[3]
    rel = chain.points(q, point) - frames[3, :3, 3]
    radius = np.linalg.norm(np.cross(rel, axis_dir), axis=1)
    best = int(np.argmin(radius))
    assert radius[best] < MIN_POINT_RADIUS
    lock = tuple(q[best])
    messages = _warnings(CampaignPlan(lock=lock, fixture=tuple(fixture)))
    import re

    found = [float(re.search(r"radius ([0-9.]+) mm", m).group(1))
             for m in messages if "'joint_a4'" in m and "radius" in m]
    # The warning reports the measured circle: the true radius give or take the ±0.01 mm noise.
    assert len(found) == 1 and abs(found[0] - radius[best] * 1e3) < 0.05, (radius[best], messages)


def test_encoder_scale_error_is_reported():
    """A joint whose encoder reads 0.3 % short: the sweep model sees the slope."""
    from dataclasses import replace

    nominal = robot("kr5")
    campaign = simulate(nominal, CampaignPlan(noise=1e-5, points=72), seed=0)
    meas = campaign.measurements
    q = meas.q.copy()
    rows = meas.sweep_rows(2)
    q[rows, 2] = q[rows, 2] / 1.003  # the joint turns 1.003 times what it reads
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cal = calibrate(replace(meas, q=q), nominal, joint_refinement=False)
    messages = [str(w.message) for w in caught if issubclass(w.category, PincalWarning)]
    scales = cal.joint_scales()
    assert abs(scales[2, 0] - 1.003) < 5 * scales[2, 1]
    assert all(abs(scales[j, 0] - 1) < 5 * scales[j, 1] for j in (0, 1, 3, 4, 5))
    import re

    assert len(messages) == 1 and "'joint_a3' turns" in messages[0]
    reported = float(re.search(r"turns ([0-9.]+) times", messages[0]).group(1))
    assert abs(reported - 1.003) < 5 * scales[2, 1] + 1e-5
