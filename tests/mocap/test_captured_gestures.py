"""Captured gestures play true: strikes found from the impact itself on capture-like takes (sideways strokes,
compliant rebounds, spread lowest points, chatter, noise, gaps, 100-250 Hz), generated from the physics of a
stroke by capture_fixtures.py."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import warp_percussion as wpc
from tests.mocap.capture_fixtures import (
    LEGATO,
    NOISE,
    PREPARED_BOUNCING,
    PREPARED_STACCATO,
    STACCATO,
    generate_take,
)
from tests.mocap.played_takes import (
    FIXTURES,
    PREPARED,
    SHOULDER_GUESS,
    Played,
    extra_strikes,
    filled,
    free_rms,
    play_take,
    scenario_file,
    struck_in_time,
)
from warp_percussion.bodies.drum import load_drum
from warp_percussion.mocap.intent import (
    APPROACH_TIME,
    BLEND_TIME,
    CLEARANCE,
    FOLLOW_TIME,
    clear_weight,
    drum_top,
    follow_through,
    level_weight,
    line_weight,
)
from warp_percussion.mocap.strikes import find_strikes
from warp_percussion.pipeline.scenario import load_scenario

#: Contact level (tip centre) of the fixtures' head [m]: the timpano's, a mallet's felt radius above it.
HEAD = np.array([0.62, -0.12, 0.878])
#: Detected impact vs the generated lowest point [s]: the V's corner of a compliant contact may lag it.
IMPACT_TIME_TOLERANCE = 0.010


@pytest.mark.parametrize("style, rate, seed", [(STACCATO, 250.0, 1), (STACCATO, 100.0, 2), (LEGATO, 250.0, 3),
                                               (LEGATO, 120.0, 4)], ids=["staccato-250", "staccato-100",
                                                                         "legato-250", "legato-120"])
def test_every_captured_stroke_is_found_with_or_without_the_head_plane(style, rate, seed):
    """Strokes arriving sideways (vertical 0.15-0.7 m/s) or along the normal, decelerated at 100-250 m/s², their
    lowest points spread over 4 cm, with chatter, noise and gaps: each is found once, within 10 ms, with or
    without the head height (then within 3 cm of it), and its approach speed within 20 %."""
    take = generate_take(style, head=HEAD, strokes=8, rate=rate, seed=seed)
    tip = filled(take)
    for head_height in (None, HEAD[2]):
        strikes = find_strikes(tip, rate, head_height=head_height, height_tolerance=0.03)
        assert strikes.times.size == take.impact_time.size
        assert np.abs(strikes.times - take.impact_time).max() <= IMPACT_TIME_TOLERANCE
        speed, truth = np.linalg.norm(strikes.velocities, axis=1), np.linalg.norm(take.approach_velocity, axis=1)
        assert np.abs(speed / truth - 1.0).max() <= 0.2
    assert take.approach_velocity[:, 2].max() < 0.0 and (style is LEGATO or -take.approach_velocity[:, 2].max() <= 0.7)


@pytest.mark.parametrize("style, seed", [(PREPARED_STACCATO, 37), (PREPARED_BOUNCING, 6), (PREPARED_BOUNCING, 15),
                                         (PREPARED_BOUNCING, 48), (STACCATO, 55), (STACCATO, 64), (STACCATO, 65)])
def test_slow_strokes_into_a_compliant_head_are_found_through_the_noise(style, seed):
    """The seven takes of seeds 1-100 (prepared staccato, bouncing, staccato at 250 Hz) where a stroke was lost:
    slow strokes (0.2 m/s along the normal, 100-230 m/s² at most) whose rebound builds after the lowest point, the
    0.3 mm noise putting the lowest sample a frame before the turn (the curvature there 23 m/s², 55 two frames
    on) or tilting the V's last samples away from the head. Each stroke is found once, within 10 ms."""
    take = generate_take(style, head=HEAD, strokes=8, rate=250.0, seed=seed, lead_in=1.0 if style.lift else 0.4)
    strikes = find_strikes(filled(take), take.rate)
    assert strikes.times.size == 8 and np.abs(strikes.times - take.impact_time).max() <= IMPACT_TIME_TOLERANCE


