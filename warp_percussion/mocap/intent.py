"""Strike intent: near each captured strike the reference follows the approach through the head.

A capture's lowest point is where the mallet pressed the head in and was thrown back: the rebound
is the head's doing, not the player's. A reference that tracks it well only grazes the simulated
head (and where the captured lowest points spread over centimetres, some never reach it). So
near each strike the tip reference is changed in two ways:

* **Level.** Each stroke is carried along the head normal by its lowest point's height above the
  simulated contact level (the tip centre touching the head), so that it meets the simulated head
  where and when the capture struck. The shift rises over :data:`LEVEL_TIME` before the approach
  line's blend and falls over :data:`LEVEL_TIME` after it (quintics: no velocity or acceleration
  added at either end), so the approach keeps its captured speed at the head; where two strikes'
  ramps overlap, the shift passes from one stroke's to the next's.
* **Through the head.** From :data:`APPROACH_TIME` before the impact the reference is the captured
  approach carried on through the head: the straight line through the strike's point at the
  contact level with the captured approach velocity, until :data:`FOLLOW_TIME` after the impact
  (the controller's lag plus the part of a contact that stops the tip), then back to the
  captured rebound. Blends of :data:`BLEND_TIME` join the line to the (shifted) captured path.
  The line starts early enough for the tip's transient from the blend to die out before the head:
  a stroke arriving at 0.2 m/s along the normal is within 20 % of it only if the tip's normal
  velocity is right to 4 cm/s.

* **Clear of the drum between strikes.** From the end of each strike's line until the next strike's
  level ramp (:func:`clear_weight`) the reference keeps at least :data:`CLEARANCE` from the
  simulated head and hoop (:func:`drum_top`) wherever it passes over them: a soft floor along the
  normal that leaves tips twice that far or more as they are. A timpani mallet's rebound comes
  back toward the head (the shaft's flex, the wrist) to within a centimetre or two of *its*
  stroke's lowest point; with the lowest points spread over centimetres and the level shift gone
  140 ms after the impact, that return lay up to 15 mm below the one simulated head plane, and
  the loop drove the tip onto the head: strikes the capture does not have, one to four per
  capture-like take whose returns end 1-2 cm above their lowest points
  (tests/mocap/capture_fixtures.py, ``Style.bounce``), in both modes.

The simulated contact then stops the tip and makes the rebound, at the captured speed, where
the capture struck; away from the strikes (:func:`level_weight` and
:func:`line_weight` both 0) the reference is the
captured path, lifted only where it comes within twice :data:`CLEARANCE` of the drum.
"""

from __future__ import annotations

import numpy as np

from ..bodies.drum import Drum

__all__ = [
    "APPROACH_TIME",
    "BLEND_TIME",
    "CLEARANCE",
    "FOLLOW_TIME",
    "LEVEL_TIME",
    "clear_weight",
    "drum_top",
    "follow_through",
    "level_weight",
    "line_weight",
    "window",
]

#: Time before the impact from which the reference is the approach line [s] (real strokes are set
#: in their last 12 ms; the tip settles on the line over the rest).
APPROACH_TIME = 0.03
#: Time after the impact the reference keeps following the approach line [s].
FOLLOW_TIME = 0.010
#: Length of each blend between the captured path and the approach line [s].
BLEND_TIME = 0.03
#: Length of each ramp of the level shift [s], before the approach line's blend and after it.
LEVEL_TIME = 0.1
#: Least height [m] of the reference's tip centre above the simulated drum (head or hoop) between strikes.
CLEARANCE = 0.01


