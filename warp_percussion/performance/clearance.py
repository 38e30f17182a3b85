"""Keeping the two sticks apart: the planner's rules, on the planned strokes (docs/play.md §2).

The kernel does not make the sticks push each other apart, so the plan keeps them apart (the
recorded motion is checked afterwards, :mod:`warp_percussion.sim.collisions`):

* **side by side on one piece**: each hand aims :data:`HAND_SPREAD` / 2 toward its own side of the
  note's place (along the surface, sideways), so that two hands alternating on a snare or a hi-hat
  never meet tip to tip;
* **the crossing stick rides over**: while one hand plays across the other (the right hand on the
  hi-hat while the left plays the snare), the other hand's strokes start from at most
  :data:`CROSSED_HEIGHT`, so that its stick stays under the crossing one instead of rising through it.

Which hand is over: the one that reaches farther across the player's middle (``-side · y``); the
other is under. Right on the hi-hat (y 0.3 m) and left on the snare (0.07 m): the right is over.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .strokes import Strokes

__all__ = ["CROSSED_HEIGHT", "CROSSED_WINDOW", "HAND_SPREAD", "keep_apart"]

HAND_SPREAD = 0.04
"""Distance [m] between the two hands' aim points on one piece."""

CROSSED_HEIGHT = 0.2
"""Highest preparation height [m] of the hand under a crossing stick (its loudest snare strokes
start from 0.39 m and their shaft would rise through the right stick at the hi-hat)."""

CROSSED_WINDOW = 0.1
"""A crossing stroke lowers the other hand's strokes whose rise, hold or fall lies within this [s] of it."""


def keep_apart(strokes: Strokes, ready: np.ndarray) -> Strokes:
    """``strokes`` with the two hands' aim points spread apart and the under hand's heights lowered.

    ``ready`` (limbs, 3) [m]: where each limb waits (its rest tip); the sign of a hand's y there is
    its own side (+y the player's left; a left-handed kit mirrors it).
    """
    hands = strokes.limb < 2
    if not hands.any():
        return strokes
    side = np.sign(ready[:2, 1])  # each hand's own side
    n = strokes.normal
    sideways = np.array([0.0, 1.0, 0.0]) - n[:, 1:2] * n  # world y along the surface
    sideways /= np.maximum(np.linalg.norm(sideways, axis=1, keepdims=True), 1e-12)
    offset = np.where(hands, 0.5 * HAND_SPREAD * side[np.minimum(strokes.limb, 1)], 0.0)
    point = strokes.point + offset[:, None] * sideways
    height = strokes.height.copy()
    y = point[:, 1] - ready[:2, 1].mean()  # sideways from the player's middle
    for over in (0, 1):  # the crossing hand, then the other way round (a loop over the two hands)
        mine, theirs = np.flatnonzero(strokes.limb == over), np.flatnonzero(strokes.limb == 1 - over)
        if not mine.size or not theirs.size:
            continue
        t_over, t_under = strokes.time[mine], strokes.time[theirs]
        # the other hand's place around each stroke: its strokes before and after it
        after = np.minimum(np.searchsorted(t_under, t_over), theirs.size - 1)
        before = np.maximum(after - 1, 0)
        # crossed and over: beyond the other hand, and farther across than the other hand is from the middle
        reach = -side[over] * y[mine]
        crossed = (reach > np.abs(y[theirs[before]])) | (reach > np.abs(y[theirs[after]]))
        # the other hand's strokes whose rise, hold or fall spans a crossing stroke's time ± the window
        t = t_over[crossed]
        first = np.minimum(np.searchsorted(t_under, t - CROSSED_WINDOW), theirs.size - 1)
        last = np.minimum(np.searchsorted(t_under, t + CROSSED_WINDOW), theirs.size - 1)
        count = last - first + 1
        lowered = theirs[np.repeat(first, count) + _ranks(count)]
        height[lowered] = np.minimum(height[lowered], CROSSED_HEIGHT)
    return replace(strokes, point=point, height=height)


def _ranks(count: np.ndarray) -> np.ndarray:
    """0, 1, …, c−1 for each c of ``count`` (k,), concatenated."""
    return np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
