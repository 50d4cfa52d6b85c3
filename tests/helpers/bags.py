"""ROS bags written for the tests of ``pincal join --bag`` (tests/measurements/test_bag_join.py,
tests/cli/test_join_bag.py), with rosbags' own writers and type stores.

A campaign becomes a timeline a real cell would record: the robot rests at each configuration
for ``DWELL`` seconds (its joint states published at ``RATE`` Hz, the same readings throughout),
moves to the next in ``MOVE`` seconds (readings interpolated), and the device publishes each
target's point in the middle of the rest, off the joint states' grid; the base points come first,
the robot resting at its first configuration. A message is (topic, message type, stamp [ns],
fields); ``write_bag`` writes any list of them, so a test can add, drop or change one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pincal.measurements import BASE

#: Joint states per second.
RATE = 50.0
#: Rest at each configuration [s].
DWELL = 0.6
#: Move between configurations [s].
MOVE = 0.8
#: The first stamp [ns]: a plausible wall clock.
START = 1_700_000_000 * 10**9
#: The device frame the points are in.
FRAME = "tracker"

JOINT_STATE = "sensor_msgs/msg/JointState"
POINT_STAMPED = "geometry_msgs/msg/PointStamped"


@dataclass(frozen=True)
class Message:
    """One message to write: topic, type, header stamp [ns] and the fields that matter.

    ``fields`` for a JointState: ``names``, ``positions``; for a PointStamped: ``point`` (3,),
    ``frame``; for any other type, its own fields. ``time``: the bag's record time [ns]
    (default: the stamp).
    """

    topic: str
    msgtype: str
    stamp: int
    fields: dict
    time: int | None = None


def seconds(ns: int) -> str:
    """A stamp [ns] as pincal prints it (``1700000000.250000000 s``)."""
    return f"{ns // 10**9}.{ns % 10**9:09d} s"


def campaign_messages(meas, joint_topic: str = "/joint_states", point_topics: tuple[str, ...] = ("/tracker/point",),
                      base_topic: str | None = "/tracker/base", extra_joints: dict | None = None,
                      rate: float = RATE) -> list[Message]:
    """The messages of a cell that measures ``meas`` (a Measurements, SI) as the module docstring says.

    ``point_topics``: one topic per target of ``meas`` (its target index picks the topic).
    ``extra_joints``: {name: position} of joints not in the chain, published in every state.
    """
    extra = extra_joints or {}
    names = [*meas.joint_names, *extra]
    robot = np.flatnonzero(meas.kind != BASE)
    base = np.flatnonzero(meas.kind == BASE)
    configs = [[int(robot[0])]]
    for r in robot[1:].tolist():
        if np.array_equal(meas.q[r], meas.q[configs[-1][0]]):
            configs[-1].append(r)
        else:
            configs.append([r])
    out, t = [], START
    step = int(round(1e9 / rate))

    def state(stamp: int, q) -> Message:
        return Message(joint_topic, JOINT_STATE, stamp, {"names": names, "positions": [*q, *extra.values()]})

    def point(topic: str, stamp: int, xyz) -> Message:
        return Message(topic, POINT_STAMPED, stamp, {"point": xyz, "frame": FRAME})

    first = meas.q[configs[0][0]]
    rest = int(DWELL * 1e9) + int(0.2 * 1e9) * len(base)
    for k in range(0, rest, step):
        out.append(state(t + k, first))
    for i, r in enumerate(base.tolist()):
        out.append(point(base_topic, t + int(0.2 * 1e9) * i + 7_000_000, meas.points[r]))
    t += rest
    previous = first
    for rows in configs:
        q = meas.q[rows[0]]
        moves = int(MOVE * 1e9) // step
        for k in range(1, moves):  # the move: states between the two rests
            out.append(state(t + k * step, previous + (q - previous) * k / moves))
        t += moves * step
        for k in range(0, int(DWELL * 1e9), step):
            out.append(state(t + k, q))
        for i, r in enumerate(rows):
            topic = point_topics[int(meas.target[r]) if len(point_topics) > 1 else 0]
            out.append(point(topic, t + int(DWELL * 1e9) // 3 + 40_000_000 * i + 7_000_000, meas.points[r]))
        t += int(DWELL * 1e9)
        previous = q
    return sorted(out, key=lambda m: (m.stamp if m.time is None else m.time))


def moving_stamp(messages: list[Message], joint_topic: str = "/joint_states") -> int:
    """A stamp in the middle of the first move between two configurations of ``messages``: where the
    readings of consecutive joint states differ."""
    states = [m for m in messages if m.topic == joint_topic]
    for a, b, c in zip(states, states[1:], states[2:]):
        if not np.allclose(a.fields["positions"], b.fields["positions"]) and \
                not np.allclose(b.fields["positions"], c.fields["positions"]):
            return b.stamp + 3_000_000
    raise ValueError("the robot never moves")


def _typestore(kind: str):
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE if kind == "rosbag2" else Stores.ROS1_NOETIC)


def _message(store, kind: str, m: Message, seq: int):
    types = store.types
    time = types["builtin_interfaces/msg/Time"](sec=m.stamp // 10**9, nanosec=m.stamp % 10**9)
    frame = m.fields.get("frame", FRAME)
    header = (types["std_msgs/msg/Header"](stamp=time, frame_id=frame) if kind == "rosbag2"
              else types["std_msgs/msg/Header"](seq=seq, stamp=time, frame_id=frame))
    if m.msgtype == JOINT_STATE:
        empty = np.array([], dtype=np.float64)
        return types[JOINT_STATE](header=header, name=list(m.fields["names"]),
                                  position=np.array(m.fields["positions"], dtype=np.float64), velocity=empty,
                                  effort=empty)
    if m.msgtype == POINT_STAMPED:
        x, y, z = (float(v) for v in m.fields["point"])
        return types[POINT_STAMPED](header=header, point=types["geometry_msgs/msg/Point"](x=x, y=y, z=z))
    if m.msgtype == "geometry_msgs/msg/PoseStamped":
        x, y, z = (float(v) for v in m.fields["point"])
        pose = types["geometry_msgs/msg/Pose"](position=types["geometry_msgs/msg/Point"](x=x, y=y, z=z),
                                               orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0,
                                                                                                  w=1.0))
        return types[m.msgtype](header=header, pose=pose)
    if m.msgtype == "std_msgs/msg/String":
        return types[m.msgtype](data=m.fields["data"])
    raise ValueError(f"no test writer for {m.msgtype}")


def write_bag(path: Path, kind: str, messages: list[Message]) -> Path:
    """Write ``messages`` as a bag of ``kind`` (``rosbag2``: a folder; ``rosbag1``: a ``.bag`` file) at ``path``."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import Writer as Writer2

    store = _typestore(kind)
    path = Path(path)
    writer = Writer2(path, version=9) if kind == "rosbag2" else Writer1(path)
    serialize = store.serialize_cdr if kind == "rosbag2" else store.serialize_ros1
    with writer:
        connections = {}
        for m in messages:
            if (m.topic, m.msgtype) not in connections:
                connections[m.topic, m.msgtype] = writer.add_connection(m.topic, m.msgtype, typestore=store)
        for seq, m in enumerate(messages):
            data = serialize(_message(store, kind, m, seq), m.msgtype)
            writer.write(connections[m.topic, m.msgtype], m.stamp if m.time is None else m.time, data)
    return path


