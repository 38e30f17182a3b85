"""Simulator.advance (the open-ended stepping of a live session): chunks of steps carry the state
over exactly, and a reset's new buffers are the ones a later advance steps."""

import numpy as np

import warp_percussion as wpc
from warp_percussion.bodies.drum import load_drum
from warp_percussion.gestures.performer import perform
from warp_percussion.sim.io import build_model, build_reference_bank
from warp_percussion.sim.simulator import SimOptions, Simulator

STEPS = 200


def _simulator() -> tuple[Simulator, np.ndarray]:
    c = wpc.load_character()
    drum = load_drum()
    ref = perform(c, drum)
    options = SimOptions(mode="hybrid", dt=1e-3, duration=STEPS * 1e-3, record_rate=1000.0)
    model = build_model([c], [drum])
    q0 = ref.q[:1].astype(np.float32)
    return Simulator(model, build_reference_bank([ref], np.zeros(1, np.int32)), options, q0), q0


def test_advance_in_chunks_matches_one_call_and_steps_the_buffers_of_a_reset():
    """Four advances of 50 steps end on the same joint angles and velocities, bit for bit, as one of
    200 (the state carries over, the clock is the steps' own); after reset(q0) the same advance moves
    the new state (not the one the first launch was recorded with) to the same numbers again."""
    sim, q0 = _simulator()
    sim.advance(0, STEPS)
    whole = (sim.state.q.numpy().copy(), sim.state.qd.numpy().copy())
    assert np.abs(whole[0] - q0).max() > 1e-3  # it moved

    sim.reset(q0)
    for begin in range(0, STEPS, 50):
        sim.advance(begin, begin + 50)
    np.testing.assert_array_equal(sim.state.q.numpy(), whole[0])
    np.testing.assert_array_equal(sim.state.qd.numpy(), whole[1])
