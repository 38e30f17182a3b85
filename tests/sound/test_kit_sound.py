"""The kit's sound (issue 23): each piece's modes in its spectrum, tunings, wires, hi-hat, loudness,
stereo, the limiter, onsets found by librosa, the block synthesis against the Warp membrane kernels,
and the files soundfile writes."""

import numpy as np
import pytest

from warp_percussion.bodies.membrane import Membrane
from warp_percussion.core.errors import UserError
from warp_percussion.outputs import audiofiles
from warp_percussion.sound import kit, mix, synthesis

FS = 48000
FORCE_RATE = 10000.0


def _strikes(piece, times, *, peak=60.0, contact=0.002, radius=0.45, angle=0.3, zone=0, closure=0.0,
             choke=np.inf):
    """Half-sine strikes (peak [N], contact [s]); every argument but ``times`` broadcasts."""
    times = np.atleast_1d(np.asarray(times, dtype=float))
    k = times.size

    def each(value, dtype=float):
        return np.broadcast_to(np.asarray(value, dtype=dtype), (k,)).copy()

    force = np.stack([synthesis.half_sine_pulse(p, c, force_rate=FORCE_RATE, window_length=80)
                      for p, c in zip(each(peak), each(contact))])
    return kit.KitStrikes(piece=each(piece, int), time=times, force=force, force_rate=FORCE_RATE,
                          radius=each(radius), angle=each(angle), speed=each(3.0), zone=each(zone, np.int8),
                          closure=each(closure), choke=each(choke))


def _mono(sound, strikes, duration=2.0, **options):
    """A piece alone, centred: the left channel times √2 (the constant-power centre)."""
    audio = kit.render_kit(strikes, [sound], np.zeros(1), duration=duration, **options)
    return audio.mix[:, 0].astype(np.float64) * np.sqrt(2.0)


def _spectrum(signal):
    size = 4 * signal.size
    return np.fft.rfftfreq(size, 1.0 / FS), np.abs(np.fft.rfft(signal * np.hanning(signal.size), size))


def _peak_near(frequency, spectrum, target, width=0.03):
    near = np.flatnonzero(np.abs(frequency - target) <= width * target)
    return frequency[near[np.argmax(spectrum[near])]]


