"""Cymbals that swing (kernels/plate.py in the step kernel) against independent integrations.

A 16" plate (1.2 kg, a thin disc) stands vertical, facing +x, on a pivot at its centre. The stick is
the pendulum of tests/sim/test_contact.py: a rigid stick on a frictionless pivot whose tip meets the
plate 0.12 m above its centre at the bottom of its swing. The plate's tilt must follow
``I θ̈ + c θ̇ + k θ = τ`` solved by scipy: after a strike, the free swing from the contact's angular
impulse ``r × J``; from a tilt it is given, the damped swing back to rest; held by a hand (a choke),
the same equation with the grip's damping ``I / CHOKE_TIME``. A plate swinging into a stick at rest
is struck at its own surface speed ``(ω × r) · n``.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from warp_percussion.kernels.plate import CHOKE_TIME

from tests.sim.test_contact import LENGTH, PIVOT, THETA0, TIP_RADIUS, pendulum
from warp_percussion.bodies.drum import Drum
from warp_percussion.bodies.kit import KIT_DIR, load_kit
from warp_percussion.bodies.reference import Reference
from warp_percussion.core.errors import UserError
from warp_percussion.sim.io import build_model, build_reference_bank
from warp_percussion.sim.simulator import SimOptions, Simulator

ARM = 0.12
"""Height [m] of the strike point above the plate's centre."""
CHUNK = 5
"""Steps between two reads of the tilt."""


def plate(gap: float = 0.0) -> Drum:
    """The plate, its surface ``gap`` [m] short of the tip at the bottom of the pendulum's swing."""
    return Drum(name="crash", center=PIVOT + np.array([-TIP_RADIUS - gap, 0.0, -LENGTH - ARM]),
                normal=np.array([1.0, 0.0, 0.0]), radius=0.2032, rim_radius=0.003, rim_height=0.0,
                shell_depth=0.002, head_stiffness=2.0e6, head_damping=0.3, rim_stiffness=2.0e6, rim_damping=0.3,
                friction=0.0, two_sided=True, plate_mass=1.2, swing_frequency=1.5, swing_damping=0.08)


def play(drum: Drum, seconds: float, *, q0: float = -THETA0, tilt=(0.0, 0.0, 0.0, 0.0), hold=(np.inf, np.inf)):
    """Step the pendulum from angle ``q0`` [rad] at rest and the plate from ``tilt``; the tilt every
    :data:`CHUNK` steps (times [s], (f,); tilts, (f, 4)) and the strike events."""
    options = SimOptions(mode="joint", dt=1.0e-3, duration=CHUNK * 1.0e-3, record_rate=1000.0, contact_substeps=50)
    frames = int(seconds * 250) + 2
    bank = build_reference_bank([Reference(rate=250.0, q=np.full((frames, 1), q0), tip=np.zeros((frames, 1, 3)))],
                                np.zeros(1, np.int32))
    model = build_model([pendulum()], [drum])
    assert model.swings
    model.plate_hold.assign(np.array([[hold]], np.float32))
    sim = Simulator(model, bank, options, np.full((1, 1), q0, np.float32))
    sim.state.tilt.assign(np.array([[tilt]], np.float32))
    times, tilts = [0.0], [np.array(tilt, np.float64)]
    for begin in range(0, int(round(seconds * 1000)), CHUNK):
        sim.advance(begin, begin + CHUNK)
        times.append((begin + CHUNK) * 1.0e-3)
        tilts.append(sim.state.tilt.numpy()[0, 0].astype(np.float64))
    events = sim.strikes.events.numpy()[0, : int(sim.strikes.count.numpy()[0])]
    return np.array(times), np.array(tilts), events


def plate_ode(drum: Drum, start: float, state, times, *, extra_damping: float = 0.0) -> np.ndarray:
    """scipy's ``I θ̈ + c θ̇ + k θ = 0`` for one tilt axis from ``state`` (θ, θ̇) at ``start`` [s],
    at ``times`` [s]: rows (θ, θ̇)."""
    inertia, k, c = drum.plate_inertia, drum.plate_stiffness, drum.plate_damping + extra_damping

    def rhs(t, y):
        return [y[1], -(k * y[0] + c * y[1]) / inertia]

    sol = solve_ivp(rhs, (start, times[-1]), state, t_eval=times, rtol=1e-11, atol=1e-14)
    return sol.y


