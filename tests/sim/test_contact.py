"""Stick–drum contact and strike events against independent solutions.

A rigid stick swings on a frictionless pivot (one passive DOF) into a vertical drum head. Near the
bottom of the swing the tip moves along the head normal with speed ``v = l ω``; a contact that short
sees the stick as a point mass ``m_eff = I_pivot / l²``, so duration, peak force and rebound speed
must match ``m_eff ẍ = −k x^1.5 (1 + c ẋ)`` solved by scipy to high accuracy, and the strike's
onset and end the pendulum ODE's contact interval.

Through the whole arm (one hand and two), a strike obeys the same law with the tip's effective
mass ``(nᵀ J M⁻¹ Jᵀ n)⁻¹`` computed by Pinocchio; on a tilted head an oblique strike slides or
sticks within the Coulomb bound.
"""

import numpy as np
import pytest
import warp as wp
from scipy.integrate import solve_ivp
from warp_percussion.kernels.contact import drum_gap, drum_out_of_reach

from warp_percussion.bodies.character import GRAVITY, Character, Joint, Stick, load_character
from warp_percussion.bodies.drum import effective_stiffness, load_drum
from warp_percussion.bodies.reference import Reference
from warp_percussion.outputs.mjcf import character_to_mjcf
from warp_percussion.pipeline.run import run_scenario, simulate
from warp_percussion.sim.io import build_model, build_reference_bank
from warp_percussion.sim.kinematics import forward_kinematics
from warp_percussion.sim.simulator import SimOptions, Simulator
from warp_percussion.sim.strikes import strike_table

LENGTH = 0.3  # pivot to tip [m]
MASS = 0.05  # [kg]
COM = 0.15  # pivot to centre of mass [m]
TIP_RADIUS = 0.006
THETA0 = 0.8  # release angle [rad]
PIVOT = np.array([0.0, 0.0, 1.0])
TOLERANCE = 0.01
"""Relative agreement with the 1-D integration (sub-step quantisation and the swing's curvature)."""


def pendulum(tip_stiffness: float = 1.0e9) -> Character:
    inertia_c = np.diag([MASS * 0.3**2 / 12.0, MASS * 0.3**2 / 12.0, 1.0e-6])
    joint = Joint(
        name="pivot", parent=-1, offset=np.zeros(3), frame=np.eye(3), axis=(1, 1), actuated=True, ks=0.0, kd=0.0,
        armature=0.0, damping=0.0, lower=-10.0, upper=10.0, limit_stiffness=0.0, rest=0.0, mass=MASS,
        com=np.array([0.0, 0.0, -COM]), inertia=inertia_c, length=LENGTH, radius=0.007,
    )
    stick = Stick(body=0, tip=np.array([0.0, 0.0, -LENGTH]), butt=np.zeros(3), tip_radius=TIP_RADIUS, radius=0.007,
                  tip_stiffness=tip_stiffness)
    return Character(name="pendulum", joints=(joint,), sticks=(stick,), root_position=PIVOT)


def pivot_inertia() -> float:
    return MASS * 0.3**2 / 12.0 + MASS * COM**2


def vertical_head(damping: float, **params):
    """A head facing +x whose surface the tip reaches exactly at the bottom of the swing."""
    return load_drum("snare", center=PIVOT + np.array([-TIP_RADIUS, 0.0, -LENGTH]), normal=(1.0, 0.0, 0.0),
                     head_damping=damping, friction=0.0, **params)


def swing(drum, *, duration=0.6, substeps=50, capacity=64, character=None):
    ref = Reference(rate=250.0, q=np.full((int(duration * 250) + 2, 1), -THETA0), tip=np.zeros((int(duration * 250) + 2, 1, 3)))
    options = SimOptions(mode="joint", dt=1.0e-3, duration=duration, record_rate=1000.0, contact_substeps=substeps,
                         strike_capacity=capacity)
    out = simulate([character or pendulum()], [ref], np.zeros(1, np.int32), options, drums=[drum])
    return out, options


