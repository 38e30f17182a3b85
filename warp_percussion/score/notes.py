"""A take's notes in seconds, and the tempo map that turns MIDI ticks into seconds (docs/score.md)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

__all__ = ["LIMBS", "Score", "TempoMap"]

LIMBS = ("right_hand", "left_hand", "right_foot", "left_foot")
"""The player's limbs, in the order a limb index counts them."""

DEFAULT_TEMPO = 500000
"""MIDI's tempo before any set_tempo [µs per beat] (120 bpm)."""


@dataclass(frozen=True, eq=False)
class TempoMap:
    """Piecewise-constant tempo: tempo ``tempo[i]`` holds from tick ``tick[i]`` to the next.

    Attributes:
        ticks_per_beat: The file's resolution (ticks per quarter note).
        tick: Ticks where each tempo starts, (k,) int64, strictly increasing, ``tick[0] == 0``.
        tempo: Microseconds per beat (MIDI set_tempo), (k,) int64, positive.
        time_signatures: ``((tick, numerator, denominator), ...)`` as read, for writing back.
    """

    ticks_per_beat: int
    tick: np.ndarray
    tempo: np.ndarray
    time_signatures: tuple = ()

    def __post_init__(self):
        tick, tempo = np.asarray(self.tick, np.int64), np.asarray(self.tempo, np.int64)
        if (self.ticks_per_beat <= 0 or tick.ndim != 1 or tick.shape != tempo.shape or not tick.size or tick[0] != 0
                or (np.diff(tick) <= 0).any() or (tempo <= 0).any()):
            raise ValueError(f"not a tempo map: ticks_per_beat={self.ticks_per_beat}, tick={tick}, tempo={tempo}")
        object.__setattr__(self, "tick", tick)
        object.__setattr__(self, "tempo", tempo)
        # tick × µs/beat at the start of each tempo, exact in integers
        object.__setattr__(self, "_start", np.concatenate([[0], np.cumsum(np.diff(tick) * tempo[:-1])]))

    @property
    def _scale(self) -> float:
        """Tick × µs/beat per second."""
        return self.ticks_per_beat * 1e6

    def seconds(self, ticks) -> np.ndarray:
        """Time [s] of ``ticks`` (any shape, ≥ 0), float64 of the same shape."""
        ticks = np.asarray(ticks)
        i = np.maximum(np.searchsorted(self.tick, ticks, side="right") - 1, 0)
        return (self._start[i] + (ticks - self.tick[i]) * self.tempo[i]) / self._scale

    def ticks(self, seconds) -> np.ndarray:
        """The nearest tick of ``seconds`` [s] (any shape, ≥ 0), int64 of the same shape."""
        units = np.asarray(seconds, dtype=np.float64) * self._scale
        i = np.maximum(np.searchsorted(self._start, units, side="right") - 1, 0)
        return np.rint(self.tick[i] + (units - self._start[i]) / self.tempo[i]).astype(np.int64)

    def shifted(self, start_tick: int) -> TempoMap:
        """The map of the music from ``start_tick`` on, that tick becoming tick 0 (the tempo and time
        signature in force there move to 0)."""
        keep = self.tick > start_tick
        i = np.searchsorted(self.tick, start_tick, side="right") - 1
        signatures = [s for s in self.time_signatures if s[0] <= start_tick][-1:] + [
            s for s in self.time_signatures if s[0] > start_tick]
        return TempoMap(self.ticks_per_beat, np.concatenate([[0], self.tick[keep] - start_tick]),
                        np.concatenate([[self.tempo[i]], self.tempo[keep]]),
                        tuple((max(t - start_tick, 0), n, d) for t, n, d in signatures))

    @staticmethod
    def constant(bpm: float = 120.0, ticks_per_beat: int = 480) -> TempoMap:
        """One tempo of ``bpm`` beats per minute from tick 0, in 4/4."""
        return TempoMap(ticks_per_beat, np.zeros(1, np.int64), np.array([round(60e6 / bpm)]), ((0, 4, 4),))


@dataclass(frozen=True, eq=False)
class Score:
    """One take's notes, sorted by time (stable).

    Attributes:
        source: The file's path (or a label).
        time: Note-on times from the tempo map [s], (n,) float64.
        note: MIDI note numbers, (n,) int16.
        velocity: Note-on velocities 1..127, (n,) int16.
        limb: The ``limb`` column of a note list (a name of :data:`LIMBS`) or None, per note, (n,) object.
        duration: End of the take [s]: its last event, note-offs and controllers included.
        tempo_map: The file's tempo map (a note list's is 120 bpm).
        pedal_time: Controller-4 (hi-hat pedal position) events [s], (m,) float64.
        pedal_value: Their values 0..127 (TD-11: 127 = fully closed), (m,) int16.
        choke_time: When a hand grabs a cymbal to choke it [s] (MIDI polyphonic aftertouch, a note
            list's ``choke`` rows), (c,) float64, sorted.
        choke_until: When it lets go [s] (aftertouch back to 0, the note's next note-on, a note list's
            seconds of hold); inf: at its piece's next strike, (c,) float64.
        choke_note: The note number whose piece is held, (c,) int16.
    """

    source: str
    time: np.ndarray
    note: np.ndarray
    velocity: np.ndarray
    limb: np.ndarray
    duration: float
    tempo_map: TempoMap
    pedal_time: np.ndarray
    pedal_value: np.ndarray
    choke_time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    choke_until: np.ndarray = field(default_factory=lambda: np.zeros(0))
    choke_note: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int16))

    def __len__(self) -> int:
        return int(self.time.shape[0])

    def clip(self, start: float, end: float) -> Score:
        """The notes in [``start``, ``end``) [s], their times shifted to start at 0. The pedal's
        position at ``start`` (its last event before it) becomes an event at 0; the tempo map starts
        at the tick nearest ``start`` (so its seconds differ from the shifted times by at most half
        a tick). The chokes that start in [``start``, ``end``) are kept, shifted likewise; one begun
        before ``start`` is dropped (it holds a cymbal nothing in the clip has struck yet, and the
        piece's first strike in the clip would end it)."""
        keep = (self.time >= start) & (self.time < end)
        choke = (self.choke_time >= start) & (self.choke_time < end)
        pedal = (self.pedal_time >= start) & (self.pedal_time < end)
        before = np.flatnonzero(self.pedal_time < start)[-1:]
        if before.size and not np.any(self.pedal_time[pedal] == start):
            pedal[before] = True
        return replace(
            self, time=self.time[keep] - start, note=self.note[keep], velocity=self.velocity[keep],
            limb=self.limb[keep], duration=max(min(end, self.duration) - start, 0.0),
            tempo_map=self.tempo_map.shifted(int(self.tempo_map.ticks(start))),
            pedal_time=np.maximum(self.pedal_time[pedal] - start, 0.0), pedal_value=self.pedal_value[pedal],
            choke_time=self.choke_time[choke] - start, choke_until=self.choke_until[choke] - start,
            choke_note=self.choke_note[choke],
        )
