"""Rehearsal: a captured take played again with the approach feed-forward learned from the last play.

Near each captured strike the reference is the approach line through the head
(:mod:`~warp_percussion.mocap.intent`), and the strike meets the head at the captured normal speed only if
the tip is on that line in the last few milliseconds. After the captured path's sharp vertical
deceleration 20-60 ms before a slow sideways stroke, the hybrid loop rings (about 40 Hz) and the tip
arrives 0.03-0.1 m/s off a 0.15-0.4 m/s line; no fixed reference or gain removes it (docs/physics.md §4).
A player rehearses; so does the simulator. Each rehearsal plays the whole batch again with two
corrections of the commanded tip path along the head normal, learned from the previous play
(iterative learning control, per variant, all variants in one batch):

* **Approach feed-forward** (every rehearsal): over each strike's approach window
  (:func:`approach_windows`: from :data:`WINDOW_LEAD` before the impact to the impact, quintic ramps of
  :data:`WINDOW_RAMP` outside) the command moves by :data:`LEARNING_GAIN` times the tip's normal error
  :data:`PHASE_LEAD` later, out of contact (phase-lead ILC). The lead is a third of the ring's 25 ms
  period, the gain a half: the update then shrinks the error at every frequency up to the ring's even
  where the loop lags it by up to 60°, at the cost of a few rehearsals.
* **Approach speed** (from the second rehearsal, once the feed-forward has taken out the ring): each
  strike whose onset lies within :data:`MATCH_TIME` of the captured impact moves its line's normal
  speed by (captured − simulated), the line's total change held within :data:`SPEED_CHANGE_LIMIT` of
  the captured speed: the tip tracks a ramp with unit velocity gain, so the error at the head is the
  step (a secant through the origin would divide by a ring-dominated speed). Before the ring is gone a
  slower line brings the overshooting tip onto the head early. A strike that began earlier touched
  the head off the line (the ring brought it down before its time), and its onset speed is the
  ring's: a step from it slowed the line, which then lay nearer the head and was touched earlier still
  (on prepared staccato takes the worst speed error grew 0.8 → 1.8 and 2.1 → 4.3 over the three
  rehearsals, and strokes were lost, their onsets 23-40 ms early).

Both corrections are zero outside the approach windows, so the rest of the take plays the captured
path. The errors are measured at the recording's frames (``sim.record_rate``); the corrections are
interpolated onto the reference's own frames and added to its tip path, which keeps the capture's detail. Joint mode is not rehearsed: it replays the reference's joint angles as
they are, the baseline the hybrid mode is compared with.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..bodies.drum import Drum
from ..bodies.reference import Reference, sample_frames
from ..mocap.intent import APPROACH_TIME, BLEND_TIME, line_weight, window
from .scenario import Scenario

__all__ = [
    "LEARNING_GAIN",
    "MATCH_TIME",
    "PHASE_LEAD",
    "SPEED_CHANGE_LIMIT",
    "WINDOW_LEAD",
    "WINDOW_RAMP",
    "Rehearsal",
    "approach_windows",
    "rehearses",
]

#: Fraction of the tip's normal error a rehearsal takes out of the command.
LEARNING_GAIN = 0.5
#: How far ahead the error is read [s]: a third of the hybrid loop's ~25 ms ring period.
PHASE_LEAD = 0.008
#: Length of the approach window's quintic ramps [s].
WINDOW_RAMP = 0.02
#: Time before the impact from which the approach window has its full weight [s]: the approach line,
#: its blend in and a ramp's length before it, where the captured deceleration sets off the ring.
WINDOW_LEAD = APPROACH_TIME + BLEND_TIME + WINDOW_RAMP
#: Largest |onset − intended time| [s] of a strike whose speed corrects its line: one that began earlier
#: touched the head off the line (5 ms early on a 0.3 m/s line is 1.5 mm below it), at the ring's speed.
MATCH_TIME = 0.005
#: Largest change of a line's normal speed, as a fraction of the captured speed: the line keeps
#: approaching the head (a step from a ring-dominated strike reversed a 0.15 m/s line).
SPEED_CHANGE_LIMIT = 0.5


def rehearses(scenario: Scenario) -> bool:
    """Whether a run of ``scenario`` may rehearse (hybrid mode, ``control.rehearsals`` > 0): then each
    variant plays a reference of its own."""
    return scenario.control.mode == "hybrid" and scenario["control.rehearsals"] > 0


def approach_windows(time: np.ndarray, strikes, hand_count: int) -> np.ndarray:
    """Weight 0-1 of the approach feed-forward at ``time`` [s] (frames,), per hand: shape (frames, hand_count)."""
    out = np.zeros((time.size, hand_count))
    for t, hand in zip(strikes.time, strikes.hand):
        out[:, hand] = np.maximum(out[:, hand], window(time, t - WINDOW_LEAD, t, WINDOW_RAMP))
    return out


def _line_slopes(time: np.ndarray, strikes) -> np.ndarray:
    """Normal displacement [m] per m/s of extra normal speed of each strike's line, shape (strike_count, frames)."""
    return np.array([-(time - t) * line_weight(time, t) for t in strikes.time]).reshape(-1, time.size)


