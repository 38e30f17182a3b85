"""The live mode (docs/live.md): the Session stepping API and the headless ``live`` command."""

import json
from pathlib import Path

import numpy as np
import pytest

from warp_percussion.cli.main import main
from warp_percussion.live.session import AUDIO_DELAY, Session, session_take
from warp_percussion.outputs.takes import strike_sounds
from warp_percussion.sound.kit import render_kit

ROOT = Path(__file__).resolve().parents[2]
GROOVE = ROOT / "examples" / "groove.mid"


@pytest.fixture(scope="module")
def session():
    return Session("rock", latency=0.15)


def _run(session, seconds, n=2):
    results = [session.step(n) for _ in range(int(round(seconds / session.dt)) // n)]
    strikes = {k: np.concatenate([r.strikes[k] for r in results]) for k in results[0].strikes}
    return strikes, np.concatenate([r.audio for r in results])


def test_notes_are_struck_at_arrival_plus_latency_and_strikes_are_the_kernels_events(session):
    """Look-ahead: every note is struck by its limb within 10 ms of arrival + 0.15 s (median under 3 ms), and the
    strikes step() returns are the kernel's events (onset, piece, limb, speed) as its buffer holds them."""
    session.reset()
    pieces = ["snare", "hihat", "kick", "tom_high", "hihat", "snare"]
    for k, piece in enumerate(pieces):
        session.schedule(0.1 + 0.12 * k, piece, 90)
    strikes, _ = _run(session, 0.95)
    notes = session.notes
    assert np.allclose(notes["due"] - notes["arrival"], 0.15)
    assert list(strikes["piece"]) == pieces
    error = strikes["time"] - notes["due"]
    assert np.all(np.abs(error) < 0.010) and np.median(np.abs(error)) < 0.003, error
    assert np.array_equal(strikes["limb"], notes["limb"])
    e = session.simulator.strikes.events.numpy()[0, : int(session.simulator.strikes.count.numpy()[0])]
    assert np.allclose(strikes["time"], e["onset"][: len(pieces)], atol=1e-6)
    assert np.allclose(strikes["impact_speed"], e["velocity"][: len(pieces)])
    assert np.array_equal(strikes["limb"], e["hand"][: len(pieces)])


def test_state_round_trips_and_replays_bit_for_bit(session):
    """A state read and written back replays the same strikes and audio, across a roll of the reference window."""
    session.reset()
    for k in range(8):
        session.schedule(0.05 + 0.13 * k, ["snare", "kick", "hihat", "ride"][k % 4], 60 + 8 * k)
    _run(session, 0.4)
    saved = session.state
    first = _run(session, 0.8)
    session.set_state(saved)
    second = _run(session, 0.8)
    assert session.time > 1.0  # the kernel's clock was moved back once
    assert first[0]["time"].size >= 4
    for key in first[0]:
        assert np.array_equal(first[0][key], second[0][key]), key
    assert np.array_equal(first[1], second[1])


def test_an_edit_changes_the_next_strokes_not_the_planned_ones(session):
    """dynamics 0.5 set after a note is planned halves the next note's target speed and its strike, not the
    planned one's; a placement offset moves where the next strokes aim."""
    session.reset()
    session.schedule(0.05, "snare", 100)
    _run(session, 0.1)  # the first note has arrived and is planned
    session.set("dynamics", 0.5)
    session.set("placement.snare", [0.0, 0.03, 0.0])
    session.schedule(0.45, "snare", 100)
    strikes, _ = _run(session, 0.8)
    notes = session.notes
    assert notes["speed"][1] == pytest.approx(0.5 * notes["speed"][0])
    assert notes["point"][1][1] - notes["point"][0][1] == pytest.approx(0.03)
    assert strikes["time"].size == 2
    assert strikes["impact_speed"][1] < 0.7 * strikes["impact_speed"][0]
    assert abs(strikes["y"][1] - strikes["y"][0] - 0.03) < 0.01
    session.set("dynamics", 1.0)
    session.set("placement.snare", [0.0, 0.0, 0.0])


def test_immediate_mode_reports_each_notes_latency():
    """Immediate mode strikes each note as soon as its stroke allows: a latency per note above the planning lead and
    well under the look-ahead default, the same for equal notes."""
    live = Session("rock", mode="immediate")
    for k in range(4):
        live.schedule(0.1 + 0.3 * k, "snare", 100)
    _run(live, 1.4)
    result, arrival = session_take(live)
    strike = result.strikes["time"][result.note_strike]
    latency = strike - arrival
    assert np.all(result.note_strike >= 0)
    assert np.all((latency > 0.02) & (latency < 0.12)), latency
    assert np.ptp(latency) < 0.005, latency


def test_streamed_audio_is_the_kits_sound_of_the_strikes(session):
    """The audio step() streams is render_kit's offline sound of the same strikes (pieces that
    do not ring into each other and whose sound is all modes: the snare's wire noise starts elsewhere in its
    noise table), delayed by AUDIO_DELAY in the stream."""
    session.reset()
    session.schedule(0.05, "ride", 100)
    session.schedule(0.35, "tom_high", 80)
    _, audio = _run(session, 1.2)
    strikes, force = session.recorded_strikes()
    assert strikes["time"].size == 2
    kit_strikes, sounds, pan = strike_sounds(strikes, force, session.options.force_rate, session.kit)
    offline = render_kit(kit_strikes, sounds, pan, duration=1.2, sample_rate=session.sample_rate).mix
    n = audio.shape[0]
    assert n == int(round((1.2 - AUDIO_DELAY) * session.sample_rate))
    assert np.abs(offline).max() > 0.01
    # the pitch glide's state changes on a grid of 256 samples, from the take's start offline and from each
    # strike's live: 1 % apart at most
    assert np.abs(audio - offline[:n]).max() < 0.01 * np.abs(offline).max()
    assert np.corrcoef(audio[:, 0], offline[:n, 0])[0, 1] > 0.999


def test_live_command_headless_records_a_take_and_consistent_stats(tmp_path):
    """``live --midi-file groove.mid --audio-out null --seconds 3``: exit 0; notes.parquet's notes are due at
    arrival + latency and struck within 10 ms; strikes.parquet and audio.wav read back; the stats file's fields
    agree with each other and with the recording (the producer made four 64-sample blocks at a time, its young
    garbage collected, and Python's automatic collector is back on after the run)."""
    import gc

    import pandas as pd
    import soundfile

    stats, out = tmp_path / "stats.json", tmp_path / "take"
    code = main(["live", "--midi-file", str(GROOVE), "--audio-out", "null", "--seconds", "3", "--stats", str(stats),
                 "--out", str(out), "--quiet"])
    assert code == 0
    s = json.loads(stats.read_text())
    assert s["latency_s"] == 0.15 and s["mode"] == "lookahead" and s["block"] == 64
    assert isinstance(s["xruns"], int) and 0 <= s["xruns"] <= s["blocks"]
    assert s["seconds"] == pytest.approx(s["blocks"] * 64 / 48000) and s["seconds"] >= 3.0
    c = s["block_compute_s"]
    assert 0 < c["mean"] <= c["max"] and c["p99"] <= c["max"]
    assert s["chunk"] == 256 and s["chunk_compute_s"]["mean"] == pytest.approx(4 * c["mean"])
    assert s["gc_s"] is not None and gc.isenabled()
    notes = pd.read_parquet(out / "notes.parquet")
    strikes = pd.read_parquet(out / "strikes.parquet")
    played = notes[notes["limb"].notna()]
    assert s["notes"] == len(notes) and s["played"] == len(played) and s["struck"] == int(notes["played"].sum())
    assert s["strikes"] == len(strikes) and len(played) >= 10
    assert np.allclose(played["time"] - played["arrival"], 0.15)
    struck = notes[notes["played"]]
    assert struck.shape[0] >= len(played) - 2  # the last ones may be due after the end
    assert np.all(np.abs(struck["time_error"]) < 0.010), struck["time_error"].to_numpy()
    assert s["time_error_s"]["count"] == len(struck)
    assert s["time_error_s"]["p95_abs"] == pytest.approx(np.percentile(np.abs(struck["time_error"]), 95))
    audio, rate = soundfile.read(out / "audio.wav")
    assert rate == 48000 and audio.shape[1] == 2
    assert abs(audio.shape[0] / rate - (s["seconds"] - AUDIO_DELAY)) < 0.1
    onset = int(struck["strike_time"].min() * rate)
    assert np.abs(audio[onset : onset + 2400]).max() > 10 * np.abs(audio[: max(onset - 100, 1)]).max() + 1e-4
