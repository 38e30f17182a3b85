"""The simulator: hybrid tracking of static targets, bitwise determinism, divergence handling."""

import numpy as np
import pytest

import warp_percussion as wpc
from warp_percussion.bodies.character import player_arm
from warp_percussion.bodies.drum import load_drum
from warp_percussion.bodies.membrane import drum_membrane, membrane_model
from warp_percussion.bodies.reference import Reference
from warp_percussion.gestures.performer import perform
from warp_percussion.outputs.mjcf import character_to_mjcf
from warp_percussion.pipeline.run import simulate
from warp_percussion.sim.io import build_model, build_reference_bank
from warp_percussion.sim.simulator import SimOptions, Simulator

REACH_TOL = 1e-3  # [m] hybrid mode's final tip error on static targets


def _static_reference(c, q_start, targets, duration):
    """A reference that holds q_start (joint angles) and asks for fixed tip targets."""
    frames = int(duration * 250) + 1
    return [
        Reference(rate=250.0, q=np.tile(q_start, (frames, 1)), tip=np.tile(t, (frames, 1, 1)).reshape(frames, 1, 3))
        for t in targets
    ]


def test_hybrid_reaches_static_tip_targets_across_workspace():
    """Hybrid mode (with gravity feed-forward, so springs need not sag) brings the tip within 1 mm of
    targets spread over the playing workspace and keeps it there for the last half second."""
    c = wpc.load_character()
    home = wpc.forward_kinematics(c, c.q_rest).tip[0]
    rng = np.random.default_rng(3)
    targets = home + rng.uniform([-0.12, -0.15, -0.2], [0.12, 0.15, 0.1], size=(12, 3))
    refs = _static_reference(c, c.q_rest, targets, 3.0)
    out = simulate([c] * len(refs), refs, np.arange(len(refs), dtype=np.int32),
                   SimOptions(mode="hybrid", dt=1e-3, duration=3.0, record_rate=100.0),
                   control={"gravity_compensation": 1.0, "ik_nullspace_gain": 0.0})
    err = np.linalg.norm(out.recording["tip"][:, :, 0] - targets[:, None], axis=-1)
    assert np.linalg.norm(targets - home, axis=1).max() > 0.1  # targets really spread out
    assert err[:, -50:].max() < REACH_TOL
    assert not out.diverged.any()


NULLSPACE_GAIN = 0.05
POSTURE_TOL = 5.0e-3
"""Largest joint-angle distance [rad] of the settled posture from the constrained optimum."""


def test_the_nullspace_pull_settles_on_the_posture_nearest_rest_that_reaches_the_target(tmp_path):
    """Hybrid mode with a null-space pull toward rest settles, for static tip targets, within 5 mrad of
    argmin |q − q_rest|² subject to tip(q) = target (SLSQP on Pinocchio's kinematics of the exported
    MJCF) with the tip within 1 mm; without the pull the redundant joints stay wherever they drifted."""
    pin = pytest.importorskip("pinocchio")
    from scipy.optimize import minimize

    c = wpc.load_character()
    path = tmp_path / "arm.xml"
    path.write_text(character_to_mjcf(c))
    model = pin.buildModelFromMJCF(str(path))
    tip_frame = model.addFrame(pin.Frame("tip", model.getJointId("fulcrum"), pin.SE3(np.eye(3), c.sticks[0].tip),
                                         pin.FrameType.OP_FRAME))
    data = model.createData()

    def tip_and_jacobian(q):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        return data.oMf[tip_frame].translation.copy(), pin.getFrameJacobian(model, data, tip_frame,
                                                                            pin.LOCAL_WORLD_ALIGNED)[:3]

    home = wpc.forward_kinematics(c, c.q_rest).tip[0]
    targets = home + np.array([[0.08, -0.06, -0.1], [-0.06, 0.08, 0.05], [0.05, 0.1, -0.05]])
    refs = _static_reference(c, c.q_rest, targets, 3.0) * 2
    gains = np.repeat([NULLSPACE_GAIN, 0.0], len(targets))
    out = simulate([c] * len(refs), refs, np.arange(len(refs), dtype=np.int32),
                   SimOptions(mode="hybrid", dt=1e-3, duration=3.0, record_rate=100.0),
                   control={"gravity_compensation": 1.0, "ik_nullspace_gain": gains})
    arm = c.actuated

    def nearest_posture(settled, target):
        """argmin |q − q_rest|² over the arm's joints with the tip on ``target`` (the fulcrum as settled)."""
        def with_arm(x):
            q = settled.copy()
            q[arm] = x
            return q

        best = minimize(lambda x: np.sum((x - c.q_rest[arm]) ** 2), c.q_rest[arm], jac=lambda x: 2 * (x - c.q_rest[arm]),
                        constraints=[{"type": "eq", "fun": lambda x: tip_and_jacobian(with_arm(x))[0] - target,
                                      "jac": lambda x: tip_and_jacobian(with_arm(x))[1][:, arm]}],
                        method="SLSQP", options={"ftol": 1e-14, "maxiter": 500})
        assert best.success
        return best.x

    for v, target in enumerate(np.concatenate([targets, targets])):
        settled = out.recording["q"][v, -1].astype(np.float64)  # recordings are float32
        distance = np.abs(nearest_posture(settled, target) - settled[arm]).max()
        if gains[v] > 0:
            assert np.linalg.norm(out.recording["tip"][v, -1, 0] - target) < 1e-3
            assert distance < POSTURE_TOL, (v, distance)
        else:
            assert distance > 5 * POSTURE_TOL, (v, distance)


