"""``pincal join --bag`` proves the join against the nominal robot before writing, as the file join does.

The bags are written from simulated campaigns of a KR5 perturbed by its manufacturing errors (1 mm,
0.1°), then spoiled as a cell would: a driver publishing degrees, a mirrored device frame, another
arm's points. The oracle of the RMS is ``register_chain`` (alternation, then Gauss–Newton: another
algorithm than the join's) on the simulated campaign's own readings and points, not the file's.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from helpers import robot
from helpers.bags import bag_path, campaign_messages, write_bag
from pincal.cli import main
from pincal.errors import PincalWarning
from pincal.identification.registration import register_chain
from pincal.measurements import BASE
from pincal.measurements.bag_join import join_bag_file
from pincal.measurements.join_check import NOMINAL_RMS
from pincal.simulation import CampaignPlan, perturb_robot, simulate

KINDS = ("rosbag2", "rosbag1")
LOCK = tuple(np.radians([10, -80, 100, 20, 40, -30]))
ONE = ("--point-topic", "/tracker/point", "--base-topic", "/tracker/base")
SMR = ("/leica/smr1", "/leica/smr2", "/leica/smr3")


def _campaign(seed: int, targets: int = 1, **plan):
    truth, _ = perturb_robot(robot("kr5"), seed=seed)
    plan = {"points": 6, "base_points": 4, "poses": 3, "lock": LOCK, "targets": targets, **plan}
    return simulate(truth, CampaignPlan(**plan), seed=seed).measurements


@pytest.fixture(scope="module")
def campaign():
    return _campaign(3)


@pytest.fixture(scope="module")
def three_targets():
    return _campaign(5, targets=3)


def _topics(meas) -> tuple[tuple[str, ...], list[str]]:
    """(the point topics of ``meas``'s bag, the options naming them)."""
    if len(meas.targets) <= 1:
        return ("/tracker/point",), list(ONE)
    return SMR, [v for t in SMR for v in ("--target-topic", t)] + ["--base-topic", "/tracker/base"]


def _bag(folder, kind, meas, name="campaign", **edits):
    """A bag of ``meas`` with its fields ``edits`` replaced."""
    topics, _ = _topics(meas)
    return write_bag(bag_path(folder, kind, name), kind, campaign_messages(dataclasses.replace(meas, **edits),
                                                                            point_topics=topics))


def _join(bag, folder, options) -> int:
    return main(["join", "--bag", str(bag), "--robot", "kr5", "--out", str(folder / "m.csv"), *options])


def _refused(bag, folder, options, capsys) -> str:
    before = sorted(p.relative_to(folder) for p in folder.rglob("*"))
    assert _join(bag, folder, options) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert sorted(p.relative_to(folder) for p in folder.rglob("*")) == before, "nothing written"
    return lines[0]


def _oracle(meas) -> float:
    """RMS [m] of the distances of the nominal KR5 registered to ``meas``'s robot points by ``register_chain``."""
    rows = meas.kind != BASE
    reg = register_chain(robot("kr5").chain(), meas.q[rows], meas.target[rows], meas.points[rows],
                         max(len(meas.targets), 1))
    return float(np.sqrt(np.mean(np.sum(reg.residuals**2, axis=1))))


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", ["campaign", "three_targets"])
def test_a_good_bag_registers_within_its_errors_and_says_so(request, tmp_path, capsys, kind, name):
    meas = request.getfixturevalue(name)
    bag = _bag(tmp_path, kind, meas)
    topics, options = _topics(meas)
    oracle = _oracle(meas)
    assert 1e-4 < oracle < NOMINAL_RMS / 5  # the perturbation's size: about a millimetre
    joined = join_bag_file(bag, tmp_path / "api.csv", robot("kr5"), joint_topic="/joint_states", point_topics=topics,
                           base_topic="/tracker/base")
    assert abs(joined.nominal_rms - oracle) < 1e-9
    assert _join(bag, tmp_path, options) == 0
    out, err = capsys.readouterr()
    assert err == "" and f"; the nominal robot registers to the points within {oracle * 1e3:.3g} mm RMS)" in out


@pytest.mark.parametrize("kind", KINDS)
def test_joint_states_in_degrees_are_refused_naming_the_joint_topic(tmp_path, capsys, kind):
    """Angles under 1.5°: in degrees their readings are within the KR5's limits in radians, so only
    the registration tells (larger angles are refused by the limits, tests/cli/test_join_bag.py)."""
    small = _campaign(3, poses=0, arc=np.radians(1.0), lock=tuple(np.radians([0.5, -0.5, 1.0, 0.5, 0.5, 0.5])))
    radians = _bag(tmp_path, kind, small, "radians")
    assert main(["join", "--bag", str(radians), "--robot", "kr5", "--out", str(tmp_path / "rad.csv"), *ONE]) == 0
    assert "the nominal robot registers to the points within " in capsys.readouterr().out  # in radians: proved
    bag = _bag(tmp_path, kind, small, "degrees", q=np.degrees(small.q))
    line = _refused(bag, tmp_path, ONE, capsys)
    assert line.startswith(f"pincal join: error: {bag}: /joint_states: the nominal robot registered to the "
                           "joined points is off by "), line
    rms = float(line.split("is off by ")[1].split(" mm RMS")[0])
    as_degrees = float(line.split("read as degrees the joint readings register to ")[1].split(" mm")[0])
    assert rms > NOMINAL_RMS * 1e3 and as_degrees < NOMINAL_RMS * 1e3 and as_degrees * 10 <= rms
    assert line.endswith("the joint states are in degrees, and ROS publishes radians: fix the driver's joint states")


@pytest.mark.parametrize("kind", KINDS)
def test_a_mirrored_device_frame_is_refused_naming_the_point_topic_and_frame(campaign, tmp_path, capsys, kind):
    bag = _bag(tmp_path, kind, campaign, points=campaign.points * [1.0, -1.0, 1.0])  # y negated: left-handed
    line = _refused(bag, tmp_path, ONE, capsys)
    assert line.startswith(f"pincal join: error: {bag}: /tracker/point: the nominal robot registered"), line
    assert "the best rigid fit is a reflection (determinant -1" in line
    assert line.endswith("the device frame is mirrored (left-handed: two axes swapped or one flipped): publish "
                         "the points of 'tracker' (header.frame_id) in a right-handed frame (x × y = z)")


def test_another_arms_points_warn_with_the_rms_and_are_written(campaign, tmp_path, capsys):
    """The KR5's joint states with the points of an arm 30 mm and 2° a joint off: no known cause."""
    other, _ = perturb_robot(robot("kr5"), 0.03, np.deg2rad(2.0), seed=5)
    far = simulate(other, CampaignPlan(points=6, base_points=4, poses=3, lock=LOCK), seed=3).measurements
    np.testing.assert_array_equal(far.q, campaign.q)
    bag = _bag(tmp_path, "rosbag2", campaign, points=far.points)
    assert _join(bag, tmp_path, ONE) == 0 and (tmp_path / "m.csv").is_file()
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"pincal: warning: {bag}: /tracker/point: the nominal robot "
                                                   "registered to the joined points is off by "), err
    rms = float(lines[0].split("is off by ")[1].split(" mm RMS")[0])
    assert rms > NOMINAL_RMS * 1e3 and "no known cause fits" in lines[0] and "/joint_states" in lines[0]
    assert f"within {rms:.3g} mm RMS)" in out
    with pytest.warns(PincalWarning, match="no known cause fits"):
        joined = join_bag_file(bag, tmp_path / "api.csv", robot("kr5"), joint_topic="/joint_states",
                               point_topics=["/tracker/point"], base_topic="/tracker/base")
    assert abs(joined.nominal_rms - _oracle(dataclasses.replace(campaign, points=far.points))) < 1e-9
