"""Targets as read from a file, with where their numbers stand in its text, and the errors of that.

Every format (``csvfile``, ``urscript``, ``krl``) reads its file into a ``TargetProgram``: the
texts read, one ``Target`` per place the TCP is sent (a pose, a position, or joint readings),
each with the spans of its numbers in the text, and what was left as it is (``Kept``: a
relative move, a computed target), with the reason. Rewriting replaces those spans only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FileLineError

__all__ = ["FORMATS", "POSE", "POSITION", "JOINTS", "Kept", "Target", "TargetFileError", "TargetProgram",
           "TargetRefusedError", "format_number", "format_of", "line_at"]

#: Target kinds: the TCP's pose, its position alone, or the joint readings themselves.
POSE, POSITION, JOINTS = "pose", "position", "joints"
#: The formats and the file name endings that say which (``--format`` for any other name).
FORMATS = {"csv": (".csv",), "urscript": (".script", ".urscript"), "krl": (".src",)}


class TargetFileError(FileLineError):
    """A target file cannot be read as targets (attributes as ``FileLineError``)."""


class TargetRefusedError(TargetFileError):
    """A target cannot be compensated: out of reach, past a joint limit, near a singularity...

    Attributes:
        name: The target's name.
        cause: Why, in words (``path``, ``line`` and ``reason`` as ``FileLineError``).
    """

    def __init__(self, path: str | Path, line: int, name: str, cause: str):
        self.name = name
        self.cause = cause
        super().__init__(path, line, f"target {name}: {cause}")


@dataclass(frozen=True, eq=False)
class Target:
    """One place a program sends the TCP.

    Attributes:
        name: Its name (a program's variable, a table's ``name``, or ``line N``).
        file: Index of the file holding its numbers in ``TargetProgram.paths``.
        line: 1-based line of its numbers in that file.
        kind: ``POSE``, ``POSITION`` or ``JOINTS``.
        pose: (4, 4) the TCP's placement in the program's frame [m] (``POSITION``: the
            rotation is unused); ``None`` for ``JOINTS``.
        readings: (n,) the joint readings [rad]: the target itself (``JOINTS``) or its seed;
            ``None``: no seed (the previous target's, or the nominal zero: ``seed``).
        seed: Where the seed comes from without ``readings``: ``"previous"`` (the readings the
            controller holds after the target before, as a program runs) or ``"zero"``.
        order: Position in the program's run (seeds pass along it).
        spans: (start, end) offsets in the file's text of each number to rewrite, in the
            format's order.
        tcp: (4, 4) offset of the TCP from the TCP frame (a program's ``set_tcp``).
        tcp_frame: The URDF frame the TCP is on; ``None``: the command's ``--tcp`` or default.
        branch: Configuration flags the controller selects a solution by (KUKA ``S``, ``T``),
            or ``None``.
        branch_spans: (start, end) of each flag's text, rewritten when the compensated readings
            have other flags.
        old: The values as written, in the format's units (numbers chosen near them when rewritten).
    """

    name: str
    file: int
    line: int
    kind: str
    pose: np.ndarray | None
    readings: np.ndarray | None
    seed: str = "zero"
    order: int = 0
    spans: tuple[tuple[int, int], ...] = ()
    tcp: np.ndarray = field(default_factory=lambda: np.eye(4))
    tcp_frame: str | None = None
    branch: tuple[int, int] | None = None
    branch_spans: tuple[tuple[int, int], ...] = ()
    old: tuple[float, ...] = ()


@dataclass(frozen=True)
class Kept:
    """A motion left as written, and why (a relative move, a computed target, a global point)."""

    file: int
    line: int
    text: str
    reason: str


@dataclass(frozen=True, eq=False)
class TargetProgram:
    """A target file as read.

    Attributes:
        format: ``"csv"``, ``"urscript"`` or ``"krl"``.
        paths: The files read (a KRL program: its ``.src``, then its ``.dat`` if any).
        texts: Their texts, as read.
        joint_names: (n,) the chain.
        targets: The targets, in file order.
        kept: Motions left as written.
        units: (length, angle) units of a table (``# units:``); ``("m", "rad")`` otherwise.
        frame: The frame the program's poses are in: ``"base"`` (the controller's base frame,
            for URScript and KRL the URDF frame ``base`` if the robot has one), or ``"root"``.
        encoding: The texts' encoding (written back in it).
    """

    format: str
    paths: tuple[Path, ...]
    texts: tuple[str, ...]
    joint_names: tuple[str, ...]
    targets: tuple[Target, ...]
    kept: tuple[Kept, ...] = ()
    units: tuple[str, str] = ("m", "rad")
    frame: str = "root"
    encoding: str = "utf-8"

    def where(self, target: Target) -> tuple[Path, int]:
        """(file, line) of a target."""
        return self.paths[target.file], target.line


def format_of(path: str | Path, given: str | None = None) -> str:
    """The format of a target file: ``given`` (``--format``), else from its name's ending.

    Raises:
        TargetFileError: unknown format, or a name that says none.
    """
    if given is not None:
        if given not in FORMATS:
            raise TargetFileError(path, None, f"unknown format {given!r} (expected {'|'.join(FORMATS)})")
        return given
    suffix = Path(path).suffix.lower()
    for name, endings in FORMATS.items():
        if suffix in endings:
            return name
    known = ", ".join(f"{e} ({name})" for name, endings in FORMATS.items() for e in endings)
    raise TargetFileError(path, None, f"cannot tell the format from the name (known: {known}): give --format")


def line_at(text: str, offset: int) -> int:
    """1-based line of character ``offset`` of ``text``."""
    return text.count("\n", 0, offset) + 1


def format_number(value: float, decimals: int) -> str:
    """``value`` with at most ``decimals`` decimals, trailing zeros dropped but one (``500.0``,
    ``-0.125``); never ``-0.0``."""
    text = f"{value:.{decimals}f}"
    if "." in text:
        text = text.rstrip("0")
        text = text + "0" if text.endswith(".") else text
    return "0.0" if float(text) == 0 else text