def _smoothstep(s: np.ndarray) -> np.ndarray:
    """0 → 1 with zero slope and curvature at both ends (quintic), for s in [0, 1] (clipped)."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


def window(t: np.ndarray, start: float, end: float, ramp: float) -> np.ndarray:
    """1 on [start, end], quintic ramps of ``ramp`` [s] outside it, 0 beyond."""
    return np.minimum(_smoothstep((t - (start - ramp)) / ramp), 1.0 - _smoothstep((t - end) / ramp))


def level_weight(t: np.ndarray, time: float) -> np.ndarray:
    """How much of a strike at ``time`` [s]'s level shift the reference takes at times ``t`` [s]: 0 (the
    captured path) to 1."""
    return window(t, time - APPROACH_TIME - BLEND_TIME, time + FOLLOW_TIME + BLEND_TIME, LEVEL_TIME)


def line_weight(t: np.ndarray, time: float) -> np.ndarray:
    """How much of a strike at ``time`` [s]'s approach line the reference takes at times ``t`` [s]: 0 (the
    (shifted) captured path) to 1."""
    return window(t, time - APPROACH_TIME, time + FOLLOW_TIME, BLEND_TIME)


def clear_weight(t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """How much the floor :data:`CLEARANCE` from the drum holds at times ``t`` [s] for strikes at ``times``
    [s]: 0 from each strike's level ramp (:func:`level_weight`'s start) to the end of its line
    (:func:`line_weight`'s full weight), 1 away from them, quintic ramps of :data:`BLEND_TIME`."""
    held = [window(t, time - APPROACH_TIME - BLEND_TIME - LEVEL_TIME, time + FOLLOW_TIME + BLEND_TIME, BLEND_TIME)
            for time in times]
    return 1.0 - np.max(held, axis=0, initial=0.0)


def drum_top(drum: Drum, rho: np.ndarray, tip_radius: float) -> np.ndarray:
    """Lowest height [m] above ``drum``'s head plane of a tip centre (a sphere of ``tip_radius`` [m]) at
    ``rho`` [m] from the head's axis that touches neither the head disk nor the hoop (the torus of
    ``rim_radius`` about a circle ``radius + rim_radius`` wide, ``rim_height`` up): shape of ``rho``,
    -inf where the tip is over neither."""
    rho = np.asarray(rho, dtype=np.float64)
    across = (drum.rim_radius + tip_radius) ** 2 - (rho - drum.radius - drum.rim_radius) ** 2
    hoop = np.where(across >= 0.0, drum.rim_height + np.sqrt(np.clip(across, 0.0, None)), -np.inf)
    return np.maximum(np.where(rho <= drum.radius, tip_radius, -np.inf), hoop)


def _lift(height: np.ndarray) -> np.ndarray:
    """How far [m] a tip ``height`` [m] above the drum is raised to keep :data:`CLEARANCE` ``C``: to the soft floor
    ``C + h²/4C`` below ``2C`` (continuous in value and slope there), to ``C`` from under the surface, none above."""
    h = np.minimum(height, 2.0 * CLEARANCE)
    return CLEARANCE + np.clip(h, 0.0, None) ** 2 / (4.0 * CLEARANCE) - h


def follow_through(
    tips: np.ndarray,
    rate: float,
    *,
    times: np.ndarray,
    hands: np.ndarray,
    lowest: np.ndarray,
    contacts: np.ndarray,
    velocities: np.ndarray,
    normal: np.ndarray,
    drum: Drum | None = None,
) -> np.ndarray:
    """Tip paths whose strikes meet the simulated head and follow the approach through it (see the
    module's description).

    Args:
        tips: Tip-centre paths [m], world frame, shape (frames, hand_count, 3).
        rate: Sampling rate [Hz].
        times: Strike (impact) times [s], shape (strike_count,).
        hands: Hand of each strike, shape (strike_count,).
        lowest: The captured tip centre at each impact (its lowest point) [m], shape (strike_count, 3).
        contacts: Tip centre touching the head at each strike [m], shape (strike_count, 3).
        velocities: Approach velocity at each strike [m/s], shape (strike_count, 3).
        normal: The head's outward normal, shape (3,).
        drum: The simulated drum: between strikes the reference keeps :data:`CLEARANCE` from its head and
            hoop (:func:`drum_top` of a tip that much bigger) where it passes over them; default: above the
            contact level everywhere.

    Returns:
        The new paths, shape (frames, hand_count, 3); frames where :func:`level_weight` and
        :func:`line_weight` are 0 for every strike are the captured ones, lifted where they come within
        twice :data:`CLEARANCE` of the drum.
    """
    out = np.array(tips, dtype=np.float64)
    t = np.arange(out.shape[0]) / rate
    for hand in np.unique(hands):
        mine = hands == hand
        weights = np.array([level_weight(t, time) for time in times[mine]]).reshape(-1, t.size)
        heights = (lowest[mine] - contacts[mine]) @ normal  # each stroke's lowest point above the contact level
        shift = heights @ weights / np.maximum(weights.sum(axis=0), 1.0)
        out[:, hand] -= np.outer(shift, normal)
    for time, hand, contact, velocity in zip(times, hands, contacts, velocities):
        weight = line_weight(t, time)
        line = contact + np.outer(t - time, velocity)
        out[:, hand] = (1.0 - weight[:, None]) * out[:, hand] + weight[:, None] * line
    if times.size == 0:
        return out
    level = float(np.mean(contacts @ normal))  # the tip centre touching the head, along the normal
    if drum is None:
        height = out @ normal - level
    else:
        local = drum.head_coordinates(out)  # the height above the surface C from the drum (a soft tip C bigger)
        rho, tip_radius = np.hypot(local[..., 0], local[..., 1]), level - drum.center @ normal
        height = local[..., 2] - drum_top(drum, rho, tip_radius + CLEARANCE) + CLEARANCE
    for hand in range(out.shape[1]):
        out[:, hand] += np.outer(clear_weight(t, times[hands == hand]) * _lift(height[:, hand]), normal)
    return out

