"""Standard MIDI files, read and written with mido (docs/score.md)."""

from __future__ import annotations

import bisect
from collections import Counter
from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..core.files import atomic_write_path
from .notes import DEFAULT_TEMPO, Score, TempoMap

__all__ = ["read_midi", "write_midi"]

PEDAL_CONTROLLER = 4
"""MIDI controller 4 (foot controller): the hi-hat pedal's position on e-kits such as the TD-11."""


def _open(path: Path):
    """The parsed file, or a UserError saying why it is not a readable MIDI file."""
    import mido

    if not path.is_file():
        raise UserError(f"{path}: {'expected a MIDI file, found a folder' if path.is_dir() else 'no such file'}")
    with open(path, "rb") as f:
        if f.read(4) != b"MThd":
            raise UserError(f"{path}: not a MIDI file (no MThd header)")
    try:
        midi = mido.MidiFile(path)
    except EOFError:
        raise UserError(f"{path}: truncated MIDI file (it ends inside a chunk)") from None
    except (OSError, ValueError, KeyError, IndexError) as exc:
        raise UserError(f"{path}: damaged MIDI file ({exc})") from None
    if midi.type == 2:
        raise UserError(f"{path}: MIDI type 2 (independent sequences) is not supported; expected type 0 or 1")
    if not 0 < midi.ticks_per_beat < 0x8000:
        raise UserError(f"{path}: time division {midi.ticks_per_beat:#06x} is not ticks per beat "
                        "(SMPTE time code is not supported)")
    return midi


def _events(midi):
    """Every message of every track with its absolute tick, merged in time order (ties: track, then
    position in it). Returns (ticks (e,) int64, messages, track numbers)."""
    ticks, messages, tracks = [], [], []
    for number, track in enumerate(midi.tracks):
        tick = 0
        for message in track:
            tick += message.time
            ticks.append(tick)
            messages.append(message)
            tracks.append(number)
    order = np.lexsort((np.arange(len(ticks)), tracks, ticks))
    return np.asarray(ticks, np.int64)[order], [messages[i] for i in order], np.asarray(tracks)[order]


def _tempo_map(path: Path, midi, ticks, messages, tracks) -> TempoMap:
    """The set_tempo and time_signature events of all tracks; of several tempi at one tick the last wins."""
    tempo = {0: DEFAULT_TEMPO}
    signatures = []
    for tick, message, track in zip(ticks, messages, tracks):
        if message.type == "set_tempo":
            if message.tempo <= 0:
                raise UserError(f"{path}: tempo 0 (set_tempo of 0 µs per beat) at tick {tick}, track {track}; "
                                "expected a positive tempo")
            tempo[int(tick)] = message.tempo
        elif message.type == "time_signature":
            signatures.append((int(tick), message.numerator, message.denominator))
    starts = sorted(tempo)
    return TempoMap(midi.ticks_per_beat, np.array(starts, np.int64), np.array([tempo[t] for t in starts], np.int64),
                    tuple(signatures))


def read_midi(path, *, channel: int | None = 9) -> Score:
    """Read a type 0 or 1 Standard MIDI File's notes on one channel.

    Args:
        path: The ``.mid`` file.
        channel: 0-based MIDI channel to read (9 is General MIDI's percussion channel 10); None
            reads all channels.

    Note-ons of velocity 0 are note-offs; a note-off with no sounding note-on of its note before it
    (or at its tick) is refused, as are files with no notes on the channel and tempo 0. Polyphonic
    aftertouch on a note is a choke (:func:`_chokes`).
    """
    path = Path(path)
    midi = _open(path)
    ticks, messages, tracks = _events(midi)
    tempo_map = _tempo_map(path, midi, ticks, messages, tracks)
    channels = sorted({m.channel + 1 for m in messages if m.type == "note_on" and m.velocity > 0})
    # a tick's note-ons before its note-offs (a retrigger writes off, on at one tick), then controllers
    chosen = sorted((int(t), _kind(m), k) for k, (t, m) in enumerate(zip(ticks, messages))
                    if _kind(m) is not None and (channel is None or m.channel == channel))
    note_tick, note, velocity, pedal_tick, pedal_value, touches = [], [], [], [], [], []
    sounding = Counter()
    for tick, kind, k in chosen:
        message = messages[k]
        key = message.channel, getattr(message, "note", None)
        if kind == 0:
            sounding[key] += 1
            note_tick.append(tick)
            note.append(message.note)
            velocity.append(message.velocity)
        elif kind == 1:
            if not sounding[key]:
                raise UserError(f"{path}: a note-off before its note-on: note {message.note} on channel "
                                f"{message.channel + 1} at tick {tick} ({tempo_map.seconds(tick):.3f} s), track "
                                f"{tracks[k]}")
            sounding[key] -= 1
        elif kind == 3:
            touches.append((tick, message.channel, message.note, message.value))
        elif message.control == PEDAL_CONTROLLER:
            pedal_tick.append(tick)
            pedal_value.append(message.value)
    if not note:
        if not channels:
            raise UserError(f"{path}: no notes (on any channel)")
        raise UserError(f"{path}: no notes on channel {channel + 1} (notes on channel(s) "
                        f"{', '.join(map(str, channels))}); pass --channel {channels[0]} or --channel all")
    note_tick = np.asarray(note_tick, np.int64)
    choke_tick, choke_end, choke_note = _chokes(touches, chosen, messages)
    return Score(
        source=str(path), time=tempo_map.seconds(note_tick), note=np.asarray(note, np.int16),
        velocity=np.asarray(velocity, np.int16), limb=np.full(len(note), None, dtype=object),
        duration=float(tempo_map.seconds(chosen[-1][0])), tempo_map=tempo_map,
        pedal_time=tempo_map.seconds(np.asarray(pedal_tick, np.int64)),
        pedal_value=np.asarray(pedal_value, np.int16),
        choke_time=tempo_map.seconds(choke_tick), choke_until=np.where(
            choke_end >= 0, tempo_map.seconds(np.maximum(choke_end, 0)), np.inf), choke_note=choke_note,
    )