@dataclass
class Rehearsal:
    """The state of one batch's rehearsals (see the module's description).

    Attributes:
        time: The recording's frame times [s], shape (frames,): where errors are measured.
        rate: Their rate [Hz].
        references: The distinct intended references; variant v plays ``references[reference_index[v]]``.
        reference_index: Shape (variants,).
        normal: Each variant's head normal, shape (variants, 3).
        counts: Each variant's rehearsals (``control.rehearsals``), shape (variants,): a variant that has
            had its own plays its last commands again while the others rehearse on, as it would alone.
        intended: Each variant's intended tip path at ``time`` [m], shape (variants, frames, hand_count, 3).
        windows: Each variant's approach windows (:func:`approach_windows`), shape (variants, frames, hand_count).
        lines: Per variant, its line's normal displacement per m/s of extra normal speed for each of its
            reference's strikes [s] (:func:`_line_slopes`, on the strike's hand), shape
            (strike_count, frames, hand_count); variants of one reference share the array.
        feedforward: Learned normal offset of the command [m], shape (variants, frames, hand_count).
        speed_change: Change of each strike's line normal speed [m/s], per variant: shape (strike_count,).
        done: Rehearsals played so far.
        worst_speed_error: Each play's worst |simulated / captured − 1| per variant over its matched strikes.
    """

    time: np.ndarray
    rate: float
    references: list[Reference]
    reference_index: np.ndarray
    normal: np.ndarray
    counts: np.ndarray
    intended: np.ndarray
    windows: np.ndarray
    lines: list[np.ndarray]
    feedforward: np.ndarray
    speed_change: list[np.ndarray]
    done: int = 0
    worst_speed_error: list[np.ndarray] = field(default_factory=list)

    @classmethod
    def start(cls, time: np.ndarray, references: list[Reference], reference_index: np.ndarray,
              drums: list[Drum], counts: np.ndarray) -> Rehearsal:
        """No corrections yet, for a batch recorded at frame times ``time`` [s]."""
        time = np.asarray(time, np.float64)
        index = np.asarray(reference_index)
        hands = references[0].hand_count
        intended = np.stack([sample_frames(r.tip, r.rate, time) for r in references])[index]
        windows = np.stack([approach_windows(time, r.strikes, hands) for r in references])[index]
        lines = [np.einsum("sf,sh->sfh", _line_slopes(time, r.strikes), np.eye(hands)[r.strikes.hand])
                 for r in references]
        return cls(time=time, rate=1.0 / (time[1] - time[0]), references=references, reference_index=index,
                   normal=np.array([d.normal for d in drums], np.float64), counts=np.asarray(counts),
                   intended=intended, windows=windows, lines=[lines[k] for k in index],
                   feedforward=np.zeros((index.size, time.size, hands)),
                   speed_change=[np.zeros(references[k].strikes.count) for k in index])

    def _line_offsets(self) -> np.ndarray:
        """The normal displacement [m] of every variant's corrected lines, shape (variants, frames, hand_count)."""
        out = np.zeros_like(self.feedforward)
        for v, (lines, change) in enumerate(zip(self.lines, self.speed_change)):
            if change.any():
                out[v] = np.einsum("s,sfh->fh", change, lines)
        return out

    def update(self, recording: dict, table) -> tuple[list[Reference], np.ndarray]:
        """Learn from a play (its ``recording``: ``tip``, ``contact_force``; its matched strike ``table``)
        and return the next play's references and each variant's index into them: the intended ones for
        variants never rehearsed, one rehearsed reference per other variant."""
        self.worst_speed_error.append(_worst_speed_errors(table, self.counts.size))
        target = np.einsum("vfhd,vd->vfh", self.intended, self.normal) + self._line_offsets()
        error = np.einsum("vfhd,vd->vfh", np.asarray(recording["tip"], np.float64), self.normal) - target
        touching = (np.linalg.norm(recording["contact_force"], axis=-1) > 0.0) | _touched(self.time, table, error.shape)
        error[touching] = 0.0  # the head's doing, not the loop's
        error = np.moveaxis(sample_frames(np.moveaxis(error, 1, 0), self.rate, self.time + PHASE_LEAD), 0, 1)
        error[touching] = 0.0
        learning = self.counts > self.done
        self.feedforward -= (LEARNING_GAIN * learning)[:, None, None] * self.windows * error
        if self.done >= 1:
            self._correct_speeds(table, learning)
        self.done += 1
        offset = self._line_offsets() + self.feedforward  # the command's normal offset from the intended path [m]
        rehearsed = np.flatnonzero(self.counts > 0)
        played = []
        for v, k in zip(rehearsed, self.reference_index[rehearsed]):  # the offset on the reference's own frames
            reference = self.references[k]
            shift = sample_frames(offset[v], self.rate, reference.time)[..., None] * self.normal[v]
            played.append(reference.with_(tip=reference.tip + shift))
        index = self.reference_index.copy()
        index[rehearsed] = len(self.references) + np.arange(rehearsed.size)
        return self.references + played, index

    def _correct_speeds(self, table, learning: np.ndarray) -> None:
        """Move each in-time strike's line normal speed by captured − simulated, in the ``learning`` variants,
        each line's change within ``SPEED_CHANGE_LIMIT`` × its captured speed."""
        hit = table[(table["intended"] >= 0) & (table["time_error"].abs() < MATCH_TIME)]
        captured = hit["intended_velocity"].to_numpy()
        step = captured - hit["velocity"].to_numpy()
        for v, k, dv, limit in zip(hit["variant"].to_numpy(), hit["intended"].to_numpy(), step,
                                   SPEED_CHANGE_LIMIT * captured):
            if np.isfinite(dv) and learning[v]:
                self.speed_change[v][k] = np.clip(self.speed_change[v][k] + dv, -limit, limit)

    def final(self, table) -> dict:
        """What ``summary.json`` records (``info["rehearsal"]``): each variant's rehearsals, its worst speed
        error in each play (variants × plays) and its final ratio per intended strike (NaN: not struck)."""
        self.worst_speed_error.append(_worst_speed_errors(table, self.counts.size))
        return {"rehearsals": self.counts.tolist(), "worst_speed_error": np.array(self.worst_speed_error).T.tolist(),
                "speed_ratio": speed_ratios(table, [self.references[k].strikes.count for k in self.reference_index])}


