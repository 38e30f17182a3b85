"""A score chokes a cymbal: MIDI polyphonic aftertouch on the crash's note (written with mido), or a
note list's ``choke`` row, holds the crash from its grab. Its ring in the take's crash stem falls
≥ 30 dB under the same crash unchoked, measured with numpy on the rendered samples; a polytouch
on a drum is ignored and counted; a hand busy at the grab leaves the choke unplayable; and each
segment's ``Model.plate_hold`` is the hold on that segment's clock."""

from __future__ import annotations

from pathlib import Path

import mido
import numpy as np
import pytest

from warp_percussion.bodies.kit import load_kit
from warp_percussion.core.errors import UserError
from warp_percussion.outputs.takes import take_audio, take_chokes
from warp_percussion.pipeline.play import PlayOptions, _plate_holds, play, prepare_take, segments
from warp_percussion.pipeline.take_tables import take_summary
from warp_percussion.score import read_score

CRASH, SNARE, KICK = 49, 38, 36
STRIKE, GRAB = 0.5, 1.0
"""The crash's note and the hand's grab [s]: the grab 0.5 s after the strike."""
RATE = 48000


def write_midi(path: Path, events, *, ticks_per_beat: int = 480) -> Path:
    """A type-0 file at 120 bpm of ``events`` = [(time [s], mido message on channel 10)], with mido."""
    tempo = mido.bpm2tempo(120)
    track, last = mido.MidiTrack([mido.MetaMessage("set_tempo", tempo=tempo, time=0)]), 0
    for t, message in sorted(events, key=lambda e: e[0]):
        tick = int(round(mido.second2tick(t, ticks_per_beat, tempo)))
        track.append(message.copy(time=tick - last, channel=9))
        last = tick
    midi = mido.MidiFile(type=0, ticks_per_beat=ticks_per_beat)
    midi.tracks.append(track)
    midi.save(path)
    return path


def _notes(*notes):
    return [e for t, n, v in notes for e in ((t, mido.Message("note_on", note=n, velocity=v)),
                                              (t + 0.05, mido.Message("note_off", note=n, velocity=0)))]


@pytest.fixture(scope="module")
def kit():
    return load_kit("rock")


@pytest.fixture(scope="module")
def played(tmp_path_factory, kit):
    """Four takes of one crash stroke (and a kick to end on) in one batch: unchoked; choked by
    aftertouch (a pressure stream, then a polytouch on the snare's note); choked by a note list's
    row; and a choke at the instant of a left-hand snare stroke."""
    folder = tmp_path_factory.mktemp("chokes")
    base = _notes((STRIKE, CRASH, 110), (2.4, KICK, 80))
    touch = [(GRAB, mido.Message("polytouch", note=CRASH, value=90)),
             (GRAB + 0.01, mido.Message("polytouch", note=CRASH, value=110)),
             (1.6, mido.Message("polytouch", note=SNARE, value=90))]
    free = write_midi(folder / "free.mid", base)
    choked = write_midi(folder / "choked.mid", base + touch)
    listed = folder / "listed.csv"
    listed.write_text(f"time,note,velocity,choke\n{STRIKE},{CRASH},110,\n{GRAB},{CRASH},,true\n2.4,{KICK},80,\n")
    busy = write_midi(folder / "busy.mid", base + _notes((GRAB, SNARE, 80), (GRAB, 42, 80))
                      + [(GRAB, mido.Message("polytouch", note=CRASH, value=90))])
    takes = [prepare_take(read_score(p), kit, name=p.stem) for p in (free, choked, listed, busy)]
    results = play(takes, kit, PlayOptions(passes=1, motion_rate=1000.0))
    return {r.take.name: r for r in results}


def _crash_energy(result, kit, since: float, until: float) -> float:
    audio = take_audio(result, kit, sample_rate=RATE, stems=True)
    stem = np.asarray(audio.stems["crash"], np.float64)
    stem = stem if stem.shape[0] != 2 else stem.T
    return float(np.sum(stem[int(since * RATE):int(until * RATE)] ** 2))