def hunt_crossley_1d(mass, stiffness, damping, speed):
    """Duration [s], peak force [N] and rebound speed [m/s] of a point mass hitting a HC surface."""

    def rhs(t, y):
        x, xd = y
        force = max(stiffness * max(x, 0.0) ** 1.5 * (1.0 + damping * xd), 0.0)
        return [xd, -force / mass]

    def left(t, y):
        return y[0] + 1e-12 if t > 1e-6 else 1.0

    left.terminal, left.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 0.1), [0.0, speed], events=left, rtol=1e-10, atol=1e-13, max_step=1e-6)
    x, xd = sol.y
    force = np.maximum(stiffness * np.maximum(x, 0.0) ** 1.5 * (1.0 + damping * xd), 0.0)
    return sol.t[-1], force.max(), -xd[-1]


@pytest.mark.parametrize("damping", [0.0, 0.2])
def test_strike_matches_point_mass_hunt_crossley(device, damping):
    """One strike: impact speed from energy conservation; duration, peak force and rebound as the 1-D law."""
    drum = vertical_head(damping)
    out, options = swing(drum)
    table, forces = strike_table(out, [drum])
    first = table.iloc[0]
    omega = np.sqrt(2.0 * MASS * -GRAVITY[2] * COM * (1.0 - np.cos(THETA0)) / pivot_inertia())
    speed = omega * LENGTH
    k = float(effective_stiffness(drum.head_stiffness, pendulum().sticks[0].tip_stiffness))
    duration, peak, rebound = hunt_crossley_1d(pivot_inertia() / LENGTH**2, k, damping, speed)
    assert first["velocity"] == pytest.approx(speed, rel=TOLERANCE)
    assert first["duration"] == pytest.approx(duration, rel=TOLERANCE)
    assert first["peak_force"] == pytest.approx(peak, rel=TOLERANCE)
    assert first["duration"] * options.force_rate >= 10  # the contact is resolved by ≥ 10 samples
    assert first["surface"] == "head" and first["bounces"] == 0
    # the recorded window is the force history: its integral is the impulse, its maximum the peak
    assert forces[0].sum() / options.force_rate == pytest.approx(first["impulse"], rel=1e-3)
    assert forces[0].max() == pytest.approx(first["peak_force"], rel=1e-6)
    # impulse = change of the tip's momentum along the normal, (1 + e) m_eff v
    assert first["impulse"] == pytest.approx(pivot_inertia() / LENGTH**2 * (speed + rebound), rel=TOLERANCE)
    # rebound: the stick leaves the head with the 1-D law's speed
    t = np.arange(out.recording["qd"].shape[1]) / 1000.0
    after = np.searchsorted(t, first["time"] + first["duration"] + 2e-3)
    assert -out.recording["qd"][0, after, 0] * LENGTH == pytest.approx(rebound, rel=TOLERANCE)


def test_a_felt_mallet_is_a_softer_spring_in_series(device):
    """A felt head (the mallet preset's tip stiffness) in series with the head: a longer, softer
    contact, as the 1-D law with the series stiffness (k₁^-2/3 + k₂^-2/3)^-3/2 predicts."""
    from warp_percussion.bodies.character import STICK_PRESETS

    felt = STICK_PRESETS["mallet"]["tip_stiffness"]
    drum = vertical_head(0.0)
    wood, _ = swing(drum)
    soft, _ = swing(drum, character=pendulum(tip_stiffness=felt))
    hard_row, soft_row = strike_table(wood, [drum])[0].iloc[0], strike_table(soft, [drum])[0].iloc[0]
    k = float(effective_stiffness(drum.head_stiffness, felt))
    duration, peak, _ = hunt_crossley_1d(pivot_inertia() / LENGTH**2, k, 0.0, soft_row["velocity"])
    assert soft_row["duration"] == pytest.approx(duration, rel=TOLERANCE)
    assert soft_row["peak_force"] == pytest.approx(peak, rel=TOLERANCE)
    assert soft_row["duration"] > 1.2 * hard_row["duration"] and soft_row["peak_force"] < hard_row["peak_force"]


