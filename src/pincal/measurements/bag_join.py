"""A measurement file (spec v2) joined from a ROS bag: each point paired with the joint state at its stamp.

The bag is read by ``bag.read_bag``; this module pairs, labels and writes:

- **Pairing.** A point stamped t takes the joint state interpolated linearly
  between the last state at or before t and the first at or after it (the
  state itself at its own stamp); both must lie within ``tolerance`` of t,
  else the point has no joint state near its stamp and is refused.
- **At rest.** Over the joint states within ``tolerance`` of t, each joint's
  range of readings over the time those states span is its speed; a point
  where a joint turned faster than ``max_speed`` was taken while the robot
  moved: refused, or with ``drop_moving`` left out, counted and listed (topic
  and stamp) in the file's comments. Motion that starts or ends within the
  tolerance of a point counts: narrow the tolerance for a tighter campaign.
- **Rows.** The base rows first, then the robot's points in stamp order (a
  tie in the order the topics were given). Consecutive points whose model
  angles agree within the lock tolerance are one configuration (the targets
  measured there). Where exactly one joint changes between consecutive
  configurations, the two are linked by that joint; a run of at least three
  configurations linked by one joint is that joint's sweep (a circle needs
  three; a configuration that ends one run and could start the next stays in
  the first), every other configuration is a pose.
- **Targets.** One point topic: no ``target`` column. Several (a tracker
  driver publishes each reflector it measures on a topic of its own): a
  ``target`` column, each target named after the last name of its topic
  (``/tracker/smr1`` is ``smr1``) unless a name is given.
- **Proof.** Given the nominal model, it is registered to the robot's points
  as the file join's is (``join_check.prove``; not the base points): beyond
  ``NOMINAL_RMS`` readings that register only as degrees (a driver that does
  not publish radians, with angles small enough to pass the limits) and a
  mirrored device frame are refused, naming the joint topic or the point
  topics and frame; no cause found, a ``PincalWarning`` with the RMS (another
  robot's readings, JointState names mapped to the wrong chain joints).

Numbers are written as Python writes a float (the shortest text that reads
back to the same value), metres and radians, and the file is the one
``join.JoinedMeasurements`` writes: a joint log and a point export holding the
same values give the same rows (the tests hold the two joins to it).
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import BagError, PincalError, format_stamp
from ..util.output import check_writable
from ..util.units import ANGLE_UNITS
from .bag import BagRecording, JointStates, StampedPoints, read_bag
from .checks import LOCK_TOLERANCE, joint_limits
from .device_files import SourceFile, printable, read_only
from .directives import format_coupling
from .join import LIMIT_SLACK, MAX_SPAN_REACHES, MIN_SPAN_REACHES, JoinedMeasurements, write_joined
from .join_check import MIN_ROWS, prove
from .sweeps import MIN_POINTS
from .value import Coupling

if TYPE_CHECKING:
    from ..geometry.kinematics import SerialChain
    from ..robot.model import Robot

__all__ = ["MAX_SPEED", "STAMP_TOLERANCE", "BagJoin", "DroppedPoint", "configuration_labels", "join_bag",
           "join_bag_file", "target_name"]

#: A point needs a joint state within this time before and after its stamp [s].
STAMP_TOLERANCE = 0.1
#: A joint turning faster than this near a point's stamp: the point was taken in motion [rad/s] (0.05 deg/s).
MAX_SPEED = float(np.deg2rad(0.05))
#: Dropped points listed by stamp in the file's comments, at most.
_LISTED = 20
_TARGET = re.compile(r"[A-Za-z0-9_-]+")


@dataclass(frozen=True)
class DroppedPoint:
    """A point left out as taken while the robot moved (``drop_moving``).

    Attributes:
        topic: Its topic.
        stamp: Its header stamp [ns].
        joint: The fastest joint near it.
        speed: That joint's speed [rad/s].
    """

    topic: str
    stamp: int
    joint: str
    speed: float


@dataclass(frozen=True, eq=False)
class BagJoin(JoinedMeasurements):
    """A measurement file joined from a bag (the fields of ``JoinedMeasurements``, and:)

    Attributes:
        frame: The device frame (the points' ``header.frame_id``).
        dropped: Points left out as taken in motion, in stamp order.
        ignored_joints: Joints the joint states name that are not in the chain.
    """

    frame: str = ""
    dropped: tuple[DroppedPoint, ...] = field(default=())
    ignored_joints: tuple[str, ...] = field(default=())

    def held(self) -> tuple[tuple[str, int], ...]:
        """((sweep label, rows), ...) in the order first met: what the rows hold."""
        counts: dict[str, int] = {}
        for row in self.rows:
            label = row.split(",", 1)[0]
            counts[label] = counts.get(label, 0) + 1
        return tuple(counts.items())

    def joined_by(self) -> str:
        return "stamp: each point with the joint state interpolated at its stamp"


def target_name(topic: str) -> str:
    """The target a point topic measures when none is named: the topic's last name (``/tracker/smr1``: ``smr1``)."""
    return topic.rstrip("/").rsplit("/", 1)[-1]


def _states_at(path: Path, states: JointStates, stamps: np.ndarray, topics: list[str],
               tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """((M, n) readings interpolated at ``stamps`` (M,) [ns] [rad], (M, n) joint speeds near them [rad/s]).

    Raises:
        BagError: a point without a joint state within ``tolerance`` [s] before or after it, or
            whose speed cannot be judged (a single joint state).
    """
    s, q = states.stamps, states.q
    tol = int(round(tolerance * 1e9))
    before = np.searchsorted(s, stamps, side="right") - 1
    after = np.searchsorted(s, stamps, side="left")
    for k, t in enumerate(stamps.tolist()):
        b, a = int(before[k]), int(after[k])
        early, late = b < 0 or t - int(s[b]) > tol, a >= len(s) or int(s[a]) - t > tol
        if early or late:
            side = "before or after" if early and late else "before" if early else "after"
            near = [format_stamp(int(s[i])) for i in (b, a) if 0 <= i < len(s)]
            raise BagError(path, topics[k], t, f"no joint state on {states.topic} within {tolerance:g} s {side} "
                           f"it (nearest: {' and '.join(near) or 'none'}); --stamp-tolerance sets the time allowed")
    b, a = np.clip(before, 0, None), np.clip(after, None, len(s) - 1)
    gap = (s[a] - s[b]).astype(float)
    weight = np.divide((stamps - s[b]).astype(float), gap, out=np.zeros(len(stamps)), where=gap > 0)
    # Readings that agree are copied, not recomputed: a point at rest gets the very numbers of the log.
    readings = np.where(q[a] == q[b], q[b], q[b] + weight[:, None] * (q[a] - q[b]))
    lo = np.searchsorted(s, stamps - tol, side="left")
    hi = np.searchsorted(s, stamps + tol, side="right")
    speed = np.empty_like(readings)
    for k in range(len(stamps)):
        i, j = int(lo[k]), int(hi[k])
        if j - i < 2:  # one state at the point's own stamp: judge by its neighbours
            i, j = max(i - 1, 0), min(j + 1, len(s))
        if j - i < 2:
            raise BagError(path, topics[k], int(stamps[k]), f"{states.topic} holds one joint state: whether the "
                           "robot stood still cannot be judged")
        window = q[i:j]
        speed[k] = (window.max(axis=0) - window.min(axis=0)) / ((int(s[j - 1]) - int(s[i])) * 1e-9)
    return readings, speed


def configuration_labels(q: np.ndarray, joint_names: Sequence[str], lock_tolerance: float = LOCK_TOLERANCE,
                         min_points: int = MIN_POINTS) -> tuple[str, ...]:
    """(N,) the ``sweep`` label of each row of readings ``q`` (N, n) [rad], in measuring order.

    Consecutive rows within ``lock_tolerance`` [rad] of their configuration's first row are one
    configuration; a run of at least ``min_points`` configurations where exactly one joint changes
    from each to the next is that joint's sweep; the other configurations are poses.
    """
    q = np.asarray(q, dtype=float)
    starts = [0]
    for k in range(1, len(q)):
        if np.abs(q[k] - q[starts[-1]]).max() > lock_tolerance:
            starts.append(k)
    configs = q[starts]
    changed = np.abs(np.diff(configs, axis=0)) > lock_tolerance  # (C - 1, n)
    link = [int(np.flatnonzero(c)[0]) if c.sum() == 1 else -1 for c in changed]
    label = ["pose"] * len(configs)
    i = 0
    while i < len(configs) - 1:
        j = link[i]
        end = i + 1
        while j >= 0 and end < len(link) and link[end] == j:
            end += 1
        if j >= 0 and end - i + 1 >= min_points:
            label[i:end + 1] = [joint_names[j]] * (end - i + 1)
            i = end + 1
        else:
            i += 1
    bounds = starts + [len(q)]
    return tuple(label[c] for c in range(len(configs)) for _ in range(bounds[c + 1] - bounds[c]))


def _model_angles(readings: np.ndarray, couplings: Sequence[Coupling]) -> np.ndarray:
    """(N, n) the model's angles of the controller's ``readings``: J's = reading + K * reading of I."""
    model = np.array(readings, dtype=float)
    for c in couplings:
        model[:, c.joint] = readings[:, c.joint] + c.factor * readings[:, c.source]
    return model


def _robot_rows(rec: BagRecording, tolerance: float, max_speed: float, drop_moving: bool):
    """The robot's points in stamp order: (stamps (M,), topic index (M,), points (M, 3), readings (M, n),
    dropped points)."""
    topics = [c.topic for c in rec.points]
    stamps = np.concatenate([c.stamps for c in rec.points])
    which = np.concatenate([np.full(len(c), k) for k, c in enumerate(rec.points)])
    points = np.vstack([c.points for c in rec.points])
    order = np.lexsort((which, stamps))
    stamps, which, points = stamps[order], which[order], points[order]
    path = Path(rec.source.path)
    q, speed = _states_at(path, rec.states, stamps, [topics[k] for k in which], tolerance)
    fastest = speed.argmax(axis=1)
    moving = speed.max(axis=1) > max_speed
    names = rec.states.joint_names
    dropped = []
    for k in np.flatnonzero(moving).tolist():
        j = int(fastest[k])
        if not drop_moving:
            raise BagError(path, topics[which[k]], int(stamps[k]), f"taken while the robot moved: {names[j]} turned "
                           f"at {np.rad2deg(speed[k, j]):.3g} deg/s within {tolerance:g} s of it, above "
                           f"{np.rad2deg(max_speed):.3g} deg/s (--max-speed); --drop-moving leaves such points out")
        dropped.append(DroppedPoint(topics[which[k]], int(stamps[k]), names[j], float(speed[k, j])))
    keep = ~moving
    if not keep.any():
        raise BagError(path, None, None, f"every one of the {len(moving)} points was taken while the robot moved "
                       f"(above {np.rad2deg(max_speed):.3g} deg/s, --max-speed)")
    return stamps[keep], which[keep], points[keep], q[keep], tuple(dropped)


def _check_limits(path: Path, topic: str, stamps: np.ndarray, model: np.ndarray, names: tuple[str, ...],
                  lower: np.ndarray | None, upper: np.ndarray | None) -> None:
    n = len(names)
    lo, hi = joint_limits(lower, n, -2 * np.pi, "lower"), joint_limits(upper, n, 2 * np.pi, "upper")
    out = (model < lo - LIMIT_SLACK) | (model > hi + LIMIT_SLACK)
    if out.any():
        k = int(np.flatnonzero(out.any(axis=1))[0])
        j = int(np.flatnonzero(out[k])[0])
        radians = np.deg2rad(model)
        if not ((radians < lo - LIMIT_SLACK) | (radians > hi + LIMIT_SLACK)).any():
            hint = "the readings look like degrees, and ROS publishes radians: fix the driver's joint states"
        else:
            hint = ("is this the robot's joint state topic, and its readings those of this robot model "
                    "(a coupling, another zero)?")
        raise BagError(path, topic, int(stamps[k]), f"joint {names[j]!r} = {float(model[k, j])!r} rad is beyond its "
                       f"limits [{lo[j]:.4g}, {hi[j]:.4g}] rad by more than {LIMIT_SLACK:g} rad: {hint}")


def _check_span(rec: BagRecording, base: StampedPoints, stamps: np.ndarray, which: np.ndarray, points: np.ndarray,
                reach: float) -> None:
    """Refuse a cloud (the ``base`` points and the robot's ``points`` (M, 3) [m]) not the robot's size."""
    path, topics = Path(rec.source.path), [base.topic] * len(base) + [rec.points[k].topic for k in which]
    points, stamps = np.vstack([base.points, points]), np.concatenate([base.stamps, stamps])
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = float(np.linalg.norm(hi - lo))
    if MIN_SPAN_REACHES * reach <= span <= MAX_SPAN_REACHES * reach:
        return
    k = int(np.argmax(np.linalg.norm(points - (lo + hi) / 2, axis=1)))
    bound = f"more than {MAX_SPAN_REACHES:g}" if span > MAX_SPAN_REACHES * reach else f"less than {MIN_SPAN_REACHES:g}"
    raise BagError(path, topics[k], int(stamps[k]), f"the points span {span:.6g} m, {bound} x the robot's reach "
                   f"{reach:.4g} m (this point the farthest): ROS points are metres; are these this robot's points?")


def _check_registration(rec: BagRecording, which: np.ndarray, points: np.ndarray, model: np.ndarray,
                        chain: SerialChain) -> float | None:
    """The RMS [m] of the nominal ``chain`` registered to the robot's ``points`` (M, 3) [m] at ``model`` (M, n)
    [rad], targets ``which`` (M,) (module docstring), or None with fewer than ``MIN_ROWS`` points.

    Raises:
        BagError: The readings register only as degrees (the joint topic named), or the points only
            mirrored (the point topics and their frame named).
    """
    if len(points) < MIN_ROWS:
        return None
    proof = prove(chain, model, model * ANGLE_UNITS["deg"], np.ones(len(points), dtype=bool), which,
                  len(rec.points), points)
    if proof.proved:
        return proof.rms
    path = Path(rec.source.path)
    if proof.other_unit is not None:
        raise BagError(path, rec.states.topic, None, f"{proof.off()}; {proof.in_other_unit('deg')}: the joint "
                       "states are in degrees, and ROS publishes radians: fix the driver's joint states")
    topics = ", ".join(c.topic for c in rec.points)
    if proof.mirrored is not None:
        raise BagError(path, topics, None, f"{proof.off()}; {proof.reflection()}: publish the points of "
                       f"{printable(rec.frame)!r} (header.frame_id) in a right-handed frame (x × y = z)")
    proof.warn(f"{path}: {topics}", "joint states in degrees, a mirrored device frame",
               f"check the robot model, and that the names on {rec.states.topic} are the chain's joints", stacklevel=3)
    return proof.rms


def join_bag(
    rec: BagRecording,
    *,
    targets: Sequence[str] | None = None,
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
    reach: float | None = None,
    tolerance: float = STAMP_TOLERANCE,
    max_speed: float = MAX_SPEED,
    drop_moving: bool = False,
    lock_tolerance: float = LOCK_TOLERANCE,
    couplings: Sequence[Coupling] = (),
    comments: tuple[str, ...] = (),
    chain: SerialChain | None = None,
) -> BagJoin:
    """Pair the points of ``rec`` with its joint states into a v2 measurement file (module docstring).

    Args:
        rec: The bag as read.
        targets: (T,) the target of each point topic, or None: one topic, no target column; several,
            each named after its topic (``target_name``).
        lower, upper: (n,) joint limits [rad], or None (then ∓2π).
        reach: The robot's reach [m], or None (no check of the cloud's size).
        tolerance: Time allowed between a point and the joint states before and after it [s].
        max_speed: A joint turning faster near a point: taken in motion [rad/s].
        drop_moving: Leave points taken in motion out (listed) instead of refusing them.
        lock_tolerance: Readings within this of a configuration's are that configuration [rad].
        couplings: The controller's couplings (``# coupling:`` written; the checks and the labels
            on the model's angles).
        comments: Free comment lines to write first (no line breaks).
        chain: The nominal model (root frame) the join is proved against (module docstring), or None.

    Raises:
        BagError: A point with no joint state near its stamp, taken in motion (not ``drop_moving``),
            a reading beyond the limits, a cloud not the robot's size, a target name that is not one,
            (``chain``) readings in degrees, a mirrored device frame.
        ValueError: ``targets`` of another length than the point topics; non-positive tolerances.
    """
    if not (tolerance > 0 and max_speed > 0 and lock_tolerance >= 0):
        raise ValueError(f"tolerance {tolerance!r} s and max_speed {max_speed!r} rad/s must be positive")
    names = tuple(_targets(rec, targets))
    stamps, which, points, q, dropped = _robot_rows(rec, tolerance, max_speed, drop_moving)
    model = _model_angles(q, couplings)
    joint_names = rec.states.joint_names
    _check_limits(Path(rec.source.path), rec.states.topic, stamps, model, joint_names, lower, upper)
    base = rec.base if rec.base is not None else StampedPoints("", np.empty(0, dtype=np.int64), np.empty((0, 3)), "")
    if reach is not None:
        _check_span(rec, base, stamps, which, points, float(reach))
    rms = None if chain is None else _check_registration(rec, which, points, model, chain)
    labels = configuration_labels(model, joint_names, lock_tolerance)
    return BagJoin(
        joint_names, "m", "rad", False, len(names) > 1, _sources(rec, names),
        _rows(labels, [names[k] for k in which] if len(names) > 1 else None, q, points, base.points),
        read_only(np.vstack([np.full((len(base), len(joint_names)), np.nan), q])),
        read_only(np.vstack([base.points, points])),
        tuple(comments) + _notes(rec, dropped, tolerance, max_speed),
        tuple(format_coupling(c, joint_names) for c in couplings), rms,
        frame=rec.frame, dropped=dropped, ignored_joints=rec.states.ignored_joints
    )


def _rows(labels: Sequence[str], targets: Sequence[str] | None, q: np.ndarray, points: np.ndarray,
          base: np.ndarray) -> tuple[str, ...]:
    """The data lines: a base row per base point (empty joint cells), then one per robot point;
    numbers as Python writes a float (the shortest text that reads back to the same value)."""
    pad = [""] if targets is not None else []
    empty = [""] * q.shape[1]
    rows = [",".join(["base", *pad, *empty, *map(repr, p)]) for p in base.tolist()]
    tags = [[t] for t in targets] if targets is not None else [[]] * len(labels)
    rows += [",".join([label, *tag, *map(repr, qi), *map(repr, p)])
             for label, tag, qi, p in zip(labels, tags, q.tolist(), points.tolist())]
    return tuple(rows)


def _targets(rec: BagRecording, targets: Sequence[str] | None) -> list[str]:
    names = [target_name(c.topic) for c in rec.points] if targets is None else list(targets)
    if len(names) != len(rec.points):
        raise ValueError(f"{len(names)} target names for {len(rec.points)} point topics")
    path = Path(rec.source.path)
    for k, (name, cloud) in enumerate(zip(names, rec.points)):
        if len(names) > 1 and not _TARGET.fullmatch(name):
            raise BagError(path, cloud.topic, None, f"target name {name!r} is not a name (letters, digits, '_' "
                           "and '-'): name it, --target-topic TOPIC=NAME")
        if name in names[:k]:
            other = rec.points[names.index(name)].topic
            raise BagError(path, cloud.topic, None, f"target name {name!r} is also {other}'s: name them apart, "
                           "--target-topic TOPIC=NAME")
    return names


def _sources(rec: BagRecording, names: Sequence[str]) -> tuple[SourceFile, SourceFile]:
    """(the joint readings, the points) as the file's ``# source:`` lines name them: the bag and its topics."""
    roles = [c.topic + (f" (target {n})" if len(names) > 1 else "") for c, n in zip(rec.points, names)]
    roles += [f"{rec.base.topic} (base)"] if rec.base is not None else []
    return (SourceFile(f"{rec.source.path} topic {rec.states.topic}", rec.source.sha256),
            SourceFile(f"{rec.source.path} topic{'s' if len(roles) > 1 else ''} " + ", ".join(roles),
                       rec.source.sha256))


def _notes(rec: BagRecording, dropped: tuple[DroppedPoint, ...], tolerance: float,
           max_speed: float) -> tuple[str, ...]:
    """The comment lines a bag join adds: the device frame, the pairing's bounds, what was left out."""
    states = rec.states
    out = [f"device frame: {printable(rec.frame)!r} (header.frame_id of the points)",
           f"joint states: {len(states)} on {states.topic}, a point paired within {tolerance:g} s, at rest below "
           f"{np.rad2deg(max_speed):.3g} deg/s"]
    if states.ignored_joints:
        out.append(f"joint states: joints not in the chain ignored: {', '.join(map(printable, states.ignored_joints))}")
    if states.skipped:
        out.append(f"joint states: {states.skipped} messages naming none of the chain's joints skipped")
    if dropped:
        listed = ", ".join(f"{d.topic} at {format_stamp(d.stamp)}" for d in dropped[:_LISTED])
        more = f" and {len(dropped) - _LISTED} more" if len(dropped) > _LISTED else ""
        out.append(f"dropped: {len(dropped)} points taken while the robot moved (--drop-moving): {listed}{more}")
    return tuple(out)


def join_bag_file(
    bag: str | Path,
    out: str | Path,
    robot: Robot,
    *,
    joint_topic: str,
    point_topics: Sequence[str],
    targets: Sequence[str] | None = None,
    base_topic: str | None = None,
    tolerance: float = STAMP_TOLERANCE,
    max_speed: float = MAX_SPEED,
    drop_moving: bool = False,
    force: bool = False,
    couplings: Sequence[Coupling] = (),
) -> BagJoin:
    """Read ``bag``, join it for ``robot`` and write ``out``; one call (``read_bag``, ``join_bag``).

    Raises:
        OutputExistsError: ``out`` exists and not ``force``.
        PincalError: ``out`` is the bag; rosbags not installed.
        BagError: See :func:`read_bag` and :func:`join_bag` (proved against ``robot``'s nominal model:
            nothing is written when refused).
    """
    out = check_writable(out, force)
    if out.exists() and Path(bag).exists() and os.path.samefile(out, bag):
        raise PincalError(f"{out}: is the bag; write the measurement file elsewhere")
    rec = read_bag(bag, robot.joint_names, joint_topic, point_topics, base_topic)
    joined = join_bag(rec, targets=targets, lower=robot.lower, upper=robot.upper, reach=robot.reach,
                      tolerance=tolerance, max_speed=max_speed, drop_moving=drop_moving, couplings=couplings,
                      comments=(f"robot: {printable(robot.name)}",), chain=robot.chain())
    write_joined(out, joined)
    return joined
