"""Stick–stick collisions of a recorded run, found on the host from the sticks' tip and butt paths.

The simulator does not make the two sticks push each other apart; this check makes sure that they do
not pass through each other silently. Each stick is the segment from its butt to its tip with the
shaft's radius; two sticks collide at a frame where their segments come closer than the sum of the
radii, or between two frames where their axes pass through each other (the closest points lie inside
both segments at both frames and the vector between them turns round: a fast stick can cross the
other within one recorded frame). Consecutive colliding frames of one pair form one episode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..core.masks import true_runs

__all__ = ["StickCollisions", "find_stick_collisions", "segment_distance"]

if TYPE_CHECKING:  # pandas is imported where a table is built (it is slow to import)
    import pandas as pd


@dataclass(frozen=True)
class StickCollisions:
    """Stick–stick collision episodes of a run.

    Attributes:
        events: One row per episode: ``variant``, ``hand_a``, ``hand_b`` (the two sticks' hands),
            ``first_frame``, ``last_frame`` (recorded frames, inclusive), ``start_time``,
            ``end_time`` [s], ``min_distance`` [m] (closest approach of the two axes; below the sum
            of the radii, 0 where they passed through each other between frames), ``time_of_min`` [s].
        count: Episodes per variant, shape (variant_count,), int.
        clearance: Least gap [m] between the sticks' surfaces (axis distance minus the two radii) per
            variant and frame, over the pairs, shape (variant_count, frame_count); negative where they
            overlap, minus the radii where they passed through each other since the frame before.
    """

    events: pd.DataFrame
    count: np.ndarray
    clearance: np.ndarray

    @property
    def closest(self) -> np.ndarray:
        """Each variant's closest approach [m] between the sticks' surfaces, (variant_count,) (inf: no frames or one stick)."""
        return self.clearance.min(axis=1, initial=np.inf)


def segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Shortest distance [m] between segments ``p0–p1`` and ``q0–q1``, each shape (..., 3) -> (...)."""
    return np.linalg.norm(_closest(p0, p1, q0, q1)[2], axis=-1)


def _closest(p0, p1, q0, q1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The closest points' parameters ``s`` on ``p0–p1`` and ``t`` on ``q0–q1`` (...), and the vector
    between them [m] (..., 3): the clamped closest-point method (Ericson, *Real-Time Collision
    Detection*, §5.1.9), vectorised."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = np.einsum("...i,...i", d1, d1)
    e = np.einsum("...i,...i", d2, d2)
    f = np.einsum("...i,...i", d2, r)
    c = np.einsum("...i,...i", d1, r)
    b = np.einsum("...i,...i", d1, d2)
    tiny = 1e-18
    denom = a * e - b * b
    s = np.where(denom > tiny, np.clip((b * f - c * e) / np.maximum(denom, tiny), 0.0, 1.0), 0.0)
    t = (b * s + f) / np.maximum(e, tiny)
    # t outside [0, 1]: clamp it and recompute s for that end of the second segment
    s = np.where(t < 0.0, np.clip(-c / np.maximum(a, tiny), 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / np.maximum(a, tiny), 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    return s, t, (p0 + s[..., None] * d1) - (q0 + t[..., None] * d2)


def find_stick_collisions(time: np.ndarray, tip: np.ndarray, butt: np.ndarray, radius) -> StickCollisions:
    """Find the frames where two sticks overlap.

    Args:
        time: Frame times [s], shape (frame_count,).
        tip: Stick-tip centres [m], shape (variant_count, frame_count, hand_count, 3).
        butt: Stick-butt ends [m], same shape.
        radius: Shaft radius [m] of each stick, shape (hand_count,) or (variant_count, hand_count).

    Returns:
        :class:`StickCollisions`; no rows (and zero counts) for a one-handed run.
    """
    tip, butt = np.asarray(tip, dtype=np.float64), np.asarray(butt, dtype=np.float64)
    variants, _, hands, _ = tip.shape
    radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (variants, hands))
    rows = []
    clearance = np.full(tip.shape[:2], np.inf)
    for a in range(hands):
        for b in range(a + 1, hands):
            s, t, gap = _closest(butt[:, :, a], tip[:, :, a], butt[:, :, b], tip[:, :, b])  # (V, F)
            inside = (s > 0.0) & (s < 1.0) & (t > 0.0) & (t < 1.0)
            passed = np.zeros_like(inside)
            passed[:, 1:] = inside[:, 1:] & inside[:, :-1] & (np.einsum("vfi,vfi->vf", gap[:, 1:], gap[:, :-1]) < 0.0)
            distance = np.where(passed, 0.0, np.linalg.norm(gap, axis=-1))
            reach = (radius[:, a] + radius[:, b])[:, None]
            clearance = np.minimum(clearance, distance - reach)
            touching = distance < reach
            for v in np.flatnonzero(touching.any(axis=1)):
                for first, last in true_runs(touching[v]):
                    k = first + int(np.argmin(distance[v, first : last + 1]))
                    rows.append((int(v), a, b, int(first), int(last), float(time[first]), float(time[last]),
                                 float(distance[v, k]), float(time[k])))
    columns = ["variant", "hand_a", "hand_b", "first_frame", "last_frame", "start_time", "end_time",
               "min_distance", "time_of_min"]
    import pandas as pd

    events = pd.DataFrame(rows, columns=columns).sort_values(["variant", "start_time"], ignore_index=True)
    count = np.bincount(events["variant"].to_numpy(dtype=np.int64), minlength=variants)
    return StickCollisions(events=events, count=count, clearance=clearance)
