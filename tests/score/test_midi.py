"""MIDI scores: hand-made files (types 0 and 1, tempo maps, resolutions, running status, channels),
bad files, the tempo map, clipping, and write_midi read back by mido and pretty_midi."""

from __future__ import annotations

import struct

import mido
import numpy as np
import pytest

from warp_percussion.core.errors import UserError
from warp_percussion.score import Score, TempoMap, read_midi, write_midi


def midi_file(path, tracks, *, ticks_per_beat=480, kind=1):
    """Save a MIDI file: ``tracks`` is a list of [(absolute tick, message), ...]."""
    midi = mido.MidiFile(type=kind, ticks_per_beat=ticks_per_beat)
    for events in tracks:
        track, now = mido.MidiTrack(), 0
        for tick, message in sorted(events, key=lambda e: e[0]):
            track.append(message.copy(time=tick - now))
            now = tick
        midi.tracks.append(track)
    midi.save(path)
    return path


def hit(tick, note, velocity=100, channel=9, length=10):
    """A note-on and its note-off (a note-on of velocity 0)."""
    return [(tick, mido.Message("note_on", channel=channel, note=note, velocity=velocity)),
            (tick + length, mido.Message("note_on", channel=channel, note=note, velocity=0))]


def tempo(tick, microseconds):
    return tick, mido.MetaMessage("set_tempo", tempo=microseconds)


def mido_seconds(path, channel=9):
    """Note-on times [s] as mido's own playback iterator computes them (its tempo handling)."""
    now, times = 0.0, []
    for message in mido.MidiFile(path):
        now += message.time
        if message.type == "note_on" and message.velocity > 0 and message.channel == channel:
            times.append(now)
    return np.array(times)


def test_type1_tempo_changes_in_any_track_set_note_times(tmp_path):
    """Type 1, tempo changes in track 0 and in the notes' track: note times follow the tempo map as a
    hand calculation gives them (and as mido's own player does)."""
    # 120 bpm; at tick 960 (1.0 s) 240 bpm; at tick 1920 (1.5 s) 60 bpm, set in the notes' track
    notes = [e for tick in (0, 480, 960, 1440, 1920, 2400) for e in hit(tick, 38)] + [tempo(1920, 1_000_000)]
    path = midi_file(tmp_path / "take.mid", [[tempo(0, 500_000), tempo(960, 250_000)], notes])
    score = read_midi(path)
    expected = [0.0, 0.5, 1.0, 1.25, 1.5, 2.5]
    np.testing.assert_allclose(score.time, expected, atol=1e-12)
    np.testing.assert_allclose(score.time, mido_seconds(path), atol=1e-9)
    np.testing.assert_array_equal(score.tempo_map.tick, [0, 960, 1920])
    np.testing.assert_array_equal(score.tempo_map.tempo, [500_000, 250_000, 1_000_000])
    assert score.duration == pytest.approx(2.5 + 10 / 480)  # the last note-off, at 60 bpm
    assert score.note.dtype == np.int16 and list(score.note) == [38] * 6 and list(score.limb) == [None] * 6


def test_type0_at_96_ticks_per_beat(tmp_path):
    """Type 0 at 96 ticks per beat and 90 bpm: a tick is 60 / 90 / 96 s."""
    events = [tempo(0, 666_667), *hit(0, 36), *hit(24, 42, 60), *hit(96, 38, 127), *hit(250, 42, 1)]
    path = midi_file(tmp_path / "take.mid", [events], ticks_per_beat=96, kind=0)
    score = read_midi(path)
    np.testing.assert_allclose(score.time, np.array([0, 24, 96, 250]) * 0.666667 / 96, atol=1e-12)
    np.testing.assert_allclose(score.time, mido_seconds(path), atol=1e-9)
    assert list(score.velocity) == [100, 60, 127, 1] and score.tempo_map.ticks_per_beat == 96


