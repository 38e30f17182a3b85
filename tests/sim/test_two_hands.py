"""The two-handed character: a mirrored left arm, a two-chain tree in the kernels, Pinocchio agreement,
and stick–stick collision detection."""

import numpy as np
import pytest

import warp_percussion as wpc
from warp_percussion.gestures.performer import perform
from warp_percussion.sim.collisions import find_stick_collisions

ABA_TOL = 1e-4  # relative error of q̈ against Pinocchio (as tests/test_dynamics.py)
MIRROR_TOL = 1e-5  # [m] float32 forward kinematics


def test_left_arm_is_the_mirror_image_of_the_right():
    """At mirrored-equal angles every left body point is the right one reflected through y = sternum y."""
    c = wpc.load_character("adult_two_hands")
    assert c.dof_count == 16 and c.hand_count == 2 and [s.hand for s in c.sticks] == [0, 1]
    assert c.topology.parents.count(-1) == 2
    rng = np.random.default_rng(0)
    half = rng.uniform(-0.5, 0.5, (8, 8)) + c.q_rest[:8]
    fk = wpc.forward_kinematics(c, np.concatenate((half, half), axis=1))
    reflect = np.array([1.0, -1.0, 1.0])
    y0 = c.root_position[1]
    for right, left in ((fk.body_pos[:, :8], fk.body_pos[:, 8:]), (fk.tip[:, 0], fk.tip[:, 1]),
                        (fk.butt[:, 0], fk.butt[:, 1])):
        mirrored = (right - [0.0, y0, 0.0]) * reflect + [0.0, y0, 0.0]
        np.testing.assert_allclose(left, mirrored, atol=MIRROR_TOL)
    assert fk.body_pos[0, 8, 1] - fk.body_pos[0, 0, 1] == pytest.approx(0.36, abs=1e-6)  # left shoulder at +y
    # the tips of the rest posture meet over the default snare, right tip on the right
    rest = wpc.forward_kinematics(c, c.q_rest)
    assert rest.tip[0, 1] < y0 < rest.tip[1, 1]


def test_the_two_arms_are_independent_chains(device):
    """A torque on the right arm does not accelerate the left one (the tree has two chains; its
    dynamics against Pinocchio are in tests/test_dynamics.py)."""
    c = wpc.load_character("adult_two_hands", stature=1.62, body_mass=58.0, grip="american")
    zero = np.zeros((1, 16))
    push = zero.copy()
    push[0, 3] = 2.0
    delta = wpc.forward_dynamics(c, c.q_rest[None], zero, push) - wpc.forward_dynamics(c, c.q_rest[None], zero, zero)
    assert np.abs(delta[0, 8:]).max() < 1e-6 * np.abs(delta[0, :8]).max()


def test_stick_collisions_are_found_at_the_frames_where_the_sticks_cross():
    """Two sticks that sweep through each other are reported at the frames where their segments come
    closer than the sum of the radii, and not elsewhere; parallel and far sticks report nothing."""
    time = np.arange(101) / 100.0
    frames = time.size
    tip = np.zeros((2, frames, 2, 3))
    butt = np.zeros_like(tip)
    # variant 0: stick 0 fixed along x at z = 0; stick 1 along y, descending through z = 0 at t = 0.5 s
    tip[0, :, 0], butt[0, :, 0] = [0.2, 0.0, 0.0], [-0.2, 0.0, 0.0]
    height = 0.5 - time
    tip[0, :, 1] = np.stack((np.zeros(frames), np.full(frames, 0.2), height), axis=1)
    butt[0, :, 1] = np.stack((np.zeros(frames), np.full(frames, -0.2), height), axis=1)
    # variant 1: parallel sticks 5 cm apart
    tip[1, :, 0], butt[1, :, 0] = [0.2, 0.0, 0.0], [-0.2, 0.0, 0.0]
    tip[1, :, 1], butt[1, :, 1] = [0.2, 0.05, 0.0], [-0.2, 0.05, 0.0]
    radius = np.array([0.007, 0.007])
    found = find_stick_collisions(time, tip, butt, radius)
    assert list(found.count) == [1, 0]  # one contiguous episode
    hit = found.events[found.events["variant"] == 0]
    expected = np.flatnonzero(np.abs(height) < 0.014 - 1e-12)
    assert hit["first_frame"].min() == expected[0] and hit["last_frame"].max() == expected[-1]
    assert hit["min_distance"].min() == pytest.approx(0.0, abs=1e-12)
    assert (found.events["variant"] == 1).sum() == 0


TRAINED_KS = [2400.0, 2400.0, 1280.0, 1600.0, 320.0, 320.0, 240.0]  # as scenarios/french-legato.toml
TRAINED_KD = [20.0, 20.0, 10.0, 12.0, 1.6, 1.2, 1.0]


def test_paradiddle_strikes_come_from_the_assigned_hands(tmp_path):
    """A paradiddle (RLRR LRLL) at 120 bpm in sixteenths, played with french-legato's springs in hybrid
    mode: every stroke is struck once, on the head, by the stick of the hand the pattern assigns,
    within 20 ms of its time, and the sticks never pass through each other. (Joint mode differs only
    by a static branch the one-armed tests cover; a second two-handed kernel costs ~45 s to compile.)"""
    mode = "hybrid"
    c, drum = wpc.load_character("adult_two_hands"), wpc.load_drum("snare")
    ref = perform(c, drum, pattern="paradiddle", tempo=120.0, subdivision=4, strokes=16)
    assert "".join("RL"[h] for h in ref.strikes.hand) == "RLRRLRLL" * 2
    wpc.save_reference(ref, tmp_path / "paradiddle.npz")
    (tmp_path / "run.toml").write_text(
        f'name = "paradiddle"\n[character]\npreset = "adult_two_hands"\n[reference]\nkind = "file"\n'
        f'file = "paradiddle.npz"\n[control]\nmode = "{mode}"\nks = {TRAINED_KS}\nkd = {TRAINED_KD}\nik_gain = 2.0\n'
        f'[sim]\nduration = {ref.duration:.3f}\n'
    )
    result = wpc.run_scenario(tmp_path / "run.toml")
    strikes = result.strikes.sort_values("time")
    assert list(strikes["intended"]) == list(range(16))
    assert list(strikes["surface"]) == ["head"] * 16
    assert list(strikes["hand"]) == list(ref.strikes.hand)
    assert np.abs(strikes["time_error"]).max() < 0.020
    assert result.metrics["stick_collisions"].tolist() == [0]


def test_two_hands_refuses_the_one_armed_shoulder_position():
    """The two-handed preset places its shoulders from the sternum; a one-armed shoulder_position is
    an error naming both keys, not silently ignored."""
    with pytest.raises(wpc.UserError, match="sternum_position.*shoulder_position"):
        wpc.load_character("adult_two_hands", shoulder_position=(0.0, 0.0, 1.4))