def test_a_slow_strokes_approach_speed_survives_the_marker_noise():
    """Forty strokes arriving at 0.15 m/s along the normal and 1.5 m/s sideways, rebounding at 3 m/s, tracked at
    250 Hz with the fixtures' 0.3 mm marker noise: each is found and its normal approach speed is within 0.04 m/s
    RMS of the truth, unbiased (a difference of two samples 8 ms apart gave 0.057 m/s RMS, a third of the speed:
    enough to slow a stroke's approach line until the hybrid tip touched the head 16 ms early)."""
    rate, count, normal_speed = 250.0, 40, 0.15
    t = np.arange(int(0.3 * (count + 1) * rate)) / rate
    impacts = 0.3 * (1 + np.arange(count))
    dt = t - impacts[np.argmin(np.abs(t[:, None] - impacts), axis=1)]  # time from the nearest impact
    tip = np.column_stack((np.zeros_like(t), 1.5 * dt, np.where(dt < 0, -normal_speed * dt, 3.0 * dt)))
    tip += np.random.default_rng(1).normal(0.0, NOISE, tip.shape)
    strikes = find_strikes(tip, rate)
    assert strikes.times.size == count and np.abs(strikes.times - impacts).max() < 1.0 / rate
    assert np.sqrt(np.mean((strikes.speeds - normal_speed) ** 2)) <= 0.04
    assert abs(strikes.speeds.mean() - normal_speed) <= 0.01


def test_a_turn_in_the_air_and_a_pause_are_not_strikes():
    """A stroke that turns 5 cm above the head at 0.6 m/s each way (8 m/s²) and a held pause give no strike."""
    rate = 250.0
    t = np.arange(int(2.0 * rate)) / rate
    z = HEAD[2] + 0.05 + 0.05 * (1.0 + np.cos(2.0 * np.pi * 2.0 * t))  # lowest 5 cm up, 0.63 m/s at most
    z[t > 1.2] = z[int(1.2 * rate)]
    tip = np.column_stack((np.full_like(t, HEAD[0]), 0.3 * t, z))
    tip += np.random.default_rng(0).normal(0.0, 3e-4, tip.shape)
    assert find_strikes(tip, rate).times.size == 0


def test_strike_intent_meets_the_head_at_the_captured_time_and_velocity():
    """Two strokes whose lowest points lie 15 mm above and 10 mm below the simulated contact level, 0.2 s apart
    (their level ramps overlap): the reference crosses the contact level at each captured impact time with the
    captured approach velocity, runs on through the head to FOLLOW_TIME after it; before the line each stroke is
    shifted by its own offset, never by more, and where both weights are 0 the reference is the captured path."""
    rate, normal = 1000.0, np.array([0.0, 0.0, 1.0])
    t = np.arange(int(1.0 * rate)) / rate
    times, heights = np.array([0.4, 0.6]), np.array([0.015, -0.010])
    velocity = np.array([[0.0, 1.5, -0.3], [0.0, -1.5, -0.3]])
    # a captured path: each stroke a V about its lowest point (approach velocity, then a 3 m/s rebound), 20 cm up
    # away from them (clear of the head)
    tip = np.zeros((t.size, 1, 3))
    tip[..., 2] = 0.2
    for time, height, v in zip(times, heights, velocity):
        near = np.abs(t - time) < 0.1
        dt = (t[near] - time)[:, None]
        tip[near, 0] = np.where(dt < 0, dt * v, dt * (v * [1, 1, 0] + [0, 0, 3.0])) + [0, 0, height]
    contacts = np.zeros((2, 3))
    out = follow_through(tip, rate, times=times, hands=np.zeros(2, int), lowest=heights[:, None] * normal,
                         contacts=contacts, velocities=velocity, normal=normal)[:, 0]
    for time, height, v in zip(times, heights, velocity):
        before = int(round((time - APPROACH_TIME - BLEND_TIME) * rate))  # the whole shift, none of the line yet
        assert out[before, 2] == pytest.approx(tip[before, 0, 2] - height, abs=1e-12)
        k = int(round(time * rate))
        np.testing.assert_allclose(out[k], 0.0, atol=1e-12)
        np.testing.assert_allclose((out[k + 1] - out[k - 1]) * rate / 2, v, atol=1e-9)
        deepest = int(round((time + FOLLOW_TIME) * rate))
        assert out[deepest, 2] == pytest.approx(v[2] * FOLLOW_TIME)
        assert out[int(round((time - APPROACH_TIME) * rate)), 2] == pytest.approx(-v[2] * APPROACH_TIME)
    shift = np.max([level_weight(t, time) for time in times], axis=0)
    line = np.max([line_weight(t, time) for time in times], axis=0)
    assert np.all((tip[:, 0, 2] - out[:, 2])[line == 0] <= heights.max() + 1e-12)
    assert np.all((tip[:, 0, 2] - out[:, 2])[line == 0] >= heights.min() - 1e-12)
    np.testing.assert_allclose(out[(shift == 0) & (line == 0)], tip[(shift == 0) & (line == 0), 0], atol=1e-12)
    assert (shift == 0).any() and (shift[(t > 0.45) & (t < 0.55)] > 0).all()


