"""Writing a measurement file: full precision, atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..output import atomic_file
from .value import Measurements
from .syntax import HEADER_LINE

__all__ = ["write_measurements"]



def _format_rows(meas: Measurements) -> list[str]:
    """One text line per row, numbers as ``repr(float)`` (shortest exact round trip)."""
    n = meas.n_joints
    names = [meas.sweep_name(k) for k in range(-2, n)]
    labels = [names[k + 2] for k in meas.kind.tolist()]
    values = np.concatenate([meas.q, meas.points], axis=1).tolist()
    row_fmt = "%s," + ",".join(["%r"] * (n + 3))
    base_fmt = "base," + "," * n + "%r,%r,%r"
    return [
        base_fmt % tuple(v[n:]) if label == "base" else row_fmt % (label, *v)
        for label, v in zip(labels, values)
    ]


def write_measurements(meas: Measurements, path: str | Path,
                       comments: tuple[str, ...] = ()) -> None:
    """Write ``meas`` as a measurement file, atomically (temporary file, then rename).

    Numbers are written with full precision (``repr(float)``), so reading the
    file back gives the same floats. The comments are ``meas.comments`` then
    ``comments``, each on one ``# `` line.

    Raises:
        ValueError: A comment holds a line break.
    """
    path = Path(path)
    all_comments = (*meas.comments, *comments)
    if any("\n" in c or "\r" in c for c in all_comments):
        raise ValueError("a comment holds a line break; write one comment per line")
    header = ",".join(["sweep", *meas.joint_names, "x", "y", "z"])
    text = [HEADER_LINE, *(f"# {c}" for c in all_comments), header, *_format_rows(meas)]
    with atomic_file(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write("\n".join(text) + "\n")

