"""The measurement file (spec: pincal-measurements v1): the value, writing, reading."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["BASE", "POSE", "Measurements", "write_measurements"]

#: Row kinds besides sweeps (a sweep row's kind is its joint's chain index >= 0).
BASE = -1
POSE = -2

HEADER_LINE = "# pincal-measurements v1"


@dataclass(frozen=True, eq=False)
class Measurements:
    """All points of one calibration, in file order.

    Attributes:
        joint_names: (n,) chain joint names, base to tip.
        kind: (N,) int row kind: joint index 0..n-1 for a sweep row,
            ``BASE`` (-1) for a base-plane point, ``POSE`` (-2) for a pose row.
        q: (N, n) joint readings [rad]; NaN on base rows.
        points: (N, 3) measured points in the device frame [m].
        lines: (N,) 1-based line number of each row in its file (0 if made in memory).
        source: The file the rows came from, or ``"<memory>"``.
        comments: Comment lines of the file, without the leading ``#``.
    """

    joint_names: tuple[str, ...]
    kind: np.ndarray
    q: np.ndarray
    points: np.ndarray
    lines: np.ndarray
    source: str = "<memory>"
    comments: tuple[str, ...] = field(default=())

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def __len__(self) -> int:
        return len(self.kind)

    def sweep_rows(self, joint: int) -> np.ndarray:
        """Row indices of the sweep of chain joint ``joint`` (0-based)."""
        return np.flatnonzero(self.kind == joint)

    def base_rows(self) -> np.ndarray:
        """Row indices of the base-plane points."""
        return np.flatnonzero(self.kind == BASE)

    def pose_rows(self) -> np.ndarray:
        """Row indices of the pose (several joints moved) points."""
        return np.flatnonzero(self.kind == POSE)

    def subset(self, rows: np.ndarray) -> "Measurements":
        """The rows ``rows`` (indices or boolean mask) as a new value."""
        return Measurements(
            self.joint_names, self.kind[rows], self.q[rows], self.points[rows],
            self.lines[rows], self.source, self.comments,
        )

    def sweep_name(self, kind: int) -> str:
        """The ``sweep`` column text of a row kind."""
        if kind == BASE:
            return "base"
        if kind == POSE:
            return "pose"
        return self.joint_names[kind]


def _format_rows(meas: Measurements) -> list[str]:
    names = np.array([meas.sweep_name(k) for k in range(-2, meas.n_joints)], dtype=object)
    label = names[meas.kind + 2]
    out = []
    for lab, q, p in zip(label, meas.q, meas.points):
        qs = "" if lab == "base" else ",".join(repr(float(v)) for v in q)
        if lab == "base":
            qs = "," * (meas.n_joints - 1)
        out.append(f"{lab},{qs},{p[0]!r},{p[1]!r},{p[2]!r}")
    return out


def write_measurements(path: str | Path, meas: Measurements, comments: tuple[str, ...] = ()) -> None:
    """Write ``meas`` as a measurement file, atomically (temporary file, then rename).

    Numbers are written with full precision (``repr(float)``).
    """
    path = Path(path)
    header = ",".join(["sweep", *meas.joint_names, "x", "y", "z"])
    text = [HEADER_LINE, *(f"# {c}" for c in (*meas.comments, *comments)), header, *_format_rows(meas)]
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        tmp.write_text("\n".join(text) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
