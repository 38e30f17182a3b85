"""The synthetic performer: timing, contact geometry, IK accuracy, dynamics, grips, rim, hands."""

import numpy as np
import pytest

from warp_percussion.bodies.character import load_character
from warp_percussion.core.errors import UserError
from warp_percussion.gestures.performer import DYNAMICS, PerformerParams, design, design_many, perform
from warp_percussion.sim.kinematics import forward_kinematics


@pytest.fixture(scope="module")
def german():
    return load_character("adult", grip="german")


@pytest.fixture(scope="module")
def french():
    return load_character("adult", grip="french")


@pytest.fixture(scope="module")
def german_legato(german, snare):
    return perform(german, snare, tempo=110, subdivision=2, strokes=8, dynamics="mf")


@pytest.fixture(scope="module")
def french_legato(french, snare):
    return perform(french, snare, tempo=110, subdivision=2, strokes=8, dynamics="mf")


def strike_frames(ref):
    return np.round(ref.strikes.time * ref.rate).astype(int)


def test_strikes_fall_on_the_tempo_grid(german_legato):
    """Strikes land on the tempo grid within half a capture frame, and the take ends after the last one."""
    ref = german_legato
    expected = 0.4 + np.arange(8) * 60.0 / (110 * 2)
    assert ref.strikes.count == 8
    assert np.abs(ref.strikes.time - expected).max() <= 0.5 / ref.rate + 1e-12
    assert ref.rate == 250.0 and ref.q.shape == (ref.frame_count, 8)
    assert ref.duration >= ref.strikes.time[-1] + 0.2


def test_tip_touches_the_head_at_the_intended_points_and_never_below(german_legato, german, snare):
    """At each strike the tip sphere touches the head at the intended point, and it never dips below the head."""
    ref = german_legato
    radius = german.sticks[0].tip_radius
    contact = ref.tip[strike_frames(ref), 0]
    assert np.abs(contact - (ref.strikes.position + radius * snare.normal)).max() < 1e-3
    assert np.abs(snare.head_coordinates(ref.strikes.position)[:, 2]).max() < 1e-9  # points on the head
    height = snare.head_coordinates(ref.tip[:, 0])[:, 2]
    assert height.min() >= radius - 1e-9  # the tip only touches, at the strikes
    x, y, _ = snare.head_coordinates(ref.strikes.position).T
    assert np.all(x < 0) and np.all(y < 0)  # "normal" spot: toward the player, right hand's side


def test_fk_of_the_joint_angles_reproduces_the_tip_path(german_legato, french_legato, german, french):
    """The IK's joint angles reproduce the designed tip and butt paths through forward kinematics."""
    for ref, character in ((german_legato, german), (french_legato, french)):
        fk = forward_kinematics(character, ref.q)
        assert np.linalg.norm(fk.tip - ref.tip, axis=-1).max() < 1e-3
        assert np.abs(fk.butt - ref.butt).max() < 1e-5
        assert np.all(ref.q[:, character.joint_names.index("fulcrum")] == 0.0)
        frames = strike_frames(ref)
        assert np.all(ref.butt[frames, 0, 2] > ref.tip[frames, 0, 2] + 0.05)  # stick points down at impact
        lower, upper = character.joint_values("lower"), character.joint_values("upper")
        assert np.all(ref.q >= lower) and np.all(ref.q <= upper)
        assert np.abs(np.diff(ref.q, axis=0)).max() < 0.1  # smooth: < 0.1 rad per 4 ms frame


def test_grips_move_the_joints_their_own_way(german_legato, french_legato, german):
    """French grip strokes come from forearm rotation, German grip strokes from wrist flexion."""
    names = german.joint_names
    fr, wf = names.index("forearm_rotation"), names.index("wrist_flexion")
    g = np.ptp(german_legato.q, axis=0)
    f = np.ptp(french_legato.q, axis=0)
    assert f[fr] > 2.0 * f[wf]  # French: forearm rotation
    assert g[wf] > 5.0 * g[fr]  # German: wrist flexion
    assert abs(np.median(french_legato.q[:, fr]) - np.radians(85)) < 0.35
    assert abs(np.median(german_legato.q[:, fr])) < 0.1


def test_speed_and_height_grow_with_dynamics(german, snare):
    """Impact speed and stroke height grow monotonically from pp to ff."""
    speeds, heights, measured = [], [], []
    for dynamics in DYNAMICS:
        ref = perform(german, snare, tempo=60, subdivision=1, strokes=2, dynamics=dynamics, lead_in=0.5)
        k = strike_frames(ref)[1]
        height = snare.head_coordinates(ref.tip[:, 0])[:, 2]
        speeds.append(ref.strikes.velocity[1])
        heights.append(height[strike_frames(ref)[0]:k].max())
        measured.append((height[k - 1] - height[k]) * ref.rate)  # last 4 ms of the down-stroke
    assert np.all(np.diff(speeds) > 0) and np.all(np.diff(heights) > 0) and np.all(np.diff(measured) > 0)
    assert 1.0 <= speeds[0] <= 2.0 and 7.0 <= speeds[-1] <= 10.0
    assert 0.02 <= heights[0] <= 0.06 and 0.3 <= heights[-1] <= 0.45
    assert np.allclose(measured, speeds, rtol=0.1)


