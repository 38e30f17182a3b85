"""The drum and the gestures, simulated: dynamics, impact locations and Cartesian edits (the paper's
comparison of joint and hybrid tracking is pinned in tests/outputs/test_claim.py).

Every run here plays the synthetic performer's gesture physically; the assertions are on the strike
events the step kernel detected, matched to the reference's intended strikes.
"""

import numpy as np
import pytest

from warp_percussion.pipeline.run import run_scenario, run_scenarios
from warp_percussion.pipeline.scenario import load_scenario

STRIKE_TIME_TOLERANCE = 0.020
"""Largest |onset − intended time| [s] of a strike (the issue's 20 ms)."""
EDIT_POSITION_TOLERANCE = 0.005
"""Largest distance [m] between a strike and an edited impact point (hybrid mode)."""
DYNAMICS = ("pp", "p", "mp", "mf", "f", "ff")
LOCATIONS = ("center", "normal", "rim")
IMPACT = (0.05, -0.04)
TEMPO_SCALE = 1.25


@pytest.fixture(scope="module")
def gestures():
    """One hybrid batch of french-legato variants: the six dynamics, three impact locations, a
    moved impact point and a faster tempo (no timing jitter, so strike times are the tempo's)."""
    base = {"variants": 1, "performer.jitter": 0.0}
    cases = [{"performer.dynamics": d} for d in DYNAMICS]
    cases += [{"performer.location": loc} for loc in LOCATIONS]
    cases += [{"edit.impact_x": IMPACT[0], "edit.impact_y": IMPACT[1]}, {"edit.tempo_scale": TEMPO_SCALE}]
    result = run_scenarios([load_scenario("french-legato", overrides={**base, **c}) for c in cases])
    return result, cases


def _variant(result, cases, **case):
    v = cases.index(case)
    return v, result.strikes[result.strikes["variant"] == v]


def test_dynamics_set_the_striking_speed_and_the_stick_leaves_the_head(gestures):
    """pp … ff: the simulated striking speed grows from about 1–2 m/s to 7–10 m/s; a snare at mf is
    touched for 3–8 ms, resolved by ≥ 10 force samples; after every strike the stick leaves the head."""
    result, cases = gestures
    speeds = []
    force_rate = result.info["force_rate"]
    for d in DYNAMICS:
        v, rows = _variant(result, cases, **{"performer.dynamics": d})
        assert len(rows) == result.references[result.reference_index[v]].strikes.count
        speeds.append(rows["velocity"].mean())
        # the stick leaves the head: no contact force halfway between consecutive onsets
        onsets = rows["time"].to_numpy()
        time = result.trajectories["time"]
        force = np.linalg.norm(result.trajectories["contact_force"][v, :, 0], axis=-1)
        for a, b in zip(onsets[:-1], onsets[1:]):
            assert force[np.searchsorted(time, 0.5 * (a + b))] == 0.0
        assert (rows["duration"] < np.diff(onsets, append=np.inf)).all()
        if d == "mf":
            assert ((rows["duration"] >= 3e-3) & (rows["duration"] <= 8e-3)).all()
            windows = result.strike_forces[rows.index.to_numpy()]
            assert ((windows > 0).sum(axis=1) >= 10).all()
            assert (rows["duration"] * force_rate >= 10).all()
    assert np.all(np.diff(speeds) > 0), speeds
    assert 0.8 <= speeds[0] <= 2.5, speeds
    assert 6.5 <= speeds[-1] <= 10.5, speeds


def test_centre_normal_and_rim_strikes_are_told_apart(gestures):
    """The three impact locations give three kinds of events: near r = 0, at the normal playing spot
    off centre, and on the rim (surface "rim", beyond the head's radius)."""
    result, cases = gestures
    radius = result.drums[0].radius
    _, centre = _variant(result, cases, **{"performer.location": "center"})
    _, normal = _variant(result, cases, **{"performer.location": "normal"})
    _, rim = _variant(result, cases, **{"performer.location": "rim"})
    assert (centre["surface"] == "head").all() and (centre["r"] < 0.01).all()
    assert (normal["surface"] == "head").all() and (normal["r"] > 0.03).all() and (normal["r"] < 0.8 * radius).all()
    assert (rim["surface"] == "rim").all() and (rim["r"] > radius).all()
    for rows in (centre, normal, rim):
        assert (rows["position_error"] < 0.01).all()


def test_moving_the_impact_point_moves_the_strikes_there(gestures):
    """A Cartesian edit to (0.05, −0.04) m on the head, performed in hybrid mode, strikes every time
    within 5 mm of the new point."""
    result, cases = gestures
    _, rows = _variant(result, cases, **{"edit.impact_x": IMPACT[0], "edit.impact_y": IMPACT[1]})
    assert len(rows) == 8
    distance = np.hypot(rows["x"] - IMPACT[0], rows["y"] - IMPACT[1])
    assert distance.max() < EDIT_POSITION_TOLERANCE


def test_a_tempo_edit_keeps_the_strikes_and_moves_them_to_the_new_times(gestures):
    """Tempo × 1.25: as many strikes as the original gesture, each at its original time / 1.25."""
    result, cases = gestures
    v0, original = _variant(result, cases, **{"performer.dynamics": "mf"})
    v, faster = _variant(result, cases, **{"edit.tempo_scale": TEMPO_SCALE})
    intended = result.references[result.reference_index[v]].strikes.time
    original_intended = result.references[result.reference_index[v0]].strikes.time
    np.testing.assert_allclose(intended, original_intended / TEMPO_SCALE, atol=2.1e-3)  # on the 250 Hz grid
    assert len(faster) == len(original)
    assert np.abs(faster["time"].to_numpy() - intended[faster["intended"].to_numpy()]).max() <= STRIKE_TIME_TOLERANCE


def test_strikes_do_not_depend_on_how_the_batch_is_split():
    """Same scenario and seed, same strikes and forces bit for bit: one thread or two, one launch or
    eight chunks (the detector's state carries over), all variants in one batch or in two."""
    from warp_percussion.pipeline.run import variant_scenarios

    whole = run_scenario("french-legato", overrides={"sim.threads": 1})
    chunked = run_scenario("french-legato", overrides={"sim.threads": 2}, progress=lambda steps: None)
    copies = variant_scenarios(load_scenario("french-legato"))
    halves = [run_scenarios(copies[:1]), run_scenarios(copies[1:])]
    assert whole.strikes.equals(chunked.strikes)
    np.testing.assert_array_equal(whole.strike_forces, chunked.strike_forces)
    np.testing.assert_array_equal(whole.trajectories["contact_force"], chunked.trajectories["contact_force"])
    split = [h.strikes.drop(columns="variant") for h in halves]
    joined = whole.strikes.drop(columns="variant")
    assert joined.iloc[: len(split[0])].reset_index(drop=True).equals(split[0])
    assert joined.iloc[len(split[0]):].reset_index(drop=True).equals(split[1])
    np.testing.assert_array_equal(whole.trajectories["q"][1:], halves[1].trajectories["q"])
