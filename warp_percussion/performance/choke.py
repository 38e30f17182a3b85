"""Chokes: a hand grabs a cymbal to stop its swing and its ring (docs/sticking.md, "Chokes")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..bodies.kit import Kit
from ..score.notes import Score
from .sticking import LEFT_HAND, LIMBS, RIGHT_HAND, _preferred

__all__ = ["CHOKE_FREE", "Chokes", "plan_chokes", "strike_chokes"]

CHOKE_FREE = 0.05
"""A hand chokes only where it has no stroke within this [s] of the grab."""

_AXIS = 1.0e7
"""Separates pieces on one time axis [s] (takes are far shorter)."""


@dataclass(frozen=True)
class Chokes:
    """A take's chokes (a score's holds), (c,) each, by grab time.

    Attributes:
        note: The note number held, int16.
        piece: Kit piece index; −1 where the note is unmapped.
        start: When the hand grabs [s].
        until: When it lets go [s]: the score's release or the piece's next note, whichever comes first
            (inf: neither).
        limb: The hand (0 right, 1 left); −1 where the choke is not played.
        reason: None where a hand holds it, ``"not a cymbal"`` (ignored: the note's piece is no
            plate, or unmapped) or ``"unplayable-choke"`` (no hand free), object.
    """

    note: np.ndarray
    piece: np.ndarray
    start: np.ndarray
    until: np.ndarray
    limb: np.ndarray
    reason: np.ndarray

    @staticmethod
    def empty() -> Chokes:
        """No chokes."""
        return Chokes(np.zeros(0, np.int16), np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros(0, np.int64),
                      np.zeros(0, dtype=object))

    @property
    def held(self) -> np.ndarray:
        """The chokes a hand plays, (c,) bool."""
        return self.limb >= 0

    def count(self, reason: str) -> dict[int, int]:
        """The chokes of ``reason`` per note number."""
        notes, counts = np.unique(self.note[self.reason == reason], return_counts=True)
        return {int(n): int(k) for n, k in zip(notes, counts)}


def _next_after(key_piece, key_time, piece, time, side: str) -> np.ndarray:
    """Per query (``piece``, ``time``) (q,), the index into the keys (k,) of the first key of that piece
    after ``time`` (at or after with ``side="left"``), −1 where none."""
    if not len(key_time):
        return np.full(len(time), -1, np.int64)
    axis = key_piece * _AXIS + key_time
    order = np.argsort(axis, kind="stable")
    i = np.searchsorted(axis[order], piece * _AXIS + time, side=side)
    found = i < order.size
    found[found] &= key_piece[order[i[found]]] == piece[found]
    return np.where(found, order[np.minimum(i, order.size - 1)], -1)


def _at(values: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``values[index]`` (q,), inf where ``index`` is −1."""
    return np.where(index >= 0, values[np.maximum(index, 0)], np.inf) if values.size else np.full(index.shape, np.inf)


def plan_chokes(score: Score, kit: Kit, piece: np.ndarray, note_piece: np.ndarray, note_limb: np.ndarray) -> Chokes:
    """The hands of ``score``'s chokes on ``kit``, whose notes are on pieces ``piece`` (c,) (−1
    unmapped): a choke on a plate is held by the first hand, on the piece's side first, that reaches
    the piece's centre and has no stroke (``note_limb``, (n,), of the notes on ``note_piece``, (n,))
    within :data:`CHOKE_FREE` of the grab; its hold ends at the score's release or the piece's next
    note, whichever comes first."""
    piece = np.asarray(piece, np.int64)
    start = np.asarray(score.choke_time, np.float64)
    c = piece.shape[0]
    plate = np.array([p.kind == "plate" for p in kit.pieces] + [False])[piece]
    following = _next_after(note_piece, score.time, piece, start, "right")
    until = np.minimum(score.choke_until, _at(score.time, following))
    limb = np.full(c, -1, np.int64)
    reason = np.where(plate, "unplayable-choke", "not a cymbal").astype(object)
    if plate.any():
        centre = np.stack([p.drum.center for p in kit.pieces])[np.maximum(piece, 0)]
        reach = kit.reachable(np.maximum(piece, 0), centre)
        hands = np.array([_preferred(kit.pieces[k].reported, centre[j, 1], LIMBS.index(kit.sticking.lead_hand))
                          if plate[j] else (RIGHT_HAND, LEFT_HAND) for j, k in enumerate(piece)], np.int64).reshape(c, 2)
        strokes = np.flatnonzero(note_limb >= 0)
        for choice in (1, 0):  # the first choice last, so that it wins where both are free
            hand = hands[:, choice]
            near = _next_after(note_limb[strokes], score.time[strokes], hand, start - CHOKE_FREE, "left")
            busy = near >= 0
            busy[busy] = score.time[strokes[near[busy]]] <= start[busy] + CHOKE_FREE
            free = plate & reach[np.arange(c), hand] & ~busy
            limb[free] = hand[free]
        reason[limb >= 0] = None
    return Chokes(note=np.asarray(score.choke_note, np.int16), piece=piece, start=start, until=until, limb=limb,
                  reason=reason)


def strike_chokes(piece: np.ndarray, time: np.ndarray, hold_piece: np.ndarray, hold_start: np.ndarray) -> np.ndarray:
    """When a hand grabs the piece after each strike [s], (k,): the first hold of the strike's piece
    (``hold_piece``, ``hold_start`` [s], (h,)) from its onset ``time`` [s] to its piece's next strike
    (``piece``, names or indices, (k,)); inf where none (the sound's ``KitStrikes.choke``)."""
    names, code = np.unique(np.concatenate([np.asarray(piece).astype(str), np.asarray(hold_piece).astype(str)]),
                            return_inverse=True)
    k = len(piece)
    strike, hold = code[:k], code[k:]
    time = np.asarray(time, np.float64)
    hold_start = np.asarray(hold_start, np.float64)
    following = _next_after(strike, time, strike, time, "right")
    ends = _at(time, following)
    grab = _next_after(hold, hold_start, strike, time, "left")
    when = _at(hold_start, grab)
    return np.where(when < ends, when, np.inf)