def test_full_buffer_counts_overflow(device):
    """An undamped swing hits the head again and again; a 2-slot buffer keeps two and counts the rest."""
    drum = vertical_head(0.0)
    full, _ = swing(drum, duration=2.0, substeps=10)
    small, _ = swing(drum, duration=2.0, substeps=10, capacity=2)
    count = int(full.event_count[0])
    assert count >= 3
    assert small.event_count[0] == 2 and small.event_overflow[0] == count - 2
    np.testing.assert_array_equal(small.events[0, :2]["onset"], full.events[0, :2]["onset"])


def test_rim_contact_is_told_apart(device):
    """The same swing into a head whose hoop is where the tip passes touches the rim, not the head."""
    drum = vertical_head(0.0)
    # the head raised and set back so that the tip meets the top of its lowest hoop point
    bottom = PIVOT + np.array([0.0, 0.0, -LENGTH])
    rim = drum.with_(center=bottom + np.array([-(TIP_RADIUS + drum.rim_height + drum.rim_radius), 0.0,
                                               drum.radius + drum.rim_radius]))
    out, _ = swing(rim)
    table, _ = strike_table(out, [rim])
    assert len(table) >= 1 and table.iloc[0]["surface"] == "rim"
    assert table.iloc[0]["r"] > rim.radius


def test_exported_mjcf_has_the_drum_where_the_contact_is(device):
    """MuJoCo, given our MJCF with the drum, finds the tip touching the head where our kernel does."""
    mujoco = pytest.importorskip("mujoco")
    drum = vertical_head(0.0)
    pressed = drum.with_(center=drum.center + np.array([1.0e-3, 0.0, 0.0]))  # 1 mm into the tip at q = 0
    model = mujoco.MjModel.from_xml_string(character_to_mjcf(pendulum(), drum=pressed))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    head = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "drum_head")
    contacts = [data.contact[i] for i in range(data.ncon) if head in (data.contact[i].geom1, data.contact[i].geom2)]
    assert len(contacts) == 1
    tip = PIVOT + np.array([0.0, 0.0, -LENGTH])
    np.testing.assert_allclose(contacts[0].pos[1:], tip[1:], atol=1e-6)
    assert contacts[0].dist == pytest.approx(-1.0e-3, abs=1e-5)
    assert abs(contacts[0].frame[:3] @ pressed.normal) == pytest.approx(1.0, abs=1e-9)
    # the rim is a ring of capsules at the hoop's circle
    rim = [model.geom(i) for i in range(model.ngeom) if model.geom(i).name.startswith("drum_rim_")]
    assert len(rim) > 8 and all(g.size[0] == pytest.approx(pressed.rim_radius) for g in rim)


def pendulum_contact_interval(drum, time, q, qd):
    """Start and end [s] of the next contact of the pendulum's ODE (gravity, the head's Hunt–Crossley
    force through the lever ``L cos θ``) from the state ``q`` [rad], ``qd`` [rad/s] at ``time`` [s]."""
    k = float(effective_stiffness(drum.head_stiffness, pendulum().sticks[0].tip_stiffness))
    inertia, c = pivot_inertia(), drum.head_damping

    def rhs(t, y):
        depth, rate = LENGTH * np.sin(y[0]), LENGTH * np.cos(y[0]) * y[1]  # past the head plane (normal +x)
        force = max(k * depth**1.5 * (1.0 + c * rate), 0.0) if depth > 0 else 0.0
        return [y[1], (MASS * GRAVITY[2] * COM * np.sin(y[0]) - LENGTH * np.cos(y[0]) * force) / inertia]

    def touch(t, y):
        return y[0]

    sol = solve_ivp(rhs, (time, time + 0.05), [q, qd], events=touch, rtol=1e-11, atol=1e-14, max_step=1e-6)
    assert len(sol.t_events[0]) >= 2, "the ODE's stick neither touched nor left the head within 50 ms"
    start, end = sol.t_events[0][:2]
    return start, end


