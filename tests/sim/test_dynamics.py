"""Rigid-body dynamics against Pinocchio and MuJoCo on the exported MJCF, and energy conservation."""

import numpy as np
import pytest

import warp_percussion as wpc
from warp_percussion.bodies.character import ADULT_DEFAULTS
from warp_percussion.gestures.stroke import smooth_stroke
from warp_percussion.outputs.mjcf import character_to_mjcf
from warp_percussion.pipeline.run import simulate
from warp_percussion.sim.simulator import SimOptions

ABA_TOL = 1e-4  # relative error of q̈ against Pinocchio
MUJOCO_TOL = 1e-3  # [rad] joint angles after 1 s of joint-mode tracking
ENERGY_TOL = 1e-3  # relative energy drift over 2 s

ANTHROPOMETRIES = [
    {},
    {"stature": 1.52, "body_mass": 50.0},
    {"stature": 1.95, "body_mass": 100.0, "grip": "french", "forearm_scale": 1.1},
    {"name": "adult_two_hands", "stature": 1.62, "body_mass": 58.0, "grip": "american"},  # two chains, 16 DOF
]


def _write_mjcf(character, tmp_path, dt=1e-3):
    path = tmp_path / "model.xml"
    path.write_text(character_to_mjcf(character, timestep=dt))
    return str(path)


@pytest.mark.parametrize("params", ANTHROPOMETRIES)
def test_forward_dynamics_matches_pinocchio_aba(device, params, tmp_path):
    """q̈ from the kernels equals Pinocchio's ABA on the exported MJCF, for random states and several
    bodies (the two-handed tree included: Pinocchio must see both arms)."""
    pin = pytest.importorskip("pinocchio")
    c = wpc.load_character(**params)
    model = pin.buildModelFromMJCF(_write_mjcf(c, tmp_path))
    data = model.createData()
    assert model.nq == c.dof_count and np.allclose(model.armature, c.joint_values("armature"))
    rng = np.random.default_rng(2)
    q = c.q_rest + rng.uniform(-0.6, 0.6, size=(64, c.dof_count))
    qd = rng.normal(0.0, 2.0, size=q.shape)
    tau = rng.normal(0.0, 5.0, size=q.shape)
    ours = wpc.forward_dynamics(c, q, qd, tau, device=device)
    ref = np.stack([pin.aba(model, data, *x) for x in zip(q, qd, tau)])
    rel = np.linalg.norm(ours - ref, axis=1) / np.linalg.norm(ref, axis=1)
    assert rel.max() < ABA_TOL


def test_joint_mode_matches_mujoco_position_actuators(tmp_path):
    """A joint-mode run and MuJoCo driven by the same q_ref through its position actuators agree over 1 s."""
    mujoco = pytest.importorskip("mujoco")
    dt, duration = 2e-4, 1.0
    c = wpc.load_character()
    ref = smooth_stroke(c, duration=duration, period=0.5)
    out = simulate([c], [ref], np.zeros(1, np.int32), SimOptions(mode="joint", dt=dt, duration=duration,
                                                                    record_rate=250.0))
    m = mujoco.MjModel.from_xml_path(_write_mjcf(c, tmp_path, dt))
    d = mujoco.MjData(m)
    d.qpos[:] = ref.q[0]
    steps = int(round(duration / dt))
    every = int(round(1.0 / (250.0 * dt)))
    qs = [d.qpos.copy()]
    for step in range(steps):
        d.ctrl[:] = ref.q_at(step * dt)[c.actuated]
        mujoco.mj_step(m, d)
        if (step + 1) % every == 0:
            qs.append(d.qpos.copy())
    ours = out.recording["q"][0]
    assert np.abs(ours - np.array(qs)).max() < MUJOCO_TOL
    assert np.ptp(ours[:, 3]) > 0.3  # the elbow really moved


def _energy(c, q, qd):
    """Kinetic + potential energy [J] from the public FK/FD API (M from q̈ responses to unit torques)."""
    n = c.dof_count
    zero = np.zeros((1, n))
    base = wpc.forward_dynamics(c, q[None], zero, zero)
    minv = np.stack([wpc.forward_dynamics(c, q[None], zero, e[None])[0] - base[0] for e in np.eye(n)], 1)
    kinetic = 0.5 * qd @ np.linalg.solve(minv, qd)
    fk = wpc.forward_kinematics(c, q)
    com = fk.body_pos + np.einsum("bij,bj->bi", fk.body_rot, c.joint_values("com").reshape(n, 3))
    return kinetic + 9.81 * np.sum(c.joint_values("mass") * com[:, 2])


