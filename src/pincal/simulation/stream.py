"""A sweep recorded as a stream: the joint's readings sampled at a fixed rate while it moves.

A device streaming at ``rate`` while the robot runs one sweep sees the
joint settle at the start (it arrived with an overshoot), stand still,
accelerate, cruise, decelerate past the end by the overshoot, come back,
and stand still again. Where it stands still the samples repeat.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["StreamProfile", "stream_readings"]


@dataclass(frozen=True)
class StreamProfile:
    """How a streamed sweep moves and is sampled.

    The move from start to end takes ``points / rate`` seconds (so about
    ``points`` samples are taken while the joint moves: ``points`` keeps its
    meaning of "samples across the arc"), with a trapezoidal speed profile
    whose ramps each take ``ramp`` of that time.

    Attributes:
        rate: Sampling rate of the device [Hz].
        dwell: Time the joint stands still at each end [s].
        overshoot: How far the joint passes each end before it settles back [rad].
        settle: Time to come back from the overshoot to the end [s].
        ramp: Fraction of the move's time spent accelerating (and as much decelerating).
    """

    rate: float = 100.0
    dwell: float = 2.0
    overshoot: float = float(np.deg2rad(0.2))
    settle: float = 0.2
    ramp: float = 0.2

    def __post_init__(self) -> None:
        if not (self.rate > 0 and self.dwell >= 0 and self.overshoot >= 0 and self.settle > 0
                and 0 < self.ramp <= 0.5):
            raise ValueError(f"invalid stream profile {self!r}: rate, settle > 0; dwell, overshoot >= 0; "
                             "0 < ramp <= 0.5")


def _settle(t: np.ndarray, duration: float, start: float, end: float) -> np.ndarray:
    """Half-cosine move from ``start`` to ``end`` in ``duration``, zero speed at both ends."""
    s = np.clip(t / duration, 0.0, 1.0)
    return start + (end - start) * 0.5 * (1.0 - np.cos(np.pi * s))


def _trapezoid(t: np.ndarray, duration: float, ramp: float, distance: float) -> np.ndarray:
    """Distance covered at time ``t`` by a trapezoidal speed profile that stops at ``distance``."""
    t = np.clip(t, 0.0, duration)
    t_r = ramp * duration
    v = distance / (duration - t_r)
    a = v / t_r
    return np.where(
        t < t_r, 0.5 * a * t**2,
        np.where(t <= duration - t_r, 0.5 * v * t_r + v * (t - t_r), distance - 0.5 * a * (duration - t) ** 2),
    )


def stream_readings(start: float, end: float, points: int, profile: StreamProfile = StreamProfile()) -> np.ndarray:
    """(K,) the swept joint's readings [rad], sampled at ``profile.rate``, for one sweep from
    ``start`` to ``end``.

    Phases: settle from ``start - overshoot`` (outside the arc) to ``start``; dwell; move to
    ``end + overshoot`` (trapezoidal speed, ``points / rate`` seconds); settle back to
    ``end``; dwell. Samples taken while the joint stands still are equal, bit for bit.
    """
    sense = 1.0 if end >= start else -1.0
    over = sense * profile.overshoot
    move = points / profile.rate
    phases = [  # (duration, function of the time in the phase)
        (profile.settle, lambda t: _settle(t, profile.settle, start - over, start)),
        (profile.dwell, lambda t: np.full_like(t, start)),
        (move, lambda t: start + _trapezoid(t, move, profile.ramp, end + over - start)),
        (profile.settle, lambda t: _settle(t, profile.settle, end + over, end)),
        (profile.dwell, lambda t: np.full_like(t, end)),
    ]
    total = sum(d for d, _ in phases)
    t = np.arange(int(np.floor(total * profile.rate)) + 1) / profile.rate
    out = np.empty_like(t)
    begin = 0.0
    for k, (duration, f) in enumerate(phases):
        last = k == len(phases) - 1
        sel = (t >= begin) & ((t <= begin + duration) if last else (t < begin + duration))
        out[sel] = f(t[sel] - begin)
        begin += duration
    return out
