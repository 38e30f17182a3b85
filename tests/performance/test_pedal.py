"""The left foot follows the hi-hat pedal (MIDI controller 4): the footboard's geometry against the
kernels' forward kinematics, the smoothing against scipy's Gaussian, the held tip path, and a played
take whose CC4 ramp moves the simulated footboard along it while its chick notes still strike the
stop at their times and the hand's hi-hat strikes sound as open as the foot holds the pedal."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from warp_percussion.bodies.kit import KIT_DIR, load_kit
from warp_percussion.outputs.takes import pedal_closure
from warp_percussion.performance.pedal import CLEARANCE, SMOOTHING, HiHatPedal
from warp_percussion.performance.strokes import Strokes, tip_paths
from warp_percussion.pipeline.play import PlayOptions, play, prepare_take
from warp_percussion.score.notes import Score, TempoMap
from warp_percussion.sim.kinematics import forward_kinematics

RAMP = (1.0, 2.0)
"""The CC4 ramp [s]: 0 (pedal up) before, 127 (down) after, an event every 10 ms between."""
NOTES = [(0.4, 44, 90), (0.7, 42, 80), (1.5, 42, 80), (2.3, 42, 80), (2.6, 44, 90)]
"""(time [s], GM note, velocity): chicks (44) with the pedal up and down, closed hi-hat notes (42) with
the pedal up, half way and down."""


@pytest.fixture(scope="module")
def kit():
    return load_kit("rock")


def _ramp_score() -> Score:
    pedal_time = np.concatenate([[0.0], np.arange(RAMP[0], RAMP[1] + 1e-9, 0.01)])
    pedal_value = np.concatenate([[0], np.round(np.linspace(0, 127, 101))]).astype(np.int16)
    time, note, velocity = (np.array(x) for x in zip(*NOTES))
    return Score("ramp", time, note.astype(np.int16), velocity.astype(np.int16), np.full(len(NOTES), None, object),
                 3.0, TempoMap.constant(), pedal_time, pedal_value)


def test_the_footboard_is_the_drummers_left_foot(kit, tmp_path):
    """Toe points equal the kernels' forward kinematics of the ``left_foot`` joint; the pedal up is the
    footboard's rest, the pedal down leaves the toe's surface CLEARANCE above the stop. A kit without a
    stop, or whose stop lies beyond the footboard's travel, has no pedal to follow."""
    pedal = HiHatPedal.of(kit)
    c = kit.character
    angles = np.linspace(-0.3, 0.1, 9)
    q = np.repeat(c.q_rest[None], angles.size, axis=0)
    q[:, c.joint_names.index("left_foot")] = angles
    tips = forward_kinematics(c, q).tip[:, pedal.limb]
    np.testing.assert_allclose(pedal.toe_point(angles), tips, atol=1e-6)
    assert pedal.open == c.q_rest[c.joint_names.index("left_foot")]
    q[:, c.joint_names.index("left_foot")] = pedal.closed
    stop = next(p for p in kit.pieces if p.kind == "stop")
    gap = (forward_kinematics(c, q[:1]).tip[0, pedal.limb] - stop.drum.center) @ stop.drum.normal
    assert gap - c.sticks[pedal.limb].tip_radius == pytest.approx(CLEARANCE, abs=2e-5)
    assert pedal.closure(pedal.angle([0, 127 / 2, 127])) == pytest.approx([0.0, 0.5, 1.0])
    assert HiHatPedal.of(load_kit("snare")) is None
    low = tmp_path / "low.toml"
    low.write_text((KIT_DIR / "rock.toml").read_text().replace("center = [0.46, 0.30, 0.07]", "center = [0.46, 0.30, -0.1]"))
    assert HiHatPedal.of(load_kit(str(low))) is None


def test_the_recorded_pedal_is_smoothed_as_a_foot_moves(kit):
    """One step of CC4 (20 → 110 at about 1 s) becomes the step convolved with a Gaussian of σ SMOOTHING:
    scipy's normal CDF, as an angle (within 0.05 % of the travel: the 1 ms grid), wherever the step falls."""
    pedal = HiHatPedal.of(kit)
    t = np.linspace(0.8, 1.2, 401)
    for step in (1.0, 1.0004):  # on the grid and between its points
        got = pedal.follow(np.array([0.0, step]), np.array([20, 110]), t)
        expected = pedal.angle(20 + 90 * norm.cdf((t - step) / SMOOTHING))
        np.testing.assert_allclose(got, expected, atol=5e-4 * abs(pedal.closed - pedal.open))


