"""The pincal exception tree and warning class.

Every error pincal raises on purpose is a :class:`PincalError`. Each subclass
carries the offending data as attributes and builds its message from them, so
that callers can react to the data and the CLI can print one line.
"""

from __future__ import annotations

from pathlib import Path


class PincalError(Exception):
    """Base class of every error pincal raises on purpose."""


class PincalWarning(UserWarning):
    """A result is usable but ill-conditioned; the message gives the number."""


class FileLineError(PincalError):
    """A file pincal reads is wrong at a line (or as a whole).

    Attributes:
        path: The file.
        line: 1-based line number in the file, or ``None`` if the problem is
            not tied to one line (e.g. a missing sweep).
        reason: What is wrong, in words.
    """

    def __init__(self, path: str | Path, line: int | None, reason: str):
        self.path = str(path)
        self.line = line
        self.reason = reason
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {reason}")


class MeasurementFileError(FileLineError):
    """A measurement file breaks the spec (attributes as ``FileLineError``)."""


class MeasurementUnitsError(MeasurementFileError):
    """The values are not in the spec's units (metres, radians)."""


class BagError(MeasurementFileError):
    """A ROS bag cannot be joined into a measurement file (``pincal.measurements.bag``).

    Attributes:
        path: The bag (a rosbag2 folder or a ROS 1 ``.bag`` file).
        topic: The topic at fault, or ``None`` for the bag as a whole.
        stamp: The message's header stamp [ns], or ``None`` if not tied to one message.
        cause: What is wrong, in words (``reason`` adds the topic and the stamp).
        line: Always ``None`` (a bag has no lines).
    """

    def __init__(self, path: str | Path, topic: str | None, stamp: int | None, cause: str):
        self.topic = topic
        self.stamp = stamp
        self.cause = cause
        where = " ".join(p for p in (topic, None if stamp is None else f"at stamp {format_stamp(stamp)}") if p)
        super().__init__(path, None, f"{where}: {cause}" if where else cause)


def format_stamp(stamp: int) -> str:
    """A ROS stamp [ns] as exact seconds (``1700000000.250000000 s``)."""
    sign = "-" if stamp < 0 else ""
    return f"{sign}{abs(stamp) // 10**9}.{abs(stamp) % 10**9:09d} s"


class DegenerateSweepError(PincalError):
    """A sweep cannot define a joint axis.

    Attributes:
        joint: Name of the swept joint.
        n_points: Number of points in the sweep.
        arc_deg: Arc covered by the sweep's joint readings [deg].
        reason: What makes it degenerate.
    """

    def __init__(self, joint: str, n_points: int, arc_deg: float, reason: str):
        self.joint = joint
        self.n_points = n_points
        self.arc_deg = arc_deg
        self.reason = reason
        super().__init__(
            f"sweep {joint!r} ({n_points} points over {arc_deg:.3g} deg): {reason}"
        )


class RobotModelError(PincalError):
    """A robot description cannot be loaded or is not a supported chain.

    Attributes:
        source: Robot name or URDF path.
        reason: What is wrong, in words.
    """

    def __init__(self, source: str | Path, reason: str):
        self.source = str(source)
        self.reason = reason
        super().__init__(f"{self.source}: {reason}")


class PackageNotFoundError(RobotModelError):
    """A ROS package named by ``$(find pkg)`` or ``package://pkg/...`` is in no folder searched.

    Attributes:
        package: The package name.
        searched: The folders searched, in order (``--package-dir``, then
            ``ROS_PACKAGE_PATH``).
        source: The file or URI that asks for the package, or ``None``.
    """

    def __init__(self, package: str, searched: tuple[str, ...], source: str | Path | None = None):
        self.package = package
        self.searched = tuple(searched)
        where = ", ".join(self.searched) if self.searched else "none given"
        super().__init__(
            source if source is not None else package,
            f"package {package!r} not found in --package-dir or ROS_PACKAGE_PATH (searched: {where})",
        )