def test_passive_arm_conserves_energy():
    """With no gains, damping or limits, a swinging arm keeps its energy within 1e-3 over 2 s.

    The drift is measured relative to the largest kinetic energy of the swing (the energy that
    is exchanged; the potential's datum is arbitrary). Semi-implicit Euler drifts as O(h) on this
    configuration-dependent inertia (measured 7e-3 at h = 1e-4, 7e-4 at 1e-5), hence h = 5e-6.
    """
    c = wpc.load_character(ks=0.0, kd=0.0, damping=0.0, fulcrum_stiffness=0.0, fulcrum_damping=0.0,
                           limit_stiffness=0.0)
    ref = smooth_stroke(c, duration=2.0, amplitude=np.zeros(c.dof_count))
    q0 = c.q_rest + np.array([0.6, 0.3, 0.2, -0.4, 0.3, 0.2, 0.1, 0.2])
    ref = ref.with_(q=np.tile(q0, (ref.frame_count, 1)))
    out = simulate([c], [ref], np.zeros(1, np.int32), SimOptions(mode="joint", dt=5e-6, duration=2.0,
                                                                    record_rate=50.0))
    rec = out.recording
    energies = np.array([_energy(c, q, qd) for q, qd in zip(rec["q"][0], rec["qd"][0])])
    potential = np.array([_energy(c, q, np.zeros_like(q)) for q in rec["q"][0]])
    kinetic_max = np.max(energies - potential)
    assert kinetic_max > 1.0  # the arm really swung
    assert np.ptp(energies) / kinetic_max < ENERGY_TOL


STIFF_SCALE = 300.0
"""Gains of the stiff arm: ks × 300 and kd × √300 (the adult preset's damping ratios)."""
IMPLICIT_TOL = 5.0e-3
"""Largest joint-angle difference [rad] of the 1 ms run from the 10 µs run (1 % of the 0.5 rad wrist stroke)."""


def test_stiff_gains_at_1ms_stay_stable_and_match_a_small_step_run_where_explicit_euler_diverges(tmp_path):
    """Springs 300 × stiffer (h·ω_max = 3.3 at h = 1 ms from Pinocchio's M, past explicit Euler's
    bound of 2): the semi-implicit step tracks a stroke at dt = 1 ms within 5 mrad of the same
    run at dt = 10 µs, while the explicit update (Pinocchio's ABA, same springs) blows up."""
    pin = pytest.importorskip("pinocchio")
    ks = np.array(ADULT_DEFAULTS["ks"]) * STIFF_SCALE
    kd = np.array(ADULT_DEFAULTS["kd"]) * np.sqrt(STIFF_SCALE)
    c = wpc.load_character(ks=tuple(ks), kd=tuple(kd), limit_stiffness=0.0)
    model = pin.buildModelFromMJCF(_write_mjcf(c, tmp_path))
    data = model.createData()
    zero = np.zeros(model.nv)
    minv = np.stack([pin.aba(model, data, c.q_rest, zero, e) - pin.aba(model, data, c.q_rest, zero, zero)
                     for e in np.eye(model.nv)], axis=1)
    omega = np.sqrt(np.max(np.linalg.eigvals(minv @ np.diag(c.joint_values("ks"))).real))
    assert 1.0e-3 * omega > 3.0
    ref = smooth_stroke(c, duration=0.5, period=0.5)
    runs = {dt: simulate([c], [ref], np.zeros(1, np.int32), SimOptions(mode="joint", dt=dt, duration=0.5,
                                                                       record_rate=250.0))
            for dt in (1.0e-3, 1.0e-5)}
    assert not any(out.diverged[0] for out in runs.values())
    coarse, fine = (runs[dt].recording["q"][0] for dt in (1.0e-3, 1.0e-5))
    assert np.ptp(fine[:, 5]) > 0.45  # the wrist really stroked
    assert np.abs(coarse - fine).max() < IMPLICIT_TOL
    h, q, qd = 1.0e-3, ref.q[0].copy(), np.zeros(model.nv)
    damping = c.joint_values("kd") + c.joint_values("damping")
    for step in range(50):
        target = np.where(c.actuated, ref.q_at(step * h), c.q_rest)
        qd = qd + h * pin.aba(model, data, q, qd, c.joint_values("ks") * (target - q) - damping * qd)
        q = q + h * qd
    assert not np.all(np.abs(q) < 10.0)  # explicit Euler: past 10 rad (or non-finite) within 50 ms