def test_strike_onset_and_duration_are_the_odes_contact_interval_within_one_substep(device):
    """The pendulum's strike opens and closes where the ODE's contact does (from the state 5 ms
    before), each to within one contact sub-step (20 µs)."""
    drum = vertical_head(0.2)
    out, options = swing(drum)
    first = strike_table(out, [drum])[0].iloc[0]
    touching = np.linalg.norm(out.recording["contact_force"][0, :, 0], axis=-1) > 0
    frame = int(np.argmax(touching)) - 5  # recorded at 1 kHz: frame k is the state at k ms
    start, end = pendulum_contact_interval(drum, frame * options.dt, out.recording["q"][0, frame, 0],
                                           out.recording["qd"][0, frame, 0])
    sub_step = options.dt / options.contact_substeps
    assert abs(first["time"] - start) <= sub_step
    assert abs(first["duration"] - (end - start)) <= sub_step


def test_an_arms_strike_opens_and_closes_at_its_first_and_last_step_with_force():
    """Every french-legato strike's onset lies within the step before its first recorded step with
    a contact force (the crossing, kernels/events.py) and its duration runs from that step to the
    last (one sub-step per step, every step recorded)."""
    result = run_scenario("french-legato", overrides={"variants": 1, "sim.duration": 1.0, "performer.strokes": 3,
                                                       "sim.contact_substeps": 1, "sim.record_rate": 1000.0})
    force = np.linalg.norm(result.trajectories["contact_force"][0, :, 0], axis=-1)
    touching = np.flatnonzero(force > 0)
    firsts = touching[np.diff(touching, prepend=-10) > 1]
    lasts = touching[np.diff(touching, append=10**9) > 1]
    assert len(result.strikes) == 3 == len(firsts)
    lead = firsts * 1e-3 - result.strikes["time"].to_numpy()
    assert np.all((lead > 0.0) & (lead <= 1e-3 + 1e-6)), lead
    np.testing.assert_allclose(result.strikes["duration"], (lasts + 1 - firsts) * 1e-3, atol=1e-6)


# --- contact through the whole arm -------------------------------------------------------------------

APPROACH = 2.0
"""Speed [m/s] of each tip toward the head at release, 1 mm above it."""
ARM_TOLERANCE = 0.03
"""Relative agreement of impulse and rebound with the effective-mass law (the arm turns during the contact)."""


def passive_arm(name: str = "adult", **params):
    """The preset with no springs, dampers or limits: a free multibody chain (a strike is then only
    inertia and the contact)."""
    count = 7
    return load_character(name, ks=(0.0,) * count, kd=(0.0,) * count, damping=(0.0,) * count, limit_stiffness=0.0,
                          fulcrum_stiffness=0.0, fulcrum_damping=0.0, **params)


def pinocchio_arm(character, tmp_path):
    """Pinocchio's model of ``character`` (from its MJCF, gravity off) with a frame at each stick
    tip; returns ``(model, data, tip_frames)``."""
    pin = pytest.importorskip("pinocchio")
    path = tmp_path / "arm.xml"
    path.write_text(character_to_mjcf(character))
    model = pin.buildModelFromMJCF(str(path))
    model.gravity = pin.Motion.Zero()
    frames = []
    for h, stick in enumerate(character.sticks):
        joint = model.getJointId(character.joints[stick.body].name)
        frames.append(model.addFrame(pin.Frame(f"tip{h}", joint, pin.SE3(np.eye(3), stick.tip), pin.FrameType.OP_FRAME)))
    return model, model.createData(), frames


