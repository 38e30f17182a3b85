"""Membrane sound: modal synthesis of strikes, batch normalisation, WAV output, two-way head state.

Tests that launch kernels take the `device` fixture (CPU, plus CUDA where present)."""

import math
import wave

import numpy as np
import pytest
import warp as wp
from warp_percussion.kernels import modal

from warp_percussion.bodies import membrane
from warp_percussion.core.errors import UserError
from warp_percussion.outputs import audiofiles
from warp_percussion.sound import synthesis

FREQUENCY_TOLERANCE = 0.01
"""Relative tolerance on spectral peak frequencies (the issue's 1 %)."""

DECAY_TOLERANCE = 0.05
"""Relative tolerance on measured decay times (the issue's 5 %)."""

IDEAL_RATIOS = (1.0, 1.593, 2.136, 2.295, 2.653, 2.917, 3.155, 3.500, 3.598, 3.647)
"""Frequency ratios of the ten lowest ideal-membrane modes to (0, 1), as tabulated to 3 decimals."""

FS = 48000
"""Audio rate of the tests [Hz]."""

FORCE_RATE = 10000.0
"""Simulation (force window) rate of the tests [Hz]."""

WINDOW = 100
"""Force window length of the tests [samples] (10 ms)."""

EVEN_RADIUS = 0.78
"""Strike radius / R where each of the ten lowest modes has |shape| ≥ 0.29 (all clearly excited)."""


def _strikes(peaks, durations=0.004, *, r=0.0, theta=0.0, time=0.01, variant=None):
    """One half-sine strike per entry (broadcast), by default one variant per strike."""
    peaks, durations, r, theta, time = np.broadcast_arrays(
        np.atleast_1d(peaks), durations, r, theta, time
    )
    count = peaks.size
    force = np.stack(
        [synthesis.half_sine_pulse(p, d, force_rate=FORCE_RATE, window_length=WINDOW) for p, d in zip(peaks, durations)]
    )
    variant = np.arange(count) if variant is None else np.asarray(variant)
    return synthesis.HeadStrikes(
        variant=variant, time=time, r=r, theta=theta, force_window=force, force_rate=FORCE_RATE,
        variant_count=int(variant.max()) + 1,
    )


def _synthesize(head, strikes, duration=2.0, **options):
    """Synthesis at the tests' audio rate on the current (fixture's) device."""
    return synthesis.synthesize(head, strikes, sample_rate=FS, duration=duration, **options)


def amplitude_spectrum(signal):
    """Amplitude spectrum (Hann window, 4× zero padding) and its frequencies [Hz]."""
    size = 4 * signal.size
    return np.fft.rfftfreq(size, 1.0 / FS), np.abs(np.fft.rfft(signal * np.hanning(signal.size), size))


def _amplitude_at(frequency, spectrum, target):
    """Largest spectrum value within ±0.2 % of ``target`` [Hz]."""
    near = np.abs(frequency - target) <= 0.002 * target
    return spectrum[near].max()


def test_mode_ratios_are_those_of_the_ideal_membrane():
    """The ten lowest modes come out in frequency order with the tabulated ideal ratios (Bessel zeros)."""
    head = membrane.Membrane(radius=0.2, fundamental=200.0, modes=10)
    assert head.modes[:4] == ((0, 1), (1, 1), (2, 1), (0, 2))
    np.testing.assert_allclose(head.mode_ratios(), IDEAL_RATIOS, atol=5e-4)
    np.testing.assert_allclose(head.mode_frequencies()[0], 200.0 * head.mode_ratios())


def test_tension_and_fundamental_agree():
    """``from_tension`` gives ``f₀₁ = j₀₁/(2πR)·sqrt(T/σ)`` per variant, and ``tension`` inverts it."""
    tension = np.array([2000.0, 3000.0, 4000.0])
    head = membrane.Membrane.from_tension(0.1778, tension, areal_density=0.26)
    expected = 2.404825557695773 / (2 * math.pi * 0.1778) * np.sqrt(tension / 0.26)
    np.testing.assert_allclose(head.fundamental, expected, rtol=1e-12)
    np.testing.assert_allclose(head.tension, tension, rtol=1e-12)
    assert head.variant_count == 3


