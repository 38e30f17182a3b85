"""The sound of the strikes: modal synthesis of the drum head, batched over variants, and WAV output.

Input contract (what the simulator's strike events provide), as flat arrays in :class:`Strikes`:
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

import json
import math
import os
import struct
import wave
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import warp as wp

from .errors import UserError
from .files import temporary_sibling
from .kernels import modal
from .membrane import TUNING_KEYS, Membrane, ModeTable, mode_table, step_coefficients

SAMPLE_RATE = 48000
"""Default audio rate [Hz]."""

DEFAULT_PEAK = 10.0 ** (-1.0 / 20.0)
"""Default batch peak after normalisation: −1 dBFS."""


@dataclass(frozen=True)
class Strikes:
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
    strikes: Strikes,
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
        strikes: The batch (see :class:`Strikes`).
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
        sample_count=_sample_count(duration, sample_rate),
        listener_azimuth=listener_azimuth,
        device=device,
        thread_count=thread_count,
    )


def strike_clips(
    membrane_or_list: Membrane | Sequence[Membrane],
    strikes: Strikes,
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
    clip_samples = _sample_count(clip_duration, sample_rate)
    pre_samples = int(round(pre_roll * sample_rate))
    onset_sample = np.floor(strikes.time * sample_rate).astype(np.int64)
    first_sample = onset_sample - pre_samples
    table = mode_table(membrane_or_list, strikes.variant_count)
    options = dict(sample_rate=sample_rate, listener_azimuth=listener_azimuth, device=device, thread_count=thread_count)
    if isolated:
        alone = Strikes(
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


def write_wav(path: str | os.PathLike, signal: np.ndarray, sample_rate: int, *, sample_format: str = "int16") -> Path:
    """Write a mono signal in full-scale units (±1) as a WAV file.

    Args:
        path: Output file.
        signal: Samples, shape (sample_count,); normalise first (:func:`normalize`).
        sample_rate: Audio rate [Hz], an integer.
        sample_format: ``"int16"`` (16-bit PCM, via the stdlib :mod:`wave`; samples beyond ±1
            are refused) or ``"float32"`` (32-bit IEEE float, WAVE format 3).

    Returns:
        The path written.
    """
    signal = np.asarray(signal)
    if signal.ndim != 1:
        raise UserError(f"write_wav takes one mono signal of shape (sample_count,), got {signal.shape}")
    if not np.all(np.isfinite(signal)):
        raise UserError("the signal contains NaN or infinite samples")
    if int(sample_rate) != sample_rate or sample_rate <= 0:
        raise UserError(f"WAV sample rate must be a positive integer [Hz], got {sample_rate}")
    path = Path(path)
    if sample_format == "int16":
        if np.max(np.abs(signal), initial=0.0) > 1.0:
            raise UserError(f"{path}: samples exceed full scale (±1); normalise the signal before writing 16-bit PCM")
        pcm = np.round(signal.astype(np.float64) * 32767.0).astype("<i2")
        with wave.open(str(path), "wb") as out:
            out.setnchannels(1)
            out.setsampwidth(2)
            out.setframerate(int(sample_rate))
            out.writeframes(pcm.tobytes())
    elif sample_format == "float32":
        data = signal.astype("<f4").tobytes()
        fmt = struct.pack("<HHIIHHH", 3, 1, int(sample_rate), int(sample_rate) * 4, 4, 32, 0)
        fact = struct.pack("<I", signal.size)
        chunks = b"fmt " + struct.pack("<I", len(fmt)) + fmt
        chunks += b"fact" + struct.pack("<I", len(fact)) + fact
        chunks += b"data" + struct.pack("<I", len(data)) + data + b"\0" * (len(data) % 2)
        path.write_bytes(b"RIFF" + struct.pack("<I", 4 + len(chunks)) + b"WAVE" + chunks)
    else:
        raise UserError(f"WAV sample format must be 'int16' or 'float32', got {sample_format!r}")
    return path


AUDIO_SUMMARY = "audio.json"
"""What :func:`write_run_audio` writes next to the WAV files: gain, rate and each variant's mode table."""