def test_the_midi_reader_holds_from_the_first_pressure_to_the_release_or_the_next_note(tmp_path):
    """A pressure stream starts one hold, value 0 ends it; a second grab held to the note's next
    note-on ends there; one never released holds on (inf); another channel's aftertouch is not read."""
    events = _notes((0.5, CRASH, 100), (3.0, CRASH, 100)) + [
        (1.0, mido.Message("polytouch", note=CRASH, value=60)), (1.02, mido.Message("polytouch", note=CRASH, value=90)),
        (1.25, mido.Message("polytouch", note=CRASH, value=0)), (2.0, mido.Message("polytouch", note=CRASH, value=70)),
        (3.5, mido.Message("polytouch", note=51, value=70))]
    path = write_midi(tmp_path / "touch.mid", events)
    midi = mido.MidiFile(path)
    midi.tracks[0].insert(1, mido.Message("polytouch", note=CRASH, value=99, channel=0, time=0))
    midi.save(path)
    score = read_score(path)
    np.testing.assert_allclose(score.choke_time, [1.0, 2.0, 3.5], atol=1e-3)
    np.testing.assert_allclose(score.choke_until, [1.25, 3.0, np.inf], atol=1e-3)
    np.testing.assert_array_equal(score.choke_note, [CRASH, CRASH, 51])
    clipped = score.clip(1.5, 4.0)  # the first hold began before the clip: dropped
    np.testing.assert_allclose(clipped.choke_time, [0.5, 2.0], atol=1e-3)
    np.testing.assert_allclose(clipped.choke_until, [1.5, np.inf], atol=1e-3)


def test_a_note_lists_choke_rows_hold_for_their_seconds_or_until_the_next_strike(tmp_path):
    """``choke`` seconds (> 0) or true make a row a hold, not a note; false, 0 and empty are notes;
    anything else is refused naming the line."""
    path = tmp_path / "notes.csv"
    path.write_text("time,note,velocity,choke\n0.5,49,100,\n1.0,49,,0.25\n1.5,49,90,false\n2.0,49,,TRUE\n2.5,38,80,0\n")
    score = read_score(path)
    np.testing.assert_array_equal(score.time, [0.5, 1.5, 2.5])
    np.testing.assert_array_equal(score.choke_time, [1.0, 2.0])
    np.testing.assert_array_equal(score.choke_until, [1.25, np.inf])
    path.write_text("time,note,velocity,choke\n0.5,49,100,\n1.0,49,,soon\n")
    with pytest.raises(UserError, match=r"notes.csv: column 'choke' at line 3 is 'soon'; expected seconds"):
        read_score(path)


def test_the_score_holds_the_crash_from_the_grab(played):
    """One hold of the crash from the grab (the pressure stream after it starts none), held by a hand
    until the take's end (no later crash note)."""
    for name in ("choked", "listed"):
        chokes = played[name].take.chokes
        crash = chokes.piece == played[name].take.piece[played[name].take.score.note == CRASH][0]
        assert crash.sum() == 1, name  # the pressure stream after the grab starts no second hold
        assert chokes.start[crash][0] == pytest.approx(GRAB, abs=1e-3)
        assert chokes.until[crash][0] == np.inf and chokes.limb[crash][0] >= 0