def tip_jacobians(model, data, frames, q):
    """Pinocchio's tip positions [m] (hands, 3) and translational Jacobians (hands, 3, dof)."""
    import pinocchio as pin

    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    tips = np.array([data.oMf[f].translation for f in frames])
    jac = np.array([pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[:3] for f in frames])
    return tips, jac


def inverse_mass_matrix(model, data, q):
    """(M + armature)⁻¹ from Pinocchio's ABA, column by column (gravity off, at rest)."""
    import pinocchio as pin

    zero = np.zeros(model.nv)
    return np.stack([pin.aba(model, data, q, zero, e) for e in np.eye(model.nv)], axis=1)


def release(character, drum, q, qd, *, dt=1.0e-4, substeps=10, duration=0.012):
    """The free arm released at ``q`` [rad], ``qd`` [rad/s] above ``drum``, gravity off, every step
    recorded. In hybrid mode (the kernel the two-handed paradiddle compiles too): with no springs
    the IK's targets exert no torque."""
    options = SimOptions(mode="hybrid", dt=dt, duration=duration, record_rate=1.0 / dt, contact_substeps=substeps)
    model = build_model([character], [drum])
    model.gravity = wp.vec3(0.0, 0.0, 0.0)
    reference = Reference(rate=250.0, q=np.tile(q, (8, 1)), tip=np.zeros((8, character.hand_count, 3)))
    sim = Simulator(model, build_reference_bank([reference], np.zeros(1, np.int32)), options, q[None])
    sim.state.qd.assign(np.asarray(qd, np.float32)[None])
    return sim.run(), options


def aim(character, drum_normal, velocity, model, data, frames, tip_radius, gap=1.0e-3, **drum_params):
    """Rest posture, joint speeds that give each tip ``velocity`` [m/s] (least norm), and a snare
    under the tips (head ``gap`` [m] below their spheres) with head normal ``drum_normal``."""
    q = character.q_rest
    tips, jac = tip_jacobians(model, data, frames, q)
    qd = np.linalg.lstsq(jac.reshape(-1, q.size), np.tile(velocity, len(frames)), rcond=None)[0]
    center = forward_kinematics(character, q).tip.mean(axis=0) - (tip_radius + gap) * np.asarray(drum_normal)
    drum = load_drum("snare", center=center, normal=drum_normal, **drum_params)
    return q, qd, drum, tips


@pytest.mark.parametrize("preset", ["adult", "adult_two_hands"])
def test_a_strike_through_the_arm_obeys_impulse_momentum_with_pinocchios_effective_mass(preset, tmp_path):
    """Each stick of a free arm (one hand, and both at once) hits the head: its normal impulse and
    rebound are the 1-D Hunt–Crossley law's for the tip's effective mass 1 / (nᵀ J M⁻¹ Jᵀ n) from
    Pinocchio, and its reported impact speed is the approach speed."""
    character = passive_arm(preset)
    model, data, frames = pinocchio_arm(character, tmp_path)
    normal = np.array([0.0, 0.0, 1.0])
    q, qd, drum, tips = aim(character, normal, -APPROACH * normal, model, data, frames,
                            character.sticks[0].tip_radius, friction=0.0)
    ours = forward_kinematics(character, q)  # the frames are our tips (Pinocchio drops the MJCF root's offset)
    np.testing.assert_allclose(tips - data.oMi[1].translation, ours.tip - ours.body_pos[0], atol=1e-6)
    _, jac = tip_jacobians(model, data, frames, q)
    delassus = np.einsum("i,hij,jk,gmk,m->hg", normal, jac, inverse_mass_matrix(model, data, q), jac, normal)
    if character.hand_count == 2:  # two arms: independent chains, one law per stick
        assert abs(delassus[0, 1]) < 1e-9 * delassus[0, 0]
    out, options = release(character, drum, q, qd)
    table, _ = strike_table(out, [drum])
    assert sorted(table["hand"]) == list(range(character.hand_count))
    k = float(effective_stiffness(drum.head_stiffness, character.sticks[0].tip_stiffness))
    for _, row in table.iterrows():
        h = int(row["hand"])
        mass = 1.0 / delassus[h, h]
        duration, _, rebound = hunt_crossley_1d(mass, k, drum.head_damping, APPROACH)
        assert row["velocity"] == pytest.approx(APPROACH, rel=0.005)
        assert row["impulse"] == pytest.approx(mass * (APPROACH + rebound), rel=ARM_TOLERANCE)
        assert row["duration"] == pytest.approx(duration, rel=ARM_TOLERANCE)
        after = int(round((row["time"] + row["duration"]) / options.dt)) + 2
        _, jac_after = tip_jacobians(model, data, frames, out.recording["q"][0, after])
        leaving = normal @ jac_after[h] @ out.recording["qd"][0, after]
        assert leaving == pytest.approx(rebound, rel=ARM_TOLERANCE)


