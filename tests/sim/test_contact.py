"""Stick–drum contact and strike events against an independent 1-D Hunt–Crossley integration.

A rigid stick swings on a frictionless pivot (one passive DOF) into a vertical drum head. Near the
bottom of the swing the tip moves along the head normal with speed ``v = l ω``; a contact that short
sees the stick as a point mass ``m_eff = I_pivot / l²``, so duration, peak force and rebound speed
must match ``m_eff ẍ = −k x^1.5 (1 + c ẋ)`` solved by scipy to high accuracy.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from warp_percussion.bodies.character import GRAVITY, Character, Joint, Stick
from warp_percussion.bodies.drum import effective_stiffness, load_drum
from warp_percussion.bodies.reference import Reference
from warp_percussion.outputs.mjcf import character_to_mjcf
from warp_percussion.pipeline.run import simulate
from warp_percussion.sim.simulator import SimOptions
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
