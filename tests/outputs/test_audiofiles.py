"""The sound of simulated strikes: the membrane driven by the contact forces the step kernel computed.

One module-scoped batch of the pendulum rig of ``test_contact`` (a stick swung into a vertical
head) gives four real strikes: at the head's centre, off-centre, off-centre and faster, off-centre
on a stiffer head. Their force windows and event positions drive the membrane through
:func:`warp_percussion.sound.synthesis.render_run`. The two-way coupling runs the same rig with the coupled
step kernel.
"""

import dataclasses
import json
import wave

import numpy as np
import pytest
import warp as wp

from tests.sim.test_contact import THETA0, pendulum, vertical_head
from tests.sound.test_audio import (
    DECAY_TOLERANCE,
    FREQUENCY_TOLERANCE,
    FS,
    IDEAL_RATIOS,
    amplitude_spectrum,
    measured_decay_times,
)
from warp_percussion.bodies.membrane import drum_membrane, membrane_model
from warp_percussion.bodies.reference import Reference
from warp_percussion.cli.main import main
from warp_percussion.core.errors import UserError
from warp_percussion.outputs import audiofiles
from warp_percussion.pipeline.run import RunResult, simulate
from warp_percussion.pipeline.scenario import scenario_from_settings
from warp_percussion.sim.io import build_model, build_reference_bank
from warp_percussion.sim.simulator import SimOptions, Simulator
from warp_percussion.sim.strikes import strike_table
from warp_percussion.sound import synthesis

DURATION = 0.3
"""Simulated time [s]: the swing reaches the head at ≈ 0.23 s and leaves it before 0.25 s."""

OFF_CENTRE = 0.09
"""Distance of the off-centre strikes from the head's centre [m] (≈ half the snare's radius)."""

HEAD = dict(fundamental=150.0, decay_time=1.0, modes=10)
"""Membrane of the rendered sound: all ten modes below the stiff head's first force-spectrum zero."""

TAIL = 1.5
"""Sound rendered after the simulation [s]."""


def _reference(release_angle):
    frames = int(DURATION * 250) + 2
    return Reference(rate=250.0, q=np.full((frames, 1), -release_angle), tip=np.zeros((frames, 1, 3)))


def _options():
    return SimOptions(mode="joint", dt=1.0e-3, duration=DURATION, record_rate=1000.0, contact_substeps=10)


def _struck_result(drums, references, *, membranes=None):
    """A :class:`RunResult` of the pendulum rig, one variant per (drum, reference)."""
    options = _options()
    out = simulate([pendulum()] * len(drums), references, np.arange(len(drums), dtype=np.int32), options,
                   drums=drums, membranes=membranes)
    table, forces = strike_table(out, drums)
    scenario = scenario_from_settings({"sim": {"dt": options.dt, "duration": DURATION}}, source="pendulum rig")
    return RunResult(
        trajectories={"time": out.time, **out.recording}, metrics={}, scenario=scenario,
        characters=[pendulum()] * len(drums), drums=list(drums), references=list(references),
        reference_index=np.arange(len(drums), dtype=np.int32), strikes=table, strike_forces=forces,
        scenarios=[scenario] * len(drums), info={"force_rate": options.force_rate},
    )


def _off_centre(drum):
    """The same head moved along its u axis, so the tip lands ``OFF_CENTRE`` from its centre."""
    return drum.with_(center=drum.center + OFF_CENTRE * drum.frame()[0])


@pytest.fixture(scope="module")
def struck():
    """Variants: 0 centre, 1 off-centre, 2 off-centre and faster, 3 off-centre on a 10× stiffer head."""
    head = vertical_head(0.2)
    stiff = vertical_head(0.2, head_stiffness=10.0 * head.head_stiffness)
    drums = [head, _off_centre(head), _off_centre(head), _off_centre(stiff)]
    references = [_reference(THETA0), _reference(THETA0), _reference(1.6 * THETA0), _reference(THETA0)]
    result = _struck_result(drums, references)
    assert list(result.strikes["variant"]) == [0, 1, 2, 3]  # one head strike each
    signal = audiofiles.render_run(result, sample_rate=FS, tail=TAIL, device="cpu", **HEAD)
    return result, signal.astype(np.float64)


