"""Strike detection in a stick-tip track: the impacts, where the tip's approach to the head turns into a rebound.

Heights are measured along the head normal (the track's z; :func:`~.alignment.align_capture` turns
the capture so that z is the normal). An impact is a sample around which

* the velocity along the normal reverses (from toward the head to away from it) with a
  deceleration of at least :data:`MIN_DECELERATION`: the head stopped the tip (captured rebounds
  decelerate at 85-265 m/s², a turn in the air at a few m/s²). The deceleration is the larger of
  a "V" fit's velocity jump (two straight lines meeting at the impact: a hard head, a reversal
  within a frame) over twice :data:`FIT_WINDOW`, and the curvature of parabolas centred from the
  lowest sample to :data:`REBOUND_LAG` after it, averaged (a compliant head and mallet, a reversal
  over several frames: a slow stroke's rebound builds after its lowest point),
* the tip arrives at ``min_speed`` or more *in any direction* (a stroke may arrive mostly
  sideways, with a vertical speed of only 0.15 m/s), and moves toward the head just before (the V's
  approach side, or the approach line where the noise tilts a slow stroke's flat bottom),
* and, when the head height is known, the tip is at most ``height_tolerance`` above it.

Of impacts closer than ``min_interval`` (chatter: the tip bouncing on the head) the one with the
largest velocity jump is kept. The V fit also gives the impact time to a fraction of a frame and
the approach speed along the normal; a line through the approach frames gives the approach velocity.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..core.errors import UserError

__all__ = ["APPROACH_FIT", "APPROACH_WINDOW", "CaptureStrikes", "FIT_WINDOW", "MIN_DECELERATION", "REBOUND_LAG", "find_strikes"]

#: Half-width of the window fitted around each candidate impact [s].
FIT_WINDOW = 0.012
#: Least deceleration along the head normal of an impact [m/s²]: the jump of the normal velocity
#: (approach + rebound speed) over twice :data:`FIT_WINDOW`. A tap of 0.5 m/s each way just passes;
#: the turnaround of a stroke in the air (a smooth curve, far below) does not.
MIN_DECELERATION = 25.0
#: How long before the lowest point a contact may begin [s] (where the approach velocity is taken).
APPROACH_WINDOW = 0.04
#: Length of the approach a strike's approach velocity is fitted over, up to the contact's start [s]: real
#: strokes are set in their last 12 ms.
APPROACH_FIT = 0.012
#: How far after the lowest sample [s] the curvature is averaged (at least one frame): a slow stroke into a
#: compliant head and mallet (0.2 m/s, 100 m/s² at most) turns over the contact's second half, and 0.3 mm of
#: marker noise may put the lowest sample a frame before the turn.
REBOUND_LAG = 0.008
#: Sub-frame offsets (in frames) searched for the V's apex around the lowest sample.
_APEX_OFFSETS = np.linspace(-1.5, 1.5, 61)


@dataclass(frozen=True)
class CaptureStrikes:
    """Detected strikes, in time order; unpacks as ``times, positions, indices``.

    Attributes:
        times: Impact times [s], shape (strike_count,), to a fraction of a frame.
        positions: Tip positions at impact [m], shape (strike_count, 3); z is the V fit's apex.
        indices: Frame nearest to each impact, shape (strike_count,).
        speeds: Approach speed along the normal (downward) as each contact begins [m/s], shape (strike_count,).
        velocities: Approach velocity as each contact begins [m/s], shape (strike_count, 3).
        rebounds: Rebound speed along the normal just after each impact [m/s], shape (strike_count,).
    """

    times: np.ndarray
    positions: np.ndarray
    indices: np.ndarray
    speeds: np.ndarray
    velocities: np.ndarray
    rebounds: np.ndarray

    def __iter__(self) -> Iterator[np.ndarray]:
        return iter((self.times, self.positions, self.indices))

    @staticmethod
    def empty() -> CaptureStrikes:
        return CaptureStrikes(np.zeros(0), np.zeros((0, 3)), np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((0, 3)),
                       np.zeros(0))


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


def _parabola_acceleration(heights: np.ndarray, rate: float) -> np.ndarray:
    """Acceleration [m/s²] of a least-squares parabola through each window, shape (candidates,)."""
    half = heights.shape[1] // 2
    n = np.arange(-half, half + 1, dtype=np.float64)
    design = np.stack((np.ones_like(n), n, n * n), axis=1)
    coeffs = np.linalg.lstsq(design, heights.T, rcond=None)[0]
    return 2.0 * coeffs[2] * rate**2


def _approach_velocity(tip: np.ndarray, centre: np.ndarray, rate: float) -> np.ndarray:
    """Tip velocity as each contact begins [m/s], shape (candidates, 3).

    A compliant head and mallet decelerate the tip over tens of ms before its lowest sample
    ``centre``: the contact began at the last sample before it (within :data:`APPROACH_WINDOW`)
    whose upward acceleration along the normal was below :data:`MIN_DECELERATION` (second differences
    over 8 ms of frames, at least one). The velocity is the slope of the least-squares line through
    the :data:`APPROACH_FIT` before that sample (at least two samples), so it never reaches into the
    contact: a difference of two 250 Hz samples 8 ms apart carries 0.05 m/s of a 0.3 mm marker noise,
    a third of a 0.15 m/s stroke's normal speed (a line through four, 0.03 m/s).
    """
    step = max(1, round(0.008 * rate))
    frames = tip.shape[0]
    i = np.arange(frames)
    back, ahead = np.clip(i - step, 0, frames - 1), np.clip(i + step, 0, frames - 1)
    acceleration = (tip[ahead, 2] - 2.0 * tip[:, 2] + tip[back, 2]) * (rate / step) ** 2
    reach = max(1, round(APPROACH_WINDOW * rate))
    span = max(1, round(APPROACH_FIT * rate))
    lag = np.arange(-span, 1, dtype=np.float64)
    weights = (lag - lag.mean()) / np.sum((lag - lag.mean()) ** 2) * rate  # slope of the line, per sample
    out = np.empty((centre.size, 3))
    for k, c in enumerate(centre):
        onset = c
        while onset > max(c - reach, 0) and acceleration[onset] >= MIN_DECELERATION:
            onset -= 1
        out[k] = weights @ tip[np.clip(onset + lag.astype(int), 0, frames - 1)]
    return out


def _keep_strongest(times: np.ndarray, strength: np.ndarray, min_interval: float) -> np.ndarray:
    """Mask of the events kept when of any two closer than ``min_interval`` [s] only the stronger stays."""
    keep = np.zeros(times.size, dtype=bool)
    for k in np.argsort(-strength, kind="stable"):
        if not np.any(keep & (np.abs(times - times[k]) < min_interval)):
            keep[k] = True
    return keep


def find_strikes(
    tip_positions: np.ndarray,
    rate: float,
    *,
    head_height: float | None = None,
    min_interval: float = 0.08,
    min_speed: float = 0.3,
    height_tolerance: float = 0.02,
) -> CaptureStrikes:
    """Find the impacts (abrupt reversals of the velocity along the head normal) in a tip track.

    Args:
        tip_positions: Stick-tip positions [m], shape (frames, 3), z along the head normal, no NaN.
        rate: Capture rate [Hz].
        head_height: Height of the drum head [m]; when given, impacts more than
            ``height_tolerance`` above it are ignored.
        min_interval: Shortest time between two strikes [s].
        min_speed: Slowest approach speed (in any direction) that counts as a strike [m/s].
        height_tolerance: How far above ``head_height`` an impact's tip may be [m] (tip radius,
            marker offset, a head pressed in by a loud stroke).

    Returns:
        :class:`CaptureStrikes`; ``times, positions, indices = find_strikes(...)`` unpacks it.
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
    half = max(2, round(FIT_WINDOW * rate))
    if frames < 2 * half + 1:
        return CaptureStrikes.empty()

    # Candidates: samples lowest within the fit window (strictly below the samples before it).
    windows = np.lib.stride_tricks.sliding_window_view(z, 2 * half + 1)
    centre = half + np.flatnonzero((windows[:, half] < windows[:, :half].min(axis=1))
                                   & (windows[:, half] <= windows[:, half + 1 :].min(axis=1)))
    heights = windows[centre - half]
    offset, apex, v_down, v_up, _ = _fit_v(heights, rate)
    velocity = _approach_velocity(tip, centre, rate)
    # a jump within a frame (the V's, over the nominal window at any rate) or a reversal over several
    # (a compliant head and mallet, seen as the parabolas' mean curvature from the lowest sample to
    # REBOUND_LAG after it: a slow stroke's rebound builds over the contact's second half)
    lag = np.arange(max(1, round(REBOUND_LAG * rate)) + 1)
    later = windows[np.clip(centre[:, None] - half + lag, 0, windows.shape[0] - 1)]
    curvature = _parabola_acceleration(later.reshape(-1, 2 * half + 1), rate).reshape(later.shape[:2]).mean(axis=1)
    deceleration = np.maximum((v_down + v_up) / (2.0 * FIT_WINDOW), curvature)
    # toward the head before: the V's approach side, or the approach line (a slow stroke's flat bottom, where
    # the noise may tilt the V's last few samples)
    toward = (v_down > 0.0) | (velocity[:, 2] < 0.0)
    keep = (toward & (v_up > 0.0) & (deceleration >= MIN_DECELERATION)
            & (np.linalg.norm(velocity, axis=1) >= min_speed))
    if head_height is not None:
        keep &= apex <= head_height + height_tolerance
    time = (centre + offset) / rate
    keep[keep] = _keep_strongest(time[keep], (v_down + v_up)[keep], min_interval)
    time = time[keep]
    frame_times = np.arange(frames) / rate
    position = np.stack(
        (np.interp(time, frame_times, tip[:, 0]), np.interp(time, frame_times, tip[:, 1]), apex[keep]), axis=1
    )
    index = np.clip(np.rint(time * rate).astype(np.int64), 0, frames - 1)
    return CaptureStrikes(time, position, index, -velocity[keep, 2], velocity[keep], v_up[keep])
