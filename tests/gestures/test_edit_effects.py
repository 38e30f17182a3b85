"""Every Cartesian edit's declared effect on the intended strikes, checked against the edited path.

An edit (:mod:`warp_percussion.gestures.editing`) declares what it does to the strikes: their
times (tempo: ``t / tempo_scale`` on the frame grid; the others keep them), their points (impact
and offsets) and their speeds (× height × speed × tempo). Here the edited tip path itself (the
gesture before its joints are solved, :func:`design_edit`) is searched for its impacts, the frames
where the tip sphere touches the head, and those are compared with the declared strikes: the
same frames, the tip a radius above the declared points, and an approach speed (a second-order
backward difference of the path's height into each impact) that has changed from the original
path's as the declared speed has.
"""

import numpy as np
import pytest

from warp_percussion.bodies.character import load_character
from warp_percussion.gestures.editing import Edit, design_edit
from warp_percussion.gestures.performer import perform

SPEED_TOLERANCE = 0.025
"""Relative agreement of the path's change of approach speed with the declared one (the difference
of a curved approach over two frames, and strike times rounded to the frame grid under a tempo edit)."""

EDITS = {
    "higher": Edit(height_scale=1.5),
    "lower": Edit(height_scale=0.6),
    "faster": Edit(speed_scale=1.5),
    "slower": Edit(speed_scale=0.8),
    "quicker-tempo": Edit(tempo_scale=1.25),
    "slower-tempo": Edit(tempo_scale=0.8),
    "impact-point": Edit(impact_x=0.03, impact_y=0.04),
    "offset": Edit(offset_x=-0.02, offset_y=0.01),
    "everything": Edit(impact_x=-0.02, impact_y=0.03, offset_x=0.01, height_scale=0.7, speed_scale=1.3, tempo_scale=1.1),
}


@pytest.fixture(scope="module")
def performer():
    return load_character("adult", grip="american")


@pytest.fixture(scope="module")
def original(performer, snare):
    return perform(performer, snare, tempo=100, subdivision=2, strokes=6, dynamics="mf", jitter=0.004, seed=2)


def impacts(tip, drum, tip_radius):
    """Frames where the tip sphere (centres ``tip`` (frames, 3)) touches the head plane, and the
    height of every frame above that contact [m]."""
    clearance = (tip - drum.center) @ drum.normal - tip_radius
    return np.flatnonzero(clearance < 1e-9), clearance


def approach_speeds(tip, drum, frames, rate):
    """Speed [m/s] of the tip toward the head into each impact frame: the second-order backward
    difference (3h_k − 4h_{k−1} + h_{k−2}) / 2Δ of its height."""
    height = (tip - drum.center) @ drum.normal
    return -(3.0 * height[frames] - 4.0 * height[frames - 1] + height[frames - 2]) * rate / 2.0


@pytest.mark.parametrize("name", EDITS)
def test_the_edited_paths_impacts_are_the_declared_strikes(name, original, performer, snare):
    """The edited tip path touches the head exactly at the declared strikes' frames (and stays
    clear of it by a millimetre elsewhere), a tip radius above their declared points, and its
    approach speed into each has changed from the original path's by the declared factor."""
    edit = EDITS[name]
    edited = design_edit(original, snare, performer, edit)
    tip, rate = edited.task.tip[:, 0], edited.rate
    radius = performer.sticks[0].tip_radius
    frames, clearance = impacts(tip, snare, radius)
    declared = edited.strikes
    np.testing.assert_array_equal(frames, np.round(declared.time * rate).astype(int))
    np.testing.assert_allclose(frames / rate, declared.time, rtol=0, atol=1e-12)  # strikes on the frame grid
    assert np.delete(clearance, frames).min() > 1e-3
    np.testing.assert_allclose(tip[frames], declared.position + radius * snare.normal, rtol=0, atol=1e-9)
    old_frames, _ = impacts(original.tip[:, 0], snare, radius)
    old_speed = approach_speeds(original.tip[:, 0], snare, old_frames, original.rate)
    new_speed = approach_speeds(tip, snare, frames, rate)
    np.testing.assert_allclose(new_speed / old_speed, declared.velocity / original.strikes.velocity,
                               rtol=SPEED_TOLERANCE)


@pytest.mark.parametrize("name", EDITS)
def test_the_declared_strikes_are_what_the_edit_says(name, original, performer, snare):
    """The declared strikes are the edit's parameters applied to the original ones: times
    ``t / tempo_scale`` rounded to the frame grid, points moved to the impact point and then by
    the offsets (in the head plane), speeds × height × speed × tempo; hands and count kept."""
    edit = EDITS[name]
    declared = design_edit(original, snare, performer, edit).strikes
    before = original.strikes
    np.testing.assert_array_equal(declared.hand, before.hand)
    np.testing.assert_allclose(declared.time, np.round(before.time / edit.tempo_scale * original.rate) / original.rate,
                               rtol=0, atol=1e-12)
    place = snare.head_coordinates(before.position)
    if edit.impact_x is not None:
        place[:, :2] = (edit.impact_x, edit.impact_y)
    place[:, :2] += (edit.offset_x, edit.offset_y)
    np.testing.assert_allclose(snare.head_coordinates(declared.position), place, rtol=0, atol=1e-12)
    factor = edit.height_scale * edit.speed_scale * edit.tempo_scale
    np.testing.assert_allclose(declared.velocity, before.velocity * factor, rtol=1e-12)


@pytest.mark.parametrize("name", ["impact-point", "offset"])
def test_a_moved_impact_carries_the_whole_stick(name, original, performer, snare):
    """Moving the impacts translates the stick with its tip: at every frame its butt keeps its
    place relative to the tip, as in the original path."""
    edited = design_edit(original, snare, performer, EDITS[name])
    frames = original.tip.shape[0]
    stick = edited.task.butt[:frames, 0] - edited.task.tip[:frames, 0]
    np.testing.assert_allclose(stick, original.butt[:, 0] - original.tip[:, 0], rtol=0, atol=1e-12)
    assert np.abs(edited.task.tip[:frames, 0] - original.tip[:, 0]).max() > 0.01  # the tip did move
