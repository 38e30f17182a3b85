"""Sound files of a run: the strikes and membranes of a :class:`~warp_percussion.pipeline.run.RunResult`
fed to :mod:`warp_percussion.sound.synthesis`, one WAV per variant with one gain for the batch,
per-strike clips for datasets, and ``audio.json`` describing what was written."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..bodies.membrane import TUNING_KEYS, Membrane
from ..core.errors import UserError
from ..core.files import temporary_sibling
from ..pipeline.build import scenario_membrane
from ..sound.synthesis import DEFAULT_PEAK, HeadStrikes, normalize, sample_count, strike_clips, synthesize

__all__ = [
    "AUDIO_SUMMARY",
    "SIGNAL_UNITS",
    "render_run",
    "run_membranes",
    "run_strike_clips",
    "run_strikes",
    "write_kit_audio",
    "write_run_audio",
    "write_wav",
]


def write_wav(path: str | os.PathLike, signal: np.ndarray, sample_rate: int, *, sample_format: str = "int16") -> Path:
    """Write a mono signal in full-scale units (±1) as a WAV file (through soundfile).

    Args:
        path: Output file.
        signal: Samples, shape (sample_count,); normalise first (:func:`normalize`).
        sample_rate: Audio rate [Hz], an integer.
        sample_format: ``"int16"`` (16-bit PCM; samples beyond ±1 are refused) or ``"float32"``
            (32-bit IEEE float, WAVE format 3).

    Returns:
        The path written.
    """
    signal = np.asarray(signal)
    if signal.ndim != 1:
        raise UserError(f"write_wav takes one mono signal of shape (sample_count,), got {signal.shape}")
    if sample_format not in _WAV_SUBTYPES:
        raise UserError(f"WAV sample format must be 'int16' or 'float32', got {sample_format!r}")
    path = Path(path)
    if sample_format == "int16" and np.max(np.abs(signal), initial=0.0) > 1.0:
        raise UserError(f"{path}: samples exceed full scale (±1); normalise the signal before writing 16-bit PCM")
    return _write_sound_file(path, signal, sample_rate, subtype=_WAV_SUBTYPES[sample_format], file_format="WAV")


_WAV_SUBTYPES = {"int16": "PCM_16", "float32": "FLOAT"}
"""soundfile subtypes of :func:`write_wav`'s sample formats."""

_SOUND_FORMATS = {".wav": "WAV", ".flac": "FLAC"}
"""File formats of :func:`write_kit_audio` by suffix."""


def write_kit_audio(path: str | os.PathLike, audio, *, subtype: str = "PCM_24") -> Path:
    """Write a kit take's stereo mix (:class:`~warp_percussion.sound.kit.KitAudio`) as WAV or FLAC,
    by the path's suffix, through soundfile.

    Args:
        path: ``*.wav`` or ``*.flac``.
        audio: The rendered take (its ``mix``, shape (samples, 2), within ±1).
        subtype: soundfile subtype, e.g. ``"PCM_16"``, ``"PCM_24"`` (default), ``"FLOAT"`` (WAV only).

    Returns:
        The path written.
    """
    path = Path(path)
    file_format = _SOUND_FORMATS.get(path.suffix.lower())
    if file_format is None:
        raise UserError(f"{path}: audio files must end in {' or '.join(_SOUND_FORMATS)}")
    return _write_sound_file(path, audio.mix, audio.sample_rate, subtype=subtype, file_format=file_format)


def _write_sound_file(path: Path, signal: np.ndarray, sample_rate: int, *, subtype: str, file_format: str) -> Path:
    """Check and write samples (shape (samples,) or (samples, channels)) with soundfile."""
    import soundfile

    if not np.all(np.isfinite(signal)):
        raise UserError("the signal contains NaN or infinite samples")
    if int(sample_rate) != sample_rate or sample_rate <= 0:
        raise UserError(f"sample rate must be a positive integer [Hz], got {sample_rate}")
    if not soundfile.check_format(file_format, subtype):
        raise UserError(f"{path}: soundfile cannot write subtype {subtype!r} in {file_format}; "
                        f"available: {', '.join(soundfile.available_subtypes(file_format))}")
    soundfile.write(path, _file_samples(signal, subtype), int(sample_rate), subtype=subtype, format=file_format)
    return path


