"""The paper's claim, pinned: `report french-legato` in both modes, as given and with the simulated
character 0.85x and 1.15x the performer, every run starting out of contact from one posture.

PINNED holds the measured figures of every row of the comparison table. They are measured
baselines (the springs' lag and the IK's residual are not derived here): re-measure them with
``python -m warp_percussion.cli report french-legato`` after a change of the numerics, and say
why they moved. The tolerances are what a real regression breaks: a strike-time shift of 1 ms, a
lost or extra strike, a tip path 2 % worse.
"""

import numpy as np
import pytest

from warp_percussion.cli import main
from warp_percussion.outputs.report import SIZE_FACTORS, compare_modes, format_table, write_report
from warp_percussion.pipeline.build import scenario_character, scenario_drum, scenario_reference
from warp_percussion.pipeline.run import run_scenario
from warp_percussion.pipeline.scenario import bundled_scenarios, load_scenario
from warp_percussion.sim.kinematics import forward_kinematics

# case, mode: tip RMS [mm], strike timing RMS [ms], strike position RMS [mm], matched, intended, missed,
# extra, diverged. Measured with package 0.4.0 (dynamics about the root joint, the CPU step's
# fast-math algebra: the figures did not move at this precision), dt 1 ms, 10 contact sub-steps,
# CPU: `warp-percussion report french-legato`.
PINNED = {
    ("as given", "joint"): (18.55, 10.06, 3.64, 32, 32, 0, 0, 0),
    ("as given", "hybrid"): (8.58, 2.60, 3.04, 32, 32, 0, 0, 0),
    ("character 0.85 x performer", "joint"): (149.07, np.nan, np.nan, 0, 8, 8, 1, 0),
    ("character 1.15 x performer", "joint"): (172.49, np.nan, np.nan, 0, 8, 8, 0, 0),
    ("character 0.85 x performer", "hybrid"): (8.90, 2.60, 1.13, 8, 8, 0, 0, 0),
    ("character 1.15 x performer", "hybrid"): (18.91, 2.65, 5.13, 8, 8, 0, 0, 0),
}
TIP_RTOL = 0.02
"""Relative tolerance of the tip RMS errors."""
TIME_ATOL_MS = 0.3
"""Absolute tolerance [ms] of the strike timing RMS (onsets fall on the 0.1 ms contact sub-steps)."""
POSITION_ATOL_MM = 0.5
"""Absolute tolerance [mm] of the strike position RMS."""
STRIKE_TIME_TOLERANCE = 0.020
"""Largest |onset − intended time| [s] of any matched strike (the issue's 20 ms)."""
COLUMNS = ("tip_rms_mm", "strike_time_rms_ms", "strike_position_rms_mm", "strikes_matched", "strikes_intended",
           "strikes_missed", "strikes_extra", "diverged")


@pytest.fixture(scope="module")
def comparison():
    """french-legato in both modes, as given and in both size cases (0.85x, 1.15x)."""
    return compare_modes(load_scenario("french-legato"), size_factors=SIZE_FACTORS)


def test_the_comparison_table_equals_the_pinned_figures(comparison):
    """Every row of the report (both modes, as given and both sizes) matches PINNED: tip RMS within
    2 %, timing RMS within 0.3 ms, position RMS within 0.5 mm, strike counts and divergences exactly."""
    table = comparison.table.set_index(["case", "mode"])
    assert sorted(table.index) == sorted(PINNED)
    for key, pinned in PINNED.items():
        row = dict(zip(COLUMNS, pinned))
        got = table.loc[key]
        assert got["tip_rms_mm"] == pytest.approx(row["tip_rms_mm"], rel=TIP_RTOL), key
        for column, tol in (("strike_time_rms_ms", TIME_ATOL_MS), ("strike_position_rms_mm", POSITION_ATOL_MM)):
            if np.isnan(row[column]):
                assert np.isnan(got[column]), (key, column)
            else:
                assert got[column] == pytest.approx(row[column], abs=tol), (key, column)
        for column in COLUMNS[3:]:
            assert got[column] == row[column], (key, column, got[column])


