"""A wrong model is named: readings against the URDF's sense or zero, another robot.

Each case is a known perturbation of a simulated campaign (joint readings
negated or shifted, the campaign of another robot); the warning must name
the joint and the size of the perturbation, and a normal calibration none.
"""

from __future__ import annotations

import dataclasses
import re
import warnings

import numpy as np
import pinocchio as pin
import pytest

from helpers import DATA, robot
from pincal.cli import main
from pincal.errors import PincalWarning
from pincal.identification.model_check import ANGLE_CLASS_DEG, MAX_ANGLE_DEG, MAX_LENGTH_FRACTION, check_model
from pincal.measurements import write_measurements
from pincal.pipeline import calibrate
from pincal.simulation import CampaignPlan, perturb_robot, simulate

SMALL = CampaignPlan(points=12, base_points=12)


def _campaign(nominal, plan=SMALL, seed=1, **perturbation):
    truth, _ = perturb_robot(nominal, seed=seed, **perturbation)
    return simulate(truth, plan, seed=seed).measurements


def _model_warnings(meas, nominal):
    """The PincalWarnings of a circle point calibration, and the check_model messages alone."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cal = calibrate(meas, nominal, joint_refinement=False)
    every = [str(w.message) for w in caught if issubclass(w.category, PincalWarning)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PincalWarning)
        return every, check_model(cal)


def _with_readings(meas, joint, change):
    """``meas`` with joint ``joint``'s readings changed (base rows keep their NaN)."""
    q = meas.q.copy()
    q[:, joint] = change(q[:, joint])
    return dataclasses.replace(meas, q=q)


def test_normal_calibration_warns_nothing():
    nominal = robot("kr5")
    every, messages = _model_warnings(_campaign(nominal), nominal)
    assert every == [] and messages == []


def test_thresholds_leave_manufacturing_errors_alone():
    # 2 mm / 0.5° per component: several times a real robot's errors, far below the thresholds.
    nominal = robot("kr5")
    for seed in (1, 2, 3):
        meas = _campaign(nominal, seed=seed, translation=2e-3, rotation=np.deg2rad(0.5))
        assert _model_warnings(meas, nominal)[1] == []
    assert (MAX_LENGTH_FRACTION, MAX_ANGLE_DEG, ANGLE_CLASS_DEG) == (0.05, 20.0, 20.0)


@pytest.mark.parametrize("fraction, warned", [(0.04, False), (0.06, True)])
def test_length_threshold_is_five_percent_of_reach(fraction, warned):
    # The upper arm (joint_a2 -> joint_a3, Hayati a of joint_a2) made longer by a known amount.
    nominal = robot("kr5")
    model = nominal.model.copy()
    jid = nominal.joint_ids[2]
    placement = model.jointPlacements[jid]
    shift = fraction * nominal.reach
    translation = placement.translation + shift * placement.translation / np.linalg.norm(placement.translation)
    model.jointPlacements[jid] = pin.SE3(placement.rotation, translation)
    meas = simulate(nominal.with_model(model), SMALL, seed=1).measurements
    messages = _model_warnings(meas, nominal)[1]
    if not warned:
        assert messages == []
        return
    assert len(messages) == 1
    assert messages[0].startswith("joint 'joint_a2': a = ")
    delta = float(re.search(r"Δ ([+-][0-9.]+) mm", messages[0]).group(1))
    assert delta == pytest.approx(shift * 1e3, abs=2.0)
    assert f"more than 5% of the reach ({MAX_LENGTH_FRACTION * nominal.reach * 1e3:.0f} mm)" in messages[0]
    assert "check the robot model" in messages[0] and "units" in messages[0]


@pytest.mark.parametrize("joint", [1, 2, 3])
def test_readings_reversed_for_one_joint(joint):
    nominal = robot("kr5")
    meas = _with_readings(_campaign(nominal), joint, np.negative)
    every, messages = _model_warnings(meas, nominal)
    name = nominal.joint_names[joint]
    assert len(messages) == 1, messages
    assert every == messages  # the pipeline warns them, and nothing else warns
    assert messages[0].startswith(f"joint {name!r} turns opposite to the URDF's joint axis")
    assert "180°" in messages[0] and "sign convention" in messages[0]
    assert "cannot tell" not in messages[0]  # a middle joint: no other explanation


