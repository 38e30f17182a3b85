"""Cleaning of captured tracks: units, axes, unit sanity, gap filling and impact-preserving filtering.

Every function works on plain arrays with time along axis 0, so the readers (:mod:`.c3d`,
:mod:`.csv`, :mod:`.bvh`) share them for markers, rigid bodies and skeletons.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np

from ..core.errors import UserError
from ..core.masks import true_runs
from ..core.units import LENGTH_UNITS
from .strikes import find_strikes

__all__ = [
    "MAX_PLAUSIBLE_SPAN",
    "MAX_PLAUSIBLE_SPEED",
    "MocapWarning",
    "axes_matrix",
    "check_units",
    "fill_gaps",
    "frame_span",
    "lowpass",
    "smooth_preserving_impacts",
    "unit_scale",
]

#: Length units a capture may be written in, as metres per unit.

#: A capture whose positions (read as metres) span more than this is not a human performance [m].
MAX_PLAUSIBLE_SPAN = 20.0
#: ... or whose typical (95th percentile) marker speed exceeds this [m/s].
MAX_PLAUSIBLE_SPEED = 100.0


class MocapWarning(UserWarning):
    """Something in a capture was repaired (gaps filled); the message names frames and columns."""


def unit_scale(units: str, *, source: str) -> float:
    """Metres per unit of ``units`` (one of :data:`~warp_percussion.core.units.LENGTH_UNITS`)."""
    try:
        return LENGTH_UNITS[units]
    except KeyError:
        raise UserError(
            f"{source}: unknown units {units!r}; expected one of {', '.join(map(repr, LENGTH_UNITS))}"
        ) from None


def axes_matrix(*, up_axis: str = "z", handedness: str = "right") -> np.ndarray:
    """The signed permutation C, shape (3, 3), with ``world = C @ capture`` for a capture's axes.

    World axes are z up and right-handed. A left-handed capture has its third axis (y for z-up,
    z for y-up) negated first; a y-up capture is then turned +90° about x, so that
    ``(x, y, z) -> (x, -z, y)``. Horizontal heading is left to the alignment step.
    """
    if up_axis not in ("z", "y"):
        raise UserError(f"up_axis must be 'z' or 'y', got {up_axis!r}")
    if handedness not in ("right", "left"):
        raise UserError(f"handedness must be 'right' or 'left', got {handedness!r}")
    c = np.eye(3)
    if handedness == "left":
        c[2 if up_axis == "y" else 1] *= -1.0
    if up_axis == "y":
        c = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]) @ c
    return c


def frame_span(start: int, stop: int, rate: float) -> str:
    """Human-readable inclusive frame range ``start..stop`` with its times."""
    return f"frames {start}–{stop} (t = {start / rate:.3f}–{stop / rate:.3f} s)"


def check_units(positions: np.ndarray, rate: float, *, source: str, units_hint: str, line_of=None) -> None:
    """Raise :class:`UserError` if positions in metres are not a plausible human performance: a
    hint at the units that fit, or where none does (values far off in one place), the frame (and
    with ``line_of(frame)``, the file's line) farthest from the capture's median point.

    Args:
        positions: Positions [m], shape (frames, points, 3); NaN where missing.
        rate: Capture rate [Hz].
        source: File path for the message.
        units_hint: Where the units came from, e.g. ``"units='m'"`` or ``"POINT:UNITS = 'm'"``.
        line_of: The file line of a frame, where frames are lines.
    """
    flat = positions.reshape(positions.shape[0], -1, 3)
    if not np.isfinite(flat).any():
        return
    span = float(np.nanmax(np.nanmax(flat, axis=(0, 1)) - np.nanmin(flat, axis=(0, 1))))
    steps = np.linalg.norm(np.diff(flat, axis=0), axis=2) * rate
    steps = steps[np.isfinite(steps)]
    speed = float(np.percentile(steps, 95)) if steps.size else 0.0
    if span <= MAX_PLAUSIBLE_SPAN and speed <= MAX_PLAUSIBLE_SPEED:
        return
    # The unit that brings the span closest to a body's size (about 1 m).
    likely = min(("mm", "cm"), key=lambda u: abs(math.log10(max(span * LENGTH_UNITS[u], 1e-12))))
    if span * LENGTH_UNITS["mm"] > MAX_PLAUSIBLE_SPAN or repr(likely) in units_hint or not math.isfinite(span):
        offset = np.linalg.norm(flat - np.nanmedian(flat, axis=(0, 1)), axis=2)
        frame = int(np.unravel_index(np.nanargmax(np.where(np.isfinite(offset), offset, np.inf)), offset.shape)[0])
        where = f"frame {frame}" + (f" (line {line_of(frame)})" if line_of else "")
        raise UserError(
            f"{source}: with {units_hint} the positions span {span:.4g} m and move at {speed:.4g} m/s (95th "
            f"percentile), which no performer does (limits {MAX_PLAUSIBLE_SPAN:g} m, {MAX_PLAUSIBLE_SPEED:g} m/s) "
            f"and no length unit mends: the farthest point is at {where}, "
            f"t = {frame / rate:.3f} s; expected positions of one performance"
        )
    name = {"mm": "millimetres", "cm": "centimetres"}[likely]
    raise UserError(
        f"{source}: with {units_hint} the positions span {span:.4g} m and move at {speed:.4g} m/s "
        f"(95th percentile), which no performer does (limits {MAX_PLAUSIBLE_SPAN:g} m, "
        f"{MAX_PLAUSIBLE_SPEED:g} m/s); values look like {name}: pass units={likely!r}"
    )


def _contiguous(valid: np.ndarray, first: int, step: int, most: int = 4) -> list[int]:
    """Up to ``most`` consecutive valid frame indices from ``first`` on, moving by ``step``."""
    found = []
    i = first
    while 0 <= i < len(valid) and valid[i] and len(found) < most:
        found.append(i)
        i += step
    return found


def _fill_run(track: np.ndarray, valid: np.ndarray, start: int, stop: int, method: str) -> None:
    """Interpolate ``track[start:stop + 1]`` in place from the valid frames around it.

    ``cubic`` fits a cubic (least squares) to up to 4 contiguous valid frames on each side; with
    fewer than 2 on a side, or ``linear``, it joins the two neighbouring frames with a line.
    """
    before, after = start - 1, stop + 1
    left, right = _contiguous(valid, before, -1), _contiguous(valid, after, +1)
    gap = np.arange(start, stop + 1)
    if method == "cubic" and len(left) >= 2 and len(right) >= 2:
        known = np.array(sorted(left) + right)
        centre = 0.5 * (before + after)
        coeffs = np.polyfit(known - centre, track[known], deg=3)
        track[gap] = np.vander(gap - centre, 4) @ coeffs
    else:
        s = ((gap - before) / (after - before))[:, None]
        track[gap] = (1.0 - s) * track[before] + s * track[after]


def fill_gaps(
    values: np.ndarray,
    rate: float,
    *,
    names: Sequence[str],
    max_gap: int,
    method: str = "cubic",
    source: str,
) -> np.ndarray:
    """Fill short runs of missing frames; refuse long ones and ones at the capture's edges.

    A frame of a track is missing when any of its channels is NaN. Runs of at most ``max_gap``
    frames are interpolated (see :func:`_fill_run`) and reported in one :class:`MocapWarning`
    naming each track's columns and frames; longer runs, and runs touching the first or last frame
    (which cannot be interpolated), raise one :class:`UserError` listing them.

    Args:
        values: Tracks, shape (frames, tracks, channels).
        rate: Capture rate [Hz], for the times in messages.
        names: How each track is named in messages (e.g. ``"tip (TipX, TipY, TipZ)"``).
        max_gap: Longest run of missing frames that is filled.
        method: ``"cubic"`` or ``"linear"``.
        source: File path for messages.

    Returns:
        A filled copy of ``values``.
    """
    if method not in ("cubic", "linear"):
        raise UserError(f"gap_method must be 'cubic' or 'linear', got {method!r}")
    out = np.array(values, dtype=np.float64, copy=True)
    frames = out.shape[0]
    filled, refused = [], []
    for track, name in enumerate(names):
        valid = np.isfinite(out[:, track]).all(axis=1)
        for start, stop in true_runs(~valid):
            length = stop - start + 1
            where = f"{name}: {length} frame(s), {frame_span(start, stop, rate)}"
            if start == 0 or stop == frames - 1:
                refused.append(f"{where} at the {'start' if start == 0 else 'end'} of the capture")
            elif length > max_gap:
                refused.append(f"{where}, longer than max_gap = {max_gap}")
            else:
                _fill_run(out[:, track], valid, start, stop, method)
                filled.append(where)
    if refused:
        shown = "; ".join(refused[:5]) + (f"; and {len(refused) - 5} more" if len(refused) > 5 else "")
        raise UserError(
            f"{source}: cannot fill missing data in {shown}. Edge gaps cannot be interpolated: pass "
            f"frames=(start, stop) to read a range with data; raise max_gap to interpolate longer gaps; "
            f"or leave the marker out (markers=... / columns=...)"
        )
    if filled:
        shown = "; ".join(filled[:10]) + (f"; and {len(filled) - 10} more" if len(filled) > 10 else "")
        warnings.warn(f"{source}: filled {len(filled)} gap(s) by {method} interpolation: {shown}", MocapWarning, stacklevel=3)
    return out


def lowpass(values: np.ndarray, rate: float, cutoff: float) -> np.ndarray:
    """Zero-phase low-pass filter along axis 0: a second-order Butterworth run forward and backward
    (:func:`scipy.signal.filtfilt`, 4th-order roll-off).

    The ends are padded by odd reflection, which keeps the first and last samples (and the local
    slope there) in place.

    Args:
        values: Samples, shape (frames, ...).
        rate: Sampling rate [Hz].
        cutoff: -6 dB frequency of the forward-backward pair [Hz] (-3 dB of each pass).
    """
    from scipy.signal import butter, filtfilt

    x = np.asarray(values, dtype=np.float64)
    frames = x.shape[0]
    if frames < 2:
        return x.copy()
    if not 0.0 < cutoff < 0.5 * rate:
        raise UserError(f"filter cutoff must lie between 0 and half the capture rate ({0.5 * rate:g} Hz), got {cutoff}")
    b, a = butter(2, cutoff, fs=rate)
    return filtfilt(b, a, x, axis=0, padtype="odd", padlen=min(frames - 1, 3 * math.ceil(rate / cutoff)))


def smooth_preserving_impacts(
    positions: np.ndarray,
    rate: float,
    *,
    cutoff: float = 12.0,
    impacts: Sequence[float] | None = None,
) -> np.ndarray:
    """Low-pass positions between impacts without rounding the impacts off.

    A stroke's velocity reverses within a frame at the impact, which a low-pass filter would
    smear into a rounded, too-high bottom. The track is therefore cut at each impact and every
    stroke segment (the frames strictly on one side of the impact time) is filtered on its own by
    :func:`lowpass`; its odd-reflection ends keep the samples next to the impact, so the stroke
    minimum stays where it was measured while the noise in between is removed.

    Args:
        positions: Positions [m], shape (frames, 3) or (frames, tracks, 3); no NaN (fill gaps first).
        rate: Capture rate [Hz].
        cutoff: Filter cutoff [Hz] (see :func:`lowpass`).
        impacts: Impact times [s] shared by all tracks; by default each track's own strikes
            from :func:`~warp_percussion.mocap.strikes.find_strikes`.

    Returns:
        The filtered positions, same shape.
    """

    x = np.asarray(positions, dtype=np.float64)
    tracks = x.reshape(x.shape[0], -1, 3)
    if not np.isfinite(tracks).all():
        raise UserError("smooth_preserving_impacts: positions contain NaN; fill gaps first (fill_gaps)")
    last = x.shape[0] - 1
    out = np.empty_like(tracks)
    for t in range(tracks.shape[1]):
        times = find_strikes(tracks[:, t], rate).times if impacts is None else np.asarray(impacts, dtype=np.float64)
        frames = np.sort(times[(times > 0.0) & (times < last / rate)]) * rate
        starts = np.concatenate(([0], np.ceil(frames))).astype(int)
        stops = np.concatenate((np.floor(frames), [last])).astype(int)
        for start, stop in zip(starts, stops):
            out[start : stop + 1, t] = lowpass(tracks[start : stop + 1, t], rate, cutoff)
    return out.reshape(x.shape)