SIGNAL_UNITS = "modal surface velocity [m/s] (sum over modes of readout x modal velocity), before the gain"
"""Units of unnormalised signals (:func:`synthesize`, :func:`render_run`, :func:`run_strike_clips`)."""


def run_strikes(result, variants: Sequence[int] | None = None) -> tuple[Strikes, np.ndarray]:
    """The head strikes of a run's variants as a :class:`Strikes` batch.

    Each strike row of ``result.strikes`` on the head (rim shots do not drive the membrane; the
    hoop's sound is not modelled) becomes one strike at its simulated onset and polar point, with
    its simulated normal-force window ``result.strike_forces`` at ``result.info["force_rate"]``.

    Args:
        result: A :class:`~warp_percussion.run.RunResult` (fresh, or from
            :func:`~warp_percussion.rundir.load_run`).
        variants: Variant indices to keep (default: all); strike ``variant`` numbers are the
            positions in this list.

    Returns:
        ``(strikes, rows)``: the batch (``variant_count = len(variants)``) and, for each of its
        strikes, the row of ``result.strikes`` it came from, shape (strike_count,).
    """
    variants = _variant_list(result, variants)
    position = np.full(result.variant_count, -1, dtype=np.int64)
    position[variants] = np.arange(len(variants))
    table = result.strikes
    variant = table["variant"].to_numpy().astype(np.int64)
    rows = np.flatnonzero((position[variant] >= 0) & (table["surface"].to_numpy() == "head"))
    forces = np.asarray(result.strike_forces, dtype=np.float32)
    strikes = Strikes(
        variant=position[variant[rows]],
        time=table["time"].to_numpy()[rows],
        r=table["r"].to_numpy()[rows],
        theta=table["theta"].to_numpy()[rows],
        force_window=forces[rows].reshape(rows.size, forces.shape[1] if forces.ndim == 2 else 0),
        force_rate=float(result.info["force_rate"]),
        variant_count=len(variants),
    )
    return strikes, rows


def run_membranes(result, variants: Sequence[int] | None = None, **overrides) -> list[Membrane]:
    """One membrane per chosen variant: its drum's membrane preset at the drum's radius, tuned by
    the variant's ``[drum]`` keys (see :func:`warp_percussion.run.scenario_membrane`).

    Args:
        result: A run result.
        variants: Variant indices (default: all).
        **overrides: ``fundamental`` [Hz], ``tension`` [N/m], ``decay_time`` [s], ``modes``: a
            value for every variant, or a sequence with one value per chosen variant (None: keep
            the scenario's).
    """
    from .run import scenario_membrane

    variants = _variant_list(result, variants)
    scenarios = result.scenarios or [result.scenario] * result.variant_count
    for key, value in overrides.items():
        if isinstance(value, (Sequence, np.ndarray)) and len(value) != len(variants):
            raise UserError(f"membrane {key}: {len(value)} values for {len(variants)} variant(s)")

    def pick(value, i):
        return value[i] if isinstance(value, (Sequence, np.ndarray)) else value

    return [
        scenario_membrane(scenarios[v], result.drums[v], **{k: pick(value, i) for k, value in overrides.items()})
        for i, v in enumerate(variants)
    ]


def render_run(
    result,
    *,
    variants: Sequence[int] | None = None,
    sample_rate: int | None = None,
    tail: float | None = None,
    listener_azimuth: float | None = None,
    membranes: Sequence[Membrane] | None = None,
    device=None,
    thread_count: int | None = None,
    **membrane_overrides,
) -> np.ndarray:
    """The sound of a run: each variant's simulated head strikes through its drum's membrane.

    Args:
        result: A run result (fresh, or from :func:`~warp_percussion.rundir.load_run`).
        variants: Variant indices to render (default: all).
        sample_rate: Audio rate [Hz] (default: the scenario's ``audio.sample_rate``).
        tail: Time rendered after the simulation's end [s] (default: ``audio.tail``).
        listener_azimuth: [rad] (default: ``audio.listener_azimuth``).
        membranes: One membrane per chosen variant, replacing the scenario's heads.
        device: Warp device (default: the scenario's ``sim.device``).
        thread_count: CPU threads (default: all cores).
        **membrane_overrides: See :func:`run_membranes` (``fundamental``, ``tension``,
            ``decay_time``, ``modes``), for sweeping the head after the fact.

    Returns:
        Unnormalised signals (:data:`SIGNAL_UNITS`), shape (len(variants), sample_count) with
        ``sample_count = round((sim.duration + tail) · sample_rate)``, float32.
    """
    variants = _variant_list(result, variants)
    signals, _ = _render_variants(
        result, variants, _chosen_membranes(result, variants, membranes, membrane_overrides), tail=tail,
        **_synthesis_options(result, sample_rate, listener_azimuth, device, thread_count),
    )
    return signals