def test_reversed_wrist_joint_says_what_it_cannot_tell_apart():
    # joint_a5 reversed = joint_a4's zero a half turn off (spherical wrist): both are named.
    nominal = robot("kr5")
    meas = _with_readings(_campaign(nominal), 4, np.negative)
    (message,) = _model_warnings(meas, nominal)[1]
    assert message.startswith("joint 'joint_a5' turns opposite")
    assert "or joint 'joint_a4''s zero is a half turn from the URDF's" in message


@pytest.mark.parametrize("joint, turns", [(2, 0.25), (3, 0.25), (1, -0.25)])
def test_quarter_turn_zero_offset(joint, turns):
    nominal = robot("kr5")
    shift = turns * 2 * np.pi
    meas = _with_readings(_campaign(nominal, plan=dataclasses.replace(SMALL, arc=np.deg2rad(60.0))),
                          joint, lambda q: q + shift)
    readings = meas.q[meas.kind >= 0]
    assert np.all((readings >= nominal.lower) & (readings <= nominal.upper))  # a campaign the robot can run
    (message,) = _model_warnings(meas, nominal)[1]
    name = nominal.joint_names[joint]
    assert message.startswith(f"joint {name!r}: θ = ")
    # The readings are a quarter turn ahead: the identified zero offset θ is a quarter turn behind.
    delta = float(re.search(r"Δ ([+-][0-9.]+)°", message).group(1))
    assert delta == pytest.approx(-np.rad2deg(shift), abs=0.5)
    assert "off by about 90° (a quarter turn" in message and "zero" in message


def test_ur5_campaign_against_the_ur3_model():
    ur3, ur5 = robot("ur3"), robot("ur5")
    meas = _campaign(ur5, seed=2)
    messages = _model_warnings(meas, ur3)[1]
    lengths = {m.split(":")[0]: float(re.search(r"Δ ([+-][0-9.]+) mm", m).group(1)) for m in messages}
    assert set(lengths) == {"joint 'shoulder_pan_joint'", "joint 'shoulder_lift_joint'", "joint 'elbow_joint'"}
    # The upper arm and forearm lengths of the two robots (URDFs): 425 vs 243.65 mm, 392.25 vs 213.25 mm.
    assert abs(lengths["joint 'shoulder_lift_joint'"]) == pytest.approx(425.0 - 243.65, abs=2.0)
    assert abs(lengths["joint 'elbow_joint'"]) == pytest.approx(392.25 - 213.25, abs=2.0)
    assert all("is it the right robot and variant?" in m for m in messages)


def test_cli_prints_the_reversed_joint(tmp_path, capsys):
    nominal = robot("kr5")
    path = tmp_path / "reversed.csv"
    write_measurements(_with_readings(_campaign(nominal), 3, np.negative), path)
    assert main(["identify", str(path), "--robot", "kr5", "--out", str(tmp_path / "out"), "--no-refine"]) == 0
    err = capsys.readouterr().err
    assert "pincal: warning: joint 'joint_a4' turns opposite to the URDF's joint axis" in err
    assert "180°" in err


def test_kr5_like_corpus_against_the_kr5_arc_model():
    # tests/data/make_bad_corpus.py simulates a KR5 sixx R650-like arm from its own classic DH
    # table: joint 1 about the base's +z (the KR5 arc URDF turns it about -z), upper arm 270 mm
    # (URDF: 600 mm). Calibrated against the KR5 arc URDF, both must be named.

    from pincal.measurements import read_measurements

    nominal = robot("kr5")
    meas = read_measurements(DATA / "good" / "kr5_sweeps.csv", nominal)
    messages = _model_warnings(meas, nominal)[1]
    assert messages[0].startswith("joint 'joint_a1' turns opposite to the URDF's joint axis")
    (upper_arm,) = [m for m in messages if m.startswith("joint 'joint_a2': a = ")]
    delta = float(re.search(r"Δ ([+-][0-9.]+) mm", upper_arm).group(1))
    assert delta == pytest.approx((0.270 - 0.600) * 1e3, abs=1.0)