def test_a_held_limb_waits_at_its_hold_and_strikes_as_planned(kit):
    """tip_paths with a hold: a limb without strokes is exactly at its hold; with a stroke it is at the
    hold far from it and at the planned impact point, with the planned speed, at the stroke."""
    ready = np.zeros((4, 3))
    t = np.arange(0.0, 2.0, 0.001)
    hold = np.stack([0.4 + 0.0 * t, 0.3 + 0.0 * t, 0.11 + 0.02 * np.sin(3.0 * t)], axis=1)
    none = Strokes(time=np.zeros(0), limb=np.zeros(0, np.int64), point=np.zeros((0, 3)), normal=np.zeros((0, 3)),
                   speed=np.zeros(0), height=np.zeros(0))
    np.testing.assert_array_equal(tip_paths(none, ready, t, {3: hold})[:, 3], hold)
    one = Strokes(time=np.array([1.0]), limb=np.array([3]), point=np.array([[0.4, 0.3, 0.08]]),
                  normal=np.array([[0.0, 0.0, 1.0]]), speed=np.array([1.0]), height=np.array([0.045]))
    held, plain = tip_paths(one, ready, t, {3: hold})[:, 3], tip_paths(one, ready, t)[:, 3]
    at = np.searchsorted(t, 1.0)
    np.testing.assert_allclose(held[at], [0.4, 0.3, 0.08], atol=1e-9)
    speed = np.gradient(held[:, 2], t)
    assert speed[at - 1] == pytest.approx(np.gradient(plain[:, 2], t)[at - 1], abs=0.02)
    far = (np.abs(t - 1.0) > 0.3)
    np.testing.assert_allclose(held[far], hold[far], atol=1e-12)


def test_the_left_foot_follows_a_cc4_ramp_and_still_strikes_its_chicks(kit):
    """Played (two rehearsal passes, joint angles kept at 1 kHz): over the ramp the simulated footboard
    turns monotonically toe-down, within kd r / ks of the ramp's angle (the ankle PD's following error at
    the ramp's rate r, 2.5 mrad, which the inverse-dynamics feed-forward only reduces) plus the half
    event interval the held values lag the line by; the two chicks are the left foot's strikes on the
    hi-hat at their times (±2 ms, at the velocity map's speed ±10 %) and the foot strikes nothing else;
    each hand's hi-hat strike sounds with the closure of the pedal's value then (±0.02)."""
    pedal = HiHatPedal.of(kit)
    take = prepare_take(_ramp_score(), kit, name="ramp", note_map="gm")
    assert take.limb.tolist() == [3, 0, 0, 0, 3]
    (result,) = play([take], kit, PlayOptions(passes=2, motion_rate=1000.0))
    t = result.motion["time"]
    angle = result.motion["q"][:, kit.character.joint_names.index("left_foot")]
    on_ramp = (t > RAMP[0] + 3 * SMOOTHING) & (t < RAMP[1] - 3 * SMOOTHING)
    assert np.all(np.diff(angle[on_ramp]) > 0.0)
    rate = (pedal.closed - pedal.open) / (RAMP[1] - RAMP[0])  # [rad/s]
    joint = kit.character.joints[kit.character.joint_names.index("left_foot")]
    line = pedal.open + rate * (t[on_ramp] - RAMP[0])
    tolerance = joint.kd * rate / joint.ks + rate * 0.005
    assert np.abs(angle[on_ramp] - line).max() < tolerance

    s = result.strikes
    foot = s["limb"] == 3
    chicks = np.array([n[0] for n in NOTES if n[1] == 44])
    assert foot.sum() == chicks.size and set(s["piece"][foot]) == {"hihat"}
    np.testing.assert_allclose(s["time"][foot], chicks, atol=0.002)
    target = kit.pieces[kit.index("hihat_pedal")].speeds.speed(90)
    np.testing.assert_allclose(s["impact_speed"][foot], target, rtol=0.1)

    hand = (s["piece"] == "hihat") & ~foot
    assert hand.sum() == 3
    closure = pedal_closure(result, kit)[hand]
    expected = np.clip((s["time"][hand] - RAMP[0]) / (RAMP[1] - RAMP[0]), 0.0, 1.0)  # the CC4 ramp's value / 127
    np.testing.assert_allclose(closure, expected, atol=0.02)
