"""Where a written file comes from: the provenance comment of a calibrated URDF.

What produced the file (pincal version, measurement file and its SHA-256,
UTC date) and what in it is calibrated and what stayed nominal, as XML
comment text (never ``--``, which XML comments may not hold). The nominal
robot is named by the file the user gave: for a xacro input, the xacro file,
its SHA-256 and the arguments it was expanded with, not the temporary
expansion (:func:`nominal_source`).
"""

from __future__ import annotations

import hashlib
import textwrap
from datetime import datetime, timezone
from pathlib import Path

from .._version import __version__
from ..errors import MeasurementFileError
from ..robot.model import Robot

__all__ = ["PROVENANCE_MARKER", "comment_safe", "file_sha256", "nominal_source", "urdf_provenance"]

#: First words of the provenance comment (an old one is replaced, not repeated).
PROVENANCE_MARKER = "Calibrated by pincal"


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes.

    Raises:
        MeasurementFileError: the file cannot be read.
    """
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise MeasurementFileError(path, None, f"cannot read the file to hash it: {exc.strerror or exc}") from None


def comment_safe(text: str) -> str:
    """``text`` made legal inside ``<!-- -->``: no ``--``, no control characters."""
    text = "".join(c if c == "\n" or c.isprintable() else "?" for c in text)
    while "--" in text:
        text = text.replace("--", "- -")
    return text + " " if text.endswith("-") else text


def nominal_source(robot: Robot) -> str:
    """Words naming the nominal robot's file: the URDF's name, or for a xacro input the xacro
    file's name, its SHA-256 and its ``name:=value`` arguments (those of the top file, not of
    the files it includes)."""
    source = robot.source_path
    if source is None or source == robot.urdf_path:
        return robot.urdf_path.name
    args = ", ".join(f"{name}:={value}" for name, value in robot.xacro_args)
    return (f"the expansion of {source.name} (SHA-256 {file_sha256(source)}; xacro arguments "
            f"{args if args else 'none'})")


def urdf_provenance(
    robot: Robot,
    frame_links: list[str],
    source: str | Path | None = None,
    *,
    when: datetime | None = None,
    tip: str | None = None,
    notes: tuple[str, ...] = (),
    digest: str | None = None,
) -> str:
    """Text of the provenance comment (without ``<!--`` and ``-->``).

    Args:
        robot: The nominal robot.
        frame_links: Links of the measured frames written.
        source: The measurement file (hashed from its bytes); ``None``: not from a file.
        when: Date of the calibration (naive: local time); default: now.
        tip: What is said of the tip link frame (``tip_frame.tip_note`` or
            ``nominal_tip_note``); default: that it stays nominal.
        notes: More sentences, one paragraph each (what else stayed nominal).
        digest: The SHA-256 of ``source`` when already known (the reader's); default: hashed here.

    Raises:
        MeasurementFileError: ``source`` cannot be read.
    """
    when = (when or datetime.now(timezone.utc)).astimezone(timezone.utc)
    if source is None:
        meas = "Measurements: not read from a file (no hash)."
    else:
        meas = f"Measurements: {Path(source).name}, SHA-256 {digest or file_sha256(source)}."
    last = robot.model.names[robot.joint_ids[-1]]
    frames = ", ".join(frame_links)
    added = (f"Added: the measured point frame{'s' if len(frame_links) > 1 else ''} {frames} "
             f"(fixed to the child link of {last})." if frame_links else "")
    paragraphs = [
        f"{PROVENANCE_MARKER} {__version__} on {when:%Y-%m-%dT%H:%M:%SZ}.",
        meas,
        f"Calibrated: the xyz and rpy of the <origin> of the chain joints {', '.join(robot.joint_names)}. {added}",
        f"Nominal, as in {nominal_source(robot)}: everything else (links, inertials, visuals, "
        "collisions, joint axes and limits, the other joints and their origins). "
        + (tip if tip is not None else f"The tip link {robot.tip_frame} is not measured: its frame stays nominal "
           f"relative to the measured point{'s' if len(frame_links) > 1 else ''}."),
        *notes,
    ]
    wrap = dict(width=78, initial_indent="     ", subsequent_indent="     ",
                break_long_words=False, break_on_hyphens=False)
    body = "\n".join(textwrap.fill(p, **wrap) for p in paragraphs)
    return comment_safe(" " + body.lstrip() + " ")