def bag_path(folder: Path, kind: str, name: str = "campaign") -> Path:
    """Where a test writes a bag of ``kind``: a folder for rosbag2, ``NAME.bag`` for ROS 1."""
    return Path(folder) / (name if kind == "rosbag2" else f"{name}.bag")


def exports(folder: Path, meas, targets: tuple[str, ...] = (), labels=None) -> tuple[Path, Path]:
    """The joint log and point export holding ``meas``'s values as Python writes floats (SI): the CSV
    join's inputs with the numbers a bag holds. ``labels``: the sweep labels (default ``meas``'s)."""
    labels = labels or [meas.sweep_name(k) for k in meas.kind.tolist()]
    tagged = bool(targets)
    head = ",".join(["sweep", *(["target"] if tagged else []), *meas.joint_names])
    rows = []
    for label, r in zip(labels, range(len(meas))):
        q = ["" if math.isnan(v) else repr(v) for v in meas.q[r].tolist()]
        target = [("" if label == "base" else targets[int(meas.target[r])])] if tagged else []
        rows.append(",".join([label, *target, *q]))
    joints, points = Path(folder) / "joints.csv", Path(folder) / "points.txt"
    joints.write_text("\n".join([head, *rows]) + "\n")
    points.write_text("\n".join(f"P{r + 1};" + ";".join(map(repr, p)) for r, p in enumerate(meas.points.tolist()))
                      + "\n")
    return joints, points