def _head():
    return drum_membrane("snare", vertical_head(0.0).radius, **HEAD)


def _after_contact(result, signal, variant):
    """The ringing after the variant's contact ends."""
    row = result.strikes.iloc[variant]
    return signal[variant, int((row["time"] + row["duration"] + 0.005) * FS):]


def test_simulated_strikes_drive_the_membrane(struck):
    """The rendered batch has one signal per variant, silent before its strike's simulated onset."""
    result, signal = struck
    assert signal.shape == (4, round((DURATION + TAIL) * FS))
    for v, onset in enumerate(result.strikes["time"]):
        assert not signal[v, : int(onset * FS)].any()
        assert np.abs(signal[v]).max() > 0
    np.testing.assert_allclose(result.strikes["r"][1:], OFF_CENTRE, rtol=0.01)
    assert result.strikes["r"][0] < 1e-3


def test_spectrum_peaks_at_mode_frequencies(struck):
    """The ten strongest peaks of an off-centre simulated strike are the modes, the ideal ratios, within 1 %."""
    find_peaks = pytest.importorskip("scipy.signal").find_peaks
    result, signal = struck
    frequency, spectrum = amplitude_spectrum(_after_contact(result, signal, 3))
    peaks, _ = find_peaks(spectrum)
    strongest = np.sort(frequency[peaks[np.argsort(spectrum[peaks])[-10:]]])
    model = np.sort(_head().mode_frequencies()[0])
    np.testing.assert_allclose(strongest, model, rtol=FREQUENCY_TOLERANCE)
    np.testing.assert_allclose(strongest, HEAD["fundamental"] * np.array(IDEAL_RATIOS), rtol=FREQUENCY_TOLERANCE)


def test_centre_strike_excites_no_asymmetric_mode(struck):
    """The centre strike (r < 1 mm) sounds like the head's m = 0 modes alone (within 0.5 % of its
    peak); the off-centre one differs from them by more than half its peak."""
    result, signal = struck
    head = _head()
    axisymmetric = dataclasses.replace(head, modes=tuple(mode for mode in head.modes if mode[0] == 0))
    only_m0 = audiofiles.render_run(result, variants=[0, 1], membranes=[axisymmetric] * 2, sample_rate=FS, tail=TAIL,
                               device="cpu")
    for v, bound in ((0, 0.005), (1, None)):
        difference = np.abs(signal[v] - only_m0[v]).max() / np.abs(signal[v]).max()
        assert difference < bound if bound else difference > 0.5, (v, difference)


def test_faster_strike_is_louder(struck):
    """A faster swing hits harder (simulated impact speed and impulse) and gives more sound energy."""
    result, signal = struck
    slow, fast = result.strikes.iloc[1], result.strikes.iloc[2]
    assert fast["velocity"] > 1.3 * slow["velocity"] and fast["impulse"] > slow["impulse"]
    energy = (signal**2).sum(axis=1)
    assert energy[2] > 1.5 * energy[1]
    # a linear head: energy ∝ impulse² for the same pulse shape; the faster strike's contact is also
    # shorter (Hertz: ∝ v^-1/5), which drives the modes harder still
    assert fast["duration"] < slow["duration"]
    assert energy[2] / energy[1] > (fast["impulse"] / slow["impulse"]) ** 2


def test_stiffer_head_shorter_contact_is_brighter(struck):
    """The stiffer head's shorter contact puts a larger share of the sound energy above 2·f₀₁."""
    result, signal = struck
    soft, stiff = result.strikes.iloc[1], result.strikes.iloc[3]
    assert stiff["duration"] < 0.6 * soft["duration"]
    frequency, soft_spectrum = amplitude_spectrum(signal[1])
    _, stiff_spectrum = amplitude_spectrum(signal[3])
    high = frequency > 2.0 * HEAD["fundamental"]

    def share(spectrum):
        return (spectrum[high] ** 2).sum() / (spectrum**2).sum()

    assert share(stiff_spectrum) > 2.0 * share(soft_spectrum)


