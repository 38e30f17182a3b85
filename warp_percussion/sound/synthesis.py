"""The sound of the strikes: modal synthesis of the drum head, batched over variants, and WAV output.

Input contract (what the simulator's strike events provide), as flat arrays in :class:`HeadStrikes`:
for strike ``s``, its variant, onset time [s], polar position on the head ``(r [m], θ [rad])``
and a window of normal contact force [N] sampled at ``force_rate`` [Hz] from the onset (sample
``i`` is the force held over ``[i, i + 1) / force_rate`` after the onset, as a time-stepping
simulator applies it).

:func:`synthesize` runs every mode of every variant through the audio samples in Warp kernels
(:mod:`warp_percussion.kernels.modal`); the signal is the sum over modes of ``readout ·`` modal
velocity [m/s] as heard from the listener's azimuth, before any gain. :func:`normalize` picks one
gain for a whole batch, :func:`strike_clips` cuts a fixed-length clip per strike, and
:func:`write_wav` writes 16-bit or 32-bit float PCM.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..bodies.membrane import Membrane, ModeTable, mode_table, step_coefficients
from ..core.errors import UserError
from ..kernels.modal import MODE_LANES, evaluate_strike_gains, synthesize_mode_lanes

__all__ = [
    "DEFAULT_PEAK",
    "HeadStrikes",
    "SAMPLE_RATE",
    "half_sine_pulse",
    "normalize",
    "sample_count",
    "strike_clips",
    "strike_gains",
    "synthesize",
    "synthesize_modes",
]

SAMPLE_RATE = 48000
"""Default audio rate [Hz]."""

DEFAULT_PEAK = 10.0 ** (-1.0 / 20.0)
"""Default batch peak after normalisation: −1 dBFS."""


@dataclass(frozen=True)
class HeadStrikes:
    """A batch of strikes, flat over all variants.

    Attributes:
        variant: Variant of each strike, shape (strike_count,), int in [0, variant_count).
        time: Onset time [s] from the start of the run, shape (strike_count,), ≥ 0.
        r: Radial position on the head [m], shape (strike_count,), in [0, R].
        theta: Azimuth on the head [rad] from the world +x axis around +z, shape (strike_count,).
        force_window: Normal contact force [N] from the onset, sampled at ``force_rate``,
            shape (strike_count, window_length), float32; zero after the contact ends.
        force_rate: Rate of the force windows [Hz] (the simulation rate).
        variant_count: Number of variants (those with no strike stay silent).
    """

    variant: np.ndarray
    time: np.ndarray
    r: np.ndarray
    theta: np.ndarray
    force_window: np.ndarray
    force_rate: float
    variant_count: int

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "variant", np.asarray(self.variant, dtype=np.int32).reshape(-1))
        for name in ("time", "r", "theta"):
            set_(self, name, np.asarray(getattr(self, name), dtype=np.float64).reshape(-1))
        set_(self, "force_window", np.asarray(self.force_window, dtype=np.float32))
        count = self.count
        if self.force_window.ndim != 2 or self.force_window.shape[0] != count:
            raise UserError(
                f"strike force windows must have shape ({count}, window_length), got {self.force_window.shape}"
            )
        if any(getattr(self, name).shape != (count,) for name in ("time", "r", "theta")):
            raise UserError("strike variant, time, r and theta must all have shape (strike_count,)")
        if count and (self.variant.min() < 0 or self.variant.max() >= self.variant_count):
            raise UserError(
                f"strike variants must lie in [0, {self.variant_count}), got {self.variant.min()}..{self.variant.max()}"
            )
        for name, values in (("time", self.time), ("r", self.r), ("theta", self.theta), ("force", self.force_window)):
            if not np.all(np.isfinite(values)):
                raise UserError(f"strike {name} contains NaN or infinite values")
        if count and (self.time.min() < 0 or self.r.min() < 0):
            raise UserError("strike onset times and radii must be ≥ 0")
        if not (math.isfinite(self.force_rate) and self.force_rate > 0):
            raise UserError(f"force_rate must be a positive rate [Hz], got {self.force_rate}")

    @property
    def count(self) -> int:
        return int(self.variant.shape[0])


def half_sine_pulse(peak_force: float, contact_duration: float, *, force_rate: float, window_length: int) -> np.ndarray:
    """A half-sine contact force ``F = peak · sin(π t / duration)`` for ``0 ≤ t < duration``.

    Sample ``i`` is the force at ``t = (i + ½) / force_rate`` (the middle of the step it is held
    over); the impulse is ``2 · peak · duration / π`` [N·s].

    Returns:
        Force [N], shape (window_length,), float32, zero after the contact.
    """
    t = (np.arange(window_length) + 0.5) / force_rate
    pulse = peak_force * np.sin(np.pi * t / contact_duration)
    return np.where(t < contact_duration, pulse, 0.0).astype(np.float32)


def synthesize(
    membrane_or_list: Membrane | Sequence[Membrane],
    strikes: HeadStrikes,
    *,
    sample_rate: float = SAMPLE_RATE,
    duration: float,
    listener_azimuth: float = 0.0,
    device=None,
    thread_count: int | None = None,
) -> np.ndarray:
    """The sound of every variant's strikes.

    Args:
        membrane_or_list: One :class:`Membrane` (possibly a sweep with per-variant arrays) for
            all variants, or one single-variant membrane per variant.
        strikes: The batch (see :class:`HeadStrikes`).
        sample_rate: Audio rate [Hz]; every mode must lie below its Nyquist frequency.
        duration: Length of each signal [s].
        listener_azimuth: Azimuth of the listener around the drum axis [rad]; a strike at
            ``θ`` sounds mode ``(m, n)`` with weight ``cos m(θ − φ)``.
        device: Warp device (default: the current one).
        thread_count: CPU threads to shard variants across (default: all cores; CUDA uses one
            launch).

    Returns:
        Signal (surface velocity [m/s] weighted by the modes' readouts), shape (variant_count,
        sample_count) with ``sample_count = round(duration · sample_rate)``, float32.
    """
    table = mode_table(membrane_or_list, strikes.variant_count)
    return _synthesize_table(
        table,
        strikes,
        sample_rate=sample_rate,
        sample_count=sample_count(duration, sample_rate),
        listener_azimuth=listener_azimuth,
        device=device,
        thread_count=thread_count,
    )


def strike_clips(
    membrane_or_list: Membrane | Sequence[Membrane],
    strikes: HeadStrikes,
    *,
    clip_duration: float,
    pre_roll: float = 0.0,
    isolated: bool = True,
    sample_rate: float = SAMPLE_RATE,
    listener_azimuth: float = 0.0,
    device=None,
    thread_count: int | None = None,
) -> np.ndarray:
    """A fixed-length clip per strike, starting ``pre_roll`` seconds before its onset.

    Args:
        membrane_or_list: As for :func:`synthesize`.
        strikes: The batch.
        clip_duration: Length of each clip [s].
        pre_roll: Time kept before each onset [s].
        isolated: True: each clip holds that strike alone, on a head at rest. False: the clip is
            cut from its variant's whole signal, so earlier strikes still ringing are heard.
        sample_rate: Audio rate [Hz].
        listener_azimuth: As for :func:`synthesize`.
        device: Warp device.
        thread_count: As for :func:`synthesize`.

    Returns:
        Clips in the strikes' order, shape (strike_count, clip_sample_count), float32, in the
        same units as :func:`synthesize` (normalise the clips together with :func:`normalize`).
    """
    clip_samples = sample_count(clip_duration, sample_rate)
    pre_samples = int(round(pre_roll * sample_rate))
    onset_sample = np.floor(strikes.time * sample_rate).astype(np.int64)
    first_sample = onset_sample - pre_samples
    table = mode_table(membrane_or_list, strikes.variant_count)
    options = dict(sample_rate=sample_rate, listener_azimuth=listener_azimuth, device=device, thread_count=thread_count)
    if isolated:
        alone = HeadStrikes(
            variant=np.arange(strikes.count),
            time=strikes.time - first_sample / sample_rate,
            r=strikes.r,
            theta=strikes.theta,
            force_window=strikes.force_window,
            force_rate=strikes.force_rate,
            variant_count=strikes.count,
        )
        return _synthesize_table(table.take(strikes.variant), alone, sample_count=clip_samples, **options)
    total = int(first_sample.max(initial=0)) + clip_samples
    signal = _synthesize_table(table, strikes, sample_count=total, **options)
    clips = np.zeros((strikes.count, clip_samples), dtype=np.float32)
    for s in range(strikes.count):
        start = first_sample[s]
        keep = slice(max(0, -start), clip_samples)
        clips[s, keep] = signal[strikes.variant[s], start + keep.start : start + clip_samples]
    return clips


def normalize(signals: np.ndarray, *, peak: float = DEFAULT_PEAK, gain: float | None = None) -> tuple[np.ndarray, float]:
    """Scale a whole batch by one gain so that its loudest sample reaches ``peak`` (full scale 1).

    One gain for the batch keeps the relative loudness of variants (a pp and an ff strike stay
    apart) and guarantees that no sample exceeds ``peak``. A given ``gain`` (e.g. an earlier
    batch's, so that several batches of a sweep stay comparable) is applied as is.

    Args:
        signals: Any shape, e.g. (variant_count, sample_count).
        peak: Target peak, in (0, 1].
        gain: Fixed gain instead of the batch's own; refused if it would clip (exceed ±1).

    Returns:
        ``(scaled, gain)``: the scaled signals (float32, same shape) and the gain applied (1 for
        an all-silent batch).
    """
    if not 0 < peak <= 1:
        raise UserError(f"normalisation peak must lie in (0, 1], got {peak}")
    loudest = float(np.max(np.abs(signals), initial=0.0))
    if gain is None:
        gain = peak / loudest if loudest > 0 else 1.0
    elif not (math.isfinite(gain) and gain > 0):
        raise UserError(f"audio gain must be a positive number, got {gain}")
    elif loudest * gain > 1.0:
        raise UserError(f"gain {gain:.6g} would clip this batch (peak {loudest * gain:.3f} of full scale); "
                        f"at most {1.0 / loudest:.6g}")
    return (np.asarray(signals, dtype=np.float64) * gain).astype(np.float32), float(gain)


def sample_count(duration: float, sample_rate: float) -> int:
    if not (math.isfinite(duration) and duration > 0):
        raise UserError(f"audio duration must be positive [s], got {duration}")
    return int(round(duration * sample_rate))


def _synthesize_table(
    table: ModeTable,
    strikes: HeadStrikes,
    *,
    sample_rate: float,
    sample_count: int,
    listener_azimuth: float,
    device,
    thread_count: int | None,
) -> np.ndarray:
    """:func:`synthesize` from a prepared mode table."""
    if not (math.isfinite(sample_rate) and sample_rate > 0):
        raise UserError(f"audio sample rate must be positive [Hz], got {sample_rate}")
    top = float(table.frequency.max(initial=0.0))
    if top >= 0.5 * sample_rate:
        raise UserError(
            f"a mode at {top:.0f} Hz lies above the Nyquist frequency of {sample_rate:g} Hz audio; use fewer modes"
        )
    device = wp.get_device(device)
    table = table.padded(MODE_LANES)
    variant_count = table.variant_count
    if strikes.count == 0:
        return np.zeros((variant_count, sample_count), dtype=np.float32)

    order = np.lexsort((strikes.time, strikes.variant))
    variant = strikes.variant[order]
    time = strikes.time[order]
    sample = np.floor(time * sample_rate).astype(np.int64)
    offset = np.clip(time - sample / sample_rate, 0.0, np.nextafter(1.0 / sample_rate, 0.0))
    if sample.max() >= np.iinfo(np.int32).max:
        raise UserError("a strike onset lies beyond the range of 32-bit sample indices")
    strike_start = np.searchsorted(variant, np.arange(variant_count + 1)).astype(np.int32)
    transition, step_input = step_coefficients(table, 1.0 / sample_rate)

    def to_device(values, dtype):
        return wp.array(values, dtype=dtype, device=device)

    mode_transition = to_device(transition, wp.vec4d)
    mode_input = to_device(step_input, wp.vec2d)
    mode_readout = to_device(table.readout, wp.float64)
    strike_variant = to_device(variant, int)
    strike_sample = to_device(sample.astype(np.int32), int)
    strike_offset = to_device(offset, wp.float64)
    force_window = to_device(strikes.force_window[order], float)
    strike_gain = wp.zeros((strikes.count, table.mode_count), dtype=wp.float64, device=device)
    strike_gains(
        to_device(table.order, int),
        to_device(table.wavenumber, wp.float64),
        strike_variant,
        to_device(strikes.r[order], wp.float64),
        to_device(strikes.theta[order], wp.float64),
        strike_gain,
        listener_azimuth=listener_azimuth,
    )
    signal = wp.zeros((variant_count, sample_count), dtype=float, device=device)
    variant_strike_start = to_device(strike_start, int)

    def run(first: int, last: int) -> None:
        synthesize_modes(
            mode_transition[first:last],
            mode_input[first:last],
            mode_readout[first:last],
            variant_strike_start[first : last + 1],
            strike_sample,
            strike_offset,
            strike_gain,
            force_window,
            signal[first:last],
            sample_rate=sample_rate,
            force_rate=strikes.force_rate,
        )

    shard_count = 1 if device.is_cuda else max(1, min(thread_count or os.cpu_count() or 1, variant_count))
    bounds = np.linspace(0, variant_count, shard_count + 1).round().astype(int)
    if shard_count == 1:
        run(0, variant_count)
    else:
        with ThreadPoolExecutor(max_workers=shard_count) as pool:
            list(pool.map(run, bounds[:-1], bounds[1:]))
    return signal.numpy()


def strike_gains(
    mode_order: wp.array2d[int],
    mode_wavenumber: wp.array2d[wp.float64],
    strike_variant: wp.array[int],
    strike_r: wp.array[wp.float64],
    strike_theta: wp.array[wp.float64],
    strike_gain: wp.array2d[wp.float64],
    *,
    listener_azimuth: float = 0.0,
) -> None:
    """How strongly each strike drives each mode, as heard from the listener's azimuth.

    A force pressing the head at ``(r, θ)`` drives the ``cos mθ'`` and ``sin mθ'`` partners of mode
    ``(m, n)`` with ``−J_m(κ r)·(cos mθ, sin mθ)``; a listener (a far-field microphone) at azimuth
    ``φ`` hears ``cos mφ · x_cos + sin mφ · x_sin``. Both partners share frequency and decay, so by
    linearity the audio needs one oscillator per mode driven with gain
    ``−J_m(κ r) cos m(θ − φ)``. A centre strike (``r = 0``) gives 0 for every ``m ≥ 1``.

    Args:
        mode_order: Azimuthal order ``m`` of each mode, shape (variant_count, mode_count).
        mode_wavenumber: Radial wavenumber ``κ = j_mn / R`` [1/m], shape (variant_count, mode_count).
        strike_variant: Variant of each strike, shape (strike_count,).
        strike_r: Radial strike position [m], shape (strike_count,), within [0, R].
        strike_theta: Strike azimuth [rad] from the world +x axis, shape (strike_count,).
        strike_gain: Output, dimensionless gain, shape (strike_count, mode_count).
        listener_azimuth: Azimuth of the listener around the drum axis [rad].
    """
    wp.launch(
        evaluate_strike_gains,
        dim=strike_gain.shape,
        inputs=[mode_order, mode_wavenumber, wp.float64(listener_azimuth), strike_variant, strike_r, strike_theta],
        outputs=[strike_gain],
        device=strike_gain.device,
    )


def synthesize_modes(
    mode_transition: wp.array2d[wp.vec4d],
    mode_input: wp.array2d[wp.vec2d],
    mode_readout: wp.array2d[wp.float64],
    variant_strike_start: wp.array[int],
    strike_sample: wp.array[int],
    strike_offset: wp.array[wp.float64],
    strike_gain: wp.array2d[wp.float64],
    force_window: wp.array2d[float],
    signal: wp.array2d[float],
    *,
    sample_rate: float,
    force_rate: float,
) -> None:
    """Add the modal sound of a batch of strikes to ``signal``.

    One thread per variant and group of :data:`MODE_LANES` modes runs those modes through every
    audio sample with the exact zero-order-hold step (see the module docstring); the load at
    sample ``n`` is the sum over the variant's strikes whose force window covers it of
    ``gain · ⟨F⟩_n``, where ``⟨F⟩_n`` is the exact mean of the sample-and-hold contact force over
    ``[n, n + 1) / sample_rate`` (so strike impulses are kept exactly whatever the two rates).
    Sample ``n`` of the output is ``Σ_modes readout · v(n / sample_rate)``.

    HeadStrikes must be sorted by variant, then by onset sample; all windows have the same length, so
    the strikes sounding at any sample form one contiguous range.

    Args:
        mode_transition: ``A`` of each mode at the audio rate, shape (variant_count, mode_count),
            ``mode_count`` a multiple of :data:`MODE_LANES`.
        mode_input: ``B`` of each mode at the audio rate [m/N, m/(N·s)], shape (variant_count,
            mode_count).
        mode_readout: Weight of each mode's velocity in the output, shape (variant_count,
            mode_count); 0 (with ``A = B = 0``) marks a padded mode.
        variant_strike_start: First strike of each variant, shape (variant_count + 1,); strikes
            ``[start[v], start[v + 1])`` belong to variant ``v``. Absolute indices into the strike
            arrays, so a slice of the variant axis (a shard) needs no renumbering.
        strike_sample: Audio sample at or just before each onset, ``floor(t · sample_rate)``,
            shape (strike_count,).
        strike_offset: Onset time minus ``strike_sample / sample_rate`` [s], in
            ``[0, 1 / sample_rate)``, shape (strike_count,).
        strike_gain: From :func:`strike_gains`, shape (strike_count, mode_count).
        force_window: Normal contact force [N] from each onset, sample ``i`` held over
            ``[i, i + 1) / force_rate``, shape (strike_count, window_length).
        signal: Output, accumulated into, shape (variant_count, sample_count).
        sample_rate: Audio rate [Hz].
        force_rate: Rate of the force windows [Hz].
    """
    if mode_readout.shape[1] % MODE_LANES:
        raise ValueError(f"the mode axis ({mode_readout.shape[1]}) must be a multiple of MODE_LANES = {MODE_LANES}")
    window_length = force_window.shape[1]
    span = int(window_length * sample_rate // force_rate) + 2
    wp.launch(
        synthesize_mode_lanes,
        dim=(mode_readout.shape[1] // MODE_LANES, mode_readout.shape[0]),
        inputs=[
            mode_transition,
            mode_input,
            mode_readout,
            wp.float64(1.0 / sample_rate),
            variant_strike_start,
            strike_sample,
            strike_offset,
            strike_gain,
            force_window,
            wp.float64(force_rate),
            span,
        ],
        outputs=[signal],
        device=signal.device,
    )
