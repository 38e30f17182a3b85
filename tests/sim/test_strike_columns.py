"""Every column of the strike table, recomputed from the recorded trajectories by a path of its own.

The run (``tests/sim/recorded_runs.py``: two hands, two variants, one sub-step per step, every step
recorded) lets the test see every state the kernel stepped through: frame ``k`` holds the state at
``k·dt`` and the contact force applied over step ``k``. From those alone (the tip centres, joint
speeds and contact forces, not the kernel's events) the test finds each strike's contacts, their
onset, place, speed, forces and bounces, matches them to the intended strikes by brute force, and
requires the table (:func:`warp_percussion.sim.strikes.strike_table` and ``match_strikes``) to
hold the same numbers, column by column.
"""

import numpy as np
import pytest

from tests.sim.recorded_runs import two_hands_run
from warp_percussion.sim.kinematics import forward_kinematics
from warp_percussion.sim.strikes import MATCH_WINDOW, STRIKE_COLUMNS

EPSILON = 1.0e-3
"""Time [s] of the central difference along the joint velocity that gives the tip's velocity."""


def head_axes(normal):
    """The head's in-plane axes ``u`` (world +x projected onto the plane, or +y for a normal along x)
    and ``v = n × u``, built here from the normal alone."""
    normal = np.asarray(normal, dtype=np.float64)
    seed = np.array([0.0, 1.0, 0.0]) if abs(normal[0]) > 0.9 else np.array([1.0, 0.0, 0.0])
    u = seed - (seed @ normal) * normal
    u /= np.linalg.norm(u)
    return u, np.cross(normal, u)


def contact_events(force_n: np.ndarray, dt: float, merge_gap: float) -> list[list[tuple[int, int]]]:
    """Runs of frames with a normal force, grouped into strikes: a run that starts within
    ``merge_gap`` [s] of the end of the previous one is a bounce of the same strike. Each strike
    is its list of ``(first, last)`` frames (inclusive)."""
    touching = np.flatnonzero(force_n > 0)
    if touching.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(touching) > 1)
    runs = list(zip(touching[np.r_[0, breaks + 1]], touching[np.r_[breaks, touching.size - 1]]))
    events = [[runs[0]]]
    for first, last in runs[1:]:
        if first * dt - (events[-1][-1][1] + 1) * dt > merge_gap + 1e-9:
            events.append([(first, last)])
        else:
            events[-1].append((first, last))
    return events


def expected_table(result) -> list[dict]:
    """The strike table's rows recomputed from ``result.trajectories``, ordered by variant then onset."""
    trajectories = result.trajectories
    dt = float(result.info["dt"])
    assert result.info["contact_substeps"] == 1 and result.info["record_rate"] == 1.0 / dt
    merge_gap = float(result.scenario.sim.merge_gap)
    rows = []
    for v in range(result.variant_count):
        character, drum = result.characters[v], result.drums[v]
        u, w = head_axes(drum.normal)
        reference = result.references[result.reference_index[v]]
        found = []
        for h in range(character.hand_count):
            tip_radius = character.sticks[h].tip_radius
            force_n = trajectories["contact_force"][v, :, h] @ drum.normal
            for runs in contact_events(force_n, dt, merge_gap):
                onset = runs[0][0]
                frames = np.concatenate([np.arange(a, b + 1) for a, b in runs])
                centre = trajectories["tip"][v, onset, h].astype(np.float64)
                x, y = (centre - drum.center) @ u, (centre - drum.center) @ w
                q, qd = trajectories["q"][v, onset].astype(np.float64), trajectories["qd"][v, onset].astype(np.float64)
                ahead, behind = forward_kinematics(character, np.stack([q + EPSILON * qd, q - EPSILON * qd])).tip[:, h]
                tip_velocity = (ahead - behind) / (2.0 * EPSILON)
                # the onset: the crossing of the head plane, back from the first frame in contact by
                # the tip's depth over its approach speed (at most one step)
                depth = tip_radius - (centre - drum.center) @ drum.normal
                approach = -tip_velocity @ drum.normal
                lead = min(depth / approach, dt) if approach > 0 else 0.0
                # the rim: a tube of radius rim_radius around the circle of radius R + rim_radius,
                # rim_height above the plane; the head strikes here never come within its reach
                local = (trajectories["tip"][v, frames, h] - drum.center) @ np.stack([u, w, drum.normal]).T
                ring = np.hypot(local[:, 0], local[:, 1]) - (drum.radius + drum.rim_radius)
                rim_touched = np.hypot(ring, local[:, 2] - drum.rim_height) < drum.rim_radius + tip_radius
                found.append({
                    "variant": v, "hand": h, "surface": "rim" if rim_touched.any() else "head",
                    "time": onset * dt - lead, "x": x, "y": y, "r": abs(complex(x, y)), "theta": np.angle(complex(x, y)),
                    "world": centre - tip_radius * drum.normal, "velocity": -tip_velocity @ drum.normal,
                    "peak_force": force_n[frames].max(), "impulse": force_n[frames].sum() * dt,
                    "duration": (runs[0][1] - runs[0][0] + 1) * dt, "bounces": len(runs) - 1,
                })
        for row in found:  # brute force: the same hand's intended strike nearest in time
            strikes = reference.strikes
            mine = np.flatnonzero(strikes.hand == row["hand"])
            gaps = np.abs(strikes.time[mine] - row["time"])
            nearest = mine[np.argmin(gaps)]
            window = min(MATCH_WINDOW, 0.5 * np.diff(strikes.time[mine]).min())
            row["intended"] = int(nearest) if gaps.min() <= window else -1
            if row["intended"] >= 0:
                point = strikes.position[nearest] - drum.center
                row["intended_time"] = strikes.time[nearest]
                row["time_error"] = row["time"] - strikes.time[nearest]
                row["position_error"] = np.hypot(row["x"] - point @ u, row["y"] - point @ w)
                row["intended_velocity"] = strikes.velocity[nearest]
                row["velocity_ratio"] = row["velocity"] / strikes.velocity[nearest]
        rows += sorted(found, key=lambda row: row["time"])
    return rows