def run_strike_clips(
    result,
    *,
    clip_duration: float | None = None,
    pre_roll: float = 0.0,
    isolated: bool = True,
    sample_rate: int | None = None,
    listener_azimuth: float | None = None,
    membranes: Sequence[Membrane] | None = None,
    device=None,
    thread_count: int | None = None,
    **membrane_overrides,
) -> np.ndarray:
    """An audio clip per row of ``result.strikes`` (see :func:`strike_clips`), for datasets.

    Clips are unnormalised (:data:`SIGNAL_UNITS`, float32), so clips of different batches of a
    sweep compare directly; rim-shot rows are silent. Defaults come from the scenario's
    ``[audio]`` section (``clip_duration``, ``sample_rate``, ``listener_azimuth``); the other
    arguments are as for :func:`render_run`.

    Returns:
        Shape (len(result.strikes), round(clip_duration · sample_rate)), float32.
    """
    strikes, rows = run_strikes(result)
    membranes = _chosen_membranes(result, None, membranes, membrane_overrides)
    options = _synthesis_options(result, sample_rate, listener_azimuth, device, thread_count)
    clip_duration = clip_duration or result.scenario["audio.clip_duration"]
    clips = np.zeros((len(result.strikes), _sample_count(clip_duration, options["sample_rate"])), dtype=np.float32)
    if strikes.count:
        clips[rows] = strike_clips(
            membranes, strikes, clip_duration=clip_duration, pre_roll=pre_roll, isolated=isolated, **options
        )
    return clips


def write_run_audio(
    result,
    out_dir: str | os.PathLike,
    *,
    variants: Sequence[int] | None = None,
    gain: float | None = None,
    peak: float = DEFAULT_PEAK,
    sample_format: str = "int16",
    **render_options,
) -> dict:
    """Write one WAV per variant (``variant-NNNNN.wav``) and :data:`AUDIO_SUMMARY` into ``out_dir``.

    All variants share one gain (the batch's loudest sample reaches ``peak``, or the given
    ``gain``, e.g. another batch's from its ``audio.json``), so loudness stays comparable across a
    sweep and nothing clips. Every file appears whole (temporary name, then renamed).

    Args:
        result: A run result.
        out_dir: Output folder (created).
        variants: Variant indices (default: all).
        gain: Fixed gain (refused if it would clip).
        peak: Target peak of the batch, in (0, 1].
        sample_format: ``"int16"`` or ``"float32"`` (see :func:`write_wav`).
        **render_options: Passed to :func:`render_run` (``sample_rate``, ``tail``, ``modes``, ...).

    Returns:
        The summary written to ``audio.json``: ``sample_rate``, ``sample_count``, ``gain``,
        ``peak`` (largest |sample| after the gain), ``units``, and per variant its ``file``,
        ``strike_count`` and mode table (``modes`` [(m, n)], ``frequency`` [Hz], ``decay_time`` [s]).
    """
    variants = _variant_list(result, variants)
    overrides = {k: render_options.pop(k) for k in TUNING_KEYS if k in render_options}
    membranes = _chosen_membranes(result, variants, render_options.pop("membranes", None), overrides)
    tail = render_options.pop("tail", None)
    options = _synthesis_options(result, **render_options)
    sample_rate = int(options["sample_rate"])
    signals, strikes = _render_variants(result, variants, membranes, tail=tail, **options)
    scaled, gain = normalize(signals, peak=peak, gain=gain)
    counts = np.bincount(strikes.variant, minlength=len(variants))
    entries = []
    for i, (v, head) in enumerate(zip(variants, membranes)):
        entries.append({
            "variant": int(v),
            "file": f"variant-{v:05d}.wav",
            "strike_count": int(counts[i]),
            "membrane": {"preset": head.name, "radius": head.radius, "fundamental": float(np.ravel(head.fundamental)[0]),
                         "tension": float(head.tension[0]), "decay_time": float(np.ravel(head.decay_time)[0])},
            "modes": [list(mode) for mode in head.modes],
            "frequency": head.mode_frequencies()[0].tolist(),
            "decay_time": head.mode_decay_times()[0].tolist(),
        })
    summary = {
        "sample_rate": sample_rate,
        "sample_count": int(scaled.shape[1]),
        "sample_format": sample_format,
        "gain": gain,
        "peak": float(np.max(np.abs(scaled), initial=0.0)),
        "units": SIGNAL_UNITS + "; file samples = signal x gain (full scale 1)",
        "variants": entries,
    }
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[tuple[str, Path]] = []
    try:
        for entry, signal in zip(entries, scaled):
            tmp = temporary_sibling(out / entry["file"])
            written.append((tmp, out / entry["file"]))
            write_wav(tmp, signal, sample_rate, sample_format=sample_format)
        tmp = temporary_sibling(out / AUDIO_SUMMARY)
        written.append((tmp, out / AUDIO_SUMMARY))
        tmp.write_text(json.dumps(summary, indent=2))
    except BaseException:
        for tmp, _ in written:
            Path(tmp).unlink(missing_ok=True)
        raise
    for tmp, final in written:
        os.replace(tmp, final)
    return summary


