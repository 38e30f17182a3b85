"""A hand leaving a piece for a lower one (issue 22): the planned tip path from the hi-hat to the
snare and from the ride to the floor tom stays above every piece's surface over its footprint but
at the hand's own strikes (checked frame by frame in plain numpy, apart from the planner's
quadratic), where the path that descends with the move dips under the piece it leaves; and the
simulated take strikes each note once, with no extra strike."""

from __future__ import annotations

import numpy as np
import pytest

from warp_percussion.bodies.kit import load_kit
from warp_percussion.performance.strokes import Footprints, Strokes, preparation_height, tip_paths
from warp_percussion.pipeline.play import INITIAL_DEPTH, PlayOptions, play, prepare_take
from warp_percussion.score.notes import Score, TempoMap

NOTES = [(0.5, 42, 40), (0.65, 38, 60), (0.9, 42, 30), (1.15, 38, 90), (1.5, 51, 40), (1.65, 41, 60),
         (2.0, 51, 30), (2.3, 41, 90), (2.6, 42, 60), (2.75, 38, 30)]
"""(time [s], GM note, velocity) of the right hand: closed hi-hat (42) → snare (38) and ride (51) →
low floor tom (41), 150 and 250–300 ms apart, soft and loud."""

OWN = 0.01
"""Time [s] around a stroke in which the tip may be under its own piece's surface (its impact)."""


@pytest.fixture(scope="module")
def kit():
    return load_kit("rock")


@pytest.fixture(scope="module")
def take(kit):
    time, note, velocity = (np.array(x) for x in zip(*NOTES))
    score = Score("descent", time, note.astype(np.int16), velocity.astype(np.int16),
                  np.full(len(NOTES), "right_hand", object), 3.2, TempoMap.constant(), np.zeros(0),
                  np.zeros(0, np.int16))
    return prepare_take(score, kit, note_map="gm")


def _strokes(kit, take) -> Strokes:
    """The right hand's strokes as the first play aims them: the note's place, the tip centre
    ``INITIAL_DEPTH`` into the surface, at the map's speed."""
    tip = kit.character.sticks[0].tip_radius
    point = take.point + (tip - INITIAL_DEPTH) * take.normal
    return Strokes(time=take.score.time, limb=take.limb, point=point, normal=take.normal,
                   speed=take.target_speed, height=preparation_height(take.target_speed, take.limb >= 2))


def _under(kit, take, path, time) -> dict[str, int]:
    """Frames per piece in which the tip centre ``path`` (f, 3) [m] is within the piece's radius,
    hoop and tip radius of its centre in its plane, less than a tip radius above its plane, and not
    within :data:`OWN` of one of the hand's strokes on that piece."""
    tip = kit.character.sticks[0].tip_radius
    out = {}
    for k, p in enumerate(kit.pieces):
        if p.kind in ("kick", "stop"):
            continue
        d = p.drum
        rel = path - d.center
        height = rel @ d.normal
        radial = np.linalg.norm(rel - height[:, None] * d.normal, axis=1)
        own = np.abs(time[:, None] - take.score.time[take.piece == k][None]).min(axis=1, initial=np.inf) < OWN
        out[p.name] = int(np.count_nonzero((radial < d.radius + d.rim_radius + tip) & (height < tip) & ~own))
    return out


def test_the_notes_are_the_right_hands_on_the_pieces_asked(kit, take):
    """The score's notes map onto the hi-hat, snare, ride and floor tom, all the right hand's, all played."""
    names = [kit.piece_names[k] for k in take.piece]
    assert names == ["hihat", "snare"] * 2 + ["ride", "tom_floor"] * 2 + ["hihat", "snare"]
    assert np.all(take.limb == 0) and np.all(take.played)


def test_the_planned_tip_never_passes_under_a_piece_but_at_its_strikes(kit, take):
    """With the kit's footprints the tip is never under a piece's surface over it but within 10 ms
    of its own strike there; descending with the move (no footprints) it is, under the hi-hat and
    the ride it leaves."""
    strokes = _strokes(kit, take)
    ready = np.zeros((4, 3))
    time = np.arange(0.0, 3.2, 0.001)
    pieces = Footprints.of(kit, kit.character.sticks[0].tip_radius)
    assert _under(kit, take, tip_paths(strokes, ready, time, pieces=pieces)[:, 0], time) == dict.fromkeys(
        ["snare", "hihat", "tom_high", "tom_mid", "tom_floor", "crash", "ride"], 0)
    before = _under(kit, take, tip_paths(strokes, ready, time)[:, 0], time)
    assert before["hihat"] > 10 and before["ride"] > 10


def test_the_planned_tip_meets_each_stroke_as_before(kit, take):
    """Keeping its height changes where the tip is between strokes, not its impacts: at each stroke
    it is at its aim point, arriving along the normal at the stroke's speed."""
    strokes = _strokes(kit, take)
    pieces = Footprints.of(kit, kit.character.sticks[0].tip_radius)
    h = 1e-5
    t = strokes.time[:, None] + np.array([-h, 0.0])[None]
    path = tip_paths(strokes, np.zeros((4, 3)), t.ravel(), pieces=pieces)[:, 0].reshape(-1, 2, 3)
    np.testing.assert_allclose(path[:, 1], strokes.point, atol=1e-9)
    velocity = (path[:, 1] - path[:, 0]) / h
    np.testing.assert_allclose(velocity, -strokes.speed[:, None] * strokes.normal, atol=2e-3 * strokes.speed.max())


def test_the_played_take_has_no_extra_strike(kit, take):
    """Simulated (4 rehearsal passes): every strike is a note's own, on its piece, within 10 ms."""
    result = play([take], kit, PlayOptions())[0]
    strikes = result.strikes
    assert np.all(result.note_strike >= 0)
    assert np.array_equal(np.sort(result.note_strike), np.arange(strikes["time"].shape[0])), (
        [(kit.piece_names[p] if not isinstance(p, str) else p, round(float(t), 3))
         for p, t in zip(strikes["piece"], strikes["time"])])
    assert np.all(np.abs(strikes["time"][result.note_strike] - take.score.time) < 0.01)