def _varied_batch(count=7):
    rng = np.random.default_rng(4)
    chars = [wpc.load_character(stature=float(s), grip=g) for s, g in
             zip(rng.uniform(1.5, 1.9, count), ["german", "french", "american"] * 3)]
    from warp_percussion.gestures.stroke import smooth_stroke

    refs = [smooth_stroke(ch, duration=0.5, period=0.4) for ch in chars]
    return chars, refs


def test_results_are_bitwise_equal_across_thread_splits_and_runs():
    """The same batch gives identical bits with 1, 2 and 3 threads (different shard layouts) and on a rerun."""
    chars, refs = _varied_batch()
    index = np.arange(len(chars), dtype=np.int32)
    layouts = ((1, 1), (2, 3), (3, 2), (2, 3))  # (threads, launches per shard); the last one is a rerun
    runs = [
        simulate(chars, refs, index, SimOptions(mode="hybrid", dt=1e-3, duration=0.5, thread_count=t, chunk_count=k))
        for t, k in layouts
    ]
    for other in runs[1:]:
        for key, value in runs[0].recording.items():
            assert np.array_equal(value, other.recording[key]), key


def test_diverged_variant_is_flagged_frozen_and_others_unchanged():
    """A variant driven unstable is flagged and frozen; the other variants' numbers equal a run without it."""
    chars, refs = _varied_batch(3)
    bad = chars[1].with_joint_values("ks", -1e5)  # negative stiffness: grows exponentially
    index = np.arange(3, dtype=np.int32)
    options = SimOptions(mode="joint", dt=1e-3, duration=0.5)
    mixed = simulate([chars[0], bad, chars[2]], refs, index, options)
    clean = simulate(chars, refs, index, options)
    assert mixed.diverged.tolist() == [False, True, False]
    assert np.all(np.isfinite(mixed.recording["q"]))
    for key in ("q", "qd", "tip"):
        assert np.array_equal(mixed.recording[key][[0, 2]], clean.recording[key][[0, 2]])
    frozen = mixed.recording["q"][1]
    assert np.array_equal(frozen[-1], frozen[-2])


def test_references_at_different_capture_rates_share_a_batch():
    """A 200 Hz and a 250 Hz performer reference run in one batch exactly as each does alone (the
    reference bank keeps one rate per reference)."""
    from warp_percussion.pipeline.run import run_scenarios
    from warp_percussion.pipeline.scenario import load_scenario

    short = {"variants": 1, "sim.duration": 1.0, "performer.strokes": 2}
    scenarios = [load_scenario("french-legato", overrides={**short, "reference.rate": rate}) for rate in (250.0, 200.0)]
    together = run_scenarios(scenarios)
    assert [r.rate for r in together.references] == [250.0, 200.0]
    for v, s in enumerate(scenarios):
        alone = run_scenarios([s])
        np.testing.assert_array_equal(together.trajectories["tip"][v], alone.trajectories["tip"][0])
        assert len(alone.strikes) == 2


def test_batch_groups_split_only_what_cannot_share_a_kernel():
    """Scenarios split by joint tree (a character without the grip fulcrum) and by SHARED_KEYS
    (the control mode), and stay together otherwise, in order."""
    from warp_percussion.pipeline.build import batch_groups
    from warp_percussion.pipeline.scenario import load_scenario

    base = load_scenario("basic-stroke")
    scenarios = [base, base.with_overrides({"character.params": {"fulcrum": False}}),
                 base.with_overrides({"character.stature": 1.6}), base.with_overrides({"control.mode": "joint"})]
    assert batch_groups(scenarios) == [[0, 2], [1], [3]]


@pytest.mark.parametrize("coupled", [False, True], ids=["rigid-head", "membrane-head"])
def test_a_reset_simulator_runs_again_exactly_as_a_fresh_one(coupled):
    """After ``reset(q0)`` a Simulator repeats its run bit for bit: the same recording and the same strike
    events (strike buffers emptied; a membrane head back at rest), where a second run without it would go on
    from the end state."""
    c, drum = player_arm(wpc.load_character(grip="french"), "trained"), load_drum("snare")  # french-legato's arm
    ref = perform(c, drum, tempo=120, strokes=2, dynamics="f")
    options = SimOptions(mode="hybrid", duration=1.0, record_rate=250.0)
    model = build_model([c] * 2, [drum] * 2, ik_gain=4.0)
    head = (membrane_model([drum_membrane(drum.membrane, drum.radius)] * 2, variant_count=2,
                           time_step=(options.dt, options.dt / options.contact_substeps)) if coupled else None)
    sim = Simulator(model, build_reference_bank([ref], np.zeros(2, np.int32)), options, np.tile(ref.q[0], (2, 1)),
                    head=head)
    first = sim.run()
    assert first.event_count.min() == 2
    first_q, first_events = first.recording["q"].copy(), first.events.copy()
    sim.reset(np.tile(ref.q[0], (2, 1)))
    again = sim.run()
    assert np.array_equal(again.recording["q"], first_q)
    assert np.array_equal(again.event_count, first.event_count) and np.array_equal(again.events, first_events)