@pytest.fixture(scope="module")
def tables():
    result = two_hands_run(1)
    return result, result.strikes, expected_table(result)


def column(expected, name):
    return np.array([row.get(name, np.nan) for row in expected])


def test_the_run_has_a_strike_per_intended_strike_of_each_hand(tables):
    """The recorded contacts are four strikes per variant, alternating hands (R L R L), each
    matched to its intended strike, and the table has exactly those rows and columns."""
    result, table, expected = tables
    assert list(table.columns) == list(STRIKE_COLUMNS)
    assert len(table) == len(expected) == 8
    assert list(column(expected, "hand")) == [0, 1, 0, 1] * 2
    assert list(column(expected, "intended")) == [0, 1, 2, 3] * 2
    for name in ("variant", "hand", "intended", "bounces"):
        np.testing.assert_array_equal(table[name], column(expected, name), err_msg=name)
    assert list(table["surface"]) == [row["surface"] for row in expected]


def test_onset_duration_forces_and_bounces_are_the_recorded_contacts(tables):
    """Onset: the head-plane crossing, depth / approach speed before the first frame with a contact
    force; duration: its first unbroken run; peak force and impulse: the maximum and the sum·dt of
    the normal force over the strike's frames."""
    _, table, expected = tables
    np.testing.assert_allclose(table["time"], column(expected, "time"), rtol=0, atol=1e-6)
    np.testing.assert_allclose(table["duration"], column(expected, "duration"), rtol=0, atol=1e-6)
    np.testing.assert_allclose(table["peak_force"], column(expected, "peak_force"), rtol=1e-5)
    np.testing.assert_allclose(table["impulse"], column(expected, "impulse"), rtol=1e-4)


def test_place_is_the_tip_at_the_first_contact_in_head_polar_and_world_coordinates(tables):
    """``x``, ``y``: the recorded tip centre at the first frame in contact on the head's own axes; ``r``, ``θ``: the
    same point as the modulus and argument of ``x + iy``; ``world_*``: the contact point, a tip
    radius below the centre along the head normal."""
    _, table, expected = tables
    for name in ("x", "y", "r", "theta"):
        np.testing.assert_allclose(table[name], column(expected, name), rtol=0, atol=1e-6, err_msg=name)
    assert np.ptp(np.sign(table["y"])) == 2  # the two hands land either side of the u axis
    world = np.stack([row["world"] for row in expected])
    np.testing.assert_allclose(table[["world_x", "world_y", "world_z"]].to_numpy(), world, rtol=0, atol=1e-6)


def test_velocity_is_the_tips_speed_toward_the_head_at_the_first_contact(tables):
    """``velocity``: the tip's speed along −n at the first frame in contact, from the recorded joint speeds through
    a central difference of forward kinematics (not the kernel's Jacobian)."""
    _, table, expected = tables
    np.testing.assert_allclose(table["velocity"], column(expected, "velocity"), rtol=3e-4)


def test_match_columns_are_the_nearest_intended_strike_of_the_same_hand(tables):
    """``intended_time``, ``time_error`` (onset − intended), ``position_error`` (head-plane distance
    to the intended point), ``intended_velocity`` and ``velocity_ratio`` of the brute-force match."""
    _, table, expected = tables
    for name in ("intended_time", "time_error", "intended_velocity"):
        np.testing.assert_allclose(table[name], column(expected, name), rtol=0, atol=1e-6, err_msg=name)
    np.testing.assert_allclose(table["position_error"], column(expected, "position_error"), rtol=0, atol=1e-6)
    np.testing.assert_allclose(table["velocity_ratio"], column(expected, "velocity_ratio"), rtol=3e-4)
    assert (table["position_error"] > 1e-3).all()  # a real distance, not a vanishing one