def test_a_choked_crash_stops_ringing_while_the_free_one_rings_on(played, kit):
    """The crash stem rings as the free one's until the grab; from two choke times (0.1 s) after it
    to a second later it is ≥ 30 dB under the free one, and only the crash's strike is choked."""
    free = played["free"]
    crash_strikes = free.strikes["piece"] == "crash"
    assert crash_strikes.sum() == 1 and abs(free.strikes["time"][crash_strikes][0] - STRIKE) < 0.01
    ringing = _crash_energy(free, kit, GRAB + 0.1, GRAB + 1.0)
    assert ringing > 0.1 * _crash_energy(free, kit, STRIKE + 0.1, GRAB)  # a crash rings for seconds
    for name in ("choked", "listed"):
        result = played[name]
        grab = take_chokes(result, kit)
        assert np.isfinite(grab[result.strikes["piece"] == "crash"]).all()
        assert np.isinf(grab[result.strikes["piece"] != "crash"]).all()
        before = _crash_energy(result, kit, STRIKE + 0.1, GRAB)
        assert before == pytest.approx(_crash_energy(free, kit, STRIKE + 0.1, GRAB), rel=0.3)
        drop = 10 * np.log10(_crash_energy(result, kit, GRAB + 0.1, GRAB + 1.0) / ringing)
        assert drop <= -30.0, (name, drop)


def test_the_choked_crash_stops_swinging_within_50_ms_of_the_grab(played, kit):
    """The kernel holds the crash (``Model.plate_hold``): its recorded tilt swings as the free one's
    until the grab; from 50 ms after it its rate is under 15 % of the free swing's there and never
    turns (the plate creeps back to rest, docs/kit.md), while the free crash swings on."""
    crash = kit.piece_names.index("crash")

    def tilt(name):
        motion = played[name].motion
        return motion["time"], motion["tilt"][:, crash].astype(np.float64)

    time, free = tilt("free")
    for name in ("choked", "listed"):
        _, held = tilt(name)
        held = held[: time.shape[0]]  # the note list ends on its last row, 50 ms before the MIDI file
        time, free = time[: held.shape[0]], free[: held.shape[0]]
        before, after = time < GRAB, time >= GRAB + 0.05
        np.testing.assert_array_equal(held[before], free[before])
        rate = np.diff(held, axis=0) / np.diff(time)[:, None]
        free_rate = np.diff(free, axis=0) / np.diff(time)[:, None]
        late = after[1:] & (time[1:] < 2.3)  # before the kick's stroke shakes the kit's stands: none here
        assert np.abs(rate[late]).max() < 0.15 * np.abs(free_rate[late]).max(), name
        assert np.all(np.sign(rate[late]) == np.sign(rate[late][0])), name
        assert np.abs(free_rate[late]).max() > 0.3 * np.abs(free_rate[before[1:]]).max()


def test_a_polytouch_on_a_drum_is_ignored_and_counted(played):
    """The aftertouch on the snare's note holds nothing and is counted per note in the summary."""
    summary = take_summary(played["choked"])
    assert summary["chokes"] == 1 and summary["ignored_chokes"] == {str(SNARE): 1}
    assert summary["unplayable_chokes"] == 0
    assert take_summary(played["free"])["chokes"] == 0


def test_a_choke_needs_a_free_hand(played, kit):
    """Both hands strike at the grab (snare and hi-hat): no hand holds the crash, the summary says so,
    and the crash rings as the free one does."""
    result = played["busy"]
    summary = take_summary(result)
    assert summary["chokes"] == 0 and summary["unplayable_chokes"] == 1
    assert np.isinf(take_chokes(result, kit)).all()


def test_each_segment_holds_the_plate_on_its_own_clock(played, kit):
    """Windows of 0.8 s: the hold from GRAB on (to the kick's end) lies in the segments that overlap
    it, at ``GRAB − (start − warmup)`` on each one's clock; the others and the other pieces hold none."""
    options = PlayOptions(window=0.8, warmup=0.5)
    take = played["choked"].take
    seg_take, start = segments(np.array([3.0]), options)
    holds = _plate_holds([take], seg_take, start, options, kit)
    crash = take.chokes.piece[take.chokes.held][0]
    begin = start - options.warmup
    overlap = GRAB < begin + options.duration
    np.testing.assert_allclose(holds[overlap, crash, 0], GRAB - begin[overlap], atol=1e-6)
    assert np.isinf(holds[overlap, crash, 1]).all() and np.isinf(holds[~overlap]).all()
    others = np.arange(kit.piece_count) != crash
    assert np.isinf(holds[:, others]).all() and overlap.sum() == 3
