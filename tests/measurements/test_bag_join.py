"""``pincal join --bag``: a ROS bag joined into the measurement file the CSV join writes of the same values.

The bags are written here with rosbags' own writers (rosbag2 and ROS 1) from a simulated campaign
(``helpers.bags``: the robot resting at each configuration, moving between them); the oracles are
the CSV join of a joint log and a point export holding the same numbers, the campaign's own row
kinds, and hand-computed interpolations. The refusals, file by file, are in tests/cli/test_join_bag.py.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from helpers import robot as load
from helpers.bags import (
    JOINT_STATE,
    POINT_STAMPED,
    START,
    Message,
    bag_path,
    campaign_messages,
    exports,
    moving_stamp,
    seconds,
    write_bag,
)
from pincal.cli import main
from pincal.errors import BagError
from pincal.measurements import read_measurements
from pincal.measurements.bag import bag_sha256, read_bag
from pincal.measurements.bag_join import configuration_labels, join_bag
from pincal.simulation import CampaignPlan, perturb_robot, simulate

KINDS = ("rosbag2", "rosbag1")
LOCK = tuple(np.radians([10, -80, 100, 20, 40, -30]))


@pytest.fixture(scope="module")
def campaign():
    """A simulated KR5 campaign: base points, a sweep per joint, poses (SI, in memory)."""
    truth, _ = perturb_robot(load("kr5"), seed=3)
    return simulate(truth, CampaignPlan(points=6, base_points=4, poses=3, lock=LOCK), seed=3).measurements


@pytest.fixture(scope="module")
def three_targets():
    truth, _ = perturb_robot(load("kr5"), seed=5)
    return simulate(truth, CampaignPlan(points=5, base_points=4, poses=2, targets=3, lock=LOCK), seed=5).measurements


def _data(path) -> list[str]:
    """The lines that are not comments: the version line aside, what the file holds."""
    return [line for line in path.read_text().splitlines() if not line.startswith("#") or "units:" in line]


def _bag_join(bag, out, *options) -> int:
    return main(["join", "--bag", str(bag), "--robot", "kr5", "--out", str(out), *options])


@pytest.mark.parametrize("kind", KINDS)
def test_the_bag_join_is_the_csv_join_of_the_same_values(campaign, tmp_path, kind):
    bag = write_bag(bag_path(tmp_path, kind), kind, campaign_messages(campaign))
    joints, points = exports(tmp_path, campaign)
    assert main(["join", str(joints), str(points), "--robot", "kr5", "--out", str(tmp_path / "csv.csv")]) == 0
    assert _bag_join(bag, tmp_path / "bag.csv", "--point-topic", "/tracker/point", "--base-topic", "/tracker/base") == 0
    assert _data(tmp_path / "bag.csv") == _data(tmp_path / "csv.csv")
    a, b = (read_measurements(tmp_path / f, load("kr5")) for f in ("csv.csv", "bag.csv"))
    for field in ("kind", "q", "points", "target"):
        np.testing.assert_array_equal(getattr(b, field), getattr(a, field))
    np.testing.assert_array_equal(b.kind, campaign.kind)  # the labels found from the motion are the campaign's
    text = (tmp_path / "bag.csv").read_text()
    digest = hashlib.sha256()
    if kind == "rosbag1":
        digest.update(bag.read_bytes())
    else:
        for f in sorted(p for p in bag.rglob("*") if p.is_file()):
            digest.update(f.relative_to(bag).as_posix().encode() + b"\0" + f.read_bytes())
    assert bag_sha256(bag) == digest.hexdigest()
    assert f"# source: joint readings {bag} topic /joint_states (sha256 {digest.hexdigest()})" in text
    assert f"# source: points {bag} topics /tracker/point, /tracker/base (base) (sha256 {digest.hexdigest()})" in text
    assert "# device frame: 'tracker'" in text and "# joined by stamp" in text


@pytest.mark.parametrize("kind", KINDS)
def test_one_topic_per_target(three_targets, tmp_path, kind):
    topics = ("/leica/smr1", "/leica/smr2", "/leica/smr3")
    bag = write_bag(bag_path(tmp_path, kind), kind, campaign_messages(three_targets, point_topics=topics))
    joints, points = exports(tmp_path, three_targets, targets=three_targets.targets)
    assert main(["join", str(joints), str(points), "--robot", "kr5", "--out", str(tmp_path / "csv.csv")]) == 0
    options = [v for t in topics for v in ("--target-topic", t)] + ["--base-topic", "/tracker/base"]
    assert _bag_join(bag, tmp_path / "bag.csv", *options) == 0
    assert _data(tmp_path / "bag.csv") == _data(tmp_path / "csv.csv")
    assert read_measurements(tmp_path / "bag.csv", load("kr5")).targets == ("smr1", "smr2", "smr3")
    # A target named on the command line, not after its topic.
    renamed = [*options[:-4], "--target-topic", "/leica/smr3=nest_c", *options[-2:]]
    assert _bag_join(bag, tmp_path / "renamed.csv", *renamed) == 0
    assert read_measurements(tmp_path / "renamed.csv", load("kr5")).targets == ("smr1", "smr2", "nest_c")


def test_a_point_between_joint_states_takes_their_interpolation(tmp_path):
    """A joint creeping below the speed bound: the point 5 ms after a state 20 ms before the next gets
    a quarter of the way between them, exactly as the arithmetic says."""
    names = load("kr5").joint_names
    q0 = np.radians([10, -80, 100, 20, 40, -30])
    q1 = q0 + np.array([4e-6, 0, -2e-6, 0, 0, 1e-6])  # 2e-4 rad/s = 0.011 deg/s at most
    msgs = [Message("/joint_states", JOINT_STATE, START + k * 20_000_000, {"names": names,
                                                                         "positions": q0 + k * (q1 - q0)})
            for k in range(10)]
    msgs.append(Message("/p", POINT_STAMPED, START + 3 * 20_000_000 + 5_000_000, {"point": (1.0, 2.0, 0.5)}))
    rec = read_bag(write_bag(tmp_path / "b.bag", "rosbag1", msgs), names, "/joint_states", ["/p"])
    joined = join_bag(rec)
    np.testing.assert_allclose(joined.q[0], q0 + 3.25 * (q1 - q0), rtol=0, atol=1e-15)
    assert joined.rows[0].split(",")[0] == "pose"


@pytest.mark.parametrize("kind", KINDS)
def test_a_point_taken_in_motion_is_refused_or_dropped_and_counted(campaign, tmp_path, kind, capsys):
    messages = campaign_messages(campaign)
    good = write_bag(bag_path(tmp_path, kind, "good"), kind, messages)
    stamp = moving_stamp(messages)
    moved = Message("/tracker/point", POINT_STAMPED, stamp, {"point": (-2.0, 2.8, -1.5)})
    bag = write_bag(bag_path(tmp_path, kind, "moving"), kind, sorted([*messages, moved], key=lambda m: m.stamp))
    options = ["--point-topic", "/tracker/point", "--base-topic", "/tracker/base"]
    assert _bag_join(bag, tmp_path / "refused.csv", *options) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bag) in err[0] and "/tracker/point" in err[0] and seconds(stamp) in err[0]
    assert "taken while the robot moved" in err[0] and "--drop-moving" in err[0]
    assert not (tmp_path / "refused.csv").exists()
    assert _bag_join(bag, tmp_path / "dropped.csv", *options, "--drop-moving") == 0
    assert "dropped 1 points taken while the robot moved" in capsys.readouterr().out
    assert _bag_join(good, tmp_path / "good.csv", *options) == 0
    assert _data(tmp_path / "dropped.csv") == _data(tmp_path / "good.csv")
    assert f"# dropped: 1 points taken while the robot moved (--drop-moving): /tracker/point at {seconds(stamp)}" \
        in (tmp_path / "dropped.csv").read_text()


def test_joints_outside_the_chain_are_ignored_and_named(campaign, tmp_path, capsys):
    """A gripper's joint in every state, and gripper-only states on the same topic."""
    messages = campaign_messages(campaign, extra_joints={"finger_left": 0.01, "finger_right": 0.01})
    messages += [Message("/joint_states", JOINT_STATE, START + k * 10**9 + 3, {"names": ["finger_left"],
                                                                            "positions": [0.02]}) for k in range(5)]
    bag = write_bag(bag_path(tmp_path, "rosbag2"), "rosbag2", sorted(messages, key=lambda m: m.stamp))
    assert _bag_join(bag, tmp_path / "m.csv", "--point-topic", "/tracker/point", "--base-topic", "/tracker/base") == 0
    assert "joints not in the chain ignored: finger_left, finger_right" in capsys.readouterr().out
    text = (tmp_path / "m.csv").read_text()
    assert "# joint states: joints not in the chain ignored: finger_left, finger_right" in text
    assert "# joint states: 5 messages naming none of the chain's joints skipped" in text
    joints, points = exports(tmp_path, campaign)
    assert main(["join", str(joints), str(points), "--robot", "kr5", "--out", str(tmp_path / "csv.csv")]) == 0
    assert _data(tmp_path / "m.csv") == _data(tmp_path / "csv.csv")