def test_staccato_stops_low_and_accents_come_from_full_height(german, snare):
    """Staccato strokes stop low between strikes; accented strokes start from full height."""
    kw = {"tempo": 90, "subdivision": 2, "strokes": 4, "dynamics": "f"}
    legato = perform(german, snare, articulation="legato", **kw)
    staccato = perform(german, snare, articulation="staccato", **kw)
    accent = perform(german, snare, articulation="accent", accents="x...", **kw)

    def mid_gap_height(ref):  # height a third of the way from the 2nd to the 3rd strike
        k = strike_frames(ref)
        return snare.head_coordinates(ref.tip[k[1] + (k[2] - k[1]) // 3, 0])[2]

    assert mid_gap_height(staccato) < 0.5 * mid_gap_height(legato)
    v = accent.strikes.velocity
    assert v[0] > 1.5 * v[1] and np.allclose(v[1:], v[1])  # f accents, taps two levels down (mp)
    assert accent.meta["accents"] == "x..." and legato.meta["articulation"] == "legato"


def test_jitter_is_seeded_and_deterministic(german, snare):
    """Timing jitter and scatter are the same for the same seed and differ for another."""
    kw = {"tempo": 120, "subdivision": 2, "strokes": 6, "jitter": 0.01, "scatter": 0.003}
    a = perform(german, snare, seed=3, **kw)
    b = perform(german, snare, seed=3, **kw)
    c = perform(german, snare, seed=4, **kw)
    assert np.array_equal(a.strikes.time, b.strikes.time) and np.array_equal(a.q, b.q)
    assert not np.array_equal(a.strikes.time, c.strikes.time)
    grid = 0.4 + np.arange(6) * 0.25
    deviation = a.strikes.time - grid
    assert 0.0 < np.abs(deviation).max() <= 0.3 * 0.25
    assert not np.allclose(a.strikes.position, a.strikes.position[0])


def test_rim_strikes_touch_the_top_of_the_hoop(german, snare):
    """Rim strikes put the tip right above the hoop's centre circle, touching its top."""
    ref = perform(german, snare, tempo=100, strokes=3, location="rim", dynamics="mp")
    radius = german.sticks[0].tip_radius
    tip = snare.head_coordinates(ref.tip[strike_frames(ref), 0])
    ring = snare.radius + snare.rim_radius
    r = np.hypot(tip[:, 0], tip[:, 1])
    assert np.abs(r - ring).max() < 1e-9  # right above the hoop's centre circle
    assert np.abs(tip[:, 2] - (snare.rim_height + snare.rim_radius + radius)).max() < 1e-9
    surface = snare.head_coordinates(ref.strikes.position)
    assert np.abs(surface[:, 2] - (snare.rim_height + snare.rim_radius)).max() < 1e-9
    assert np.linalg.norm(forward_kinematics(german, ref.q).tip - ref.tip, axis=-1).max() < 1e-3


def test_explicit_point_and_centre(german, snare):
    """An explicit impact point is struck where asked; a point off the head is refused."""
    ref = perform(german, snare, tempo=100, strokes=2, location="point", x=0.03, y=-0.05)
    assert np.allclose(snare.head_coordinates(ref.strikes.position)[:, :2], [0.03, -0.05])
    with pytest.raises(UserError, match="does not fit on the head"):
        perform(german, snare, strokes=2, location="point", x=0.2, y=0.0)


@pytest.mark.parametrize(
    "values, message",
    [
        ({"dynamics": "fff"}, "'dynamics' must be one of"),
        ({"articulation": "legatto"}, "did you mean 'legato'"),
        ({"tempo": -1}, "'tempo' must be > 0"),
        ({"x": 0.1}, "both 'x' and 'y'"),
        ({"accents": "x?"}, "'accents'"),
        ({"pattern": "RXL"}, "'pattern'"),
        ({"strokes": None}, "'strokes' or 'duration'"),
    ],
)
def test_bad_parameters_are_user_errors(values, message):
    """Out-of-range performer parameters raise a UserError naming the problem."""
    with pytest.raises(UserError, match=message):
        PerformerParams(**values)


def test_one_handed_character_refuses_left_hand_patterns(german, snare):
    """A one-armed character refuses left-hand patterns and strokes closer than it can play."""
    with pytest.raises(UserError, match="left hand"):
        perform(german, snare, strokes=4, pattern="RL")
    with pytest.raises(UserError, match="apart"):
        perform(german, snare, tempo=240, subdivision=8, strokes=4)


def test_two_hand_patterns_assign_strikes_to_the_right_hands(snare):
    """Two-hand patterns (paradiddle, flam) give each strike to its assigned hand."""
    character = load_character("adult_two_hands")
    ref = perform(character, snare, tempo=100, subdivision=2, strokes=8, pattern="paradiddle")
    side = np.array([character.sticks[h].hand for h in ref.strikes.hand])
    assert "".join("RL"[s] for s in side) == "RLRRLRLL"
    assert np.linalg.norm(forward_kinematics(character, ref.q).tip - ref.tip, axis=-1).max() < 1e-3
    flam = perform(character, snare, tempo=80, subdivision=1, strokes=2, pattern="flam")
    assert flam.strikes.count == 4 and np.isclose(np.diff(flam.strikes.time)[0], 0.032, atol=0.005)


def test_every_grip_swings_its_strokes_sideways(snare):
    """Strokes travel sideways between impacts, as captured ones do: mf staccato French strokes 80-150 mm per
    stroke, American ones about sin 35° / sin 85° of that and German ones (swung by the wrist's deviation)
    about a third; the joint angles stay smooth (< 0.1 rad per 4 ms frame) and reproduce the path."""
    travel = {}
    for grip in ("french", "american", "german"):
        character = load_character("adult", grip=grip)
        ref = perform(character, snare, tempo=100, subdivision=2, strokes=6, dynamics="mf", articulation="staccato")
        frames = strike_frames(ref)
        side = ref.tip[:, 0, 1]  # the snare is ahead of the player: the sway runs along world y
        travel[grip] = np.mean([np.ptp(side[a:b + 1]) for a, b in zip(frames[:-1], frames[1:])])
        assert np.abs(np.diff(ref.q, axis=0)).max() < 0.1, grip
        assert np.linalg.norm(forward_kinematics(character, ref.q).tip - ref.tip, axis=-1).max() < 1e-3, grip
    assert 0.08 < travel["french"] < 0.15
    assert travel["american"] / travel["french"] == pytest.approx(np.sin(np.radians(35)) / np.sin(np.radians(85)), abs=0.06)
    assert travel["german"] / travel["french"] == pytest.approx(1.0 / 3.0, abs=0.06)


def test_performances_designed_together_are_those_designed_alone(german, french, snare):
    """design_many (every hand path of a batch in one set of array operations) gives each performance the
    numbers its own design gives, bit for bit, in a batch mixing one and two hands (one of them idle), rates,
    lengths, grips, rim and point strikes and flams; and a bad performance is named by its label."""
    two = load_character("adult_two_hands")
    performances = [
        (german, snare, PerformerParams(strokes=5, jitter=0.004, scatter=0.01, seed=1)),
        (french, snare, PerformerParams(strokes=3, location="rim", articulation="staccato", rate=200.0)),
        (two, snare, PerformerParams(strokes=6, pattern="RLRL", dynamics="f", seed=2)),
        (two, snare, PerformerParams(strokes=4, pattern="R", tempo=90.0)),  # the left hand waits
        (two, snare, PerformerParams(strokes=4, pattern="flam", location="point", x=0.02, y=-0.03)),
        (german, snare, PerformerParams(strokes=5, jitter=0.004, scatter=0.01, seed=1, dynamics="pp")),
    ]
    together = design_many(performances)
    for (character, drum, params), batched in zip(performances, together):
        alone = design(character, drum, params)
        for name in ("tip", "butt", "weights", "posture"):
            np.testing.assert_array_equal(getattr(batched, name), getattr(alone, name))
        np.testing.assert_array_equal(batched.strikes.time, alone.strikes.time)
    assert together[3].tip.shape[1] == 2 and np.ptp(together[3].tip[:, 1, 2]) < 1e-12  # the idle hand holds
    with pytest.raises(UserError, match=r"^variant 1: performer: impact point"):
        design_many([performances[0], (german, snare, PerformerParams(location="point", x=0.5, y=0.0))],
                    labels=["variant 0", "variant 1"])


def test_performances_of_one_structure_with_other_lengths_and_the_first_fault_named(german, french, snare):
    """Performances of one score structure (one set of array operations) whose tempi give them other
    lengths and frame counts each get their own design's numbers, bit for bit; among faulty
    performances in different structures the first in the list is named, with its own first fault."""
    performances = [(german, snare, PerformerParams(strokes=4, tempo=t, jitter=0.002, seed=s, duration=None))
                    for t, s in ((80.0, 1), (125.0, 2), (97.5, 3))]
    for (character, drum, params), batched in zip(performances, design_many(performances)):
        alone = design(character, drum, params)
        assert batched.tip.shape == alone.tip.shape
        np.testing.assert_array_equal(batched.tip, alone.tip)
        np.testing.assert_array_equal(batched.butt, alone.butt)
    assert len({d.tip.shape[0] for d in design_many(performances)}) == 3
    faulty = [performances[0],
              (french, snare, PerformerParams(location="point", x=0.5, y=0.0)),  # off the head
              (german, snare, PerformerParams(strokes=4, tempo=400.0, subdivision=4))]  # too fast for one hand
    with pytest.raises(UserError, match=r"^b: performer: impact point"):
        design_many(faulty, labels=["a", "b", "c"])
    with pytest.raises(UserError, match=r"^c: performer: strokes of one hand come 3[0-9] ms apart"):
        design_many([faulty[0], faulty[2], faulty[1]], labels=["a", "c", "b"])
