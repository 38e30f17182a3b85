"""A rehearsal learns the approach, not the rebound: a contact shorter than a recorded frame (the strikes
sweep's 8.2 m/s strokes touch the head 3.4 ms, frames are 4 ms apart) still counts as contact, so the
error read ``PHASE_LEAD`` ahead of the impact is not the rebound's (docs/physics.md §4, Rehearsal)."""

import numpy as np

from warp_percussion.bodies.reference import save_reference
from warp_percussion.pipeline.build import scenario_character, scenario_reference
from warp_percussion.pipeline.rehearsal import MATCH_TIME
from warp_percussion.pipeline.run import run_scenarios
from warp_percussion.pipeline.sweep import load_sweep


def test_a_saved_performer_reference_rehearsed_strikes_as_the_one_in_memory(tmp_path):
    """The strikes sweep's first variant (ff, three strokes at 8.2 m/s), rehearsed once, in memory and
    saved and played from a file: the same strikes and tips bit for bit, and each intended stroke struck
    within MATCH_TIME. (Before, the rebound's 6 cm error, read 8 ms ahead, lifted the command 3 cm at
    each impact and neither struck at all; unrehearsed, both strike all three 2.7 ms late.)"""
    scenario = load_sweep("strikes").scenarios(0, 1)[0]
    reference = scenario_reference(scenario, scenario_character(scenario))
    save_reference(reference, tmp_path / "take.npz")
    in_memory = scenario.with_overrides({"control.rehearsals": 1})
    from_file = in_memory.with_overrides({"reference.kind": "file", "reference.file": str(tmp_path / "take.npz")})
    memory, file = (run_scenarios([s], strict_reach=False) for s in (in_memory, from_file))
    assert memory.info["rehearsal"]["rehearsals"] == file.info["rehearsal"]["rehearsals"] == [1]
    assert file.strikes.equals(memory.strikes)
    np.testing.assert_array_equal(file.trajectories["tip"], memory.trajectories["tip"])
    struck = file.strikes
    assert struck.intended.tolist() == list(range(reference.strikes.count))
    assert (struck.time_error.abs() < MATCH_TIME).all() and (struck.velocity > 0.0).all()