def test_bessel_function_matches_scipy(device):
    """The Warp ``bessel_j`` (Miller recurrence), seen through the strike gains, equals SciPy's ``J_m``."""
    special = pytest.importorskip("scipy.special")
    orders = np.arange(13)
    x = np.concatenate([[0.0, 1e-6, 1e-3], np.linspace(0.05, 40.0, 300)])
    gain = wp.zeros((x.size, orders.size), dtype=wp.float64)
    synthesis.strike_gains(
        wp.array(orders[None, :], dtype=int),
        wp.array(np.ones((1, orders.size)), dtype=wp.float64),
        wp.zeros(x.size, dtype=int),
        wp.array(x, dtype=wp.float64),
        wp.zeros(x.size, dtype=wp.float64),
        gain,
    )
    np.testing.assert_allclose(-gain.numpy(), special.jv(orders[None, :], x[:, None]), rtol=0, atol=1e-12)


def test_spectrum_peaks_at_mode_frequencies(device):
    """The ten strongest spectral peaks of a strike are the model's mode frequencies within 1 %."""
    find_peaks = pytest.importorskip("scipy.signal").find_peaks
    head = membrane.Membrane(radius=0.1778, fundamental=200.0, modes=10, decay_time=0.5)
    signal = _synthesize(head, _strikes(40.0, r=EVEN_RADIUS * head.radius))[0]
    frequency, spectrum = amplitude_spectrum(signal)
    peaks, _ = find_peaks(spectrum)
    strongest = np.sort(frequency[peaks[np.argsort(spectrum[peaks])[-10:]]])
    model = np.sort(head.mode_frequencies()[0])
    np.testing.assert_allclose(strongest, model, rtol=FREQUENCY_TOLERANCE)
    np.testing.assert_allclose(strongest, 200.0 * np.array(IDEAL_RATIOS), rtol=FREQUENCY_TOLERANCE)


def test_timpano_principal_modes_are_nearly_harmonic(device):
    """The timpano preset's (1,1), (2,1), (3,1) sound near 2 : 3 : 4 and a strike peaks there."""
    head = membrane.timpano(principal=146.8)
    principal = {mode: f for mode, f in zip(head.modes, head.mode_frequencies()[0])}
    ratios = np.array([principal[(1, 1)], principal[(2, 1)], principal[(3, 1)]]) / principal[(1, 1)]
    np.testing.assert_allclose(ratios, [1.0, 1.5, 2.0], rtol=FREQUENCY_TOLERANCE)
    assert head.radius == pytest.approx(0.3302)
    signal = _synthesize(head, _strikes(40.0, r=0.25 * head.radius))[0]
    frequency, spectrum = amplitude_spectrum(signal)
    peak = frequency[np.argmax(spectrum)]
    assert min(abs(peak - f) / f for f in principal.values()) < FREQUENCY_TOLERANCE


def test_centre_strike_excites_no_asymmetric_mode(device):
    """A centre strike sounds exactly like the head's m = 0 modes alone; an off-centre one has every m ≥ 1 peak."""
    head = membrane.Membrane(radius=0.1778, fundamental=400.0, modes=10, decay_time=1.0, decay_exponent=0.0)
    axisymmetric = membrane.Membrane(
        radius=0.1778, fundamental=400.0, modes=tuple(mode for mode in head.modes if mode[0] == 0),
        decay_time=1.0, decay_exponent=0.0,
    )
    strikes = _strikes(40.0, r=[0.0, EVEN_RADIUS * head.radius])
    full = _synthesize(head, strikes)
    only_m0 = _synthesize(axisymmetric, strikes)
    np.testing.assert_allclose(full[0], only_m0[0], rtol=0, atol=1e-6 * np.abs(full[0]).max())
    assert np.abs(full[1] - only_m0[1]).max() > 0.1 * np.abs(full[1]).max()
    frequency, centre = amplitude_spectrum(full[0])
    _, off_centre = amplitude_spectrum(full[1])
    for (m, _), f in zip(head.modes, head.mode_frequencies()[0]):
        if m >= 1:
            assert _amplitude_at(frequency, off_centre, f) > 10.0 * _amplitude_at(frequency, centre, f), (m, f)


