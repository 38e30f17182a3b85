"""Small real runs recorded at every step, shared by the strike-table and timing tests (each made
once per test process): the two-handed ``french-legato`` (hybrid mode, a snare, RL sticking, two
variants of their own jitter), 1.4 s, four strokes."""

import functools

from warp_percussion.pipeline.run import RunResult, run_scenario

TWO_HANDS = {"variants": 2, "sim.duration": 1.4, "performer.strokes": 4, "character.preset": "adult_two_hands",
             "performer.pattern": "RL", "sim.record_rate": 1000.0}
"""Overrides of ``french-legato``: both hands, every 1 ms step recorded (dt = 1 ms)."""


@functools.cache
def two_hands_run(contact_substeps: int) -> RunResult:
    """The run with ``contact_substeps`` sub-steps in contact (1: every step the kernel takes is a
    recorded frame, so frame k is the state at k·dt and the contact force applied over step k)."""
    return run_scenario("french-legato", overrides={**TWO_HANDS, "sim.contact_substeps": contact_substeps},
                        device="cpu")