def test_between_strikes_the_reference_stays_clear_of_the_head():
    """A captured path that comes back through the head after its first strike (to 15 mm below the contact level,
    as a bouncing mallet's return over a stroke that struck lower than the others) and to 5 mm above it before the
    second: between the strikes the reference keeps CLEARANCE above the contact level over the head, as the soft
    floor C + h²/4C computed here says, and is the unfloored reference wherever that is 2 C up or more, within the
    strikes' level ramps and lines (a slow approach 6 mm above the head stays as it is), and off the drum."""
    rate, normal = 1000.0, np.array([0.0, 0.0, 1.0])
    t = np.arange(int(1.6 * rate)) / rate
    times, velocity = np.array([0.3, 1.2]), np.array([[0.0, 1.0, -0.2], [0.0, -1.0, -0.2]])
    knots = ([0.0, 0.1, 0.3, 0.33, 0.4, 0.55, 0.7, 0.85, 1.0, 1.2, 1.3, 1.6],
             [0.2, 0.1, 0.0, 0.08, 0.06, -0.015, 0.06, 0.005, 0.04, 0.0, 0.2, 0.2])
    tip = np.zeros((t.size, 1, 3))
    tip[:, 0, 2] = np.interp(t, *knots)
    tip[:, 0, 1] = 0.05 * np.sin(t)
    common = {"times": times, "hands": np.zeros(2, int), "lowest": np.zeros((2, 3)), "contacts": np.zeros((2, 3)),
              "velocities": velocity, "normal": normal}
    drum = load_drum("timpano").with_(center=np.zeros(3))  # the head plane the contact level (a point tip)
    out = follow_through(tip, rate, **common, drum=drum)[:, 0]
    free = follow_through(tip, rate, **common)[:, 0]  # no drum: the floor over the contact level everywhere
    unfloored = follow_through(tip, rate, **common, drum=drum.with_(center=np.array([5.0, 0.0, 0.0])))[:, 0]
    np.testing.assert_allclose(out, free, atol=1e-15)
    weight = clear_weight(t, times)
    h = unfloored[:, 2]
    floor = np.where(h >= 2 * CLEARANCE, h, CLEARANCE + np.clip(h, 0, None) ** 2 / (4 * CLEARANCE))
    np.testing.assert_allclose(out[:, 2], h + weight * (floor - h), atol=1e-12)
    np.testing.assert_array_equal(out[:, :2], unfloored[:, :2])
    between = weight == 1.0
    assert between[(t > 0.5) & (t < 0.9)].all() and out[between, 2].min() >= CLEARANCE - 1e-12
    assert h[(t > 0.5) & (t < 0.6)].min() < -0.01 and h[(t > 0.8) & (t < 0.9)].min() < CLEARANCE
    untouched = (weight == 0.0) | (h >= 2 * CLEARANCE)
    np.testing.assert_array_equal(out[untouched], unfloored[untouched])
    approach = (t > times[1] - APPROACH_TIME - BLEND_TIME) & (t < times[1])
    assert h[approach].max() < 2 * CLEARANCE and weight[approach].max() == 0.0
    assert np.abs(np.diff(out[:, 2])).max() <= np.abs(np.diff(unfloored[:, 2])).max() + 1e-3  # no jump


