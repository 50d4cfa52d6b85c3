"""One entry to the formats: read a target file by its format, write the compensated texts, and
the provenance comment they carry."""

from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

from .._version import __version__
from ..exports.provenance import file_sha256
from ..exports.result_dir import CALIBRATED_URDF, CalibrationResult
from .csvfile import compensated_csv, read_csv_targets
from .krl import read_krl, rewrite_krl
from .table import Compensation
from .targets import TargetProgram, format_of
from .urscript import read_urscript, rewrite_urscript

__all__ = ["output_paths", "program_texts", "provenance", "read_targets"]

_READERS = {"csv": read_csv_targets, "urscript": read_urscript, "krl": read_krl}


def read_targets(path: str | Path, joint_names: tuple[str, ...], format: str | None = None) -> TargetProgram:
    """The targets of ``path`` in ``format`` (default: from the file's name: ``targets.format_of``).

    Raises:
        TargetFileError: an unknown format, or the file breaks its format (file, line, cause).
    """
    return _READERS[format_of(path, format)](Path(path), tuple(joint_names))


def provenance(result: CalibrationResult, table: Compensation, when: datetime | None = None) -> str:
    """One line: what compensated the program, from which calibration, and what changed."""
    when = (when or datetime.now(timezone.utc)).astimezone(timezone.utc)
    urdf = result.directory / CALIBRATED_URDF
    tcp, frame = table.tcp
    return (f"Compensated by pincal {__version__} on {when:%Y-%m-%dT%H:%M:%SZ} for {urdf} (SHA-256 "
            f"{file_sha256(urdf)}), TCP {tcp}, {frame} frame: {int(table.changed.sum())} of {len(table)} "
            f"targets changed, {int(table.skipped.sum())} skipped; nothing else.")


def program_texts(table: Compensation, comment: str) -> tuple[str, ...]:
    """The compensated files' texts, one per file read (``TargetProgram.paths``), ``comment`` in each."""
    program = table.program
    if program.format == "csv":
        return (compensated_csv(table, comment),)
    if program.format == "urscript":
        return (rewrite_urscript(program, table.changed, table.readings, table.commanded, comment),)
    return rewrite_krl(program, table.changed, table.readings, table.commanded, comment, table.flags)


def output_paths(program: TargetProgram, out: str | Path) -> tuple[Path, ...]:
    """Where the compensated files go: ``out``, and for a KRL program with a ``.dat`` the ``.dat``
    of ``out``'s name beside it.

    Raises:
        ValueError: a KRL output whose name does not end in ``.src``.
    """
    out = Path(out)
    if program.format != "krl":
        return (out,)
    if out.suffix.lower() != ".src":
        raise ValueError(f"{out}: a KRL program is written as NAME.src (and NAME.dat beside it)")
    dat_suffix = ".DAT" if out.suffix == ".SRC" else ".dat"
    return (out, out.with_suffix(dat_suffix))[: len(program.paths)]