def test_louder_strikes_carry_more_energy(device):
    """Bigger force pulses give more sound energy, quadratically in the force (the model is linear)."""
    head = membrane.snare()
    peaks = np.array([10.0, 40.0, 160.0])
    signal = _synthesize(head, _strikes(peaks, r=0.5 * head.radius), duration=1.0)
    energy = (signal.astype(np.float64) ** 2).sum(axis=1)
    assert np.all(np.diff(energy) > 0)
    np.testing.assert_allclose(energy[1:] / energy[:-1], 16.0, rtol=1e-4)


def test_shorter_contact_is_brighter(device):
    """Same impulse: a 3 ms half-sine contact puts a larger share of energy above 2·f₀₁ than an 8 ms one."""
    head = membrane.Membrane(radius=0.1778, fundamental=100.0, modes=10, decay_time=0.5)
    durations = np.array([0.003, 0.008])
    strikes = _strikes(0.1 / durations, durations, r=EVEN_RADIUS * head.radius)
    impulse = strikes.force_window.sum(axis=1) / FORCE_RATE
    assert impulse[0] == pytest.approx(impulse[1], rel=0.01)
    signal = _synthesize(head, strikes)
    frequency, short = amplitude_spectrum(signal[0])
    _, long = amplitude_spectrum(signal[1])
    high = frequency > 2.0 * 100.0

    def share(spectrum):
        return (spectrum[high] ** 2).sum() / (spectrum**2).sum()

    assert share(short) > 2.0 * share(long)


def measured_decay_times(signal, frequencies, *, start=0.05, length=0.25, gap=0.1, sample_rate=FS):
    """Amplitude decay time [s] at each frequency [Hz]: the ratio of the signal's demodulated
    amplitude in two Blackman–Harris windows of ``length`` s, ``gap`` s apart, from ``start`` s."""
    signal = np.asarray(signal, dtype=np.float64)
    length, first, gap = (int(round(value * sample_rate)) for value in (length, start, gap))
    n = np.arange(length)
    phase = 2 * np.pi * n / length
    blackman_harris = 0.35875 - 0.48829 * np.cos(phase) + 0.14128 * np.cos(2 * phase) - 0.01168 * np.cos(3 * phase)
    times = []
    for f in frequencies:
        carrier = blackman_harris * np.exp(-2j * np.pi * f * n / sample_rate)
        early = abs(signal[first : first + length] @ carrier)
        late = abs(signal[first + gap : first + gap + length] @ carrier)
        times.append((gap / sample_rate) / math.log(early / late))
    return np.array(times)


def test_decay_times_match_damping(device):
    """Each mode's amplitude decays with its model decay time within 5 % (windowed demodulation)."""
    head = membrane.Membrane(radius=0.1778, fundamental=400.0, modes=10, decay_time=0.5, decay_exponent=1.0)
    signal = _synthesize(head, _strikes(40.0, r=EVEN_RADIUS * head.radius), duration=1.0)[0]
    measured = measured_decay_times(signal, head.mode_frequencies()[0])
    np.testing.assert_allclose(measured, head.mode_decay_times()[0], rtol=DECAY_TOLERANCE)


def test_per_variant_sweep_and_membrane_list(device):
    """A tension sweep sets each variant's pitch, and a list of different heads gives each variant its own."""
    sweep = membrane.snare(fundamental=np.array([200.0, 300.0]))
    lists = [membrane.tom(fundamental=150.0), membrane.timpano(principal=120.0)]
    strikes = _strikes([40.0, 40.0], r=0.3 * 0.1778)
    for heads in (sweep, lists):
        table = membrane.mode_table(heads, 2)
        signal = _synthesize(heads, strikes)
        for v in range(2):
            frequency, spectrum = amplitude_spectrum(signal[v])
            peak = frequency[np.argmax(spectrum)]
            model = table.frequency[v][table.readout[v] > 0]
            assert np.min(np.abs(model - peak) / model) < FREQUENCY_TOLERANCE
    assert membrane.mode_table(lists, 2).readout[1, 6:].sum() == 0  # timpano has 6 modes, padded to 10


