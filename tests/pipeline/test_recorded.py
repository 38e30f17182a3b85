"""A run that keeps fewer trajectories (``run_scenarios(recorded=...)``, what a dataset without
trajectories asks for) records only those and what its results read, and its metrics, strikes and
force windows are the same bits as a run that records everything; so are a dataset's tables."""

import dataclasses

import numpy as np
import pytest

from warp_percussion import load_dataset
from warp_percussion.bodies.reference import save_reference
from warp_percussion.cli.bench import resized
from warp_percussion.outputs.dataset import load_variants, run_sweep
from warp_percussion.pipeline.build import scenario_character, scenario_reference
from warp_percussion.pipeline.run import RESULT_KEYS, TRAJECTORY_KEYS, run_scenarios
from warp_percussion.pipeline.sweep import load_sweep

VARIANTS = 3


def _same_results(kept, full) -> None:
    """Metrics, strike table and force windows bit for bit; the kept trajectories as the full run's."""
    assert kept.metrics.equals(full.metrics)
    assert kept.strikes.equals(full.strikes)
    np.testing.assert_array_equal(kept.strike_forces, full.strike_forces)
    for key, values in kept.trajectories.items():
        np.testing.assert_array_equal(values, full.trajectories[key], err_msg=key)


@pytest.fixture(scope="module")
def strikes_scenarios():
    """The first variants of the strikes sweep (each its own performer gesture, hybrid mode)."""
    sweep = load_sweep("strikes")
    return sweep.scenarios(0, VARIANTS)


def test_a_run_keeps_what_it_is_asked_and_what_its_results_read(strikes_scenarios):
    """``recorded=()`` keeps time and RESULT_KEYS only, ``("body_pos",)`` those and the body origins,
    the default every trajectory; metrics, strikes and forces are the same bits in all three."""
    full = run_scenarios(strikes_scenarios, strict_reach=False)
    assert set(full.trajectories) == set(TRAJECTORY_KEYS) and len(full.strikes) >= VARIANTS
    none = run_scenarios(strikes_scenarios, strict_reach=False, recorded=())
    assert set(none.trajectories) == {"time", *RESULT_KEYS}
    _same_results(none, full)
    poses = run_scenarios(strikes_scenarios, strict_reach=False, recorded=("body_pos",))
    assert set(poses.trajectories) == {"time", "body_pos", *RESULT_KEYS}
    _same_results(poses, full)
    assert full.trajectories["q"].shape[:2] == (VARIANTS, full.trajectories["time"].size)


def test_a_rehearsed_batch_also_keeps_the_contact_force_it_learns_from(strikes_scenarios, tmp_path):
    """A reference played from a file (strike speeds known), rehearsed three times: with
    ``recorded=()`` the batch still records ``contact_force`` (each rehearsal reads it), and the final
    play's metrics, strikes and forces are the same bits as with every field recorded, and each variant
    strikes all its intended strokes (tests/pipeline/test_rehearsal_contacts.py)."""
    scenario = strikes_scenarios[0]
    reference = scenario_reference(scenario, scenario_character(scenario))
    assert np.isfinite(reference.strikes.velocity).any()
    save_reference(reference, tmp_path / "take.npz")
    played = scenario.with_overrides({"reference.kind": "file", "reference.file": str(tmp_path / "take.npz"),
                                      "control.rehearsals": 3})
    batch = [played, played.with_overrides({"control.ik_gain": 3.0})]
    full = run_scenarios(batch)
    kept = run_scenarios(batch, recorded=())
    assert full.info["rehearsal"]["rehearsals"] == [3, 3]
    struck = full.strikes[full.strikes.intended >= 0]
    assert struck.groupby("variant").intended.nunique().tolist() == [reference.strikes.count] * 2
    assert set(kept.trajectories) == {"time", "contact_force", *RESULT_KEYS}
    _same_results(kept, full)
    plain = run_scenarios([s.with_overrides({"control.rehearsals": 0}) for s in batch], recorded=())
    assert "contact_force" not in plain.trajectories and len(plain.strikes) > 0
    assert np.all(plain.metrics["tip_rms_error"] != full.metrics["tip_rms_error"])


def test_a_dataset_without_trajectories_writes_the_tables_of_one_with_them(tmp_path):
    """Six strikes-sweep variants written with and without trajectories (the latter recording only
    RESULT_KEYS): the strike and variant tables and the force windows are the same bytes."""
    sweep = resized(load_sweep("strikes"), 6)
    with_trajectories = dataclasses.replace(sweep, base=sweep.base.with_overrides({"outputs.trajectories": True}))
    run_sweep(sweep, tmp_path / "without")
    run_sweep(with_trajectories, tmp_path / "with")
    for kind, suffix in (("strikes", "parquet"), ("variants", "parquet"), ("forces", "npy")):
        name = f"{kind}/part-00000.{suffix}"
        assert (tmp_path / "without" / name).read_bytes() == (tmp_path / "with" / name).read_bytes(), name
    assert not (tmp_path / "without" / "trajectories").exists()
    _, arrays = load_dataset(tmp_path / "with", arrays=True)
    assert arrays["q"].shape[0] == 6 and len(load_variants(tmp_path / "without")) == 6
