"""Warnings for data that give a usable but ill-conditioned result.

Each warning is a ``PincalWarning`` carrying the number that makes it so.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import PincalWarning
from .calibration import Calibration

__all__ = ["MIN_ARC_DEG", "MIN_POINT_RADIUS", "MIN_SCALE_ERROR", "SCALE_SIGMAS", "WELL_DETERMINED_POINTS",
           "check_conditioning"]

#: A sweep shorter than this arc [deg] determines its axis poorly.
MIN_ARC_DEG = 30.0
#: A sweep with fewer points than this is weakly determined.
WELL_DETERMINED_POINTS = 8
#: The measured point closer than this to the last axis [m] fixes the last
#: frame poorly; a sweep circle smaller than this too (a near-singular lock).
MIN_POINT_RADIUS = 0.01
#: A joint whose turned angle differs from its reading by more than this
#: many σ and this ratio has a scale error.
SCALE_SIGMAS = 5.0
MIN_SCALE_ERROR = 1e-4


def check_conditioning(cal: Calibration) -> list[str]:
    """Warn (``PincalWarning``) about each ill-conditioned sweep; returns the messages."""
    messages = []
    for name, _, _, circle in cal.circles():
        arc = np.rad2deg(circle.arc)
        if arc < MIN_ARC_DEG:
            messages.append(f"sweep {name!r} covers {arc:.1f} deg (< {MIN_ARC_DEG:g} deg): "
                            "its axis is poorly determined")
        n = len(circle.residuals)
        if n < WELL_DETERMINED_POINTS:
            messages.append(f"sweep {name!r} has {n} points (< {WELL_DETERMINED_POINTS}): "
                            "its axis is weakly determined")
        if circle.radius < MIN_POINT_RADIUS:
            messages.append(
                f"sweep {name!r} traces a circle of radius {circle.radius * 1e3:.2f} mm "
                f"(< {MIN_POINT_RADIUS * 1e3:g} mm): the point is almost on that axis "
                "(near-singular lock configuration or fixture)"
            )
    for (name, _, _, _circle), (scale, std) in zip(cal.circles(), cal.joint_scales()):
        if abs(scale - 1.0) > max(SCALE_SIGMAS * std, MIN_SCALE_ERROR):
            messages.append(
                f"joint {name!r} turns {scale:.5f} times its reading (± {std:.1e}): "
                "an encoder-scale or gear-ratio error, which the geometric model cannot absorb, or the joint "
                "bending under a gravity torque that changes along the sweep (pincal identify --joint-errors "
                "compliance models that)"
            )
    for message in messages:
        warnings.warn(message, PincalWarning, stacklevel=3)
    return messages
