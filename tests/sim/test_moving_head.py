"""A strike on a moving head (two-way coupling with the membrane's modes) against an independent solution.

The pendulum rig of ``test_contact`` swings a stick into a vertical head whose membrane moves
under it. Over a contact that short the stick is a point mass ``m_eff = I_pivot / L²`` moving
along the head normal, and the head under the tip is its modes at the contact point: for mode
``(m, n)`` at ``(r, θ)`` the ``cos mθ`` and ``sin mθ`` partners combine into one coordinate
``y = cos mθ·x_cos + sin mθ·x_sin`` with ``y'' + 2σ y' + ω₀² y = −F J_m(κr) / M`` and the head's
displacement there is ``w = Σ J_m(κr) y``. With ``δ = w − z`` (``z`` the tip sphere's height above
the rest plane) the force is the same Hunt–Crossley law ``F = k δ^1.5 (1 + c δ̇)`` and
``m_eff z'' = F``. scipy's ``solve_ivp`` integrates that system from the impact speed of energy
conservation, with modal masses ``σ R² J_{m+1}(j_mn)² π / (2 if m else 1)`` computed here.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import jn_zeros, jv

from tests.sim.test_contact import COM, LENGTH, MASS, THETA0, pendulum, pivot_inertia, vertical_head
from warp_percussion.bodies.character import GRAVITY
from warp_percussion.bodies.drum import effective_stiffness
from warp_percussion.bodies.membrane import drum_membrane
from warp_percussion.bodies.reference import Reference
from warp_percussion.pipeline.run import simulate
from warp_percussion.sim.simulator import SimOptions
from warp_percussion.sim.strikes import strike_table

OFF_CENTRE = 0.09
"""Distance [m] of the off-centre strike from the head's centre (≈ half the snare's radius)."""
TOLERANCE = 0.01
"""Relative agreement of peak force, first-contact impulse and duration with the scipy solution (0.2 % here)."""


def point_mass_on_modes(membrane, r, theta, mass, stiffness, damping, speed):
    """Peak force [N], impulse [N·s] and duration [s] of the first contact of a point mass arriving
    at ``speed`` [m/s] on the head's modes at the polar point ``(r, θ)``."""
    order = np.array([m for m, _ in membrane.modes])
    zeros = np.array([jn_zeros(m, n)[-1] for m, n in membrane.modes])
    shape = jv(order, zeros / membrane.radius * r)
    frequency = membrane.mode_frequencies()[0]
    sigma = 1.0 / membrane.mode_decay_times()[0]
    omega0_sq = (2.0 * np.pi * frequency) ** 2 + sigma**2
    modal_mass = membrane.areal_density * membrane.radius**2 * jv(order + 1, zeros) ** 2 * np.pi / np.where(order, 2, 1)
    count = order.size

    def force(y):
        z, zd, w, wd = y[0], y[1], shape @ y[2:2 + count], shape @ y[2 + count:]
        depth, rate = w - z, wd - zd
        return max(stiffness * depth**1.5 * (1.0 + damping * rate), 0.0) if depth > 0 else 0.0

    def rhs(t, y):
        f = force(y)
        x, v = y[2:2 + count], y[2 + count:]
        return np.concatenate([[y[1], f / mass], v, -2.0 * sigma * v - omega0_sq * x - f * shape / modal_mass])

    def leaves(t, y):
        return shape @ y[2:2 + count] - y[0] if t > 1e-6 else 1.0

    leaves.terminal, leaves.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 0.02), np.r_[0.0, -speed, np.zeros(2 * count)], events=leaves, rtol=1e-10,
                    atol=1e-13, max_step=1e-6)
    forces = np.array([force(y) for y in sol.y.T])
    return forces.max(), np.trapezoid(forces, sol.t), sol.t[-1]


DURATION = 0.3
"""Simulated time [s]: the swing reaches the head at ≈ 0.23 s."""


def swing(drums, membranes=None):
    """The pendulum released at −THETA0 toward each of ``drums`` (one variant each), 50 sub-steps
    per 1 ms step; ``membranes``: one moving head per variant (two-way coupling), or still heads."""
    frames = int(DURATION * 250) + 2
    reference = Reference(rate=250.0, q=np.full((frames, 1), -THETA0), tip=np.zeros((frames, 1, 3)))
    options = SimOptions(mode="joint", dt=1.0e-3, duration=DURATION, record_rate=1000.0, contact_substeps=50)
    out = simulate([pendulum()] * len(drums), [reference], np.zeros(len(drums), np.int32), options, drums=drums,
                   membranes=membranes)
    return strike_table(out, drums), options.force_rate


@pytest.fixture(scope="module")
def strikes():
    """The coupled rig's strikes at the head's centre and off it (the head moved along its u axis),
    and the same swings on a still head; 50 sub-steps per 1 ms step."""
    drum = vertical_head(0.2)
    head = drum_membrane(drum.membrane, drum.radius)
    drums = [drum, drum.with_(center=drum.center + OFF_CENTRE * drum.frame()[0])]
    (table, _), _ = swing([drum])
    (moving, forces), force_rate = swing(drums, membranes=[head] * 2)
    assert list(moving["variant"]) == [0, 1]  # one strike each
    return drum, head, table.iloc[0], [(moving.iloc[v], forces[v]) for v in range(2)], force_rate


def test_a_strike_on_the_moving_head_is_the_point_mass_on_its_modes(strikes):
    """Centre and off-centre strikes on the coupled head: peak force, first-contact impulse and
    duration within 1 % of scipy's point mass on the modes, each differing from the still head's
    by more than that (the test can tell the head's motion apart)."""
    drum, head, still, rows, force_rate = strikes
    omega = np.sqrt(2.0 * MASS * -GRAVITY[2] * COM * (1.0 - np.cos(THETA0)) / pivot_inertia())
    k = float(effective_stiffness(drum.head_stiffness, pendulum().sticks[0].tip_stiffness))
    for (row, window), r in zip(rows, (0.0, OFF_CENTRE)):
        assert row["r"] == pytest.approx(r, abs=1e-3) and row["surface"] == "head"
        peak, impulse, duration = point_mass_on_modes(head, row["r"], row["theta"], pivot_inertia() / LENGTH**2, k,
                                                      drum.head_damping, omega * LENGTH)
        first = window[: int(round(row["duration"] * force_rate))]
        assert row["velocity"] == pytest.approx(omega * LENGTH, rel=0.005)
        assert row["peak_force"] == pytest.approx(peak, rel=TOLERANCE)
        assert first.sum() / force_rate == pytest.approx(impulse, rel=TOLERANCE)
        assert row["duration"] == pytest.approx(duration, rel=TOLERANCE)
        assert abs(still["peak_force"] / peak - 1.0) > 2 * TOLERANCE
        assert abs(still["duration"] / duration - 1.0) > 2 * TOLERANCE