def test_decay_times_match_damping(struck):
    """Every mode of the simulated strike rings down with its model decay time within 5 %."""
    result, signal = struck
    head = _head()
    # long windows: (0, 3) and (5, 1) lie only 7 Hz apart
    measured = measured_decay_times(_after_contact(result, signal, 3), head.mode_frequencies()[0], start=0.02,
                                    length=0.8, gap=0.3)
    np.testing.assert_allclose(measured, head.mode_decay_times()[0], rtol=DECAY_TOLERANCE)


def test_strike_clips_sit_next_to_the_rows(struck):
    """One clip per strike row; the isolated clip is the variant's signal from its onset."""
    result, signal = struck
    clips = audiofiles.run_strike_clips(result, clip_duration=0.2, sample_rate=FS, device="cpu", **HEAD)
    assert clips.shape == (4, int(0.2 * FS))
    for v, onset in enumerate(result.strikes["time"]):
        start = int(np.floor(onset * FS))
        scale = np.abs(clips[v]).max()
        np.testing.assert_allclose(clips[v], signal[v, start : start + clips.shape[1]], atol=1e-5 * scale)


def test_wav_files_of_a_batch_share_one_gain(struck, tmp_path):
    """write_run_audio: WAVs read back (wave) as signal × the one gain of audio.json, no sample clipped."""
    result, signal = struck
    summary = audiofiles.write_run_audio(result, tmp_path, sample_rate=FS, tail=TAIL, device="cpu", **HEAD)
    written = json.loads((tmp_path / audiofiles.AUDIO_SUMMARY).read_text())
    assert written["gain"] == pytest.approx(summary["gain"]) and written["sample_rate"] == FS
    gain = written["gain"]
    assert np.abs(signal).max() * gain == pytest.approx(synthesis.DEFAULT_PEAK, rel=1e-5)
    for entry in written["variants"]:
        with wave.open(str(tmp_path / entry["file"]), "rb") as wav:
            assert (wav.getnchannels(), wav.getsampwidth(), wav.getframerate()) == (1, 2, FS)
            pcm = np.frombuffer(wav.readframes(wav.getnframes()), dtype="<i2") / 32767.0
        assert np.abs(pcm).max() < 1.0
        np.testing.assert_allclose(pcm, signal[entry["variant"]] * gain, atol=1.0 / 32767.0)
        np.testing.assert_allclose(entry["frequency"], _head().mode_frequencies()[0])
    with pytest.raises(UserError, match="clip"):
        audiofiles.write_run_audio(result, tmp_path / "loud", gain=10 * gain, sample_rate=FS, tail=TAIL, **HEAD)
    assert not (tmp_path / "loud").exists() or not any((tmp_path / "loud").iterdir())


def test_cli_run_and_audio_write_wavs(tmp_path, capsys):
    """`run` with outputs.audio = true and `audio RUN_DIR` write WAVs of the adult arm's real strikes."""
    run_dir = tmp_path / "run"
    overrides = ["sim.duration=0.6", "variants=1", "drum.center=[0.6, 0.03, 1.255]", "outputs.audio=true"]
    assert main(["--quiet", "run", "basic-stroke", "--out", str(run_dir)]
                + [x for o in overrides for x in ("-o", o)]) == 0
    first = json.loads((run_dir / "audio" / audiofiles.AUDIO_SUMMARY).read_text())
    assert first["variants"][0]["strike_count"] >= 1
    assert first["peak"] == pytest.approx(synthesis.DEFAULT_PEAK, abs=0.5 / 32767.0)  # the batch's own gain
    assert main(["--quiet", "audio", str(run_dir), "--out", str(tmp_path / "a"), "--rate", "32000", "--modes", "4",
                 "--gain", str(first["gain"])]) == 0
    again = json.loads((tmp_path / "a" / audiofiles.AUDIO_SUMMARY).read_text())
    assert again["gain"] == first["gain"] and len(again["variants"][0]["modes"]) == 4
    with wave.open(str(tmp_path / "a" / "variant-00000.wav"), "rb") as wav:
        assert wav.getframerate() == 32000 and wav.getnframes() == again["sample_count"]
    assert main(["--quiet", "audio", str(run_dir), "--out", str(tmp_path / "b"), "--variants", "3"]) == 2
    assert "out of range" in capsys.readouterr().err