def test_running_status_and_velocity_zero_note_offs(tmp_path):
    """A track written by hand with running status (one status byte for several note-ons) and
    note-ons of velocity 0 as note-offs: three notes, no more."""
    def delta(ticks):  # variable-length quantity
        out = [ticks & 0x7F]
        while ticks > 0x7F:
            ticks >>= 7
            out.insert(0, (ticks & 0x7F) | 0x80)
        return bytes(out)

    body = (delta(0) + bytes([0x99, 36, 100]) + delta(0) + bytes([42, 80])  # two note-ons, one status byte
            + delta(240) + bytes([36, 0]) + delta(0) + bytes([42, 0])       # their note-offs (velocity 0)
            + delta(200) + bytes([38, 90]) + delta(40) + bytes([38, 0])
            + delta(0) + bytes([0xFF, 0x2F, 0]))
    path = tmp_path / "running.mid"
    path.write_bytes(b"MThd" + struct.pack(">IHHH", 6, 0, 1, 480) + b"MTrk" + struct.pack(">I", len(body)) + body)
    score = read_midi(path)
    assert list(score.note) == [36, 42, 38] and list(score.velocity) == [100, 80, 90]
    np.testing.assert_allclose(score.time, [0.0, 0.0, 440 / 960], atol=1e-12)
    assert score.duration == pytest.approx(480 / 960)


def test_channels_and_pedal_controller(tmp_path):
    """Channel 10 by default, another or all on request; controller 4 on the channel is the pedal."""
    events = [*hit(0, 36), *hit(480, 60, channel=0), *hit(960, 38),
              (100, mido.Message("control_change", channel=9, control=4, value=127)),
              (200, mido.Message("control_change", channel=0, control=4, value=5)),
              (300, mido.Message("control_change", channel=9, control=7, value=90))]
    path = midi_file(tmp_path / "take.mid", [events], kind=0)
    assert list(read_midi(path).note) == [36, 38]
    assert list(read_midi(path, channel=0).note) == [60]
    assert list(read_midi(path, channel=None).note) == [36, 60, 38]
    score = read_midi(path)
    np.testing.assert_allclose(score.pedal_time, [100 / 960])
    assert list(score.pedal_value) == [127]


@pytest.mark.parametrize("events, message", [
    ([*hit(0, 36, channel=0), *hit(10, 38, channel=3)],
     "no notes on channel 10 (notes on channel(s) 1, 4); pass --channel 1 or --channel all"),
    ([tempo(0, 500_000)], "no notes (on any channel)"),
    ([tempo(0, 500_000), tempo(480, 0), *hit(960, 36)], "tempo 0"),
    ([(0, mido.Message("note_off", channel=9, note=38)), *hit(10, 38)],
     "a note-off before its note-on: note 38 on channel 10 at tick 0"),
])
def test_bad_contents_are_refused_naming_the_file(tmp_path, events, message):
    """No notes on the channel (naming the channels that have some), none at all, tempo 0, a
    note-off before its note-on: one UserError naming the file."""
    path = midi_file(tmp_path / "bad.mid", [events], kind=0)
    with pytest.raises(UserError, match=f"^{path}: .*") as error:
        read_midi(path)
    assert message in str(error.value)


