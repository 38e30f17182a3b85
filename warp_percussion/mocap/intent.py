"""Strike intent: near each captured strike the reference follows the approach through the head.

A capture's lowest point is where the mallet pressed the head in and was thrown back: the rebound
is the head's doing, not the player's. A reference that tracks it well only grazes the simulated
head (and where the captured lowest points spread over centimetres, some never reach it). So
near each strike the tip reference is replaced by the captured approach carried on through the
head: the straight line through the strike's point at the contact level (the tip centre touching
the simulated head) with the captured approach velocity, from :data:`APPROACH_TIME` before the
impact until it lies :func:`follow_depth` below the contact level. Smooth blends of
:data:`BLEND_TIME` join it to the captured path on both sides. The simulated contact then stops
the tip and makes the rebound, at the captured speed, where the capture struck.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "APPROACH_TIME",
    "BLEND_TIME",
    "FOLLOW_TIME",
    "MIN_DEPTH",
    "approach_speed",
    "follow_depth",
    "follow_through",
    "follow_weight",
]

#: Time before the impact over which the reference is the approach line [s] (real strokes are set in
#: their last 12 ms).
APPROACH_TIME = 0.012
#: Time the reference keeps following the approach past the contact level [s]: the controller's lag
#: plus half a contact, so that the tip meets the head at the approach speed instead of being
#: slowed by its springs on the way.
FOLLOW_TIME = 0.025
#: Least depth below the contact level the reference reaches [m] (a stroke arriving mostly sideways
#: still presses the head).
MIN_DEPTH = 0.01
#: Length of each blend between the captured path and the approach line [s].
BLEND_TIME = 0.03


def follow_depth(normal_speed: np.ndarray) -> np.ndarray:
    """How far below the contact level [m] the reference follows an approach at ``normal_speed`` [m/s]."""
    return np.maximum(np.asarray(normal_speed, dtype=np.float64) * FOLLOW_TIME, MIN_DEPTH)


def _smoothstep(s: np.ndarray) -> np.ndarray:
    """0 → 1 with zero slope and curvature at both ends (quintic), for s in [0, 1] (clipped)."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


def follow_weight(t: np.ndarray, time: float, normal_speed: float) -> np.ndarray:
    """How much of the approach line the reference of a strike at ``time`` [s], approaching at
    ``normal_speed`` [m/s], takes at times ``t`` [s]: 0 (the captured path) to 1 (the line)."""
    follow = follow_depth(normal_speed) / normal_speed
    rise = _smoothstep((t - (time - APPROACH_TIME - BLEND_TIME)) / BLEND_TIME)
    fall = 1.0 - _smoothstep((t - (time + follow)) / BLEND_TIME)
    return np.minimum(rise, fall)


def follow_through(
    tips: np.ndarray,
    rate: float,
    *,
    times: np.ndarray,
    hands: np.ndarray,
    contacts: np.ndarray,
    velocities: np.ndarray,
    normal: np.ndarray,
) -> np.ndarray:
    """Tip paths whose strikes follow the approach through the head (see the module's description).

    Args:
        tips: Tip-centre paths [m], world frame, shape (frames, hand_count, 3).
        rate: Sampling rate [Hz].
        times: Strike (impact) times [s], shape (strike_count,).
        hands: Hand of each strike, shape (strike_count,).
        contacts: Tip centre touching the head at each strike [m], shape (strike_count, 3).
        velocities: Approach velocity at each strike [m/s], shape (strike_count, 3).
        normal: The head's outward normal, shape (3,).

    Returns:
        The new paths, shape (frames, hand_count, 3); frames where every :func:`follow_weight` is 0
        are the captured ones.
    """
    out = np.array(tips, dtype=np.float64)
    t = np.arange(out.shape[0]) / rate
    for time, hand, contact, velocity in zip(times, hands, contacts, velocities):
        weight = follow_weight(t, time, approach_speed(velocity, normal))[:, None]
        line = contact + np.outer(t - time, velocity)
        out[:, hand] = (1.0 - weight) * out[:, hand] + weight * line
    return out


def approach_speed(velocity: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Speed toward the head along its ``normal`` [m/s] of approach velocities, shape (..., 3) -> (...);
    at least 1 mm/s (a stroke that does not approach still presses the head :data:`MIN_DEPTH`)."""
    return np.maximum(-(np.asarray(velocity) @ normal), 1e-3)
