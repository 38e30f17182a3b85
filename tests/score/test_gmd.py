"""Real drummers' takes: every file of the shared Groove MIDI Dataset subset read and checked against
independent counts (mido's raw tracks) and times (pretty_midi), TD-11 auto-detection on them, and
the bundled clip (tests/data/gmd, examples/groove.mid) against its take."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import mido
import numpy as np
import pytest

from warp_percussion.core.errors import UserError
from warp_percussion.score import TD11, find_scores, load_note_map, read_score

ROOT = Path(__file__).resolve().parents[2]
GMD = Path(__file__).resolve().parents[3] / "shared" / "gmd"  # ../shared beside the checkout
CLIP = ROOT / "tests" / "data" / "gmd" / "groove_rock_93.mid"
CLIP_TAKE = GMD / "drummer7" / "session1" / "7_rock_93_beat_4-4.mid"
needs_gmd = pytest.mark.skipif(not GMD.is_dir(), reason="the shared Groove MIDI Dataset is not here")


def raw_note_counts(path) -> Counter:
    """Note-ons of velocity > 0 on channel 10 per note number, straight from mido's tracks."""
    return Counter(m.note for track in mido.MidiFile(path).tracks for m in track
                   if m.type == "note_on" and m.velocity > 0 and m.channel == 9)


def player_seconds(path, kind="note_on") -> np.ndarray:
    """Times [s] of channel 10's note-ons (velocity > 0) or hi-hat pedal moves (``kind="pedal"``: controller 4)
    as mido's playback iterator computes them (its own tempo handling)."""
    now, times = 0.0, []
    for message in mido.MidiFile(path):
        now += message.time
        if message.type == "note_on" and message.velocity > 0 and message.channel == 9 and kind == "note_on":
            times.append(now)
        elif message.type == "control_change" and message.control == 4 and message.channel == 9 and kind == "pedal":
            times.append(now)
    return np.array(times)


@needs_gmd
def test_every_gmd_take_reads_with_its_notes_times_and_map():
    """All 49 takes (found recursively): note counts per note number as mido's raw tracks count them,
    note times as mido's player computes them, the notes pretty_midi keeps at our times and the take's
    end as it computes it (within 1 µs), every note mapped by
    TD-11, and auto picking TD-11 exactly for the takes that use 22, 26 or 58. The folder's info.csv
    is found too (a .csv) and refused as a note list."""
    pretty_midi = pytest.importorskip("pretty_midi")
    found = find_scores(GMD)
    takes = [p for p in found if p.suffix == ".mid"]
    assert len(takes) == 49 and takes == sorted(GMD.rglob("*.mid")) and set(found) - set(takes) == {GMD / "info.csv"}
    with pytest.raises(UserError, match="info.csv: no column"):
        read_score(GMD / "info.csv")
    total, td11, dropped = 0, 0, 0
    for path in takes:
        score = read_score(path)
        assert Counter(score.note.tolist()) == raw_note_counts(path), path
        assert np.all(np.diff(score.time) >= 0) and score.velocity.min() >= 1 and score.velocity.max() <= 127
        np.testing.assert_allclose(score.time, player_seconds(path), atol=1e-9, err_msg=str(path))
        pm = pretty_midi.PrettyMIDI(str(path))  # it drops notes whose note-off shares their tick (a few)
        kept = np.sort([n.start for i in pm.instruments for n in i.notes])
        dropped += len(score) - len(kept)
        assert len(kept) >= 0.98 * len(score) and np.abs(score.time[np.searchsorted(score.time, kept - 1e-6)]
                                                          - kept).max() < 1e-6, path
        assert score.duration == pytest.approx(pm.get_end_time(), abs=1e-6), path
        assert TD11.apply(score.note)[2] == {}, path
        uses_td11_only = bool(set(score.note.tolist()) & {22, 26, 58})
        assert load_note_map("auto", score.note).name == ("td11" if uses_td11_only else "gm"), path
        total += len(score)
        td11 += uses_td11_only
    assert total == 23516 and dropped < 0.005 * total and td11 == 35  # 35 takes play an edge or the floor tom rim


@needs_gmd
def test_the_bundled_clip_is_its_take_cut_and_shifted():
    """The clip's notes are the take's notes in its window (a sixteenth before bar 9 to beat 2 of bar
    12), their times shifted by the pickup's start, velocities unchanged; examples/groove.mid is it."""
    take, clip = read_score(CLIP_TAKE), read_score(CLIP)
    beat = take.tempo_map.ticks_per_beat
    origin = take.tempo_map.seconds(8 * 4 * beat - beat)
    first, last = take.tempo_map.seconds([8 * 4 * beat - beat // 4, 11 * 4 * beat + beat])
    keep = (take.time >= first) & (take.time < last)
    np.testing.assert_allclose(clip.time, take.time[keep] - origin, atol=1e-9)
    assert list(clip.note) == list(take.note[keep]) and list(clip.velocity) == list(take.velocity[keep])
    assert clip.tempo_map.time_signatures == ((0, 1, 4), (beat, 4, 4))
    assert (ROOT / "examples" / "groove.mid").read_bytes() == CLIP.read_bytes()


def test_the_bundled_clip_is_a_rock_groove():
    """The clip (no shared data needed): about 9 s on the TD-11 map with kick, snare, hi-hat, the
    three toms and a crash, the hi-hat pedal's controller recorded; its notes, pedal moves and end as
    mido reads and times them."""
    clip = read_score(CLIP)
    assert Counter(clip.note.tolist()) == raw_note_counts(CLIP)
    np.testing.assert_allclose(clip.time, player_seconds(CLIP), atol=1e-9)
    np.testing.assert_allclose(clip.pedal_time, player_seconds(CLIP, "pedal"), atol=1e-9)
    assert clip.duration == pytest.approx(mido.MidiFile(CLIP).length, abs=1e-9)
    note_map = load_note_map("auto", clip.note)
    piece, _, unmapped = note_map.apply(clip.note)
    assert note_map.name == "td11" and unmapped == {} and 8 < clip.duration < 10
    assert set(piece) == {"kick", "snare", "hihat", "tom_high", "tom_mid", "tom_floor", "crash"}
    assert Counter(piece)["hihat"] >= 24 and len(clip.pedal_time) > 0 and clip.time[0] > 0.5
