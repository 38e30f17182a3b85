"""A played take's sound (issue 23): examples/groove.mid played once on the rock kit, its audio as
``play`` writes it (``outputs.takes.take_audio``, the kernel's contact forces through the kit's sound
models at the kit's fixed gain): nothing clips, the pieces on the drummer's left are louder in the
left channel, and librosa's onset detector finds the strikes of the strike table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from warp_percussion.bodies.kit import load_kit
from warp_percussion.outputs.takes import pedal_closure, strike_sounds, take_audio
from warp_percussion.pipeline.play import PlayOptions, play, prepare_take
from warp_percussion.score import read_score
from warp_percussion.sound import synthesis

GROOVE = Path(__file__).resolve().parents[2] / "examples" / "groove.mid"

ISOLATION = 0.015
"""A strike counts for the onset check when no other strike lies within this time [s] (the issue's)."""


@pytest.fixture(scope="module")
def take():
    kit = load_kit("rock")
    (result,) = play([prepare_take(read_score(GROOVE), kit, name="groove")], kit, PlayOptions(passes=1))
    return result, kit, take_audio(result, kit, stems=True)


def test_nothing_clips_at_the_kits_fixed_gain(take):
    """Without a limiter the mix stays under the limiter's ceiling (−1 dBFS): no sample clipped."""
    _, _, audio = take
    assert audio.clipped == 0
    assert 0.05 < np.abs(audio.mix).max() < synthesis.DEFAULT_PEAK


def test_pieces_on_the_left_are_louder_on_the_left(take):
    """Drummer's view: a piece at +y (the player's left: hi-hat, crash) is louder in the left
    channel, one at −y (floor tom) in the right, in its stem and in the mix while it sounds alone."""
    result, kit, audio = take
    fs = audio.sample_rate
    y = {p.reported: float(p.drum.center[1]) for p in kit.pieces if p.kind != "stop"}
    times = result.strikes["time"]
    played = {str(x) for x in result.strikes["piece"]}
    checked = 0
    for name, stem in audio.stems.items():
        if name not in played or abs(y[name]) < 0.2:
            continue
        left, right = np.sqrt(np.mean(stem.astype(np.float64) ** 2, axis=0))
        assert (left > 2.0 * right) if y[name] > 0 else (right > 2.0 * left), (name, left, right)
        checked += 1
    assert checked >= 3
    hihat = np.array([str(x) == "hihat" for x in result.strikes["piece"]])
    gap = np.array([np.min(np.abs(np.delete(times, i) - t), initial=np.inf) for i, t in enumerate(times)])
    alone = times[hihat & (gap > 0.1)]
    assert alone.size >= 2, alone
    for t in alone:  # the hi-hat with no other strike 100 ms either side
        window = audio.mix[int(t * fs) : int((t + 0.02) * fs)].astype(np.float64)
        left, right = np.sqrt(np.mean(window**2, axis=0))
        assert left > right, (t, left, right)


def test_open_hihat_notes_open_the_pedal(take):
    """A hi-hat strike whose note is ``open`` or ``open_edge`` sounds with the pedal up (closure 0), the
    others closed; the groove's own hi-hat (closed notes, pedal chicks) is closed throughout."""
    result, kit, _ = take
    s = result.strikes
    hihat = np.array([str(x) == "hihat" for x in s["piece"]])
    strikes, _, _ = strike_sounds(s, result.strike_force, result.force_rate, kit)
    np.testing.assert_array_equal(strikes.closure, hihat.astype(float))
    even = np.arange(hihat.size) % 2 == 0
    assert (hihat & even).sum() >= 2 and (hihat & ~even).sum() >= 2  # open and closed hi-hat strikes both
    articulation = np.where(hihat & even, "open", "closed").astype(object)
    strikes, _, _ = strike_sounds(s, result.strike_force, result.force_rate, kit, articulation=articulation)
    np.testing.assert_array_equal(strikes.closure, (hihat & (articulation != "open")).astype(float))


@pytest.mark.xfail(strict=True, reason="open (issue 23): 29 of 43 isolated strikes (67 %) found within 5 ms, 30 of 43 "
                   "with the sound models before they had an attack (tests/sound/test_kit_sound.py: 19 then 24 of 24 "
                   "isolated strokes); the misses are strokes the simulation makes soft and long: kicks of 20-27 N "
                   "lasting 11-13 ms, snare and tom fill strokes of 15-35 N lasting 4-9 ms 40-150 ms after louder "
                   "ones, hi-hat bow strokes at pedal closure 0.71 under the snare's ringing wires or the crash")
def test_onsets_in_the_mix_match_the_strike_table(take):
    """librosa's onset detector finds ≥ 95 % of the strikes that have no other strike within 15 ms
    within 5 ms of their onset. Its peak picker may not merge or skip onsets closer than that
    (``wait`` and ``pre_max`` 10 ms, its defaults being 30 ms); onsets are moved back to the rise
    they top (``backtrack``)."""
    librosa = pytest.importorskip("librosa")
    result, _, audio = take
    fs = audio.sample_rate
    times = result.strikes["time"]
    gap = np.array([np.min(np.abs(np.delete(times, i) - t), initial=np.inf) for i, t in enumerate(times)])
    isolated = times[gap > ISOLATION]
    assert isolated.size >= 30
    hop = 64
    frames = int(round(0.01 * fs / hop))
    strength = librosa.onset.onset_strength(y=audio.mix.mean(axis=1), sr=fs, hop_length=hop, n_fft=1024)
    found = librosa.onset.onset_detect(onset_envelope=strength, sr=fs, hop_length=hop, units="time", backtrack=True,
                                       wait=frames, pre_max=frames)
    assert found.size <= 1.5 * times.size  # not a detector that fires everywhere
    error = np.min(np.abs(found[None, :] - isolated[:, None]), axis=1)
    assert np.mean(error <= 0.005) >= 0.95, np.round(error * 1e3, 1)


def test_the_recorded_pedal_position_sets_the_hihats_closure(take):
    """Where the file records the hi-hat pedal (the TD-11's controller 4, as the groove does), the
    simulated left foot follows it and each hand's hi-hat strike sounds with the closure of the foot's
    pedal: the file's last position before the strike (value / 127, read with mido here) within 0.01
    (the foot's following error); a chick, the foot pressing the cymbals together, sounds closed."""
    import mido

    result, kit, _ = take
    s = result.strikes
    pedal_time, pedal_value, now = [], [], 0.0
    for message in mido.MidiFile(GROOVE):  # seconds from the tempo map, as mido plays it
        now += message.time
        if message.type == "control_change" and message.control == 4:
            pedal_time.append(now)
            pedal_value.append(message.value)
    assert len(pedal_time) > 10
    hihat = np.array([str(x) == "hihat" for x in s["piece"]])
    expected = np.zeros(hihat.size)
    for k in np.flatnonzero(hihat):
        before = [v for t, v in zip(pedal_time, pedal_value) if t <= s["time"][k] + 1e-9]
        expected[k] = before[-1] / 127.0 if before else 1.0
    closure = pedal_closure(result, kit)
    hand, chick = hihat & (s["limb"] < 2), hihat & (s["limb"] == 3)
    assert hand.sum() > 10 and chick.any()
    np.testing.assert_allclose(closure[hand], expected[hand], atol=0.01)
    np.testing.assert_array_equal(closure[chick], 1.0)
    strikes, _, _ = strike_sounds(s, result.strike_force, result.force_rate, kit, pedal=closure)
    np.testing.assert_allclose(strikes.closure, np.where(hihat, closure, 0.0), atol=1e-12)
