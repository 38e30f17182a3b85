"""Captured gestures play true: strikes found from the impact itself on capture-like takes (sideways strokes,
compliant rebounds, spread lowest points, chatter, noise, gaps, 100-250 Hz), generated from the physics of a
stroke by capture_fixtures.py."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from capture_fixtures import LEGATO, STACCATO, generate_take

from warp_percussion.mocap import MocapWarning, fill_gaps, find_strikes

#: Contact level (tip centre) of the fixtures' head [m]: the timpano's, a mallet's felt radius above it.
HEAD = np.array([0.62, -0.12, 0.878])
#: Detected impact vs the generated lowest point [s]: the V's corner of a compliant contact may lag it.
IMPACT_TIME_TOLERANCE = 0.010


def filled(take) -> np.ndarray:
    """The take's marker with its gaps filled, as a reader would give it, shape (frames, 3)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MocapWarning)
        return fill_gaps(take.tip[:, None], take.rate, names=["tip"], max_gap=10, source="fixture")[:, 0]


@pytest.mark.parametrize("style, rate, seed", [(STACCATO, 250.0, 1), (STACCATO, 100.0, 2), (LEGATO, 250.0, 3),
                                               (LEGATO, 120.0, 4)], ids=["staccato-250", "staccato-100",
                                                                         "legato-250", "legato-120"])
def test_every_captured_stroke_is_found_with_or_without_the_head_plane(style, rate, seed):
    """Strokes arriving sideways (vertical 0.15-0.7 m/s) or along the normal, decelerated at 100-250 m/s², their
    lowest points spread over 4 cm, with chatter, noise and gaps: each is found once, within 10 ms, with or
    without the head height (then within 3 cm of it), and its approach speed within 20 %."""
    take = generate_take(style, head=HEAD, strokes=8, rate=rate, seed=seed)
    tip = filled(take)
    for head_height in (None, HEAD[2]):
        strikes = find_strikes(tip, rate, head_height=head_height, height_tolerance=0.03)
        assert strikes.times.size == take.impact_time.size
        assert np.abs(strikes.times - take.impact_time).max() <= IMPACT_TIME_TOLERANCE
        speed, truth = np.linalg.norm(strikes.velocities, axis=1), np.linalg.norm(take.approach_velocity, axis=1)
        assert np.abs(speed / truth - 1.0).max() <= 0.2
    assert take.approach_velocity[:, 2].max() < 0.0 and (style is LEGATO or -take.approach_velocity[:, 2].max() <= 0.7)


def test_a_turn_in_the_air_and_a_pause_are_not_strikes():
    """A stroke that turns 5 cm above the head at 0.6 m/s each way (8 m/s²) and a held pause give no strike."""
    rate = 250.0
    t = np.arange(int(2.0 * rate)) / rate
    z = HEAD[2] + 0.05 + 0.05 * (1.0 + np.cos(2.0 * np.pi * 2.0 * t))  # lowest 5 cm up, 0.63 m/s at most
    z[t > 1.2] = z[int(1.2 * rate)]
    tip = np.column_stack((np.full_like(t, HEAD[0]), 0.3 * t, z))
    tip += np.random.default_rng(0).normal(0.0, 3e-4, tip.shape)
    assert find_strikes(tip, rate).times.size == 0