SLIP = {True: 1.0, False: 0.1}
"""Tangential approach speed [m/s] of the sliding and the sticking strike (2 m/s along the normal)."""


@pytest.mark.parametrize("friction, sliding", [(0.1, True), (0.6, False)])
def test_an_oblique_strike_on_a_tilted_head_slides_or_sticks_within_the_coulomb_bound(friction, sliding, tmp_path):
    """A head tilted so that its normal is a principal direction of the tip's mobility J M⁻¹ Jᵀ
    (from Pinocchio; a normal push then moves the tip only along the normal) is struck obliquely:
    the tangential force never exceeds μ times the normal one and opposes the slip; with μ = 0.1
    and 1 m/s of slip the tip slides through (tangential impulse = μ × normal impulse), with
    μ = 0.6 and 0.1 m/s the slip stops (the tangential impulse is the one that stops it,
    vₜ / (tᵀ J M⁻¹ Jᵀ t), inside the bound); the reported impact speed is the normal component. The
    slip is along the in-plane principal direction of lower effective mass (a light stick on its
    fulcrum, not the whole arm, so that the normal impulse can stop it)."""
    character = passive_arm()
    model, data, frames = pinocchio_arm(character, tmp_path)
    q = character.q_rest
    _, jac = tip_jacobians(model, data, frames, q)
    mobility = jac[0] @ inverse_mass_matrix(model, data, q) @ jac[0].T
    mobilities, axes = np.linalg.eigh(mobility)
    up = int(np.argmax(np.abs(axes[2])))
    normal = axes[:, up] * np.sign(axes[2, up])
    assert np.degrees(np.arccos(normal[2])) > 10.0  # a tilted head
    tangent = axes[:, max(set(range(3)) - {up}, key=lambda i: mobilities[i])]  # the lighter in-plane direction
    velocity = -APPROACH * normal + SLIP[sliding] * tangent
    _, qd, drum, _ = aim(character, normal, velocity, model, data, frames, character.sticks[0].tip_radius,
                         friction=friction)
    out, options = release(character, drum, q, qd, substeps=1)
    (row,) = strike_table(out, [drum])[0].itertuples()
    assert row.velocity == pytest.approx(APPROACH, rel=0.005)  # the normal component, not |v|
    force = out.recording["contact_force"][0, :, 0]
    f_n = force @ normal
    f_t = force - f_n[:, None] * normal
    assert np.all(np.linalg.norm(f_t, axis=1) <= friction * f_n * (1 + 1e-5) + 1e-9)
    impulse_n, impulse_t = f_n.sum() * options.dt, f_t.sum(axis=0) * options.dt
    assert impulse_n == pytest.approx(row.impulse, rel=1e-4)
    tip = out.recording["tip"][0, :, 0]
    slip = np.diff(tip, axis=0) / options.dt  # slip[i - 1] is the velocity the force of step i sees
    slip -= (slip @ normal)[:, None] * normal
    contact = np.flatnonzero(f_n > 0)
    moving = contact[np.linalg.norm(slip[contact - 1], axis=1) > 2 * drum.friction_velocity]
    cosine = np.einsum("ij,ij->i", f_t[moving], slip[moving - 1])
    assert np.all(cosine < -0.99 * np.linalg.norm(f_t[moving], axis=1) * np.linalg.norm(slip[moving - 1], axis=1))
    if sliding:
        assert np.linalg.norm(impulse_t) == pytest.approx(friction * impulse_n, rel=0.03)
        assert len(moving) == len(contact)
    else:
        stopping = SLIP[sliding] / (tangent @ mobility @ tangent)  # along a principal direction
        assert -impulse_t @ tangent == pytest.approx(stopping, rel=0.1)
        assert np.linalg.norm(impulse_t) < 0.8 * friction * impulse_n
        assert np.linalg.norm(slip[contact[-1]]) < drum.friction_velocity