def test_the_drum_top_is_where_the_tip_touches_the_head_or_the_hoop():
    """drum_top, the lowest tip centre clear of the drum at each distance from its axis, is where Drum.gap (the
    host twin of the step kernel's contact distance) turns from positive to negative, over the head, across the
    hoop and just inside it; beyond the hoop nothing is under the tip."""
    drum, radius = load_drum("timpano"), 0.018
    rho = np.concatenate((np.linspace(0.0, drum.radius, 50), drum.radius + drum.rim_radius
                          + np.linspace(-0.999, 0.999, 41) * (drum.rim_radius + radius)))
    top = drum_top(drum, rho, radius)
    for side, sign in ((1e-7, 1.0), (-1e-7, -1.0)):
        local = np.stack((rho, np.zeros_like(rho), top + side), axis=1)
        gap, _ = drum.gap(drum.center + local @ drum.frame(), radius)
        assert np.all(np.sign(gap) == sign) and np.abs(gap).max() < 1e-6
    assert drum_top(drum, drum.radius + 2 * drum.rim_radius + radius + 1e-6, radius) == -np.inf


# --------------------------------------------------------------------------------------------
# Played on the simulated timpano


@pytest.fixture(scope="module", params=list(FIXTURES))
def fixture_take(request, tmp_path_factory) -> Played:
    """Each fixture take, played once for the tests below."""
    return play_take(tmp_path_factory.mktemp(request.param), *FIXTURES[request.param])


def test_captured_strokes_are_struck_and_followed(fixture_take):
    """On the timpano with the felt mallet, defaults only (the capture player, the whole take): every captured
    stroke is found on import and struck in hybrid mode within 20 ms; the hybrid tip follows its reference within
    10 mm RMS over the whole take and the captured path within 10 mm RMS away from the contacts, closer than joint
    mode with the same springs."""
    take, reference, captured, hybrid, joint = (fixture_take.take, fixture_take.reference, fixture_take.captured,
                                                fixture_take.hybrid, fixture_take.joint)
    assert reference.strikes.count == take.impact_time.size
    assert np.abs(reference.strikes.time - take.impact_time).max() <= IMPACT_TIME_TOLERANCE
    assert hybrid.scenario["sim.duration"] == pytest.approx(reference.duration)
    assert hybrid.scenario["control.player"] == "capture" and hybrid.scenario["control.ik_gain"] == 8.0
    assert hybrid.summary()["springs"] == joint.summary()["springs"]
    np.testing.assert_allclose(hybrid.summary()["springs"]["kd"][:7], 2 * np.sqrt(2) * np.array([10, 10, 5, 6, 0.8, 0.6, 0.5]))
    assert struck_in_time(hybrid).size == take.impact_time.size
    assert hybrid.metrics["tip_rms_error"][0] <= 0.010
    rms = {name: free_rms(result, reference, captured) for name, result in (("hybrid", hybrid), ("joint", joint))}
    assert rms["hybrid"] <= 0.010 and rms["hybrid"] < rms["joint"]


def test_impact_speeds_follow_the_captured_approach(fixture_take):
    """Each struck stroke meets the head at a normal speed within 20 % of its captured approach speed along the
    normal (the strike table's intended_velocity: 0.15-0.7 m/s for the sideways staccato strokes), closer than
    joint mode's, after the default three rehearsals; summary.json records them and the final per-strike ratios."""
    hybrid, joint = fixture_take.hybrid, fixture_take.joint
    ratio = {name: result.strikes.velocity_ratio.dropna() for name, result in (("hybrid", hybrid), ("joint", joint))}
    assert ratio["hybrid"].size == fixture_take.take.impact_time.size
    assert np.abs(ratio["joint"] - 1.0).max() > np.abs(ratio["hybrid"] - 1.0).max()
    assert ratio["hybrid"].between(0.8, 1.2).all()
    rehearsal = hybrid.summary()["info"]["rehearsal"]
    assert rehearsal["rehearsals"] == [3] and "rehearsal" not in joint.summary()["info"]
    np.testing.assert_allclose(sorted(rehearsal["speed_ratio"][0]), sorted(ratio["hybrid"]))
    assert len(rehearsal["worst_speed_error"][0]) == 4


@pytest.fixture(scope="module")
def claim_take(tmp_path_factory) -> Played:
    """The take of the claim below (staccato at 100 Hz, seed 12), played once in both modes with the defaults."""
    return play_take(tmp_path_factory.mktemp("claim"), STACCATO, 100.0, 12)


