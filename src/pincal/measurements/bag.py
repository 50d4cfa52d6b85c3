"""A ROS bag read for ``pincal join --bag``: the robot's joint states and the device's points, by stamp.

rosbags reads both kinds of bag without a ROS install: a rosbag2 folder
(``metadata.yaml`` beside its sqlite3 or mcap storage) or a ROS 1 ``.bag``
file. It is the optional extra ``pincal[ros]``, imported only when a bag is
read; without it reading a bag is refused with the install hint.

What is read, all in SI units as ROS has them (m, rad):

- the joint topic, ``sensor_msgs/JointState``: each message's ``name`` must
  cover the chain (positions taken by name, in chain order); joints not in
  the chain (a gripper's, a track's) are ignored and named; a message naming
  none of the chain's joints (another group published on the same topic) is
  skipped and counted, one naming some but not all of them is refused;
- the point topics, ``geometry_msgs/PointStamped``: one topic per target.
  A tracker driver publishes each reflector it measures on a topic of its
  own (``/tracker/smr1``, ``/tracker/smr2``): with several topics every point
  is a row of the target named after its topic (see ``bag_join``);
- optionally a topic of points measured on the base plane (``base`` rows).

Every point's ``header.frame_id`` names the device frame: it is one frame
for the whole bag (a change is refused: the points would mix two frames).
Stamps are the header stamps, the time the controller read its joints and
the device took its point (not when the recorder received the message, which
lags by the transport); a zero stamp (a publisher that does not stamp) is
refused. The bag's SHA-256, written in the file's ``# source:`` lines, is that
of the ``.bag`` file's bytes or, for a rosbag2 folder, of the name and bytes
of each of its files in name order.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import BagError, PincalError
from .device_files import SourceFile, read_only

__all__ = ["JOINT_STATE", "POINT_STAMPED", "BagRecording", "JointStates", "StampedPoints", "bag_sha256", "read_bag"]

#: The message type of the joint topic, as rosbags names it (ROS 1 types are named alike).
JOINT_STATE = "sensor_msgs/msg/JointState"
#: The message type of the point topics.
POINT_STAMPED = "geometry_msgs/msg/PointStamped"

_INSTALL_HINT = "reading a ROS bag needs the rosbags package: pip install 'pincal[ros]' (or pip install rosbags)"


@dataclass(frozen=True, eq=False)
class JointStates:
    """The chain's joint states of one topic, in stamp order (S messages, n chain joints).

    Attributes:
        topic: The topic.
        joint_names: (n,) the chain's joints, base to tip.
        stamps: (S,) header stamps [ns], ascending, distinct.
        q: (S, n) the chain's positions [rad], chain order.
        ignored_joints: Joints the messages name that are not in the chain, sorted.
        skipped: Messages naming none of the chain's joints, left out.
    """

    topic: str
    joint_names: tuple[str, ...]
    stamps: np.ndarray
    q: np.ndarray
    ignored_joints: tuple[str, ...]
    skipped: int

    def __len__(self) -> int:
        return len(self.stamps)


@dataclass(frozen=True, eq=False)
class StampedPoints:
    """The points of one ``PointStamped`` topic, in stamp order (M points).

    Attributes:
        topic: The topic.
        stamps: (M,) header stamps [ns], ascending.
        points: (M, 3) the points [m], device frame.
        frame: Their ``header.frame_id``.
    """

    topic: str
    stamps: np.ndarray
    points: np.ndarray
    frame: str

    def __len__(self) -> int:
        return len(self.stamps)


@dataclass(frozen=True, eq=False)
class BagRecording:
    """What a bag holds for a join.

    Attributes:
        source: The bag (path as given, SHA-256: ``bag_sha256``).
        states: The joint states.
        points: Per point topic, in the order given, its points.
        base: The base-plane points, or ``None`` without a base topic.
        frame: The device frame, the ``header.frame_id`` of every point.
    """

    source: SourceFile
    states: JointStates
    points: tuple[StampedPoints, ...]
    base: StampedPoints | None
    frame: str


def bag_sha256(path: str | Path) -> str:
    """SHA-256 of a ``.bag`` file's bytes, or of a rosbag2 folder's files (name, NUL, bytes, each in name order)."""
    path = Path(path)
    digest = hashlib.sha256()
    if not path.is_dir():
        digest.update(path.read_bytes())
        return digest.hexdigest()
    for file in sorted(p for p in path.rglob("*") if p.is_file()):
        digest.update(file.relative_to(path).as_posix().encode("utf-8") + b"\0")
        digest.update(file.read_bytes())
    return digest.hexdigest()


def _open(path: Path):
    """(the open rosbags ``AnyReader`` of ``path``, the errors its reading raises); refuses a missing
    rosbags or a path that is no bag."""
    try:
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise PincalError(_INSTALL_HINT) from None
    if not path.exists():
        raise BagError(path, None, None, "no such file or folder")
    errors = (AnyReaderError, OSError, ValueError, KeyError)  # what a damaged bag makes rosbags raise
    try:
        # A rosbag2 folder of an older ROS 2 holds no message definitions: then these (alike in every distribution).
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except errors as e:
        raise BagError(path, None, None, f"not a ROS bag rosbags can read ({_first_line(e)}): a rosbag2 folder "
                       "or a ROS 1 .bag file") from None
    return reader, errors


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def read_bag(
    path: str | Path,
    joint_names: Sequence[str],
    joint_topic: str,
    point_topics: Sequence[str],
    base_topic: str | None = None,
) -> BagRecording:
    """Read the joint states and the points of ``path`` (see the module docstring).

    Args:
        path: A rosbag2 folder or a ROS 1 ``.bag`` file.
        joint_names: (n,) the chain's joints, base to tip.
        joint_topic: The ``JointState`` topic.
        point_topics: The ``PointStamped`` topics, one per target (at least one).
        base_topic: A ``PointStamped`` topic of base-plane points, or ``None``.

    Raises:
        PincalError: rosbags is not installed (with the install hint).
        BagError: Not a bag; a topic missing (the bag's topics listed), of another message
            type, given twice or without messages; a joint state naming some chain joints
            but not all, with names and positions of different lengths, a value that is not
            finite, a zero stamp, two readings at one stamp; a point not finite or in another
            frame than the points before it; no joint state covering the chain.
    """
    path = Path(path)
    topics = [joint_topic, *point_topics, *([base_topic] if base_topic is not None else [])]
    if not point_topics:
        raise ValueError("at least one point topic")
    repeated = next((t for k, t in enumerate(topics) if t in topics[:k]), None)
    if repeated is not None:
        raise BagError(path, repeated, None, "given twice: one role per topic")
    reader, errors = _open(path)
    try:
        _check_topics(path, reader.topics, joint_topic, topics[1:])
        messages = _messages(reader, topics)
    except errors as e:
        raise BagError(path, None, None, f"cannot read the bag: {_first_line(e)}") from None
    finally:
        reader.close()
    states = _joint_states(path, joint_topic, messages[joint_topic], tuple(joint_names))
    clouds = [_points(path, topic, messages[topic]) for topic in topics[1:]]
    frame = _one_frame(path, clouds)
    base = clouds.pop() if base_topic is not None else None
    return BagRecording(SourceFile(str(path), bag_sha256(path)), states, tuple(clouds), base, frame)


def _check_topics(path: Path, available, joint_topic: str, point_topics: list[str]) -> None:
    listing = ", ".join(f"{name} ({info.msgtype})" for name, info in sorted(available.items())) or "no topics"
    for topic, wanted in [(joint_topic, JOINT_STATE)] + [(t, POINT_STAMPED) for t in point_topics]:
        if topic not in available:
            raise BagError(path, topic, None, f"no such topic in the bag; it holds {listing}")
        info = available[topic]
        if info.msgtype != wanted:
            kind = info.msgtype or "of several message types"
            raise BagError(path, topic, None, f"is {kind}, not {wanted.replace('/msg/', '/')}")
        if not info.msgcount:
            raise BagError(path, topic, None, "has no messages")


def _messages(reader, topics: list[str]) -> dict[str, list]:
    """{topic: [(bag time [ns], message), ...]} of ``topics``, in bag order."""
    out: dict[str, list] = {t: [] for t in topics}
    connections = [c for c in reader.connections if c.topic in out]
    for connection, time, raw in reader.messages(connections=connections):
        out[connection.topic].append((time, reader.deserialize(raw, connection.msgtype)))
    return out


def _stamp(path: Path, topic: str, message, time: int) -> int:
    stamp = int(message.header.stamp.sec) * 10**9 + int(message.header.stamp.nanosec)
    if stamp == 0:
        raise BagError(path, topic, time, "header stamp zero (the message recorded at this bag time): "
                       "the publisher does not stamp its messages, so they cannot be paired by stamp")
    return stamp


def _joint_states(path: Path, topic: str, messages: list, names: tuple[str, ...]) -> JointStates:
    """The chain's positions of every message that names its joints, sorted by stamp."""
    chain, ignored, skipped = set(names), set(), 0
    stamps, rows = [], []
    for time, msg in messages:
        stamp = _stamp(path, topic, msg, time)
        position = np.asarray(msg.position, dtype=float)
        if len(position) != len(msg.name):
            raise BagError(path, topic, stamp, f"{len(msg.name)} joint names but {len(position)} positions")
        index = {name: k for k, name in enumerate(msg.name)}
        ignored |= set(index) - chain
        present = [j for j in names if j in index]
        if not present:
            skipped += 1
            continue
        if len(present) < len(names):
            missing = [j for j in names if j not in index]
            raise BagError(path, topic, stamp, f"names {', '.join(present)} of the chain but not "
                           f"{', '.join(missing)}: every joint state of the chain's joints names all of them")
        q = position[[index[j] for j in names]]
        if not np.isfinite(q).all():
            j = names[int(np.argmin(np.isfinite(q)))]
            raise BagError(path, topic, stamp, f"position of {j} is {float(q[names.index(j)])!r}, not a finite number")
        stamps.append(stamp)
        rows.append(q)
    if not rows:
        raise BagError(path, topic, None, f"no message names the chain's joints ({', '.join(names)}); "
                       f"it names {', '.join(sorted(ignored)) or 'no joint'}")
    stamps_a = np.array(stamps, dtype=np.int64)
    order = np.argsort(stamps_a, kind="stable")
    stamps_a, q_a = stamps_a[order], np.array(rows)[order]
    same = np.flatnonzero(stamps_a[1:] == stamps_a[:-1])
    differ = [k for k in same if not np.array_equal(q_a[k], q_a[k + 1])]
    if differ:
        raise BagError(path, topic, int(stamps_a[differ[0]]), "two joint states at this stamp with different "
                       "positions: the stamps do not tell when the joints were read")
    keep = np.ones(len(stamps_a), dtype=bool)
    keep[same + 1] = False
    return JointStates(topic, names, read_only(stamps_a[keep]), read_only(q_a[keep]), tuple(sorted(ignored)), skipped)


def _points(path: Path, topic: str, messages: list) -> StampedPoints:
    """A ``PointStamped`` topic's points by stamp (its frame checked by ``_one_frame``)."""
    stamps, xyz, frames = [], [], []
    for time, msg in messages:
        stamp = _stamp(path, topic, msg, time)
        p = (float(msg.point.x), float(msg.point.y), float(msg.point.z))
        if not all(math.isfinite(v) for v in p):
            raise BagError(path, topic, stamp, f"point ({p[0]!r}, {p[1]!r}, {p[2]!r}) is not finite")
        stamps.append(stamp)
        xyz.append(p)
        frames.append(str(msg.header.frame_id))
    stamps_a = np.array(stamps, dtype=np.int64)
    order = np.argsort(stamps_a, kind="stable")
    frames = [frames[k] for k in order]
    cloud = StampedPoints(topic, read_only(stamps_a[order]), read_only(np.array(xyz)[order]), frames[0])
    odd = next((k for k, f in enumerate(frames) if f != frames[0]), None)
    if odd is not None:
        raise BagError(path, topic, int(cloud.stamps[odd]), f"point in frame {frames[odd]!r}, the earlier points "
                       f"of this topic in {frames[0]!r}: one device frame for the whole bag")
    return cloud


def _one_frame(path: Path, clouds: list[StampedPoints]) -> str:
    """The device frame shared by every topic's points; refuses the first point (by stamp) in another."""
    first = min(clouds, key=lambda c: (int(c.stamps[0]), clouds.index(c)))
    for cloud in clouds:
        if cloud.frame != first.frame:
            raise BagError(path, cloud.topic, int(cloud.stamps[0]), f"point in frame {cloud.frame!r}, the earlier "
                           f"points ({first.topic}) in {first.frame!r}: one device frame for the whole bag")
    return first.frame