class DHTableError(RobotModelError):
    """A DH table file breaks its format (``pincal.dh_table``).

    Attributes:
        path: The file (also ``source``).
        line: 1-based line number in the file, or ``None`` if the problem is
            not tied to one line (e.g. an empty file).
        reason: What is wrong, in words.
    """

    def __init__(self, path: str | Path, line: int | None, reason: str):
        self.path = str(path)
        self.line = line
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(where, reason)
        self.source = self.path


class FixtureFileError(FileLineError):
    """A fixture file (``pincal.tip_frame``) breaks its format or does not fit the measurements
    (attributes as ``FileLineError``; ``line`` None when not tied to one line, e.g. too few targets)."""


class IdentificationError(PincalError):
    """The measurements do not determine the kinematics (e.g. a point on an axis)."""


class CampaignError(IdentificationError):
    """The rows of a measurement file cannot determine what is asked of them: too few
    configurations for the model's parameters, targets on a line for the tip frame.

    Attributes:
        path: The measurement file (``Measurements.source``).
        reason: What the rows lack, in words.
    """

    def __init__(self, path: str | Path, reason: str):
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


class OutputRefusedError(PincalError):
    """An output path cannot be written or replaced without losing or hiding something.

    Attributes:
        path: The output path.
        reason: Why, in words: what would be lost (an input, the current folder, files pincal
            did not write), or what stands in the way (a symbolic link, a file where a folder goes).
    """

    def __init__(self, path: str | Path, reason: str):
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


class OutputExistsError(OutputRefusedError):
    """An output path exists and ``force`` was not given.

    Attributes:
        path: The existing path.
        reason: ``"exists; pass --force to replace it"``, or what else to do.
    """

    def __init__(self, path: str | Path, reason: str = "exists; pass --force to replace it"):
        super().__init__(path, reason)


class OutputBusyError(OutputRefusedError):
    """Another pincal run holds the output's lock (it is writing the same path).

    Attributes:
        path: The output path.
        holder: What the lock file says of its owner (``"pid 1234, pincal identify"``), or ``""``.
    """

    def __init__(self, path: str | Path, holder: str):
        self.holder = holder
        who = f"({holder}) " if holder else ""
        super().__init__(path, f"another pincal run {who}is writing it; wait for it to finish or choose another path")


class OutputSpaceError(OutputRefusedError):
    """The output's filesystem, or the process's file size limit, cannot take what a command will write.

    Attributes:
        path: The output path.
        needed: What the command will write [bytes], at least (``limit`` free space) or in its
            largest file (``limit`` file size).
        available: The free space for it, or the file size limit [bytes].
        limit: ``"free space"`` or ``"file size"`` (``ulimit -f``, RLIMIT_FSIZE).
    """

    def __init__(self, path: str | Path, needed: int, available: int, limit: str = "free space"):
        self.needed, self.available, self.limit = int(needed), int(available), limit
        if limit == "free space":
            reason = (f"pincal will write about {_size(needed)} there and its filesystem has {_size(available)} "
                      "free; free some space or write elsewhere")
        else:
            reason = (f"pincal will write a file of about {_size(needed)} there and the file size limit "
                      f"(ulimit -f) is {_size(available)}; raise it or write elsewhere")
        super().__init__(path, reason)


class ChainTooLongError(PincalError):
    """A chain too long for the joint refinement's memory, refused before any heavy work.

    Attributes:
        n_joints: Joints in the chain.
        needed: Memory the refinement would need [bytes].
        limit: The memory it may use [bytes] (the machine's total RAM).
    """

    def __init__(self, n_joints: int, needed: int, limit: int):
        self.n_joints, self.needed, self.limit = int(n_joints), int(needed), int(limit)
        super().__init__(f"a chain of {n_joints} joints: the joint refinement would need about {_size(needed)} "
                         f"of memory, more than this machine's {_size(limit)} of RAM (the limit); calibrate a "
                         "shorter chain (--tip LINK)")


def _size(count: int) -> str:
    """``count`` bytes in words: ``"700 bytes"``, ``"12 KiB"``, ``"3.4 GiB"``."""
    if count < 1024:
        return f"{int(count)} bytes"
    value, unit = float(count) / 1024, "KiB"
    for larger in ("MiB", "GiB", "TiB"):
        if value < 1024:
            break
        value, unit = value / 1024, larger
    return f"{value:.3g} {unit}"
