"""The stereo mix of a kit: constant-power panning, the pan of a piece from its place, a limiter.

Pan ``p`` in [−1 (left), +1 (right)] sends a mono piece to ``(cos φ, sin φ)`` with
``φ = (p + 1) π / 4``: equal power at every pan, −3 dB each side at the centre. The limiter is a
gain envelope (no waveshaping): where the mix would exceed the ceiling, the gain falls to
``ceiling / |x|`` over a few milliseconds before the peak and recovers as long after it; away from
peaks it is exactly 1. Its gain is a moving average of a running minimum, which provably keeps
every sample at or below the ceiling (docs/sound.md).
"""

from __future__ import annotations

import numpy as np

from ..core.errors import UserError
from ..core.masks import true_runs

__all__ = ["LIMITER_TIME", "PAN_WIDTH", "limit", "pan_from_positions", "pan_gains"]

PAN_WIDTH = 0.8
"""Pan of the piece furthest to a side in :func:`pan_from_positions` (not hard left/right)."""

LIMITER_TIME = 0.003
"""Attack and release of the limiter's gain [s]."""


def pan_gains(pan: np.ndarray) -> np.ndarray:
    """Constant-power (left, right) gains of each pan in [−1, 1], shape (pieces, 2)."""
    pan = np.asarray(pan, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(pan)) or np.any(np.abs(pan) > 1.0):
        raise UserError(f"pan must lie in [-1 (left), +1 (right)], got {pan.tolist()}")
    angle = (pan + 1.0) * np.pi / 4.0
    return np.stack([np.cos(angle), np.sin(angle)], axis=1)


def pan_from_positions(y_world: np.ndarray, audience: bool = False) -> np.ndarray:
    """Pans of pieces from their world ``y`` [m] (``+y`` is to the player's left).

    The drummer's view (default) puts ``+y`` on the left channel (a right-handed kit's hi-hat on
    the left); the audience's mirrors it. The piece furthest from the kit's centre line (``y = 0``)
    gets ``±PAN_WIDTH``; all pieces at ``y = 0`` are centred.

    Returns:
        Pan of each piece in [−1, 1], shape (pieces,).
    """
    y = np.asarray(y_world, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(y)):
        raise UserError("piece positions contain NaN or infinite values")
    reach = float(np.max(np.abs(y), initial=0.0))
    side = 1.0 if audience else -1.0
    return side * PAN_WIDTH * y / reach if reach > 0 else np.zeros_like(y)


def limit(signal: np.ndarray, *, ceiling: float, sample_rate: float) -> tuple[np.ndarray, int]:
    """A stereo signal under ``ceiling`` by a smooth gain envelope.

    With ``w = LIMITER_TIME · sample_rate`` samples, the wanted gain ``g = min(1, ceiling / peak)``
    (peak over the channels) is replaced by the mean over ``±w`` of its minimum over ``±2w``; every
    term of that mean is at most ``g`` at the sample itself, so no sample exceeds the ceiling; farther
    than ``3w`` from any sample over the ceiling the gain is exactly 1.

    Args:
        signal: Shape (samples, channels).
        ceiling: Largest allowed |sample|, in (0, 1].
        sample_rate: [Hz].

    Returns:
        ``(limited, touched)``: the signal (float32, same shape) and the number of samples whose
        gain is below 1.
    """
    from scipy import ndimage

    peak = np.maximum.reduce(np.abs(signal), axis=1)
    wanted = np.minimum(1.0, ceiling / np.maximum(peak, 1e-30))
    if wanted.min(initial=1.0) >= 1.0:
        return signal.astype(np.float32), 0
    w = max(1, int(round(LIMITER_TIME * sample_rate)))
    reach = 3 * w  # the gain at a sample depends on ``wanted`` within ±reach only
    gain = np.ones_like(wanted)
    near = ndimage.maximum_filter1d(wanted < 1.0, 2 * reach + 1)
    for first, last in true_runs(near):  # the envelope where it can differ from 1, each run with its reach
        lo, hi = max(first - reach, 0), min(last + 1 + reach, wanted.shape[0])
        floor = ndimage.minimum_filter1d(wanted[lo:hi], 4 * w + 1, mode="nearest")
        part = np.minimum(ndimage.uniform_filter1d(floor, 2 * w + 1, mode="nearest"), wanted[lo:hi])
        part[ndimage.minimum_filter1d(floor, 2 * w + 1, mode="nearest") >= 1.0] = 1.0  # a mean of ones (no drift)
        gain[first : last + 1] = part[first - lo : last + 1 - lo]
    return (signal * gain[:, None]).astype(np.float32), int(np.count_nonzero(gain < 1.0))
