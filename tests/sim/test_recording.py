"""SimOptions.recorded: a run that keeps only some recording fields gets those fields bit for bit as a
run that keeps all, holds frames only for them, and the kernel's writes of the others stay in their
one frame per variant."""

import numpy as np
import pytest

import warp_percussion as wpc
from warp_percussion.bodies.drum import load_drum
from warp_percussion.core.errors import UserError
from warp_percussion.gestures.performer import perform
from warp_percussion.sim.io import build_model, build_reference_bank
from warp_percussion.sim.simulator import SimOptions, Simulator
from warp_percussion.sim.types import Recording

VARIANTS, STEPS = 3, 500
KEPT = ("q", "tip", "contact_force")


def _run(recorded):
    c = wpc.load_character()
    drum = load_drum()
    ref = perform(c, drum)  # the first strike at 0.4 s: contact forces are recorded
    options = SimOptions(mode="hybrid", dt=1e-3, duration=STEPS * 1e-3, record_rate=250.0, recorded=recorded)
    q0 = np.tile(ref.q[0], (VARIANTS, 1)).astype(np.float32)
    sim = Simulator(build_model([c] * VARIANTS, [drum] * VARIANTS),
                    build_reference_bank([ref], np.zeros(VARIANTS, np.int32)), options, q0)
    return sim, sim.run()


def test_kept_fields_match_a_full_recording_and_the_others_hold_one_frame():
    """Three variants striking a drum for 0.5 s, keeping q, tip and contact_force: those come back
    bit for bit as in the run that keeps all, they alone, with every frame's memory; each other
    field holds one frame a variant, and that frame is the full recording's last."""
    full_sim, full = _run(None)
    kept_sim, kept = _run(KEPT)
    assert set(full.recording) == set(Recording.__dataclass_fields__)
    assert set(kept.recording) == set(KEPT)
    assert np.abs(full.recording["contact_force"]).max() > 1.0  # the run struck the drum
    for name in KEPT:
        np.testing.assert_array_equal(kept.recording[name], full.recording[name])
    frames = full.recording["q"].shape[1]
    assert frames == 126
    for name in Recording.__dataclass_fields__:
        whole, held = getattr(full_sim.recording, name), getattr(kept_sim.recording, name)
        assert held.capacity == (whole.capacity if name in KEPT else whole.capacity // frames)
    # every frame of a dropped field lands in its one frame: it ends holding the last one
    held_frame = kept_sim.recording.body_pos._ref.numpy()  # the buffer behind the zero-stride view
    assert held_frame.shape == (VARIANTS, 1, 8, 3)
    np.testing.assert_array_equal(held_frame[:, 0], full.recording["body_pos"][:, -1])


def test_an_unknown_field_is_refused():
    """A field the recording does not have is named in a UserError."""
    with pytest.raises(UserError, match=r"recorded: no recording fields \['body_velocity'\]"):
        SimOptions(recorded=("q", "body_velocity"))