def test_coupling_lengthens_and_softens_the_contact():
    """Two-way coupling: the head gives way under the stick, so the contact lasts longer with a lower
    peak force; a head that cannot move (zero modal input) gives the default kernel's numbers bitwise."""
    drum = vertical_head(0.2)
    head = drum_membrane(drum.membrane, drum.radius)
    references = [_reference(THETA0)] * 2
    drums = [drum, _off_centre(drum)]
    one_way = _struck_result(drums, references)
    coupled = _struck_result(drums, references, membranes=[head, head])
    for v in range(2):
        free, moving = one_way.strikes.iloc[v], coupled.strikes.iloc[v]
        assert moving["velocity"] == pytest.approx(free["velocity"], rel=1e-6)  # same swing up to the contact
        assert moving["duration"] > 1.05 * free["duration"]
        assert moving["peak_force"] < 0.95 * free["peak_force"]

    options = _options()
    model = build_model([pendulum()], [drum])
    bank = build_reference_bank([references[0]], np.zeros(1, np.int32))
    q0 = np.array([[-THETA0]])
    still = membrane_model([head], variant_count=1, time_step=(options.dt, options.dt / options.contact_substeps))
    still = dataclasses.replace(still, mode_input=wp.zeros_like(still.mode_input))
    fixed = Simulator(model, bank, options, q0, head=still).run()
    default = Simulator(model, bank, options, q0).run()
    for key, value in default.recording.items():
        np.testing.assert_array_equal(fixed.recording[key], value, err_msg=key)
    np.testing.assert_array_equal(fixed.force_window, default.force_window)
    assert not fixed.diverged.any() and default.event_count[0] == 1


def test_sweep_writes_strike_audio_next_to_the_rows(tmp_path):
    """outputs.strike_audio: a tension sweep's dataset holds one clip per strike row, pitched by its tension."""
    from warp_percussion.bodies.membrane import J01, MYLAR_HEAD_DENSITY
    from warp_percussion.outputs.dataset import load_dataset, run_sweep
    from warp_percussion.pipeline.sweep import load_sweep

    (tmp_path / "sweep.toml").write_text(
        '[sweep]\ndescription = "tension"\nscenario = "basic-stroke"\nmethod = "grid"\n'
        '[set]\n"sim.duration" = 0.6\n"outputs.trajectories" = false\n"outputs.strike_audio" = true\n'
        '"audio.clip_duration" = 0.3\n"drum.center" = [0.6, 0.03, 1.255]\n'
        '[axes]\n"drum.tension" = [3000.0, 6000.0]\n')
    run_sweep(load_sweep(tmp_path / "sweep.toml"), tmp_path / "data", device="cpu")
    table, arrays = load_dataset(tmp_path / "data", arrays=True)
    assert arrays["audio"].shape == (len(table), int(0.3 * 48000)) and len(table) >= 2
    radius = vertical_head(0.0).radius
    for tension, clip in zip(table["drum.tension"], arrays["audio"]):
        frequency = np.fft.rfftfreq(4 * clip.size, 1.0 / 48000)
        peak = frequency[np.argmax(np.abs(np.fft.rfft(clip, 4 * clip.size)))]
        f01 = J01 / (2 * np.pi * radius) * np.sqrt(tension / MYLAR_HEAD_DENSITY)
        assert peak == pytest.approx(f01, rel=FREQUENCY_TOLERANCE)