def _chokes(touches, chosen, messages) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Holds from polyphonic aftertouch ``touches`` [(tick, channel, note, value)] in time order, as
    e-kits such as the TD-11 send a hand's grip on a cymbal's edge: a value above 0 on a note not held
    starts a hold (the pressure stream that follows adds nothing); 0, or the note's next note-on
    (``chosen``'s kind-0 events), ends it. Returns each hold's start tick (c,), end tick (c,) (−1:
    not ended in the file, so its piece's next strike ends it) and note (c,) int16."""
    ons = {}
    for tick, kind, k in chosen:  # in tick order
        if kind == 0:
            ons.setdefault((messages[k].channel, messages[k].note), []).append(tick)
    start, end, note, held = [], [], [], {}  # held: (channel, note) -> its open hold's index
    for tick, channel, number, value in touches:
        key = channel, number
        k = held.get(key)
        if k is not None and 0 <= end[k] <= tick:  # a note-on has ended it since
            del held[key]
            k = None
        if value > 0 and k is None:
            later = ons.get(key, [])
            i = bisect.bisect_right(later, tick)
            held[key] = len(start)
            start.append(tick)
            end.append(later[i] if i < len(later) else -1)
            note.append(number)
        elif value == 0 and k is not None:
            end[held.pop(key)] = tick
    return np.asarray(start, np.int64), np.asarray(end, np.int64), np.asarray(note, np.int16)


def _kind(message) -> int | None:
    """0 for a note-on, 1 for a note-off (or a note-on of velocity 0), 2 for a controller, 3 for
    polyphonic aftertouch, else None."""
    if message.type == "note_on":
        return 0 if message.velocity > 0 else 1
    return {"note_off": 1, "control_change": 2, "polytouch": 3}.get(message.type)


def write_midi(path, time, note, velocity, tempo_map: TempoMap, *, channel: int = 9,
               note_length: float = 0.05) -> Path:
    """Write notes as a type-1 MIDI file with ``tempo_map``'s tempi, time signatures and resolution.

    Args:
        path: The ``.mid`` file to write (whole, atomically).
        time: Note-on times [s], (n,), finite and ≥ 0.
        note: MIDI note numbers 0..127, (n,).
        velocity: Velocities, (n,); rounded and clipped to 1..127.
        tempo_map: Track 0's tempo map (the input's, so the file lines up bar for bar with it).
        channel: 0-based channel of the notes (9: General MIDI percussion).
        note_length: Each note's length [s], shortened to end by the next note-on of its note.
    """
    import mido

    time = np.asarray(time, np.float64)
    note = np.asarray(note, np.int64)
    if not np.isfinite(time).all() or (time < 0).any() or ((note < 0) | (note > 127)).any():
        raise ValueError("write_midi: times must be finite and >= 0, notes 0..127")
    velocity = np.clip(np.rint(np.asarray(velocity, np.float64)), 1, 127).astype(np.int64)
    on = tempo_map.ticks(time)
    off = tempo_map.ticks(time + note_length)
    by_note = np.lexsort((on, note))
    next_on = np.full(on.shape, np.iinfo(np.int64).max)
    same = note[by_note][1:] == note[by_note][:-1]
    next_on[by_note[:-1][same]] = on[by_note[1:][same]]
    off = np.maximum(np.minimum(off, next_on), on + 1)
    # events: (tick, note-offs before note-ons at one tick, note, velocity)
    tick = np.concatenate([off, on])
    kind = np.concatenate([np.zeros_like(off), np.ones_like(on)])
    pitch = np.concatenate([note, note])
    level = np.concatenate([np.zeros_like(velocity), velocity])
    order = np.lexsort((pitch, kind, tick))

    meta = [(int(t), mido.MetaMessage("set_tempo", tempo=int(v))) for t, v in zip(tempo_map.tick, tempo_map.tempo)]
    meta += [(t, mido.MetaMessage("time_signature", numerator=n, denominator=d)) for t, n, d in
             tempo_map.time_signatures]
    notes = [(int(tick[i]), mido.Message("note_on", channel=channel, note=int(pitch[i]), velocity=int(level[i])))
             for i in order]
    midi = mido.MidiFile(type=1, ticks_per_beat=tempo_map.ticks_per_beat)
    for events in (sorted(meta, key=lambda e: e[0]), notes):
        track, last = mido.MidiTrack(), 0
        for t, message in events:
            track.append(message.copy(time=t - last))
            last = t
        track.append(mido.MetaMessage("end_of_track", time=0))
        midi.tracks.append(track)
    return atomic_write_path(path, lambda tmp: midi.save(tmp))
