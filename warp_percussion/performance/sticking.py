"""Sticking: which limb plays each note, automatic and deterministic (docs/sticking.md)."""

from __future__ import annotations

import numpy as np

from ..bodies.kit import Sticking
from ..score.notes import LIMBS

__all__ = ["LIMBS", "MERGE_WINDOW", "Sticking", "assign_limbs", "merge_strokes"]

MERGE_WINDOW = 0.005
"""Notes of one piece closer than this [s] are one stroke (an e-kit's head and rim of one rimshot)."""

HIHAT_LAST = 0.01
"""Notes this close [s] to a hi-hat note are given their hands before it."""

RIGHT_HAND, LEFT_HAND, RIGHT_FOOT, LEFT_FOOT = range(4)


def merge_strokes(time, piece, free) -> np.ndarray:
    """Per note (n,), the note whose stroke it shares (itself where it starts one): a note of the same
    ``piece`` (a merge key per note) less than MERGE_WINDOW after the first note of that piece's last
    stroke. Only notes with ``free`` (mapped, no override) merge."""
    n = time.shape[0]
    order = np.lexsort((np.arange(n), time, piece.astype(str)))
    t, p = time[order], piece[order]
    joins = np.zeros(n, bool)
    joins[1:] = (p[1:] == p[:-1]) & (t[1:] - t[:-1] < MERGE_WINDOW) & free[order][1:] & free[order][:-1]
    head = np.arange(n)
    for j in np.flatnonzero(joins):  # rare (e-kit double triggers): the window counts from the stroke's first note
        if t[j] - t[head[j - 1]] < MERGE_WINDOW:
            head[j] = head[j - 1]
    leader = np.empty(n, np.int64)
    leader[order] = order[head]
    return leader


def _preferred(piece: str, side: float, lead: int) -> tuple[int, int]:
    """The hands to try for a piece, first choice first: the ``lead`` hand crosses over to the hi-hat,
    the other plays the snare, other pieces go to the hand on their side (+y is the player's left)."""
    other = LEFT_HAND + RIGHT_HAND - lead
    if piece in ("hihat", "snare"):
        return (lead, other) if piece == "hihat" else (other, lead)
    return (RIGHT_HAND, LEFT_HAND) if side < 0 else (LEFT_HAND, RIGHT_HAND)


def assign_limbs(time, piece, articulation, side, limb_override=None, *, allowed=None,
                 rules: Sticking | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Assign a limb to every note.

    Args:
        time: Note times [s], (n,), any order.
        piece: Each note's kit piece, (n,) object (None: unmapped, unplayable).
        articulation: Each note's articulation, (n,) object (``"kick"`` and ``"pedal"`` are the feet's).
        side: Lateral position of each note's piece, world y [m], (n,); +y is the player's left.
        limb_override: A limb name of :data:`LIMBS` or None per note, (n,) object; a name wins where
            ``allowed`` lets it reach the note.
        allowed: Which limbs can reach each note's place, (n, 4) bool by limb (default: every limb).
        rules: The lead hand and the times and distances of the rules (a kit's ``[sticking]``,
            :class:`~warp_percussion.bodies.kit.Sticking`, default its defaults; its ``limbs`` come in
            as ``limb_override``).

    Returns:
        limb: Index into :data:`LIMBS` per note, (n,) int8; -1 where unplayable.
        reason: None, ``"merged"`` (one stroke with an earlier note of its piece, same limb), or why
            the note is unplayable (``"unmapped"``, ``"no free hand"``, ``"no free foot"``,
            ``"arms would cross"``, ``"out of reach"``), (n,) object.
    """
    time = np.asarray(time, np.float64)
    n = time.shape[0]
    piece = np.asarray(piece, dtype=object)
    articulation = np.asarray(articulation, dtype=object)
    side = np.asarray(side, np.float64)
    override = np.full(n, None, dtype=object) if limb_override is None else np.asarray(limb_override, dtype=object)
    given = override != None  # noqa: E711 (elementwise)
    limb = np.full(n, -1, np.int8)
    limb[given] = [LIMBS.index(name) for name in override[given]]
    reason = np.full(n, None, dtype=object)
    mapped = piece != None  # noqa: E711 (elementwise)
    reason[~mapped & ~given] = "unmapped"

    foot = np.where(articulation == "kick", RIGHT_FOOT, np.where(articulation == "pedal", LEFT_FOOT, -1))
    # the hi-hat's pedal chick and a stick's note on it are two strokes
    leader = merge_strokes(time, np.where(foot >= 0, piece.astype(str) + ":foot", piece), mapped & ~given)
    follower = leader != np.arange(n)
    reason[follower] = "merged"

    rules = rules or Sticking()
    lead = LIMBS.index(rules.lead_hand)
    last = np.full(4, -np.inf)       # each limb's last stroke [s]
    last_side = np.zeros(4)          # and the side of its piece
    strokes = np.flatnonzero((mapped | given) & ~follower)
    # the hi-hat is assigned after the hand notes of the same instant, so that the right hand crosses
    # over to it only when no other note needs it
    for i in strokes[np.argsort(time[strokes] + HIHAT_LAST * (piece[strokes] == "hihat"), kind="stable")]:
        t = time[i]
        if given[i]:
            chosen = limb[i] if allowed is None or allowed[i, limb[i]] else -1
            reason[i] = None if chosen >= 0 else "out of reach"
        elif foot[i] >= 0:
            chosen = foot[i] if t - last[foot[i]] >= rules.foot_interval else -1
            reason[i] = None if chosen >= 0 else "no free foot"
        else:
            chosen, crossed = -1, False
            for least in (rules.min_interval, rules.double_interval):  # a single if a hand has time, else a double
                for hand in _preferred(piece[i], side[i], lead):
                    if allowed is not None and not allowed[i, hand]:
                        continue
                    other, across = LEFT_HAND + RIGHT_HAND - hand, 1.0 if hand == RIGHT_HAND else -1.0
                    if t - last[hand] < least or abs(side[i] - last_side[hand]) > rules.travel_speed * (t - last[hand]):
                        continue
                    # the crossing rule: not across to a far piece while the other hand is across at a far one
                    if (across * side[i] > rules.far and -across * last_side[other] > rules.far
                            and t - last[other] < rules.min_interval):
                        crossed = True
                        continue
                    chosen = hand
                    break
                if chosen >= 0:
                    break
            unreachable = allowed is not None and not allowed[i, :2].any()
            reason[i] = (None if chosen >= 0 else "out of reach" if unreachable else "arms would cross" if crossed
                         else "no free hand")
        limb[i] = chosen
        if chosen >= 0:
            last[chosen], last_side[chosen] = t, side[i]
    limb[follower] = limb[leader[follower]]
    reason[follower & (limb < 0)] = reason[leader[follower & (limb < 0)]]
    return limb, reason
