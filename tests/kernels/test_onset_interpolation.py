"""A strike's onset is the surface crossing inside its first contact sub-step, not the sub-step.

The pendulum of tests/sim/test_contact.py swings into a vertical head set back by a quarter of the
distance the tip covers in a sub-step at a time, so its first contact sub-step starts at four
phases of the crossing. scipy's ODE of the swing from the recorded state 5 ms before gives each
crossing (as tests/sim/test_contact.py's contact interval does): the onset must be it within
a small fraction of a sub-step at every phase, while the force window stays on the grid (its
sample 0 is the first contact sub-step, ``lead`` after the onset).
"""

import numpy as np
from scipy.integrate import solve_ivp

from tests.sim.test_contact import COM, LENGTH, MASS, PIVOT, THETA0, TIP_RADIUS, pivot_inertia, swing
from warp_percussion.bodies.character import GRAVITY
from warp_percussion.bodies.drum import load_drum
from warp_percussion.sim.strikes import strike_table

SUBSTEPS = 4
"""Contact sub-steps per 1 ms step: a coarse 0.25 ms grid, so that the phase is large."""


def crossing(setback: float, time: float, q: float, qd: float) -> float:
    """Time [s] the pendulum's tip sphere, at angle ``q`` [rad] and rate ``qd`` [rad/s] at ``time``
    [s], first reaches the head plane ``setback`` [m] past the bottom of the swing: the swing's ODE,
    free until then."""
    inertia = pivot_inertia()

    def rhs(t, y):
        return [y[1], MASS * GRAVITY[2] * COM * np.sin(y[0]) / inertia]

    def touch(t, y):
        return LENGTH * np.sin(y[0]) - setback

    touch.terminal, touch.direction = True, 1
    sol = solve_ivp(rhs, (time, time + 0.05), [q, qd], events=touch, rtol=1e-12, atol=1e-14, max_step=1e-5)
    return float(sol.t_events[0][0])


def test_the_onset_is_the_odes_crossing_at_every_phase_of_the_sub_step():
    """At four setbacks a quarter of a sub-step's travel apart, |onset − crossing| < 1 % of a
    sub-step (the first contact sub-step alone is up to a whole sub-step late), the lead is the
    distance to that sub-step and covers the phases, and window sample 0 is its positive force."""
    h = 1.0e-3 / SUBSTEPS
    speed = LENGTH * np.sqrt(2.0 * MASS * -GRAVITY[2] * COM * (1.0 - np.cos(THETA0)) / pivot_inertia())
    errors, leads = [], []
    for k in range(4):
        setback = k / 4.0 * speed * h
        drum = load_drum("snare", center=PIVOT + np.array([-TIP_RADIUS - setback, 0.0, -LENGTH]),
                         normal=(1.0, 0.0, 0.0), head_damping=0.2, friction=0.0)
        out, _ = swing(drum, substeps=SUBSTEPS)
        table, forces = strike_table(out, [drum])
        first = table.iloc[0]
        event = out.events[0, 0]
        grid = (float(event["onset"]) + float(event["lead"])) / h
        assert abs(grid - round(grid)) < 1e-2 and 0.0 <= event["lead"] <= h  # sample 0 is on the grid
        assert forces[0, 0] > 0.0
        touching = np.linalg.norm(out.recording["contact_force"][0, :, 0], axis=-1) > 0
        frame = int(np.argmax(touching)) - 5  # recorded at 1 kHz: frame k is the state at k ms
        recorded = out.recording["q"][0, frame, 0], out.recording["qd"][0, frame, 0]
        errors.append(first["time"] - crossing(setback, frame * 1.0e-3, *recorded))
        leads.append(float(event["lead"]))
    errors, leads = np.array(errors) / h, np.array(leads) / h
    assert np.abs(errors).max() < 0.01, errors
    assert np.ptp(leads) > 0.5, leads  # the four first contact sub-steps met the crossing at different phases
    assert np.abs(errors + leads).max() > 0.5  # so the sub-step alone would be this far off