def test_batch_normalisation_keeps_relative_loudness(device):
    """One gain for the batch: the loudest sample reaches the target, none exceeds full scale, ratios are kept."""
    head = membrane.snare()
    signal = _synthesize(head, _strikes([5.0, 20.0, 80.0, 320.0], r=0.4 * head.radius), duration=1.0)
    scaled, gain = synthesis.normalize(signal)
    assert np.abs(scaled).max() <= 1.0
    assert np.abs(scaled).max() == pytest.approx(synthesis.DEFAULT_PEAK, rel=1e-6)
    rms = np.sqrt((signal.astype(np.float64) ** 2).mean(axis=1))
    scaled_rms = np.sqrt((scaled.astype(np.float64) ** 2).mean(axis=1))
    np.testing.assert_allclose(scaled_rms / scaled_rms[-1], rms / rms[-1], rtol=1e-5)
    np.testing.assert_allclose(scaled, signal * gain, rtol=1e-5, atol=1e-7)
    silent, unit = synthesis.normalize(np.zeros((2, 10)))
    assert unit == 1.0 and not silent.any()


def test_strike_clips_isolated_and_in_context(device):
    """Isolated clips hold one strike on a head at rest; in-context clips also hold the earlier strike's ring."""
    head = membrane.tom()
    strikes = _strikes([40.0, 40.0], r=0.5 * head.radius, time=[0.1, 0.3], variant=[0, 0])
    signal = _synthesize(head, strikes, duration=1.0)[0]
    options = dict(clip_duration=0.15, pre_roll=0.01, sample_rate=FS)
    alone = synthesis.strike_clips(head, strikes, isolated=True, **options)
    context = synthesis.strike_clips(head, strikes, isolated=False, **options)
    assert alone.shape == context.shape == (2, int(0.15 * FS))
    start = int(0.1 * FS) - int(0.01 * FS)
    np.testing.assert_allclose(context[0], signal[start : start + alone.shape[1]], atol=1e-6)
    scale = np.abs(alone).max()
    np.testing.assert_allclose(alone[0], context[0], atol=1e-5 * scale)
    np.testing.assert_allclose(alone[1], alone[0], atol=1e-5 * scale)
    assert np.abs(context[1] - alone[1]).max() > 0.05 * scale
    assert np.abs(alone[:, : int(0.01 * FS)]).max() == 0.0


def test_wav_round_trip(device, tmp_path):
    """16-bit WAV reads back with the stdlib ``wave`` within one LSB; 32-bit float WAV reads back exactly."""
    head = membrane.snare()
    signal, _ = synthesis.normalize(_synthesize(head, _strikes(40.0, r=0.5 * head.radius), duration=0.5))
    path = audiofiles.write_wav(tmp_path / "strike.wav", signal[0], FS)
    with wave.open(str(path), "rb") as wav:
        assert (wav.getnchannels(), wav.getsampwidth(), wav.getframerate()) == (1, 2, FS)
        assert wav.getnframes() == signal.shape[1]
        pcm = np.frombuffer(wav.readframes(wav.getnframes()), dtype="<i2")
    np.testing.assert_allclose(pcm / 32767.0, signal[0], atol=0.5 / 32767.0 + 1e-7)
    with pytest.raises(UserError):
        audiofiles.write_wav(tmp_path / "loud.wav", 2.0 * signal[0], FS)
    wavfile = pytest.importorskip("scipy.io.wavfile")
    path = audiofiles.write_wav(tmp_path / "strike_f32.wav", signal[0], FS, sample_format="float32")
    rate, data = wavfile.read(path)
    assert rate == FS and data.dtype == np.float32
    np.testing.assert_array_equal(data, signal[0])


def _step_head(model, state, forces, r, theta):
    """Step one variant's head through ``forces`` [N]; return the displacement at (r, θ) after each step."""
    force = wp.zeros(1, dtype=float)
    r_in = wp.full(1, r, dtype=float)
    theta_in = wp.full(1, theta, dtype=float)
    displacement = wp.zeros(1, dtype=float)
    history = np.empty(len(forces))
    states = np.empty((len(forces),) + state.shape + (4,))
    for i, value in enumerate(forces):
        force.fill_(float(value))
        model.step(state, force, r_in, theta_in)
        model.displacement(state, r_in, theta_in, displacement)
        history[i] = displacement.numpy()[0]
        states[i] = state.numpy()
    return history, states