def test_the_disc_on_its_stand():
    """The plate's parameters: a thin disc's inertia m R² / 4, the spring and damper of its swing."""
    d = plate()
    inertia = 1.2 * 0.2032**2 / 4
    assert d.plate_inertia == pytest.approx(inertia, rel=1e-12)
    assert np.sqrt(d.plate_stiffness / inertia) / (2 * np.pi) == pytest.approx(1.5, rel=1e-12)
    assert d.plate_damping / (2 * np.sqrt(d.plate_stiffness * inertia)) == pytest.approx(0.08, rel=1e-12)


def test_the_kits_plates_swing_as_their_toml_says(tmp_path):
    """The rock kit's cymbals carry the TOML's mass, frequency and damping ratio (the drums none, and
    the mirrored kit the same); a plate without them weighs 9.7 kg/m² of its area; a drum given a
    mass, or a plate a swing stiffer than the kernel's step allows, is a UserError naming the key."""
    kit = load_kit("rock")
    for name, mass, frequency, damping in (("crash", 1.2, 1.5, 0.08), ("ride", 2.3, 4.0, 0.1), ("hihat", 0.7, 6.0, 0.3)):
        d = kit.pieces[kit.index(name)].drum
        assert (d.plate_mass, d.swing_frequency, d.swing_damping) == (mass, frequency, damping)
        assert d.plate_stiffness == pytest.approx(d.plate_inertia * (2 * np.pi * frequency) ** 2, rel=1e-12)
    assert all(p.drum.plate_inertia == 0.0 for p in kit.pieces if p.kind != "plate")
    assert [p.drum.plate_mass for p in load_kit("rock", left_handed=True).pieces] == [p.drum.plate_mass
                                                                                      for p in kit.pieces]
    base = (KIT_DIR / "rock.toml").read_text()
    path = tmp_path / "kit.toml"
    path.write_text(base.replace("mass = 1.2 ", "# "))
    crash = load_kit(str(path)).pieces[kit.index("crash")].drum
    assert crash.plate_mass == pytest.approx(9.7 * np.pi * 0.2032**2)
    for old, new, key in (('[pieces.snare]\n', '[pieces.snare]\nmass = 2.0\n', "mass"),
                          ("swing_frequency = 1.5", "swing_frequency = 500.0", "swing_frequency")):
        path.write_text(base.replace(old, new))
        with pytest.raises(UserError, match=key) as info:
            load_kit(str(path))
        assert str(path) in str(info.value)


def test_a_struck_plate_swings_with_the_angular_impulse_of_the_contact(device):
    """The pendulum strikes the plate at rest once; from then on the plate's tilt about u (the
    strike's lever is along v, the force along −n) is scipy's free swing from the rate
    ``((r × J) · u) / I``, within 2 % of its amplitude, and the other axis stays still."""
    d = plate()
    times, tilts, events = play(d, 0.3)
    assert len(events) == 1  # the stick rebounds and does not come back within 0.3 s
    e = events[0]
    u, v, n = d.frame()
    arm = e["point"].astype(np.float64) - d.center
    assert arm @ v == pytest.approx(ARM, abs=2e-3) and abs(arm @ u) < 1e-6
    impulse = -e["impulse"] * n  # the stick's push on the plate, against its normal
    rate = np.cross(arm, impulse) @ u / d.plate_inertia
    assert rate < -0.3  # the top of the plate swings away from the stick
    contact = e["onset"] + 0.5 * e["duration"]
    after = times > e["onset"] + e["duration"] + 2e-3
    expected = plate_ode(d, contact, [0.0, rate], np.concatenate([[contact], times[after]]))[:, 1:]
    amplitude = np.abs(expected[0]).max()
    np.testing.assert_allclose(tilts[after, 0], expected[0], atol=0.02 * amplitude)
    np.testing.assert_allclose(tilts[after, 2], expected[1], atol=0.02 * np.abs(expected[1]).max())
    assert np.abs(tilts[:, [1, 3]]).max() < 1e-6
    # the approach speed is the pendulum's at the bottom of its swing (the plate was at rest)
    omega = np.sqrt(2.0 * 0.05 * 9.81 * 0.15 * (1.0 - np.cos(THETA0)) / (0.05 * 0.3**2 / 12.0 + 0.05 * 0.15**2))
    assert e["velocity"] == pytest.approx(omega * LENGTH, rel=0.01)