def test_on_a_take_where_joint_mode_loses_a_stroke_hybrid_mode_strikes_them_all(claim_take):
    """The paper's claim on capture-like data: of the twelve staccato and legato takes that
    benchmarks/capture_figures.py plays (seeds 1-4, 11-14, 21-24), joint mode loses a stroke on one, a
    sideways staccato take at 100 Hz (seed 12), whose every stroke hybrid mode strikes within 20 ms with the
    same springs, tracking the captured path away from the contacts over twice as closely."""
    run = claim_take
    assert struck_in_time(run.hybrid).size == run.take.impact_time.size
    assert struck_in_time(run.joint).size < run.take.impact_time.size
    assert 2.0 * free_rms(run.hybrid, run.reference, run.captured) < free_rms(run.joint, run.reference, run.captured)
    assert run.hybrid.strikes.velocity_ratio.dropna().between(0.8, 1.2).all()


def test_rehearsals_bring_slow_sideways_strokes_to_the_captured_speed(claim_take):
    """The take of the claim above (staccato at 100 Hz, seed 12: strokes arriving at 0.16-0.64 m/s along the
    normal) played with control.rehearsals = 0 meets the head up to 1.5x too fast (the hybrid tip rings after
    the captured vertical deceleration); each default rehearsal brings the worst stroke closer, the last within
    20 %, and each variant of a batch, rehearsed or not, plays exactly as it does alone (one whose take has no
    known approach speeds is not rehearsed, in a batch or alone); progress adds up to the batch's variant-steps
    however many plays it takes (a sweep's bar counts variants from it)."""
    take, reference, folder = claim_take.take, claim_take.reference, claim_take.folder
    unknown = reference.with_(strikes=replace(reference.strikes, velocity=np.full(reference.strikes.count, np.nan)))
    wpc.save_reference(unknown, folder / "unknown.npz")
    scenario = load_scenario(scenario_file(folder, "hybrid"))
    alone = wpc.run_scenario(scenario.with_overrides({"control.rehearsals": 0}))
    worst = np.abs(alone.strikes.velocity_ratio.dropna() - 1.0).max()
    assert worst > 0.4
    calls = []
    speeds_unknown = scenario.with_overrides({"reference.file": "unknown.npz"})
    mixed = wpc.run_scenarios([scenario, scenario.with_overrides({"control.rehearsals": 0}), speeds_unknown],
                              progress=calls.append)
    steps = round(scenario.sim.duration / scenario.sim.dt)
    assert sum(calls) == pytest.approx(3 * steps)  # the four plays report shares of the run's variant-steps
    errors, unrehearsed_errors, _ = mixed.info["rehearsal"]["worst_speed_error"]
    assert unrehearsed_errors == pytest.approx([worst] * 4)
    assert errors[0] == pytest.approx(worst) and errors[-1] < 0.2 and np.all(np.diff(errors) < 0.0)
    assert mixed.info["rehearsal"]["rehearsals"] == [3, 0, 0]
    np.testing.assert_array_equal(mixed.trajectories["tip"][2], wpc.run_scenario(speeds_unknown).trajectories["tip"][0])
    first = mixed.strikes[mixed.strikes.variant == 0].velocity_ratio.dropna()
    assert first.size == take.impact_time.size and first.between(0.8, 1.2).all()
    unrehearsed = mixed.strikes[mixed.strikes.variant == 1].reset_index(drop=True).drop(columns="variant")
    np.testing.assert_array_equal(unrehearsed.velocity.to_numpy(), alone.strikes.velocity.to_numpy())
    np.testing.assert_array_equal(mixed.trajectories["tip"][1], alone.trajectories["tip"][0])
    rehearsed_alone = claim_take.hybrid  # and the rehearsed variant too: the batch does not matter
    np.testing.assert_array_equal(mixed.trajectories["tip"][0], rehearsed_alone.trajectories["tip"][0])
    for name in ("tip_rms_error", "tip_max_error", "strike_time_rms"):  # the metrics, as a dataset records them
        assert mixed.metrics[name][0] == rehearsed_alone.metrics[name][0], name
        assert mixed.metrics[name][1] == alone.metrics[name][0], name
    np.testing.assert_array_equal(first.to_numpy(), rehearsed_alone.strikes.velocity_ratio.dropna().to_numpy())


