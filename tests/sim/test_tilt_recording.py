"""The plates' tilt in the recording (``Recording.tilt``): what the swinging step kernel holds in
``State.tilt``, frame by frame, bit for bit; zero and never written for a model without plates; left
out of a run that does not keep it.

The set-up is tests/kernels/test_plate_swing.py's: a pendulum's stick strikes a vertical 16" crash
0.12 m above its centre, which swings about its u axis.
"""

from dataclasses import replace

import numpy as np

from tests.kernels.test_plate_swing import CHUNK, plate, play
from tests.sim.test_contact import THETA0, pendulum
from warp_percussion.bodies.reference import Reference
from warp_percussion.sim.io import build_model, build_reference_bank
from warp_percussion.sim.simulator import SimOptions, Simulator

SECONDS = 0.3


def _run(drums, *, recorded=None, thread_count=1, variants=1):
    """The pendulum against ``drums`` for :data:`SECONDS`, recorded every :data:`CHUNK` steps, in one run."""
    options = SimOptions(mode="joint", dt=1.0e-3, duration=SECONDS, record_rate=1000.0 / CHUNK, contact_substeps=50,
                         recorded=recorded, thread_count=thread_count)
    frames = int(SECONDS * 250) + 2
    bank = build_reference_bank([Reference(rate=250.0, q=np.full((frames, 1), -THETA0), tip=np.zeros((frames, 1, 3)))],
                                np.zeros(variants, np.int32))
    model = build_model([pendulum()] * variants, [drums] * variants)
    sim = Simulator(model, bank, options, np.full((variants, 1), -THETA0, np.float32))
    return sim, sim.run()


def test_a_struck_crash_records_the_kernels_tilt(device):
    """After the strike the crash swings by ≈ 0.1 rad about u; every recorded frame holds the angles of
    ``State.tilt`` at that step (read after each chunk of an open-ended run of the same steps), and the
    last frame those at the end of the run, bit for bit; the axis the lever does not turn stays 0."""
    sim, out = _run(plate())
    tilt = out.recording["tilt"]
    assert tilt.shape == (1, out.time.shape[0], 1, 2) and tilt.dtype == np.float32
    np.testing.assert_array_equal(tilt[0, -1, 0], sim.state.tilt.numpy()[0, 0, :2])
    _, stepped, _ = play(plate(), SECONDS)
    np.testing.assert_array_equal(tilt[0, :, 0], stepped[:, :2].astype(np.float32))
    assert np.abs(tilt[0, :, 0, 0]).max() > 0.02  # it did swing
    assert np.all(tilt[0, :, 0, 1] == 0.0)


def test_the_recorded_tilt_is_the_same_bits_however_the_batch_is_split(device):
    """Four variants on one thread and on two: the same tilt recording."""
    one = _run(plate(), variants=4, thread_count=1)[1].recording["tilt"]
    two = _run(plate(), variants=4, thread_count=2)[1].recording["tilt"]
    assert one.shape[0] == 4 and np.abs(one[:, :, 0, 0]).max(axis=1).min() > 0.02  # every variant swung
    np.testing.assert_array_equal(one, two)


def test_a_fixed_piece_records_no_tilt_and_a_run_may_leave_it_out(device):
    """The same plate fixed (no mass: the kernel without ``swing``) records zeros; a run that keeps
    only ``q`` holds no ``tilt`` and the same ``q``."""
    _, out = _run(replace(plate(), plate_mass=0.0))
    assert not out.recording["tilt"].any()
    _, full = _run(plate())
    _, lean = _run(plate(), recorded=("q",))
    assert set(lean.recording) == {"q"}
    np.testing.assert_array_equal(lean.recording["q"], full.recording["q"])
