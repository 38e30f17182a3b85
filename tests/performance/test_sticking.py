"""Sticking: hand-made note sequences (a roll, a flam, feet together, the standard groove, three
notes at once, a rimshot's two notes, crossing) and the shared GMD takes (few notes unplayable)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from warp_percussion.performance.sticking import LIMBS, assign_limbs
from warp_percussion.score import find_scores, load_note_map, read_score

GMD = Path(__file__).resolve().parents[3] / "shared" / "gmd"  # ../shared beside the checkout
SIDE = {"hihat": 0.30, "snare": 0.05, "tom_high": 0.12, "tom_mid": -0.12, "tom_floor": -0.35, "crash": 0.40,
        "ride": -0.45, "kick": 0.0}
"""World y [m] of a rock kit's pieces (+y the player's left), as a right-handed kit sets them."""
ARTICULATION = {"kick": "kick", "hihat": "closed", "crash": "bow", "ride": "bow"}


def assign(notes, **options):
    """Limb names and reasons of (time, piece) notes, or (time, piece, articulation)."""
    time = np.array([n[0] for n in notes])
    piece = np.array([n[1] for n in notes], dtype=object)
    articulation = np.array([n[2] if len(n) > 2 else ARTICULATION.get(n[1], "head") for n in notes], dtype=object)
    limb, reason = assign_limbs(time, piece, articulation, np.array([SIDE[p] for p in piece]), **options)
    assert limb.dtype == np.int8 and limb.shape == reason.shape == time.shape
    return [LIMBS[k] if k >= 0 else None for k in limb], list(reason)


def test_a_sixteenth_note_roll_at_200_bpm_alternates():
    """16ths at 200 bpm (75 ms apart, closer than one limb's single strokes) alternate, left hand first."""
    limbs, reasons = assign([(k * 0.075, "snare") for k in range(16)])
    assert limbs == ["left_hand", "right_hand"] * 8 and reasons == [None] * 16


def test_a_slow_roll_stays_on_one_hand_and_a_fast_one_doubles():
    """Snare notes 0.3 s apart stay on the left hand; 32nds at 200 bpm (37.5 ms) are too fast even for
    alternating singles, so each hand plays doubles (two strokes 75 ms apart)."""
    limbs, _ = assign([(k * 0.3, "snare") for k in range(4)])
    assert limbs == ["left_hand"] * 4
    limbs, reasons = assign([(k * 0.0375, "snare") for k in range(8)])
    assert reasons == [None] * 8 and limbs == ["left_hand", "right_hand"] * 4


def test_a_flam_gets_two_hands_and_a_rimshot_one_stroke():
    """A flam (grace note 30 ms before the main note) is played by two hands; a head and rim note
    3 ms apart (one rimshot on an e-kit) are one stroke: the second is merged into the first's limb."""
    limbs, reasons = assign([(1.0, "snare"), (1.03, "snare")])
    assert sorted(limbs) == ["left_hand", "right_hand"] and reasons == [None, None]
    limbs, reasons = assign([(1.0, "snare", "head"), (1.003, "snare", "rim"), (1.2, "snare")])
    assert limbs[0] == limbs[1] and reasons == [None, "merged", None]


def test_kick_and_hihat_pedal_together_go_to_the_two_feet():
    """Kick and hi-hat pedal at one instant: the right foot and the left foot; a kick 40 ms after a
    kick is too soon for the foot (a double needs 60 ms), one 70 ms after is a double."""
    limbs, reasons = assign([(0.5, "kick"), (0.5, "hihat", "pedal"), (1.0, "kick"), (1.04, "kick"), (1.11, "kick")])
    assert limbs == ["right_foot", "left_foot", "right_foot", None, "right_foot"]
    assert reasons == [None, None, None, "no free foot", None]


def test_the_standard_groove_crosses_the_right_hand_over_to_the_hihat():
    """Hi-hat eighths, snare on 2 and 4, kick on 1 and 3 at 100 bpm: the right hand crosses over to the
    hi-hat, the left plays the snare, the right foot the kick."""
    eighth = 0.3
    notes = [(k * eighth, "hihat") for k in range(8)] + [(2 * eighth, "snare"), (6 * eighth, "snare"),
                                                          (0.0, "kick"), (4 * eighth, "kick")]
    limbs, reasons = assign(notes)
    assert limbs == ["right_hand"] * 8 + ["left_hand"] * 2 + ["right_foot"] * 2 and set(reasons) == {None}


def test_three_hand_notes_at_once_leave_the_third_unplayable():
    """Snare, crash and floor tom at one instant: two hands, the third note has no free hand."""
    limbs, reasons = assign([(1.0, "snare"), (1.0, "crash"), (1.0, "tom_floor")])
    assert sorted(filter(None, limbs)) == ["left_hand", "right_hand"] and limbs[2] is None
    assert reasons == [None, None, "no free hand"]


def test_crossing_rule():
    """Hi-hat and floor tom together: the right hand takes the floor tom and the left the hi-hat (the
    right crosses over only when free). A floor tom 20 ms after a right-hand hi-hat note would need the
    left hand far right while the right is far left: unplayable, arms would cross."""
    limbs, reasons = assign([(1.0, "hihat"), (1.0, "tom_floor")])
    assert limbs == ["left_hand", "right_hand"] and reasons == [None, None]
    limbs, reasons = assign([(1.0, "hihat"), (1.02, "tom_floor")])
    assert limbs == ["right_hand", None] and reasons == [None, "arms would cross"]


def test_overrides_and_unmapped_notes():
    """A limb override wins over the rules (and is not merged); unmapped notes are unplayable, named so."""
    time = np.array([0.0, 0.001, 0.5, 0.6])
    piece = np.array(["snare", "snare", "hihat", None], dtype=object)
    articulation = np.array(["head", "head", "closed", None], dtype=object)
    limb, reason = assign_limbs(time, piece, articulation, np.array([0.05, 0.05, 0.3, 0.0]),
                                np.array([None, "right_hand", "left_hand", None], dtype=object))
    assert [LIMBS[k] if k >= 0 else None for k in limb] == ["left_hand", "right_hand", "left_hand", None]
    assert list(reason) == [None, None, None, "unmapped"]


@pytest.mark.skipif(not GMD.is_dir(), reason="the shared Groove MIDI Dataset is not here")
def test_gmd_takes_are_nearly_all_playable():
    """Over the 49 shared takes fewer than 2 % of notes are unplayable; feet play exactly the kicks and
    pedal notes; the right hand plays most hi-hat notes and the left most snare notes."""
    count = unplayable = 0
    hands = {("hihat", 0): 0, ("hihat", 1): 0, ("snare", 0): 0, ("snare", 1): 0}
    for path in (p for p in find_scores(GMD) if p.suffix == ".mid"):
        score = read_score(path)
        piece, articulation, _ = load_note_map("auto", score.note).apply(score.note)
        limb, reason = assign_limbs(score.time, piece, articulation, np.array([SIDE[p] for p in piece]))
        assert all(reason[limb < 0]), path  # every unplayable note says why
        feet = (articulation == "kick") | (articulation == "pedal")
        assert np.all(np.isin(limb[feet], [-1, 2, 3])) and np.all(np.isin(limb[~feet], [-1, 0, 1])), path
        count += len(score)
        unplayable += int((limb < 0).sum())
        for key in hands:
            hands[key] += int(((piece == key[0]) & (articulation != "pedal") & (limb == key[1])).sum())
    assert count == 23516 and unplayable < 0.02 * count
    assert hands["hihat", 0] > 5 * hands["hihat", 1] and hands["snare", 1] > 3 * hands["snare", 0]