def test_a_swinging_plate_returns_to_rest_with_its_damping(device):
    """Tilted and swinging about both axes, out of the stick's reach, the plate follows scipy's damped
    oscillator on each axis over 4 s within 0.5 % of its amplitude, and its swing dies away as
    ``exp(−ζ ω t)`` says (7 % of its amplitude left after 3.5 s)."""
    d = plate(gap=0.5)
    start = (0.04, -0.03, 0.3, 0.2)
    times, tilts, events = play(d, 4.0, q0=0.0, tilt=start)
    assert len(events) == 0
    for axis in (0, 1):
        expected = plate_ode(d, 0.0, [start[axis], start[axis + 2]], times)
        scale = np.abs(expected[0]).max()
        np.testing.assert_allclose(tilts[:, axis], expected[0], atol=0.005 * scale)
        np.testing.assert_allclose(tilts[:, axis + 2], expected[1], atol=0.005 * np.abs(expected[1]).max())
        envelope = np.exp(-d.plate_damping / (2 * d.plate_inertia) * 3.5)
        assert envelope < 0.08 and np.abs(tilts[times > 3.5, axis]).max() < 1.1 * envelope * scale


def test_a_choked_plate_stops_within_its_time(device):
    """A hand holds the swinging plate from 0.3 s: until then the free swing; from then scipy's
    oscillator with the grip's damping I / CHOKE_TIME. Within 5 CHOKE_TIME its rate is below 5 % of
    the free swing's and it never swings back: it creeps to rest, while the free plate still swings."""
    d = plate(gap=0.5)
    start, grab = (0.0, 0.0, 0.4, 0.0), 0.3
    times, held, _ = play(d, 1.0, q0=0.0, tilt=start, hold=(grab, np.inf))
    _, free, _ = play(d, 1.0, q0=0.0, tilt=start)
    before = times <= grab
    np.testing.assert_array_equal(held[before], free[before])
    at_grab = free[before][-1]
    expected = plate_ode(d, grab, [at_grab[0], at_grab[2]], np.concatenate([[grab], times[~before]]),
                         extra_damping=d.plate_inertia / CHOKE_TIME)[:, 1:]
    peak_rate = np.abs(free[:, 2]).max()
    np.testing.assert_allclose(held[~before, 0], expected[0], atol=0.005 * np.abs(free[:, 0]).max())
    np.testing.assert_allclose(held[~before, 2], expected[1], atol=0.03 * peak_rate)  # the grip: h / τ = 0.1
    stopped = times >= grab + 5 * CHOKE_TIME
    assert np.abs(held[stopped, 2]).max() < 0.05 * peak_rate
    assert np.all(np.sign(held[stopped, 0]) == np.sign(held[stopped, 0][0]))  # no swing back through rest
    assert np.abs(free[stopped, 2]).max() > 0.5 * peak_rate


def test_a_plate_swinging_into_a_still_stick_strikes_at_its_surface_speed(device):
    """The pendulum hangs at rest 3 mm from the plate; the plate, set swinging toward it, strikes it:
    the approach speed the strike reports is the plate's surface speed (ω × r) · n at the onset, with
    the tilt's rate from scipy's free swing (a rigid plate would report 0)."""
    d = plate(gap=0.003)
    start = (0.0, 0.0, 2.0, 0.0)
    times, tilts, events = play(d, 0.05, q0=0.0, tilt=start)
    assert len(events) >= 1
    e = events[0]
    angle, rate = plate_ode(d, 0.0, [start[0], start[2]], np.array([0.0, e["onset"]]))[:, 1]
    u, v, n = d.frame()
    turned = np.cos(angle) * n + np.sin(angle) * np.cross(u, n)  # n turned about u by the tilt
    arm = e["point"].astype(np.float64) - d.center
    speed = np.cross(rate * u, arm) @ turned
    assert speed > 0.2
    assert e["velocity"] == pytest.approx(speed, rel=0.01)
