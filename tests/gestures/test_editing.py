"""Cartesian gesture editing: impact points, height, speed, tempo and retargeting."""

import numpy as np
import pytest

from warp_percussion.bodies.character import load_character
from warp_percussion.core.errors import UserError
from warp_percussion.gestures.editing import Edit, edit_reference
from warp_percussion.gestures.performer import perform
from warp_percussion.sim.kinematics import forward_kinematics


@pytest.fixture(scope="module")
def performer():
    return load_character("adult", grip="american")


@pytest.fixture(scope="module")
def original(performer, snare):
    return perform(performer, snare, tempo=100, subdivision=2, strokes=6, dynamics="mf", jitter=0.004, seed=2)


def frames_of(ref):
    return np.round(ref.strikes.time * ref.rate).astype(int)


def heights(ref, drum):
    return drum.head_coordinates(ref.tip[:, 0])[:, 2]


def test_moved_impacts_land_on_the_new_point(original, performer, snare):
    """An impact edit moves every strike onto the new head point, the tip touching it there."""
    edited = edit_reference(original, snare, performer, Edit(impact_x=0.03, impact_y=0.04))
    target = snare.head_point(0.03, 0.04)
    radius = performer.sticks[0].tip_radius
    assert np.abs(edited.strikes.position - target).max() < 1e-12
    contact = edited.tip[frames_of(edited), 0]
    assert np.linalg.norm(contact - (target + radius * snare.normal), axis=-1).max() < 0.5e-3
    assert np.array_equal(edited.strikes.time, original.strikes.time)
    assert np.linalg.norm(forward_kinematics(performer, edited.q).tip - edited.tip, axis=-1).max() < 1e-3
    assert heights(edited, snare).min() >= radius - 1e-9  # still only touches at the strikes
    step = np.linalg.norm(np.diff(edited.tip[:, 0], axis=0), axis=-1)
    assert step.max() < 1.2 * np.linalg.norm(np.diff(original.tip[:, 0], axis=0), axis=-1).max() + 1e-3

    shifted = edit_reference(original, snare, performer, Edit(offset_x=-0.02, offset_y=0.01))
    moved = snare.head_coordinates(shifted.strikes.position) - snare.head_coordinates(original.strikes.position)
    assert np.allclose(moved, [-0.02, 0.01, 0.0], atol=1e-12)
    contact = shifted.tip[frames_of(shifted), 0]
    assert np.linalg.norm(contact - (shifted.strikes.position + radius * snare.normal), axis=-1).max() < 0.5e-3


def test_tempo_edit_keeps_the_strikes_and_moves_them_to_the_new_times(original, performer, snare):
    """A tempo edit keeps every strike and moves it to the scaled time."""
    edited = edit_reference(original, snare, performer, Edit(tempo_scale=1.25))
    assert edited.strikes.count == original.strikes.count
    expected = original.strikes.time / 1.25
    assert np.abs(edited.strikes.time - expected).max() <= 0.5 / edited.rate + 1e-12
    contact = edited.tip[frames_of(edited), 0]
    assert np.abs(contact - original.tip[frames_of(original), 0]).max() < 1e-9
    assert np.allclose(edited.strikes.velocity, 1.25 * original.strikes.velocity)
    assert edited.duration >= original.duration
    slow = edit_reference(original, snare, performer, Edit(tempo_scale=0.8))
    assert slow.strikes.count == original.strikes.count
    assert slow.duration >= original.duration / 0.8 - 1e-9