def test_prepared_takes_have_the_real_takes_statistics():
    """A prepared staccato take has DESIGN §5's figures of real strokes: 4-8 strokes per 10 s, 100-200 mm sideways
    per stroke, in the last 12 ms before the lowest point at most 0.7 m/s down and 1.1-1.9 m/s in all, then up at
    2.4-3.8 m/s, the lowest points spread over 2.5-5 cm."""
    take = generate_take(PREPARED_STACCATO, head=HEAD, strokes=8, rate=250.0, seed=PREPARED["prepared-staccato-250"][2],
                         lead_in=1.0)
    clean, n = take.clean, round(0.012 * take.rate)
    low = np.round(take.impact_time * take.rate).astype(int)
    last = (clean[low - n] - clean[low]) * take.rate / n  # mean velocity over the last 12 ms, reversed
    rebound = np.array([np.gradient(clean[k : k + 15, 2]).max() * take.rate for k in low])
    assert 4.0 <= 10.0 * (low.size - 1) / np.ptp(take.impact_time) <= 8.0
    assert np.all((np.abs(np.diff(clean[low, 1])) >= 0.1) & (np.abs(np.diff(clean[low, 1])) <= 0.2))
    assert last[:, 2].max() <= 0.7 and np.linalg.norm(last, axis=1).min() >= 1.1
    assert np.linalg.norm(last, axis=1).max() <= 1.9
    assert rebound.min() >= 2.4 and rebound.max() <= 3.8
    assert 0.025 <= np.ptp(clean[low, 2]) <= 0.05


def test_a_bouncing_take_comes_back_toward_the_head_below_other_strokes_level():
    """The bouncing prepared take (seed 7): after each rebound the mallet comes back down to 10-20 mm above its own
    stroke's lowest point, 150-250 ms after its apex, without touching (the importer finds the 8 strokes and no
    more), and some of those returns lie below the median lowest point, the level the simulated head is set at."""
    take = generate_take(PREPARED_BOUNCING, head=HEAD, strokes=8, rate=250.0,
                         seed=PREPARED["prepared-bouncing-250"][2], lead_in=1.0)
    t, z = take.time, take.clean[:, 2]
    returns = np.array([z[(t > a + 0.03) & (t < b - 0.3)].min() - p[2]
                        for a, b, p in zip(take.impact_time, np.append(take.impact_time[1:], t[-1]), take.impact_point)])
    assert returns.min() >= 0.01 - 1e-9 and returns.max() <= 0.02 + 1e-9
    assert np.any(returns + take.impact_point[:, 2] < np.median(take.impact_point[:, 2]))
    found = find_strikes(filled(take), take.rate)
    assert found.times.size == 8 and np.abs(found.times - take.impact_time).max() <= IMPACT_TIME_TOLERANCE


@pytest.fixture(scope="module", params=list(PREPARED))
def prepared_take(request, tmp_path_factory) -> Played:
    """Each prepared take, imported with the shoulder guessed 10 cm off and played once."""
    return play_take(tmp_path_factory.mktemp(request.param), *PREPARED[request.param], SHOULDER_GUESS)


def test_prepared_takes_strike_each_stroke_once(prepared_take):
    """At the real takes' pace, each stroke prepared from rest and swept in sideways, imported as they were (the
    shoulder guessed, the scale estimated from it: about 1.09): hybrid mode strikes every captured stroke once
    within 20 ms with no strike the capture lacks, its tip within 10 mm RMS of the reference, and the rehearsals
    leave the worst speed error below the unrehearsed play's. (Before the rehearsal kept its speed steps to
    strikes begun on the line, the staccato take lost 2 of 8 strokes, touched 23 and 28 ms early, the worst error
    growing 0.80 -> 1.79 over the rehearsals. Before the reference kept clear of the head between strikes, the
    bouncing take's returns toward the head were struck twice, in both modes: two strikes the capture lacks.
    Every strike begins within 8 ms of its captured impact: before the approach speed was fitted over the last
    12 ms, the marker noise slowed the staccato take's first line by 12 % and the tip touched 16 ms early.)"""
    run = prepared_take
    assert run.reference.strikes.count == run.take.impact_time.size
    assert struck_in_time(run.hybrid).size == run.take.impact_time.size
    assert extra_strikes(run.hybrid) == 0
    assert run.hybrid.metrics["tip_rms_error"][0] <= 0.010
    assert run.hybrid.strikes.time_error.abs().max() < 0.008
    errors = run.hybrid.summary()["info"]["rehearsal"]["worst_speed_error"][0]
    assert errors[-1] < errors[0]