def test_configuration_labels():
    """Rest positions built by hand: a sweep of joint 1, a junction shared with a sweep of joint 3 (the
    earlier sweep keeps it), two positions differing in one joint (poses: a circle needs three),
    repeated rows (the targets of one position), and noise below the lock tolerance."""
    names = ("a", "b", "c")
    rows = [[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0.2, 0, 0.1], [0.2, 0, 0.2], [0.2, 0, 0.3],  # a x3, c x3
            [1, 1, 1], [1, 1.2, 1],                                                             # two poses
            [2, 2, 2], [2, 2, 2], [2.1, 2, 2 + 1e-5], [2.1, 2, 2], [2.2, 2, 2]]                 # a, 2 rows each
    labels = configuration_labels(np.array(rows, dtype=float), names, lock_tolerance=2e-4)
    assert labels == ("a", "a", "a", "c", "c", "c", "pose", "pose", "a", "a", "a", "a", "a")
    assert configuration_labels(np.array(rows[:2], dtype=float), names) == ("pose", "pose")


def test_errors_name_the_bag_the_topic_and_the_stamp():
    e = BagError("run.bag", "/tracker/point", 1_700_000_000 * 10**9 + 250_000_000, "taken while the robot moved")
    assert str(e) == "run.bag: /tracker/point at stamp 1700000000.250000000 s: taken while the robot moved"
    assert (e.path, e.topic, e.stamp, e.line) == ("run.bag", "/tracker/point", 1700000000250000000, None)
    assert str(BagError("x", None, None, "not a bag")) == "x: not a bag"
    assert math.isclose(e.stamp * 1e-9, 1.70000000025e9)
