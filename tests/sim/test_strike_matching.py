"""Matching strike events to intended strikes, on hand-made tables whose right answer is known."""

from __future__ import annotations

import numpy as np
import pandas as pd

from warp_percussion.bodies.drum import load_drum
from warp_percussion.bodies.reference import IntendedStrikes, Reference
from warp_percussion.sim.strikes import MATCH_WINDOW, STRIKE_COLUMNS, match_strikes


def _reference(times, hands) -> Reference:
    """A still reference whose intended strikes are at ``times`` [s] by ``hands``."""
    times = np.asarray(times, float)
    strikes = IntendedStrikes(time=times, position=np.tile([0.1, 0.0, 0.8], (times.size, 1)),
                              hand=np.asarray(hands, np.int32), velocity=np.full(times.size, 2.0))
    return Reference(rate=100.0, q=np.zeros((300, 8)), tip=np.zeros((300, 2, 3)), strikes=strikes)


def _table(variants, hands, times) -> pd.DataFrame:
    """A strike table as :func:`strike_table` leaves it: the match columns unfilled."""
    k = len(times)
    columns = {c: np.zeros(k) for c in STRIKE_COLUMNS}
    columns.update(variant=np.asarray(variants, np.int64), hand=np.asarray(hands, np.int64),
                   time=np.asarray(times, float), velocity=np.full(k, 1.0), intended=np.full(k, -1),
                   **{c: np.full(k, np.nan) for c in ("intended_time", "time_error", "position_error",
                                                       "intended_velocity", "velocity_ratio")})
    return pd.DataFrame(columns)[list(STRIKE_COLUMNS)]


def test_each_intended_strike_takes_its_closest_event_once_per_variant():
    """Two variants share one reference and each gets its own matches; of two events near one strike the
    closer takes it and the other stays extra; an event of the other hand, or beyond the window, stays
    unmatched; the time error is the onset minus the intended time."""
    reference = _reference([0.5, 1.0, 1.5, 0.7], [0, 0, 0, 1])
    drum = load_drum("snare")
    table = _table(
        variants=[0, 0, 0, 0, 1, 1, 1],
        hands=[0, 0, 0, 1, 0, 0, 1],
        times=[0.505, 0.992, 1.01, 1.0, 0.52, 1.498, 0.7 + MATCH_WINDOW + 0.01],
    )
    out = match_strikes(table, [reference], np.zeros(2, np.int32), [drum, drum])
    assert out["intended"].tolist() == [0, 1, -1, -1, 0, 2, -1]
    np.testing.assert_allclose(out["time_error"].to_numpy()[[0, 1, 4, 5]], [0.005, -0.008, 0.02, -0.002], atol=1e-12)
    assert out["intended_velocity"].isna().tolist() == [False, False, True, True, False, False, True]


def test_the_window_shrinks_to_half_the_spacing_of_the_hands_strikes():
    """Strikes 80 ms apart match only within 40 ms (half the spacing of that hand's strikes, capped at
    MATCH_WINDOW): an event 45 ms after the first (35 ms before the second) takes the second, a later event
    39 ms after the second finds it taken and stays extra, and an event 35 ms after the first takes it. Events
    45 ms from a strike, which the full window would match, stay extra: one 45 ms before the first, and one
    45 ms after it whose other candidate, the second, goes to an event 2 ms from it."""
    reference = _reference([1.0, 1.08], [0, 0])
    drum = load_drum("snare")
    out = match_strikes(_table([0, 0], [0, 0], [1.045, 1.119]), [reference], np.zeros(1, np.int32), [drum])
    assert out["intended"].tolist() == [1, -1]
    out = match_strikes(_table([0], [0], [1.035]), [reference], np.zeros(1, np.int32), [drum])
    assert out["intended"].tolist() == [0]
    out = match_strikes(_table([0, 0, 0], [0, 0, 0], [0.955, 1.045, 1.078]), [reference], np.zeros(1, np.int32), [drum])
    assert out["intended"].tolist() == [-1, -1, 1]