def test_hybrid_tracks_the_tip_better_than_joint_with_the_same_springs(comparison, tmp_path):
    """The paper's claim: with the same ks, kd the hybrid tip RMS error and strike position error are
    lower; the table shows matched, missed, extra and diverged; the figures are written."""
    given = comparison.table[comparison.table["case"] == "as given"].set_index("mode")
    assert given.loc["hybrid", "tip_rms_mm"] < given.loc["joint", "tip_rms_mm"]
    assert given.loc["hybrid", "strike_position_rms_mm"] < given.loc["joint", "strike_position_rms_mm"]
    runs = comparison.runs
    for name in ("ks", "kd"):
        np.testing.assert_array_equal(runs["joint"].characters[0].joint_values(name),
                                      runs["hybrid"].characters[0].joint_values(name))
    header = format_table(comparison.table).splitlines()[0].split()
    assert header[-4:] == ["matched", "missed", "extra", "diverged"]
    paths = write_report(comparison, tmp_path)
    names = {p.name for p in paths}
    assert {"fig2_elbow_flexion.png", "fig3_tip_trajectories.png", "comparison.csv",
            "size_0.85_tip_trajectories.png", "size_1.15_tip_trajectories.png"} <= names
    assert all(p.stat().st_size > 10_000 for p in paths if p.suffix == ".png")


def test_no_run_starts_in_contact_and_both_modes_start_alike(comparison):
    """At t = 0 every stick of every run is clear of the drum and feels no force, and the joint and
    hybrid runs of each case start from the same joint angles; the 0.85x character, whose
    performer angles put the stick 20 mm into the head, starts from its own solved posture."""
    cases = [comparison.runs, comparison.sized]
    for runs in cases:
        joint, hybrid = runs["joint"], runs["hybrid"]
        np.testing.assert_array_equal(joint.trajectories["q"][:, 0], hybrid.trajectories["q"][:, 0])
        for result in (joint, hybrid):
            assert np.all(result.trajectories["contact_force"][:, 0] == 0.0)
            assert (result.strikes["time"] > 0.0).all()
            for v, (character, drum) in enumerate(zip(result.characters, result.drums)):
                gap, _ = drum.gap(result.trajectories["tip"][v, 0], [s.tip_radius for s in character.sticks])
                assert gap.min() > 0.0, (v, gap)
    small = comparison.sized["hybrid"]
    performer_angles = small.references[small.reference_index[0]].q[0]
    tip = forward_kinematics(small.characters[0], performer_angles).tip
    gap, _ = small.drums[0].gap(tip, small.characters[0].sticks[0].tip_radius)
    assert gap[0] == pytest.approx(-0.020, abs=1e-3)
    np.testing.assert_allclose(small.trajectories["tip"][0, 0], small.trajectories["tip_ref"][0, 0], atol=1e-3)


def test_a_start_inside_the_drum_that_no_posture_clears_is_refused(tmp_path, capsys):
    """A drum raised over the stick's first position (the reference's own tip inside the head): exit
    2 and one line naming the variant, the stick and the depth."""
    scenario = load_scenario("basic-stroke")
    reference = scenario_reference(scenario, character := scenario_character(scenario), scenario_drum(scenario))
    tip = forward_kinematics(character, reference.q[0]).tip[0]
    center = (tip + [0.0, 0.0, 0.010]).round(6).tolist()  # head 10 mm over the tip centre: 16 mm deep
    assert main(["--quiet", "run", "basic-stroke", "-o", f"drum.center={center}", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "variant 0: stick 0 starts 16.0 mm inside the drum's head" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "summary.json").exists()


def assert_each_intended_strike_struck_once(result):
    for v in range(result.variant_count):
        intended = result.references[result.reference_index[v]].strikes
        rows = result.strikes[result.strikes["variant"] == v]
        assert len(rows) == intended.count, f"variant {v}: {len(rows)} events for {intended.count} intended strikes"
        assert sorted(rows["intended"]) == list(range(intended.count)), f"variant {v}: missed or doubled strikes"
        assert np.abs(rows["time_error"]).max() <= STRIKE_TIME_TOLERANCE
        assert (rows["hand"].to_numpy() == intended.hand[rows["intended"].to_numpy()]).all()


def test_every_intended_strike_of_the_bundled_scenarios_is_struck_once(comparison):
    """No missed and no doubled strikes (chatter), each within 20 ms of its intended time, by the
    intended hand, in both modes; bundled scenarios without intended strikes strike nothing."""
    for mode in ("joint", "hybrid"):
        assert_each_intended_strike_struck_once(comparison.runs[mode])
    assert_each_intended_strike_struck_once(comparison.sized["hybrid"])
    for name in sorted(bundled_scenarios()):
        if name == "french-legato":
            continue
        result = run_scenario(name, overrides={"variants": 1})
        if any(r.strikes.count for r in result.references):
            assert_each_intended_strike_struck_once(result)
        else:
            assert len(result.strikes) == 0, f"{name}: strikes without an intended one"
