"""Strike detection in a stick-tip track: the stroke minima where the tip's fall turns into a rebound.

A strike is a local minimum of the tip height that is

* the lowest point within ``min_interval`` on either side (so no stroke is counted twice),
* sharp: over a short window around it, a "V" (two straight lines meeting at the impact) fits the
  height better than a parabola (a smooth turnaround in the air), and
* fast: the tip arrives at ``min_speed`` or more,
* and, when the head height is known, at most ``height_tolerance`` above it.

The V fit also gives the impact time to a fraction of a frame and the approach speed.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..core.errors import UserError

#: Half-width of the window fitted around each candidate minimum [s].
FIT_WINDOW = 0.012
#: Sub-frame offsets (in frames) searched for the V's apex around the lowest sample.
_APEX_OFFSETS = np.linspace(-1.5, 1.5, 61)


@dataclass(frozen=True)
class Strikes:
    """Detected strikes, in time order; unpacks as ``times, positions, indices``.

    Attributes:
        times: Impact times [s], shape (strike_count,), to a fraction of a frame.
        positions: Tip positions at impact [m], shape (strike_count, 3); z is the V fit's apex.
        indices: Frame nearest to each impact, shape (strike_count,).
        speeds: Downward tip speed just before each impact [m/s], shape (strike_count,).
    """

    times: np.ndarray
    positions: np.ndarray
    indices: np.ndarray
    speeds: np.ndarray

    def __iter__(self) -> Iterator[np.ndarray]:
        return iter((self.times, self.positions, self.indices))


def _fit_v(heights: np.ndarray, rate: float) -> tuple[np.ndarray, ...]:
    """Least-squares fit of ``z = h + v_down·max(t0 − t, 0) + v_up·max(t − t0, 0)`` per window.

    Args:
        heights: Window heights [m], shape (candidates, 2k + 1), centred on the lowest sample.
        rate: Capture rate [Hz].

    Returns:
        apex offset from the centre [frames], apex height h [m], approach speed v_down [m/s],
        rebound speed v_up [m/s], residual sum of squares [m²]; each shape (candidates,).
    """
    half = heights.shape[1] // 2
    n = np.arange(-half, half + 1, dtype=np.float64)
    best = None
    for u in _APEX_OFFSETS:
        design = np.stack((np.ones_like(n), np.maximum(u - n, 0.0) / rate, np.maximum(n - u, 0.0) / rate), axis=1)
        coeffs = np.linalg.lstsq(design, heights.T, rcond=None)[0]
        residual = ((design @ coeffs - heights.T) ** 2).sum(axis=0)
        fit = np.vstack((np.full_like(residual, u), coeffs, residual))
        best = fit if best is None else np.where(residual < best[4], fit, best)
    return tuple(best)


def _parabola_residual(heights: np.ndarray) -> np.ndarray:
    """Residual sum of squares of a least-squares parabola through each window, shape (candidates,)."""
    half = heights.shape[1] // 2
    n = np.arange(-half, half + 1, dtype=np.float64)
    design = np.stack((np.ones_like(n), n, n * n), axis=1)
    coeffs = np.linalg.lstsq(design, heights.T, rcond=None)[0]
    return ((design @ coeffs - heights.T) ** 2).sum(axis=0)


def find_strikes(
    tip_positions: np.ndarray,
    rate: float,
    *,
    head_height: float | None = None,
    min_interval: float = 0.08,
    min_speed: float = 0.3,
    height_tolerance: float = 0.02,
) -> Strikes:
    """Find the strikes (stroke minima with a sharp velocity reversal) in a tip track.

    Args:
        tip_positions: Stick-tip positions [m], shape (frames, 3), z up, no NaN.
        rate: Capture rate [Hz].
        head_height: Height of the drum head [m]; when given, minima more than
            ``height_tolerance`` above it (strokes in the air) are ignored.
        min_interval: Shortest time between two strikes [s].
        min_speed: Slowest downward tip speed that counts as a strike [m/s].
        height_tolerance: How far above ``head_height`` an impact's tip may be [m] (tip radius,
            marker offset).

    Returns:
        :class:`Strikes`; ``times, positions, indices = find_strikes(...)`` unpacks it.
    """
    tip = np.asarray(tip_positions, dtype=np.float64)
    if tip.ndim != 2 or tip.shape[1] != 3:
        raise UserError(f"find_strikes: tip positions must have shape (frames, 3), got {tip.shape}")
    if not np.isfinite(tip).all():
        raise UserError("find_strikes: tip positions contain NaN; fill gaps first (fill_gaps)")
    if not rate > 0:
        raise UserError(f"find_strikes: rate must be a positive number of Hz, got {rate}")
    z = tip[:, 2]
    frames = z.shape[0]
    reach = max(1, round(min_interval * rate))
    half = max(2, round(FIT_WINDOW * rate))
    if frames < 2 * half + 1:
        return Strikes(np.zeros(0), np.zeros((0, 3)), np.zeros(0, dtype=np.int64), np.zeros(0))

    # Lowest within `reach` frames each side: strictly below everything before, at most after.
    padded = np.concatenate((np.full(reach, np.inf), z, np.full(reach, np.inf)))
    windows = np.lib.stride_tricks.sliding_window_view(padded, reach)
    before, after = windows[:frames].min(axis=1), windows[reach + 1 : reach + 1 + frames].min(axis=1)
    candidate = (z < before) & (z <= after)
    candidate[:half] = candidate[frames - half :] = False
    centre = np.flatnonzero(candidate)

    heights = np.lib.stride_tricks.sliding_window_view(z, 2 * half + 1)[centre - half]
    offset, apex, v_down, v_up, residual = _fit_v(heights, rate)
    keep = (v_down >= min_speed) & (v_up > 0.0) & (residual < _parabola_residual(heights))
    if head_height is not None:
        keep &= apex <= head_height + height_tolerance
    time = (centre + offset)[keep] / rate
    frame_times = np.arange(frames) / rate
    position = np.stack(
        (np.interp(time, frame_times, tip[:, 0]), np.interp(time, frame_times, tip[:, 1]), apex[keep]), axis=1
    )
    index = np.clip(np.rint(time * rate).astype(np.int64), 0, frames - 1)
    return Strikes(time, position, index, v_down[keep])