def _file_samples(signal: np.ndarray, subtype: str) -> np.ndarray:
    """Samples as soundfile should store them: integer PCM rounded here (``x · (2^(b−1) − 1)``, so that
    +1 and −1 map to ±full scale alike; integers are written as given), float subtypes as float32."""
    signal = np.asarray(signal, dtype=np.float64)
    if subtype == "PCM_16":
        return np.round(np.clip(signal, -1.0, 1.0) * 32767.0).astype(np.int16)
    if subtype in ("PCM_24", "PCM_32"):
        bits = int(subtype[-2:])
        return (np.round(np.clip(signal, -1.0, 1.0) * (2.0 ** (bits - 1) - 1.0)) * 2.0 ** (32 - bits)).astype(np.int32)
    return signal.astype(np.float32)


AUDIO_SUMMARY = "audio.json"
"""What :func:`write_run_audio` writes next to the WAV files: gain, rate and each variant's mode table."""


SIGNAL_UNITS = "modal surface velocity [m/s] (sum over modes of readout x modal velocity), before the gain"
"""Units of unnormalised signals (:func:`synthesize`, :func:`render_run`, :func:`run_strike_clips`)."""


def run_strikes(result, *, variants: Sequence[int] | None = None) -> tuple[HeadStrikes, np.ndarray]:
    """The head strikes of a run's variants as a :class:`HeadStrikes` batch.

    Each strike row of ``result.strikes`` on the head (rim shots do not drive the membrane; the
    hoop's sound is not modelled) becomes one strike at its simulated onset and polar point, with
    its simulated normal-force window ``result.strike_forces`` at ``result.info["force_rate"]``.

    Args:
        result: A :class:`~warp_percussion.pipeline.run.RunResult` (fresh, or from
            :func:`~warp_percussion.outputs.rundir.load_run`).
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
    strikes = HeadStrikes(
        variant=position[variant[rows]],
        time=table["time"].to_numpy()[rows],
        r=table["r"].to_numpy()[rows],
        theta=table["theta"].to_numpy()[rows],
        force_window=forces[rows].reshape(rows.size, forces.shape[1] if forces.ndim == 2 else 0),
        force_rate=float(result.info["force_rate"]),
        variant_count=len(variants),
    )
    return strikes, rows


def run_membranes(result, *, variants: Sequence[int] | None = None, **overrides) -> list[Membrane]:
    """One membrane per chosen variant: its drum's membrane preset at the drum's radius, tuned by
    the variant's ``[drum]`` keys (see :func:`warp_percussion.pipeline.run.scenario_membrane`).

    Args:
        result: A run result.
        variants: Variant indices (default: all).
        **overrides: ``fundamental`` [Hz], ``tension`` [N/m], ``decay_time`` [s], ``modes``: a
            value for every variant, or a sequence with one value per chosen variant (None: keep
            the scenario's).
    """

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
        result: A run result (fresh, or from :func:`~warp_percussion.outputs.rundir.load_run`).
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
    clip_duration = clip_duration or result.scenario.audio.clip_duration
    clips = np.zeros((len(result.strikes), sample_count(clip_duration, options["sample_rate"])), dtype=np.float32)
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
    settings = result.scenario.audio
    return {
        "sample_rate": sample_rate or settings.sample_rate,
        "listener_azimuth": settings.listener_azimuth if listener_azimuth is None else listener_azimuth,
        "device": device or result.scenario.sim.device,
        "thread_count": thread_count,
    }


def _chosen_membranes(result, variants, membranes, overrides: dict) -> list[Membrane]:
    """The given ``membranes``, or the scenario's heads of ``variants`` retuned by ``overrides``
    (:data:`~warp_percussion.bodies.membrane.TUNING_KEYS`; None keeps the scenario's value)."""
    if membranes is None:
        return run_membranes(result, variants=variants, **overrides)
    if any(value is not None for value in overrides.values()):
        raise UserError("give membranes or membrane overrides, not both")
    return list(membranes)


def _render_variants(result, variants: list[int], membranes: list[Membrane], *, tail: float | None,
                     **options) -> tuple[np.ndarray, HeadStrikes]:
    """:func:`render_run` for resolved variants, membranes and synthesis options; also returns the strikes."""
    strikes, _ = run_strikes(result, variants=variants)
    tail = result.scenario.audio.tail if tail is None else tail
    duration = float(result.scenario.sim.duration) + tail
    return synthesize(membranes, strikes, duration=duration, **options), strikes


def _variant_list(result, variants: Sequence[int] | None) -> list[int]:
    count = result.variant_count
    chosen = list(range(count)) if variants is None else [int(v) for v in variants]
    bad = [v for v in chosen if not 0 <= v < count]
    if bad or not chosen:
        raise UserError(f"variants {bad or chosen} out of range; the run has {count} variant(s)")
    return chosen
