"""``pincal join --bag`` on bad bags: exit status 2, one line naming the bag, the topic, the stamp and the
cause, nothing written; each case in rosbag2 and ROS 1, written here with rosbags' writers from a good
campaign with one thing changed (``helpers.bags``)."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

from helpers import robot
from helpers.bags import (
    POINT_STAMPED,
    Message,
    bag_path,
    campaign_messages,
    moving_stamp,
    seconds,
    write_bag,
)
from pincal.cli import main
from pincal.measurements.bag import bag_sha256
from pincal.simulation import CampaignPlan, perturb_robot, simulate

KINDS = ("rosbag2", "rosbag1")
OPTIONS = ["--point-topic", "/tracker/point", "--base-topic", "/tracker/base"]


@pytest.fixture(scope="module")
def messages():
    truth, _ = perturb_robot(robot("kr5"), seed=7)
    plan = CampaignPlan(points=4, base_points=3, poses=2, lock=tuple(np.radians([10, -80, 100, 20, 40, -30])))
    return campaign_messages(simulate(truth, plan, seed=7).measurements, rate=20.0)


def _points(msgs, topic="/tracker/point"):
    return [k for k, m in enumerate(msgs) if m.topic == topic]


def _states(msgs):
    return [k for k, m in enumerate(msgs) if m.topic == "/joint_states"]


def _change(msgs, k, **fields):
    out = list(msgs)
    out[k] = dataclasses.replace(out[k], fields={**out[k].fields, **fields})
    return out


def _late_point(msgs):
    last = msgs[_states(msgs)[-1]].stamp
    return [*msgs, Message("/tracker/point", POINT_STAMPED, last + 2 * 10**9, {"point": (-2.0, 2.8, -1.5)})]


def _gap(msgs):
    """The joint states within 0.5 s of the fourth point removed."""
    t = msgs[_points(msgs)[3]].stamp
    return [m for m in msgs if m.topic != "/joint_states" or abs(m.stamp - t) > 5 * 10**8]


def _moving(msgs):
    return sorted([*msgs, Message("/tracker/point", POINT_STAMPED, moving_stamp(msgs), {"point": (-2.0, 2.8, -1.5)})],
                  key=lambda m: m.stamp)


def _retype(msgs, topic, msgtype):
    return [dataclasses.replace(m, msgtype=msgtype) if m.topic == topic else m for m in msgs]


def _degrees(msgs):
    return [_change([m], 0, positions=np.degrees(m.fields["positions"]))[0] if m.topic == "/joint_states" else m
            for m in msgs]


def _zero_stamp(msgs):
    k = _points(msgs)[2]
    out = list(msgs)
    out[k] = dataclasses.replace(msgs[k], stamp=0, time=msgs[k].stamp)
    return out


#: name: (edit of the good messages, options in place of OPTIONS or None, topic named, stamp named
#: (a function of the edited messages) or None, words of the cause)
CASES = {
    "no_joint_topic": (None, ["--joint-topic", "/robot/joint_states", *OPTIONS], "/robot/joint_states", None,
                       "no such topic in the bag; it holds /joint_states (sensor_msgs/msg/JointState)"),
    "no_point_topic": (None, ["--point-topic", "/leica/point"], "/leica/point", None, "no such topic"),
    "no_base_topic": (None, ["--point-topic", "/tracker/point", "--base-topic", "/floor"], "/floor", None,
                      "no such topic"),
    "point_topic_of_poses": (lambda m: _retype(m, "/tracker/point", "geometry_msgs/msg/PoseStamped"), None,
                             "/tracker/point", None,
                             "is geometry_msgs/msg/PoseStamped, not geometry_msgs/PointStamped"),
    "joint_topic_of_points": (None, ["--joint-topic", "/tracker/base", "--point-topic", "/tracker/point"],
                              "/tracker/base", None, "not sensor_msgs/JointState"),
    "no_state_after_the_point": (_late_point, None, "/tracker/point", lambda m: m[-1].stamp,
                                 "no joint state on /joint_states within 0.1 s before or after it (nearest: "),
    "gap_in_the_joint_states": (_gap, None, "/tracker/point", lambda m: m[_points(m)[3]].stamp,
                                "no joint state on /joint_states within 0.1 s"),
    "point_frame_changes": (lambda m: _change(m, _points(m)[5], frame="tracker_2"), None, "/tracker/point",
                            lambda m: m[_points(m)[5]].stamp, "point in frame 'tracker_2'"),
    "points_in_another_frame_than_the_base": (
        lambda m: _retype_frame(m, "/tracker/base"), None, "/tracker/point", lambda m: m[_points(m)[0]].stamp,
        "the earlier points (/tracker/base) in 'floor_scanner': one device frame for the whole bag"),
    "point_taken_in_motion": (_moving, None, "/tracker/point", lambda m: moving_stamp(m),
                              "taken while the robot moved"),
    "state_without_a_chain_joint": (lambda m: _drop_joint(m, _states(m)[40]), None, "/joint_states",
                                    lambda m: m[_states(m)[40]].stamp, "but not joint_a4"),
    "positions_in_degrees": (_degrees, None, "/joint_states", lambda m: m[_points(m)[0]].stamp,
                             "= -155.0 rad is beyond its limits [-2.705, 2.705] rad by more than 0.001 rad: the "
                             "readings look like degrees"),
    "position_not_a_number": (lambda m: _nan_joint(m, _states(m)[12]), None, "/joint_states",
                              lambda m: m[_states(m)[12]].stamp, "position of joint_a3 is nan, not a finite number"),
    "point_not_a_number": (lambda m: _change(m, _points(m)[1], point=(np.nan, 1.0, 1.0)), None, "/tracker/point",
                           lambda m: m[_points(m)[1]].stamp, "is not finite"),
    "unstamped_point": (_zero_stamp, None, "/tracker/point", lambda m: m[_points(m)[2]].time, "header stamp zero"),
}


def _retype_frame(msgs, topic):
    return [_change([m], 0, frame="floor_scanner")[0] if m.topic == topic else m for m in msgs]


def _drop_joint(msgs, k):
    names, positions = list(msgs[k].fields["names"]), list(msgs[k].fields["positions"])
    i = names.index("joint_a4")
    return _change(msgs, k, names=names[:i] + names[i + 1:], positions=positions[:i] + positions[i + 1:])


def _nan_joint(msgs, k):
    positions = list(msgs[k].fields["positions"])
    positions[2] = float("nan")
    return _change(msgs, k, positions=positions)


def _refused(argv, folder, capsys) -> str:
    before = sorted(p.name for p in folder.iterdir())
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert sorted(p.name for p in folder.iterdir()) == before, "nothing written"
    return lines[0]


def test_corpus_is_there():
    assert len(CASES) >= 12


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_bag_exits_2_with_one_line(messages, tmp_path, capsys, kind, case):
    edit, options, topic, stamp, words = CASES[case]
    msgs = edit(messages) if edit is not None else messages
    bag = write_bag(bag_path(tmp_path, kind), kind, msgs)
    line = _refused(["join", "--bag", str(bag), "--robot", "kr5", "--out", str(tmp_path / "m.csv"),
                     *(OPTIONS if options is None else options)], tmp_path, capsys)
    if stamp is not None:
        assert line.startswith(f"pincal join: error: {bag}: {topic} at stamp {seconds(stamp(msgs))}: ")
    else:
        assert line.startswith(f"pincal join: error: {bag}: {topic}: ") and " at stamp " not in line
    assert words in line


@pytest.mark.parametrize("make", ["text file", "missing", "empty folder"])
def test_what_is_not_a_bag(tmp_path, capsys, make):
    path = tmp_path / ("run.bag" if make != "empty folder" else "run")
    if make == "text file":
        path.write_text("sweep,joint_a1\n")
    elif make == "empty folder":
        path.mkdir()
    line = _refused(["join", "--bag", str(path), "--robot", "kr5", "--out", str(tmp_path / "m.csv"),
                     "--point-topic", "/p"], tmp_path, capsys)
    assert line.startswith(f"pincal join: error: {path}: ")
    assert ("no such file or folder" if make == "missing" else "not a ROS bag rosbags can read") in line


def test_without_rosbags_the_bag_join_says_how_to_install_it(messages, tmp_path, capsys, monkeypatch):
    bag = write_bag(bag_path(tmp_path, "rosbag1"), "rosbag1", messages)
    for name in [m for m in sys.modules if m == "rosbags" or m.startswith("rosbags.")]:
        monkeypatch.setitem(sys.modules, name, None)
    monkeypatch.setitem(sys.modules, "rosbags", None)
    line = _refused(["join", "--bag", str(bag), "--robot", "kr5", "--out", str(tmp_path / "m.csv"), *OPTIONS],
                    tmp_path, capsys)
    assert "rosbags" in line and "pip install 'pincal[ros]'" in line


@pytest.mark.parametrize("argv,words", [
    (["--bag", "B", "joints.csv", "points.txt", "--point-topic", "/p"], "give no JOINTS.csv"),
    (["--bag", "B", "--point-topic", "/p", "--length-unit", "mm"], "--length-unit mm: a ROS bag holds SI values"),
    (["--bag", "B", "--point-topic", "/p", "--angle-unit", "deg"], "--angle-unit deg: a ROS bag holds SI values"),
    (["--bag", "B"], "give --point-topic TOPIC (one target) or --target-topic"),
    (["--bag", "B", "--point-topic", "/p", "--target-topic", "/q"], "give --point-topic TOPIC (one target) or"),
    (["--bag", "B", "--point-topic", "/p", "--stamp-tolerance", "0"], "--stamp-tolerance 0: must be positive"),
    (["--bag", "B", "--point-topic", "/p", "--max-speed", "-1"], "--max-speed -1: must be positive"),
    (["joints.csv", "points.txt", "--point-topic", "/p"], "--point-topic: an option of a bag join"),
    (["joints.csv", "points.txt", "--drop-moving"], "--drop-moving: an option of a bag join"),
    (["joints.csv"], "give JOINTS.csv and POINTS.txt, or --bag PATH"),
])
def test_bag_options_that_do_not_go_together(tmp_path, capsys, argv, words):
    argv = [str(tmp_path / a) if a in ("B", "joints.csv", "points.txt") else a for a in argv]
    line = _refused(["join", *argv, "--robot", "kr5", "--out", str(tmp_path / "m.csv")], tmp_path, capsys)
    assert words in line


@pytest.mark.parametrize("kind", KINDS)
def test_target_names_that_are_not_names(messages, tmp_path, capsys, kind):
    msgs = [dataclasses.replace(m, topic="/a/smr") if m.topic == "/tracker/point" else m for m in messages]
    msgs += [dataclasses.replace(m, topic="/b/smr") for m in messages if m.topic == "/tracker/point"]
    bag = write_bag(bag_path(tmp_path, kind), kind, sorted(msgs, key=lambda m: m.stamp))
    base = ["join", "--bag", str(bag), "--robot", "kr5", "--out", str(tmp_path / "m.csv")]
    line = _refused([*base, "--target-topic", "/a/smr", "--target-topic", "/b/smr"], tmp_path, capsys)
    assert "/b/smr" in line and "target name 'smr' is also /a/smr's" in line
    line = _refused([*base, "--target-topic", "/a/smr=smr 1", "--target-topic", "/b/smr"], tmp_path, capsys)
    assert "/a/smr" in line and "'smr 1' is not a name" in line
    line = _refused([*base, "--target-topic", "/a/smr", "--target-topic", "/a/smr=x"], tmp_path, capsys)
    assert "/a/smr" in line and "given twice" in line


@pytest.mark.parametrize("kind", KINDS)
def test_the_bag_is_never_the_output(messages, tmp_path, capsys, kind):
    bag = write_bag(bag_path(tmp_path, kind), kind, messages)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    digest = bag_sha256(bag)
    line = _refused(["join", "--bag", str(bag), "--robot", "kr5", "--out", str(bag), "--force", *OPTIONS],
                    tmp_path, capsys)
    assert str(bag) in line
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before
    assert bag_sha256(bag) == digest
