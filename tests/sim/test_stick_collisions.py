"""The stick–stick check: the segment distance against scipy's bounded minimiser on random pairs,
a stick that passes through the other between two recorded frames counted as a crossing (its
frames alone never come closer than the radii), a stick passing over the other at a clearance
reported with that clearance, and each variant's closest approach."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from warp_percussion.sim.collisions import find_stick_collisions, segment_distance

RADIUS = 0.00725


def test_segment_distance_is_the_least_distance_scipy_finds():
    """200 random segment pairs (parallel, crossing, end to end): the closed form equals the least
    distance found by L-BFGS-B over both segments' parameters in [0, 1]² from nine starts."""
    rng = np.random.default_rng(3)
    p0, p1, q0, q1 = rng.normal(size=(4, 200, 3)) * 0.2
    q1[:20] = q0[:20] + (p1[:20] - p0[:20])  # parallel pairs
    ours = segment_distance(p0, p1, q0, q1)
    for k in range(200):
        def gap(x, k=k):
            return float(np.linalg.norm(p0[k] + x[0] * (p1[k] - p0[k]) - q0[k] - x[1] * (q1[k] - q0[k])))
        best = min(minimize(gap, [a, b], bounds=[(0, 1), (0, 1)], method="L-BFGS-B").fun
                   for a in (0.0, 0.5, 1.0) for b in (0.0, 0.5, 1.0))
        assert ours[k] == pytest.approx(best, abs=1e-6)


def _sticks(heights) -> tuple[np.ndarray, np.ndarray]:
    """Stick 0 along x at z = 0; stick 1 along y above its middle at each frame's height [m]:
    tip and butt, shape (1, frames, 2, 3)."""
    f = len(heights)
    tip, butt = np.zeros((1, f, 2, 3)), np.zeros((1, f, 2, 3))
    butt[0, :, 0], tip[0, :, 0] = [-0.2, 0.0, 0.0], [0.2, 0.0, 0.0]
    butt[0, :, 1, 1], tip[0, :, 1, 1] = -0.2, 0.2
    butt[0, :, 1, 2] = tip[0, :, 1, 2] = heights
    return tip, butt


def test_a_stick_that_passes_through_between_frames_is_a_crossing():
    """Stick 1 drops from 3 cm above stick 0 to 3 cm below it in one frame: no frame has the shafts
    closer than the two radii (6 cm apart either side), yet it is one episode, at the axes' meeting
    (distance 0, clearance minus the radii). Dropping to 3 cm above the other (no pass) is none, with
    its clearance."""
    time = np.arange(4) * 0.01
    tip, butt = _sticks([0.05, 0.03, -0.03, -0.05])
    found = find_stick_collisions(time, tip, butt, [RADIUS, RADIUS])
    assert found.count.tolist() == [1]
    assert found.events["min_distance"].iloc[0] == 0.0 and found.events["start_time"].iloc[0] == pytest.approx(0.02)
    assert found.closest[0] == pytest.approx(-2 * RADIUS)
    tip, butt = _sticks([0.05, 0.04, 0.03, 0.03])
    clear = find_stick_collisions(time, tip, butt, [RADIUS, RADIUS])
    assert clear.count.tolist() == [0] and clear.closest[0] == pytest.approx(0.03 - 2 * RADIUS)


def test_sliding_past_an_end_is_no_crossing():
    """Stick 1 moves sideways past stick 0's end, 3 cm below its height to 3 cm above: the closest
    points sit at an end, so the turn of the vector between them is no pass-through."""
    time = np.arange(2) * 0.01
    tip, butt = _sticks([-0.03, 0.03])
    tip[0, :, 1, 0] = butt[0, :, 1, 0] = [0.25, 0.3]  # beyond stick 0's tip at x = 0.2
    found = find_stick_collisions(time, tip, butt, [RADIUS, RADIUS])
    assert found.count.tolist() == [0] and found.closest[0] > 0.04