def test_bad_files_are_refused_naming_the_file(tmp_path):
    """Not MIDI, truncated anywhere, type 2, a folder, a missing file: a UserError naming the file."""
    text = tmp_path / "notes.mid"
    text.write_text("time,note\n")
    with pytest.raises(UserError, match=f"^{text}: not a MIDI file \\(no MThd header\\)$"):
        read_midi(text)
    good = midi_file(tmp_path / "good.mid", [[tempo(0, 500_000), *hit(0, 36), *hit(480, 38)]], kind=0)
    data = good.read_bytes()
    for cut in (6, 14, 20, len(data) // 2, len(data) - 1):
        (tmp_path / "cut.mid").write_bytes(data[:cut])
        with pytest.raises(UserError, match="cut.mid: truncated MIDI file"):
            read_midi(tmp_path / "cut.mid")
    two = midi_file(tmp_path / "two.mid", [hit(0, 36), hit(0, 38)], kind=2)
    with pytest.raises(UserError, match="two.mid: MIDI type 2"):
        read_midi(two)
    with pytest.raises(UserError, match="found a folder"):
        read_midi(tmp_path)
    with pytest.raises(UserError, match="absent.mid: no such file"):
        read_midi(tmp_path / "absent.mid")


def test_tempo_map_seconds_and_ticks_are_inverse():
    """ticks(seconds(t)) == t on a map with several tempi; seconds is piecewise linear with the
    tempo's slope; constant() is the given bpm."""
    tempo_map = TempoMap(96, np.array([0, 100, 250]), np.array([500_000, 300_000, 1_200_000]))
    ticks = np.arange(0, 1000)
    seconds = tempo_map.seconds(ticks)
    np.testing.assert_array_equal(tempo_map.ticks(seconds), ticks)
    slope = np.diff(seconds) * 96 * 1e6
    np.testing.assert_allclose(slope, np.select([ticks[:-1] < 100, ticks[:-1] < 250], [5e5, 3e5], 1.2e6))
    assert TempoMap.constant(90, 240).seconds(240 * 90) == pytest.approx(60.0)
    with pytest.raises(ValueError):
        TempoMap(96, np.array([5]), np.array([500_000]))


def test_clip_shifts_notes_pedal_and_tempo_map(tmp_path):
    """clip(start, end): the notes in [start, end) shifted to 0, the pedal's position at start as an
    event at 0, the tempo map (and time signature) in force at start moved to tick 0."""
    events = ([tempo(0, 500_000), tempo(960, 250_000),
               (0, mido.MetaMessage("time_signature", numerator=3, denominator=4)),
               (1440, mido.MetaMessage("time_signature", numerator=4, denominator=4))]
              + [e for tick in range(0, 2400, 120) for e in hit(tick, 42)]
              + [(t, mido.Message("control_change", channel=9, control=4, value=v)) for t, v in ((0, 0), (500, 90),
                                                                                                  (1500, 127))])
    score = read_midi(midi_file(tmp_path / "take.mid", [events], kind=0))
    clip = score.clip(0.8, 1.5)
    keep = (score.time >= 0.8) & (score.time < 1.5)
    np.testing.assert_allclose(clip.time, score.time[keep] - 0.8)
    assert clip.time[0] == pytest.approx(0.075) and len(clip) == keep.sum() == 9  # ticks 840 to 1800
    np.testing.assert_allclose(clip.pedal_time, [0.0, score.pedal_time[2] - 0.8])
    assert list(clip.pedal_value) == [90, 127]
    assert clip.duration == pytest.approx(0.7)
    half_tick = 0.5 * 250_000 / 480e6
    np.testing.assert_allclose(clip.tempo_map.seconds(clip.tempo_map.ticks(clip.time)), clip.time, atol=half_tick)
    assert clip.tempo_map.time_signatures[0][0] == 0 and clip.tempo_map.time_signatures[-1][1:] == (4, 4)


def test_write_midi_reads_back_in_mido_and_pretty_midi(tmp_path):
    """write_midi's file, read by mido (its own tempo handling) and by pretty_midi, holds the notes at
    their times within a tick, with the tempo map, resolution and time signature of the input, and
    velocities clipped to 1..127; read_midi reads it back the same."""
    tempo_map = TempoMap(96, np.array([0, 192, 400]), np.array([500_000, 400_000, 700_000]), ((0, 4, 4), (192, 3, 4)))
    rng = np.random.default_rng(3)
    time = np.sort(rng.uniform(0, 4.0, 200))
    note = rng.choice([36, 38, 42, 46], 200)
    velocity = rng.uniform(-20, 160, 200)
    time[10:12] = time[10]  # two notes at one instant
    note[11] = 36 if note[10] != 36 else 38
    path = write_midi(tmp_path / "out.mid", time, note, velocity, tempo_map)
    tick = 700_000 / 96e6  # the longest tick of the map [s]

    midi = mido.MidiFile(path)
    assert midi.type == 1 and midi.ticks_per_beat == 96
    meta = [m for m in midi.tracks[0] if m.type in ("set_tempo", "time_signature")]
    assert [m.tempo for m in meta if m.type == "set_tempo"] == [500_000, 400_000, 700_000]
    assert [(m.numerator, m.denominator) for m in meta if m.type == "time_signature"] == [(4, 4), (3, 4)]
    np.testing.assert_allclose(mido_seconds(path), time, atol=tick / 2)

    pretty_midi = pytest.importorskip("pretty_midi")
    notes = sorted(pretty_midi.PrettyMIDI(str(path)).instruments[0].notes, key=lambda n: (n.start, n.pitch))
    order = np.lexsort((note, tempo_map.ticks(time)))  # notes within a tick of each other come by pitch
    np.testing.assert_allclose([n.start for n in notes], time[order], atol=tick / 2)
    assert [n.pitch for n in notes] == list(note[order])
    assert [n.velocity for n in notes] == list(np.clip(np.rint(velocity), 1, 127).astype(int)[order])
    assert all(n.end > n.start for n in notes)

    back = read_midi(path)
    np.testing.assert_allclose(back.time, time, atol=tick / 2)
    np.testing.assert_array_equal(back.tempo_map.tempo, tempo_map.tempo)
    assert isinstance(back, Score) and back.tempo_map.time_signatures == tempo_map.time_signatures
