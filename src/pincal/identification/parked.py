"""Joints parked for the whole campaign: a chain joint whose angle is the same on every row.

A torso or a track axis is often held still while the arm is measured. Its angle never
changes, so the data do not see its axis: the link before it and the link after it move as
one body, and where the axis sits inside that body leaves every measured point unchanged.
Such a joint is not refused. The calibration holds its axis where the start put it (the
nominal axis, placed on the data: ``circle_point`` or ``pose_start``), as a convention, and
the calibrated model is exact at that reading and makes no claim about others (its
predicted accuracy is evaluated there).

A joint is parked when its model angle, on every row that has one (base rows have none), stays
within the lock tolerance (``measurements.LOCK_TOLERANCE``: a few encoder counts). A joint whose
angle is unknown on some row (a points-only sweep of it) moved.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..measurements import BASE, LOCK_TOLERANCE, Measurements
from ..util.arrays import distinct, median

__all__ = ["ParkedJoint", "find_parked"]

#: Rows read first, evenly spread: a joint whose angle spreads over more than the tolerance on them moved.
_SAMPLE = 1024


@dataclass(frozen=True)
class ParkedJoint:
    """A chain joint held at one angle for the whole campaign.

    Attributes:
        joint: Chain index (0-based).
        name: Its name.
        reading: The median of its model angles over the rows [rad]: where it was held.
        spread: Largest minus smallest of those angles [rad] (within the lock tolerance).
    """

    joint: int
    name: str
    reading: float
    spread: float

    @property
    def note(self) -> str:
        """In words, for the outputs."""
        return (f"held at reading {self.reading:.6g} rad for the whole campaign (spread {self.spread:.2g} rad): "
                "the data do not see its axis, which stays where the start put it (the nominal axis, "
                "placed on the data); the calibrated model holds at that reading")


def find_parked(meas: Measurements, tolerance: float = LOCK_TOLERANCE) -> tuple[ParkedJoint, ...]:
    """The joints of ``meas`` whose model angle stays within ``tolerance`` [rad] on every row
    but base rows (none where some row lacks the angle: a points-only sweep of it moved it).

    A joint that moves shows it on a few rows: only the joints that stay put on ``_SAMPLE`` evenly
    spread rows are read whole (a big file's readings are not copied for the joints that move)."""
    arm = np.flatnonzero(np.asarray(meas.kind) != BASE)
    if not len(arm):
        return ()
    sample = meas.q[arm[distinct(np.linspace(0, len(arm) - 1, min(len(arm), _SAMPLE)).astype(int))]]
    out = []
    for j in np.flatnonzero(sample.max(axis=0) - sample.min(axis=0) <= tolerance):  # NaN: moved
        readings = meas.q[arm, j]
        spread = float(readings.max() - readings.min())
        if spread <= tolerance:
            out.append(ParkedJoint(int(j), meas.joint_names[j], median(readings), spread))
    return tuple(out)
