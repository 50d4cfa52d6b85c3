"""A URScript program that drives a Universal Robots arm through a campaign.

The program moves to the lock configuration, then to every row of the
campaign in order with ``movej`` (joint-space moves, as the campaign's
checks assume), waits ``dwell`` seconds for the arm to settle, and calls
``measure_point(i)``: the hook where the user triggers the tracker. As
written, the hook only logs (``textmsg``); replace its body with the
trigger (a digital output, a socket message to the tracker software...).
Rows whose straight move is not free (``Campaign.blocked``) are reached
through the lock configuration.

The readings are the URDF's; for the example-robot-data UR models (from
ROS-Industrial's ``ur_description``) those are the controller's own joint
angles. Check the first moves at low speed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import RobotModelError
from ..robot.model import is_universal_robot
from ..util.output import atomic_file
from .campaign import Campaign

__all__ = ["urscript_program", "write_urscript"]

def _vector(q: np.ndarray) -> str:
    return "[" + ", ".join(repr(float(v)) for v in q) + "]"


def urscript_program(
    campaign: Campaign, acceleration: float = 0.5, velocity: float = 0.3, dwell: float = 1.0,
) -> str:
    """The program's text.

    Args:
        campaign: The campaign of a UR arm.
        acceleration: Joint acceleration of every move [rad/s²].
        velocity: Joint speed of every move [rad/s].
        dwell: Wait after each move, before the measurement [s].

    Raises:
        RobotModelError: the campaign's robot is not a UR arm.
        ValueError: a non-positive acceleration or velocity, a negative dwell.
    """
    if not is_universal_robot(campaign.joint_names):
        raise RobotModelError(campaign.robot, "URScript is for Universal Robots arms only")
    if not (acceleration > 0 and velocity > 0 and dwell >= 0):
        raise ValueError(f"bad motion settings: a={acceleration!r}, v={velocity!r}, dwell={dwell!r}")
    move = f"a={acceleration!r}, v={velocity!r}"
    lock = _vector(campaign.lock)
    lines = [
        "def pincal_campaign():",
        f"  # pincal campaign for {campaign.robot}: {len(campaign)} points; joint readings [rad].",
        "  # Base-plane points are measured with the device, not by the robot.",
        "",
        "  # ---- MEASUREMENT HOOK ---------------------------------------------------",
        "  # Replace the body of measure_point with your tracker trigger",
        "  # (e.g. set_standard_digital_out(0, True), or socket_send_string to the tracker),",
        "  # and wait there until the measurement is taken.",
        "  def measure_point(i):",
        '    textmsg("pincal: measure point ", i)',
        "  end",
        "  # --------------------------------------------------------------------------",
        "",
        "  # Start from a place whence the straight joint move to the lock configuration is free.",
        f"  movej({lock}, {move})  # lock configuration",
    ]
    blocked = set(campaign.blocked)
    for i, q in enumerate(campaign.q):
        if i in blocked:
            lines.append(f"  movej({lock}, {move})  # via the lock configuration")
        lines += [
            f"  movej({_vector(q)}, {move})  # row {i + 1}: {campaign.label(i)}",
            f"  sleep({dwell!r})",
            f"  measure_point({i + 1})",
        ]
    lines += [
        f"  movej({lock}, {move})  # back to the lock configuration",
        '  textmsg("pincal: campaign done")',
        "end",
        "",
    ]
    return "\n".join(lines)


def write_urscript(path: str | Path, campaign: Campaign, **settings: float) -> None:
    """Write :func:`urscript_program` to ``path``, atomically (nothing written on error)."""
    text = urscript_program(campaign, **settings)
    with atomic_file(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write(text)