def _touched(time: np.ndarray, table, shape: tuple) -> np.ndarray:
    """Frames at ``time`` [s] (frames,) that the head touched the tip since the previous frame, by the
    strike ``table``'s onsets and first contacts: shape ``shape`` (variants, frames, hand_count). A
    recorded frame holds the contact force of one instant, and a contact shorter than a frame (3.4 ms
    at 8 m/s against 4 ms frames) can fall between two; the error read :data:`PHASE_LEAD` ahead would
    then be the rebound's (the strikes sweep's first variant: +3 cm on the command at its impact, and
    no strike)."""
    variant, hand = table["variant"].to_numpy(np.int64), table["hand"].to_numpy(np.int64)
    onset = table["time"].to_numpy(np.float64)
    end = onset + table["duration"].to_numpy(np.float64) + (time[1] - time[0])
    # each strike's frames [first, last) in the sorted frame times, marked at once by a difference array
    first = np.searchsorted(time, onset, side="left")
    last = np.maximum(np.where(np.isnan(end), first, np.searchsorted(time, end, side="left")), first)
    count = np.zeros((shape[0], shape[1] + 1, shape[2]), np.int64)
    np.add.at(count, (variant, first, hand), 1)
    np.add.at(count, (variant, last, hand), -1)
    return np.cumsum(count[:, :-1], axis=1) > 0


def _worst_speed_errors(table, variant_count: int) -> np.ndarray:
    """Each variant's worst |velocity_ratio − 1| over its matched strikes (NaN without any), shape (variants,)."""
    ratio = table["velocity_ratio"].to_numpy()
    ok = np.isfinite(ratio)
    out = np.full(variant_count, -np.inf)
    np.maximum.at(out, table["variant"].to_numpy()[ok], np.abs(ratio[ok] - 1.0))
    return np.where(np.isfinite(out), out, np.nan)


def speed_ratios(table, counts: list[int]) -> list[list[float]]:
    """Each variant's simulated-to-intended normal speed ratio per intended strike (NaN where none matched)."""
    out = [np.full(n, np.nan) for n in counts]
    hit = table[table["intended"] >= 0]
    for v, k, ratio in zip(hit["variant"].to_numpy(), hit["intended"].to_numpy(), hit["velocity_ratio"].to_numpy()):
        out[v][k] = ratio
    return [r.tolist() for r in out]