def _centroid(signal):
    """Spectral centroid [Hz] of the attack (the first 100 ms)."""
    frequency, spectrum = _spectrum(signal[: FS // 10])
    return float(np.sum(frequency * spectrum**2) / np.sum(spectrum**2))


@pytest.mark.parametrize("preset", sorted(kit.PIECE_SOUNDS))
def test_each_piece_sounds_its_modes(preset):
    """A stroke's spectrum peaks within 1 % of each of the piece's strong, isolated modes (at least 3):
    its neighbours lie more than 2 % and more than three half-power bandwidths ``1 / (π τ)`` away (a
    mode whose resonance overlaps its neighbours' has no peak of its own)."""
    sound = kit.load_piece_sound(preset, glide=0.0, wires=0.0)
    modes = sound.modes(FS)
    bank = modes.bank
    strikes = _strikes(0, [0.01], zone=0)
    frequency, spectrum = _spectrum(_mono(sound, strikes))
    gain = np.abs(modes.strike_gains(strikes.radius, strikes.angle, strikes.zone, 0.0)[0])
    strength = gain * np.abs(bank.readout[0]) / bank.modal_mass * bank.decay_time / (1.0 + (bank.frequency / 400.0) ** 2)
    ordered = np.sort(bank.frequency)
    gap = np.minimum(np.diff(ordered, prepend=0.0), np.diff(ordered, append=np.inf))
    gap = np.interp(bank.frequency, ordered, gap) / bank.frequency
    isolated = (gap > 0.02) & (gap * bank.frequency > 3.0 / (np.pi * bank.decay_time))
    candidates = np.flatnonzero(isolated & (strength > 0.02 * strength.max()) & (bank.frequency < 8000.0))
    checked = candidates[np.argsort(-strength[candidates])][:8]
    assert checked.size >= 3, f"{preset}: only {checked.size} isolated strong modes"
    for m in checked:
        found = _peak_near(frequency, spectrum, bank.frequency[m], width=min(0.03, 0.5 * gap[m]))
        assert abs(found / bank.frequency[m] - 1.0) < 0.01, (preset, bank.frequency[m], found)


def _strongest_below(preset, limit=1000.0):
    sound = kit.load_piece_sound(preset, glide=0.0)
    frequency, spectrum = _spectrum(_mono(sound, _strikes(0, [0.01], radius=0.3)))
    low = frequency < limit
    return frequency[low][np.argmax(spectrum[low])]


def test_toms_are_pitched_apart_and_the_kick_is_low():
    """Measured strongest low peaks: high tom > mid tom > floor tom; the kick's lies below 100 Hz."""
    high, mid, floor = (_strongest_below(name) for name in ("tom_high", "tom_mid", "tom_floor"))
    assert high > 1.15 * mid and mid > 1.15 * floor
    assert _strongest_below("kick") < 100.0


@pytest.mark.parametrize("preset", ["timpani_32", "timpani_29", "timpani_26", "timpani_23"])
def test_timpani_partials_follow_the_tuned_ratios(preset):
    """The measured (2,1), (3,1), (4,1) peaks lie within 2 % of 1.50, 1.98, 2.44 times the (1,1) peak."""
    sound = kit.load_piece_sound(preset, glide=0.0)
    frequency, spectrum = _spectrum(_mono(sound, _strikes(0, [0.01], radius=0.75, angle=0.0), duration=3.0))
    principal_claimed = float(sound.head.mode_frequencies()[0, 1])
    principal = _peak_near(frequency, spectrum, principal_claimed)
    for ratio in (1.50, 1.98, 2.44):
        found = _peak_near(frequency, spectrum, ratio * principal_claimed) / principal
        assert abs(found / ratio - 1.0) < 0.02, (preset, ratio, found)


def _band_energy(signal, low):
    frequency, spectrum = _spectrum(signal)
    return float(np.sum(spectrum[frequency > low] ** 2))


def test_snare_wires_brighten_the_snare():
    """Energy above 5 kHz grows more than threefold with the wires on."""
    strikes = _strikes(0, [0.01], peak=80.0)
    wet = _band_energy(_mono(kit.load_piece_sound("snare"), strikes, duration=0.6), 5000.0)
    dry = _band_energy(_mono(kit.load_piece_sound("snare", wires=0.0), strikes, duration=0.6), 5000.0)
    assert wet > 3.0 * dry


def _time_to_minus_40_db(signal):
    frame = FS // 200
    envelope = np.sqrt(np.mean(signal[: signal.size // frame * frame].reshape(-1, frame) ** 2, axis=1))
    top = int(np.argmax(envelope))
    below = np.flatnonzero(envelope[top:] < 0.01 * envelope[top])
    return (below[0] if below.size else envelope.size - top) / 200.0


def test_closed_hihat_dies_five_times_faster_than_open():
    """The time to fall 40 dB below the peak (5 ms RMS frames) is ≥ 5× longer open than closed."""
    sound = kit.load_piece_sound("hihat")
    open_ = _time_to_minus_40_db(_mono(sound, _strikes(0, [0.01], closure=0.0), duration=4.0))
    closed = _time_to_minus_40_db(_mono(sound, _strikes(0, [0.01], closure=1.0), duration=4.0))
    assert open_ >= 5.0 * closed, (open_, closed)


def test_a_choke_stops_the_crash():
    """A hand at 0.5 s leaves the crash 40 dB quieter than free at 0.8 s on, and changes nothing before."""
    sound = kit.load_piece_sound("crash")
    free = _mono(sound, _strikes(0, [0.01]), duration=2.0)
    held = _mono(sound, _strikes(0, [0.01], choke=0.5), duration=2.0)
    late = slice(int(0.8 * FS), None)
    assert np.sqrt(np.mean(held[late] ** 2)) < 0.01 * np.sqrt(np.mean(free[late] ** 2))
    np.testing.assert_allclose(held[: int(0.49 * FS)], free[: int(0.49 * FS)], atol=1e-6)


@pytest.mark.parametrize("preset", ["snare", "tom_mid", "ride", "kick"])
def test_a_faster_impact_is_louder_and_brighter(preset):
    """A faster impact (higher peak force, shorter contact, as a stiffer contact law gives) raises
    the peak level and the spectral centroid."""
    sound = kit.load_piece_sound(preset)
    soft = _mono(sound, _strikes(0, [0.01], peak=30.0, contact=0.004), duration=1.0)
    hard = _mono(sound, _strikes(0, [0.01], peak=120.0, contact=0.0015), duration=1.0)
    assert np.abs(hard).max() > 1.5 * np.abs(soft).max()
    assert _centroid(hard) > 1.1 * _centroid(soft)


def _band_ratio(signal, edge, reference=None):
    """Energy above ``edge`` [Hz] over the energy below it (or over ``reference``'s above it) [dB]."""
    frequency, spectrum = _spectrum(signal)
    high = np.sum(spectrum[frequency >= edge] ** 2)
    if reference is None:
        return 10.0 * np.log10(high / np.sum(spectrum[frequency < edge] ** 2))
    frequency, spectrum = _spectrum(reference)
    return 10.0 * np.log10(high / np.sum(spectrum[frequency >= edge] ** 2))


@pytest.mark.parametrize("preset", ["snare", "tom_high", "tom_mid", "tom_floor"])
@pytest.mark.parametrize("contact", [0.001, 0.003])
def test_a_drum_stroke_has_a_bright_attack_that_dies_fast(preset, contact):
    """The first 10 ms of a stick stroke carry energy above 2 kHz within 40 dB of the energy below
    (the head's high modes and the stick's click: the attack), and 200 ms later that band has fallen
    more than 50 dB (the high modes die within milliseconds). The heads' 14-16 modes decaying as
    ``1 / f`` before, with no click, gave −42 to −65 dB and −14 to −48 dB: they fail both."""
    sound = kit.load_piece_sound(preset, wires=0.0, glide=0.0)
    signal = _mono(sound, _strikes(0, [0.01], peak=100.0, contact=contact), duration=0.5)
    attack, late = signal[int(0.01 * FS) : int(0.02 * FS)], signal[int(0.21 * FS) : int(0.22 * FS)]
    assert _band_ratio(attack, 2000.0) > -40.0
    assert _band_ratio(late, 2000.0, reference=attack) < -50.0


def test_a_piece_panned_left_is_louder_on_the_left():
    """Drummer's view: +y pans left, the audience's mirrors it; a left piece is louder on the left."""
    pan = kit.pan_from_positions(np.array([0.4, -0.3]))  # +y is the player's left
    assert pan[0] < 0 < pan[1]
    np.testing.assert_allclose(kit.pan_from_positions(np.array([0.4, -0.3]), audience=True), -pan)
    sounds = [kit.load_piece_sound("hihat"), kit.load_piece_sound("tom_floor")]
    for piece, side in ((0, 0), (1, 1)):
        audio = kit.render_kit(_strikes(piece, [0.01]), sounds, pan, duration=0.5)
        rms = np.sqrt(np.mean(audio.mix.astype(np.float64) ** 2, axis=0))
        assert rms[side] > 2.0 * rms[1 - side]


def test_a_loud_dense_groove_never_clips():
    """Eight pieces, 130–400 N strokes every 60 ms: the limiter keeps every sample at or below −1 dBFS
    (and reports what it touched); without it, samples are clipped at ±1 and counted. Farther than
    its reach (3 × 3 ms) from every sample over the ceiling, the limited mix is the stems' sum."""
    from scipy import ndimage

    rng = np.random.default_rng(3)
    times = np.arange(0.01, 3.0, 0.06)
    strikes = _strikes(rng.integers(0, 8, times.size), times, peak=rng.uniform(130.0, 400.0, times.size))
    names = ("kick", "snare", "tom_high", "tom_mid", "tom_floor", "hihat", "crash", "ride")
    sounds = [kit.load_piece_sound(name) for name in names]
    pan = np.linspace(-0.8, 0.8, len(names))
    limited = kit.render_kit(strikes, sounds, pan, duration=3.5, limiter=True, stems=True)
    assert np.abs(limited.mix).max() <= synthesis.DEFAULT_PEAK + 1e-6
    assert limited.clipped > 0 and set(limited.stems) == set(names)
    raw = kit.render_kit(strikes, sounds, pan, duration=3.5)
    assert np.abs(raw.mix).max() <= 1.0 and raw.clipped > 0
    summed = sum(limited.stems.values())
    loud = np.max(np.abs(summed), axis=1) > synthesis.DEFAULT_PEAK
    for stem in limited.stems.values():  # a stem clipped at ±1 is not its share of the mix
        loud |= np.max(np.abs(stem), axis=1) >= 1.0
    reach = 3 * round(mix.LIMITER_TIME * FS)
    untouched = ~ndimage.maximum_filter1d(loud, 2 * reach + 3)
    assert np.count_nonzero(untouched) > FS // 10  # at least 0.1 s of the mix checked
    assert limited.clipped <= np.count_nonzero(~untouched)
    np.testing.assert_allclose(limited.mix[untouched], summed[untouched], atol=2e-6)


def test_the_limiter_equals_its_envelope_computed_over_the_whole_signal():
    """``mix.limit`` computes its gain only around the samples over the ceiling: the same gain as the
    documented envelope (mean over ±w of the minimum over ±2w of ``min(1, ceiling / peak)``) taken over
    the whole signal, with loud bursts inside and at both ends."""
    from scipy import ndimage

    rng = np.random.default_rng(5)
    signal = 0.05 * rng.standard_normal((FS * 3, 2))
    for start in rng.integers(0, FS * 3 - 400, 12):
        signal[start : start + 400] *= 30.0
    signal[:40] *= 40.0
    signal[-25:] *= 40.0
    wanted = np.minimum(1.0, synthesis.DEFAULT_PEAK / np.abs(signal).max(axis=1))
    w = round(mix.LIMITER_TIME * FS)
    floor = ndimage.minimum_filter1d(wanted, 4 * w + 1, mode="nearest")
    gain = np.minimum(ndimage.uniform_filter1d(floor, 2 * w + 1, mode="nearest"), wanted)
    gain[ndimage.minimum_filter1d(floor, 2 * w + 1, mode="nearest") >= 1.0] = 1.0
    limited, touched = mix.limit(signal, ceiling=synthesis.DEFAULT_PEAK, sample_rate=FS)
    np.testing.assert_array_equal(limited, (signal * gain[:, None]).astype(np.float32))
    assert touched == np.count_nonzero(gain < 1.0) > 0
    assert np.abs(limited).max() <= synthesis.DEFAULT_PEAK + 1e-6


def test_onsets_found_by_librosa_match_the_strikes():
    """librosa's onset detector finds ≥ 95 % of isolated strikes (drums and cymbals) within 5 ms; its
    peak picker may not merge onsets closer than the issue's 15 ms (``wait``, ``pre_max`` 10 ms)."""
    librosa = pytest.importorskip("librosa")
    rng = np.random.default_rng(7)
    names = ("kick", "snare", "tom_high", "tom_mid", "tom_floor", "hihat", "ride")
    times = np.cumsum(rng.uniform(0.25, 0.4, 24)) + 0.05
    strikes = _strikes(rng.integers(0, len(names), times.size), times, peak=rng.uniform(100.0, 200.0, times.size),
                       closure=1.0)
    audio = kit.render_kit(strikes, [kit.load_piece_sound(n) for n in names], np.zeros(len(names)),
                           duration=float(times[-1]) + 0.5)
    signal = audio.mix.mean(axis=1)
    hop = 64
    strength = librosa.onset.onset_strength(y=signal, sr=FS, hop_length=hop, n_fft=1024)
    frames = int(round(0.01 * FS / hop))
    found = librosa.onset.onset_detect(onset_envelope=strength, sr=FS, hop_length=hop, units="time", backtrack=True,
                                       wait=frames, pre_max=frames)
    error = np.min(np.abs(found[None, :] - times[:, None]), axis=1)
    assert np.mean(error <= 0.005) >= 0.95, np.round(error * 1e3, 1)


def test_block_synthesis_equals_the_warp_membrane_kernels(device):
    """A single-headed drum with no hoop, glide or click is the membrane model of
    :mod:`warp_percussion.sound.synthesis` (Warp kernels, which hold each audio sample's mean force
    where this holds the 10 kHz samples themselves): the same samples to 0.1 % of the peak."""
    head = Membrane(radius=0.15, fundamental=160.0, decay_time=0.4, modes=12)
    sound = kit.PieceSound(name="plain", head=head, glide=0.0, air_density=0.0)
    strikes = _strikes(0, [0.0131, 0.4017], peak=[50.0, 120.0], contact=[0.003, 0.0012], radius=[0.3, 0.7],
                       angle=[0.2, 1.1])
    ours = kit.piece_signal(sound, strikes, np.arange(2), sample_rate=FS, sample_count=FS, floor=1e-12)
    theirs = synthesis.synthesize(head, synthesis.HeadStrikes(
        variant=[0, 0], time=strikes.time, r=strikes.radius * head.radius, theta=strikes.angle,
        force_window=strikes.force, force_rate=FORCE_RATE, variant_count=1), sample_rate=FS, duration=1.0)[0]
    np.testing.assert_allclose(ours, theirs, atol=1e-3 * np.abs(theirs).max())


@pytest.mark.parametrize("suffix", [".wav", ".flac"])
def test_kit_audio_files_read_back(tmp_path, suffix):
    """24-bit WAV (read by scipy) and FLAC (read by soundfile) hold the mix to within 1 LSB."""
    import soundfile

    audio = kit.render_kit(_strikes(0, [0.01]), [kit.load_piece_sound("snare")], np.array([-0.5]), duration=0.4)
    path = audiofiles.write_kit_audio(tmp_path / f"take{suffix}", audio)
    if suffix == ".wav":
        from scipy.io import wavfile

        rate, data = wavfile.read(path)
        data = data / 2.0**31
    else:
        data, rate = soundfile.read(path)
    assert rate == FS and data.shape == audio.mix.shape
    np.testing.assert_allclose(data, audio.mix, atol=1.0 / 2**23)
    with pytest.raises(UserError):
        audiofiles.write_kit_audio(tmp_path / "take.mp4", audio)


def test_bad_presets_and_keys_are_user_errors():
    """Unknown presets, unknown override keys and pans outside [-1, 1] are user errors."""
    with pytest.raises(UserError, match="unknown piece sound"):
        kit.load_piece_sound("cowbell")
    with pytest.raises(UserError, match="unknown key"):
        kit.load_piece_sound("snare", wire=0.0)
    with pytest.raises(UserError):
        mix.pan_gains(np.array([1.5]))