def test_height_and_speed_scale_the_strokes(original, performer, snare):
    """Height and speed edits scale stroke heights and approach speeds as asked."""
    k = frames_of(original)
    base = heights(original, snare)
    higher = edit_reference(original, snare, performer, Edit(height_scale=1.5))
    radius = performer.sticks[0].tip_radius
    lifted = heights(higher, snare)
    assert np.allclose(lifted - radius, 1.5 * (base - radius), atol=1e-9)
    faster = edit_reference(original, snare, performer, Edit(speed_scale=1.5))
    assert np.array_equal(faster.strikes.time, original.strikes.time)
    fast = heights(faster, snare)
    def approach(h):
        return (h[k - 1] - h[k]) * original.rate
    assert np.allclose(approach(fast), 1.5 * approach(base), rtol=0.12)
    assert abs(fast.max() - base.max()) < 0.01  # heights kept
    assert np.allclose(faster.strikes.velocity, 1.5 * original.strikes.velocity)
    assert np.abs(fast[k] - radius).max() < 1e-9


def test_retargeting_keeps_the_tip_path_and_re_solves_the_joints(original, snare):
    """Retargeting to another body keeps the tip path and re-solves joint angles that reproduce it."""
    small = load_character("adult", grip="american", stature=1.6)
    retargeted = edit_reference(original, snare, small, Edit())
    assert np.abs(retargeted.tip - original.tip).max() < 1e-9
    fk = forward_kinematics(small, retargeted.q)
    assert np.linalg.norm(fk.tip - retargeted.tip, axis=-1).max() < 1e-3
    assert np.abs(retargeted.q - original.q).max() > 0.05  # a smaller arm bends differently
    assert np.abs(np.diff(retargeted.q, axis=0)).max() < 0.1
    assert retargeted.meta["edited_for"]["stature"] == 1.6


@pytest.mark.parametrize(
    "values, message",
    [
        ({"impact_x": 0.1}, "both 'impact_x' and 'impact_y'"),
        ({"tempo_scale": 0.0}, "'tempo_scale'"),
        ({"speed_scale": 5.0}, "'speed_scale'"),
        ({"height_scale": float("nan")}, "finite"),
    ],
)
def test_bad_edits_are_user_errors(values, message):
    """Out-of-range edit parameters raise a UserError naming the problem."""
    with pytest.raises(UserError, match=message):
        Edit(**values)


def test_impacts_moved_off_the_head_are_refused(original, performer, snare):
    """An edit that moves impacts off the head is refused."""
    with pytest.raises(UserError, match="off the head"):
        edit_reference(original, snare, performer, Edit(offset_x=0.3))


def test_scenario_builds_and_edits_the_performer_reference(snare):
    """A scenario's [edit] section is applied to its performer reference."""
    from warp_percussion.pipeline.build import scenario_character, scenario_reference
    from warp_percussion.pipeline.scenario import load_scenario

    scenario = load_scenario("french-legato")
    character = scenario_character(scenario)
    ref = scenario_reference(scenario, character)
    assert ref.strikes.count == 8 and ref.meta["grip"] == "french" and ref.duration >= scenario["sim.duration"]
    assert ref.strikes.time[-1] < scenario["sim.duration"] - 0.2
    again = scenario_reference(load_scenario("french-legato"), character)
    other_seed = scenario_reference(load_scenario("french-legato", overrides=["seed=1"]), character)
    assert np.array_equal(again.strikes.time, ref.strikes.time)
    assert not np.array_equal(other_seed.strikes.time, ref.strikes.time)  # the scenario's seed drives the jitter
    moved = scenario_reference(load_scenario("french-legato", overrides=["edit.offset_x=0.02", "edit.tempo_scale=1.1"]),
                               character)
    shift = snare.head_coordinates(moved.strikes.position) - snare.head_coordinates(ref.strikes.position)
    assert np.allclose(shift[:, 0], 0.02) and moved.strikes.count == 8
    with pytest.raises(UserError, match=r"french-legato.toml: \[performer\]:.*'pattern'"):
        scenario_reference(load_scenario("french-legato", overrides=["performer.pattern=RXL"]), character)
    with pytest.raises(UserError, match="did you mean 'edit.tempo_scale'"):
        load_scenario("french-legato", overrides=["edit.tempo_scal=2"])