@wp.kernel(enable_backward=False)
def _gap_and_cull(points: wp.array[wp.vec3], tip_radius: float, radius: float, rim_radius: float, rim_height: float,
                  reach: float, gap_out: wp.array[float], far_out: wp.array[int]):
    k = wp.tid()
    gap_out[k] = drum_gap(points[k], tip_radius, radius, rim_radius, rim_height)
    far_out[k] = wp.where(drum_out_of_reach(points[k], tip_radius, radius, rim_radius, rim_height, reach), 1, 0)


def test_the_step_skips_the_drum_only_where_the_tip_is_out_of_reach():
    """The step's square-root-free cull never skips a tip that drum_gap puts within reach of the head or rim
    (200,000 tip centres around a snare, and 4,000 placed 10 µm inside the reach: over the head's middle, and around
    the rim's circle from above, outside and below), and it does skip the tips well away: above the rim, under the head,
    outside the hoop."""
    drum = load_drum("snare")
    rng = np.random.default_rng(0)
    reach, tip = 0.063, 0.006
    ring = drum.radius + drum.rim_radius
    points = np.column_stack([rng.uniform(-1.6, 1.6, (200_000, 2)) * ring, rng.uniform(-0.1, 0.15, 200_000)])
    azimuth, rho = rng.uniform(0.0, 2.0 * np.pi, 2000), 0.5 * drum.radius * np.sqrt(rng.uniform(size=2000))
    over_head = np.column_stack([rho * np.cos(azimuth), rho * np.sin(azimuth), np.full(2000, tip + reach - 1e-5)])
    around, tilt = rng.uniform(0.0, 2.0 * np.pi, 2000), rng.uniform(-0.5 * np.pi, 0.5 * np.pi, 2000)  # outward
    distance = drum.rim_radius + tip + reach - 1e-5  # from the rim's circle
    radial = ring + distance * np.cos(tilt)
    at_rim = np.column_stack([radial * np.cos(around), radial * np.sin(around),
                              drum.rim_height + distance * np.sin(tilt)])
    points = np.concatenate([points, over_head, at_rim]).astype(np.float32)
    gap, far = wp.zeros(len(points), dtype=float), wp.zeros(len(points), dtype=int)
    wp.launch(_gap_and_cull, len(points), inputs=[wp.array(points, dtype=wp.vec3), tip, drum.radius, drum.rim_radius,
                                                   drum.rim_height, reach, gap, far], device="cpu")
    gap, far = gap.numpy(), far.numpy().astype(bool)
    assert not np.any(far & (gap < reach))
    edge = slice(200_000, None)
    assert np.all(gap[edge] < reach) and np.all(gap[edge] > reach - 3e-5) and not far[edge].any()
    assert np.any(gap < reach) and np.any(gap < 0.0)
    clear = gap > reach + 0.05  # more than 5 cm beyond the reach: the bounds are not that loose
    assert far[clear].mean() > 0.9