def test_point_force_on_head_state_decays_at_mode_rates(device):
    """Two-way head state: a point force pushes the head in, then each mode's amplitude decays at its own rate."""
    head = membrane.tom(modes=((0, 1), (1, 1), (2, 1)), decay_time=0.05)
    dt = 1.0e-4
    r, theta = 0.4 * head.radius, 0.3
    forces = np.zeros(1200)
    forces[:40] = synthesis.half_sine_pulse(50.0, 0.004, force_rate=1.0 / dt, window_length=40)
    model = membrane.membrane_model(head, variant_count=1, time_step=dt)
    history, states = _step_head(model, model.state(), forces, r, theta)
    assert history[:40].min() < 0.0  # the head gives way under the stick (+z is up)
    special = pytest.importorskip("scipy.special")
    table = model.table
    shapes = special.jv(table.order[0], table.wavenumber[0] * r)
    q = states[:, 0]
    angle = table.order[0] * theta
    host = (shapes * (q[..., 0] * np.cos(angle) + q[..., 2] * np.sin(angle))).sum(axis=1)
    np.testing.assert_allclose(history, host, rtol=1e-4, atol=1e-6 * np.abs(host).max())
    omega0 = np.sqrt((2 * np.pi * table.frequency[0]) ** 2 + table.decay_time[0] ** -2)
    amplitude = np.sqrt(q[..., 0] ** 2 + q[..., 2] ** 2 + (q[..., 1] ** 2 + q[..., 3] ** 2) / omega0**2)
    early, late = 200, 1000
    measured = (late - early) * dt / np.log(amplitude[early] / amplitude[late])
    np.testing.assert_allclose(measured, table.decay_time[0], rtol=DECAY_TOLERANCE)
    np.testing.assert_array_equal(q[:, 0, 2:], 0.0)  # the (0, 1) mode has no sine partner


def test_head_state_and_audio_synthesis_agree(device):
    """Stepped at the audio rate, the two-way head state's modal velocities sum to the synthesised signal."""
    head = membrane.snare(modes=6)
    steps = 2400
    pulse = synthesis.half_sine_pulse(30.0, 0.004, force_rate=FS, window_length=240)
    forces = np.zeros(steps)
    forces[48:288] = pulse
    strikes = synthesis.HeadStrikes(
        variant=[0], time=[48 / FS], r=[0.5 * head.radius], theta=[0.0], force_window=pulse[None], force_rate=FS,
        variant_count=1,
    )
    signal = _synthesize(head, strikes, duration=steps / FS)[0]
    model = membrane.membrane_model(head, variant_count=1, time_step=1.0 / FS)
    _, states = _step_head(model, model.state(), forces, 0.5 * head.radius, 0.0)
    velocity = states[:, 0, :, 1].sum(axis=1)  # v_cos after step i is the velocity at sample i + 1
    np.testing.assert_allclose(signal[1:], velocity[:-1], rtol=0, atol=1e-4 * np.abs(signal).max())


def test_bad_input_is_refused(device):
    """Strikes or modes the synthesis cannot honour raise a UserError naming the problem."""
    head = membrane.snare()
    with pytest.raises(UserError, match="Nyquist"):
        synthesis.synthesize(head, _strikes(10.0), sample_rate=2000, duration=0.1)
    with pytest.raises(UserError, match="force windows"):
        synthesis.HeadStrikes(
            variant=[0], time=[0.0], r=[0.0], theta=[0.0], force_window=np.zeros(5), force_rate=1e4, variant_count=1
        )
    with pytest.raises(UserError, match="variants"):
        synthesis.HeadStrikes(
            variant=[0, 3], time=[0, 0], r=[0, 0], theta=[0, 0], force_window=np.zeros((2, 3)), force_rate=1e4,
            variant_count=2,
        )
    with pytest.raises(UserError, match="sweeps"):
        _synthesize(membrane.snare(fundamental=np.array([200.0, 250.0, 300.0])), _strikes([1.0, 1.0]))


def test_modal_kernels_compile_for_cuda(tmp_path):
    """The modal kernels module compiles to PTX for sm_90 with NVRTC (no GPU needed)."""
    if 90 not in wp.get_cuda_supported_archs():
        pytest.skip("NVRTC for sm_90 is not available")
    artifacts = wp.compile_aot_module(modal, arch=90, use_ptx=True, module_dir=tmp_path)
    assert artifacts and all(path.exists() and path.stat().st_size > 0 for path in artifacts)