def _synthesis_options(result, sample_rate=None, listener_azimuth=None, device=None, thread_count=None) -> dict:
    """Keywords of :func:`synthesize` / :func:`strike_clips` for a run's sound: None takes the
    scenario's ``audio.sample_rate``, ``audio.listener_azimuth`` and ``sim.device``."""
    settings = result.scenario["audio"]
    return {
        "sample_rate": sample_rate or settings["sample_rate"],
        "listener_azimuth": settings["listener_azimuth"] if listener_azimuth is None else listener_azimuth,
        "device": device or result.scenario["sim.device"],
        "thread_count": thread_count,
    }


def _chosen_membranes(result, variants, membranes, overrides: dict) -> list[Membrane]:
    """The given ``membranes``, or the scenario's heads of ``variants`` retuned by ``overrides``
    (:data:`~warp_percussion.membrane.TUNING_KEYS`; None keeps the scenario's value)."""
    if membranes is None:
        return run_membranes(result, variants, **overrides)
    if any(value is not None for value in overrides.values()):
        raise UserError("give membranes or membrane overrides, not both")
    return list(membranes)


def _render_variants(result, variants: list[int], membranes: list[Membrane], *, tail: float | None,
                     **options) -> tuple[np.ndarray, Strikes]:
    """:func:`render_run` for resolved variants, membranes and synthesis options; also returns the strikes."""
    strikes, _ = run_strikes(result, variants)
    tail = result.scenario["audio.tail"] if tail is None else tail
    duration = float(result.scenario["sim.duration"]) + tail
    return synthesize(membranes, strikes, duration=duration, **options), strikes


def _variant_list(result, variants: Sequence[int] | None) -> list[int]:
    count = result.variant_count
    chosen = list(range(count)) if variants is None else [int(v) for v in variants]
    bad = [v for v in chosen if not 0 <= v < count]
    if bad or not chosen:
        raise UserError(f"variants {bad or chosen} out of range; the run has {count} variant(s)")
    return chosen


def _sample_count(duration: float, sample_rate: float) -> int:
    if not (math.isfinite(duration) and duration > 0):
        raise UserError(f"audio duration must be positive [s], got {duration}")
    return int(round(duration * sample_rate))


def _synthesize_table(
    table: ModeTable,
    strikes: Strikes,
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
    table = table.padded(modal.MODE_LANES)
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
    modal.strike_gains(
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
        modal.synthesize_modes(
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
