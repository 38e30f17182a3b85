"""The strike table: the kernel's strike events as rows, matched to the reference's intended strikes."""

from __future__ import annotations

import numpy as np

from ..bodies.drum import Drum
from ..bodies.reference import Reference

__all__ = ["MATCH_WINDOW", "STRIKE_COLUMNS", "STRIKE_UNITS", "match_strikes", "strike_table"]

STRIKE_COLUMNS = (
    "variant", "hand", "surface", "time", "x", "y", "r", "theta", "world_x", "world_y", "world_z", "velocity",
    "peak_force", "impulse", "duration", "bounces", "intended", "intended_time", "time_error", "position_error",
    "intended_velocity", "velocity_ratio",
)
"""Columns of the strike table, one row per event: ``variant``, ``hand`` (0 right, 1 left),
``surface`` ("head" | "rim"), ``time`` [s] onset, head coordinates ``x``, ``y`` [m] and polar
``r`` [m], ``theta`` [rad] of the contact at the onset, its world point ``world_*`` [m],
``velocity`` [m/s] toward the head at the onset, ``peak_force`` [N], ``impulse`` [N·s],
``duration`` [s] of the first continuous contact, ``bounces`` (re-contacts merged in),
``intended`` (index of the matched intended strike of the variant's reference, −1 if none),
``intended_time`` [s], ``time_error`` [s] (onset − intended) and ``position_error`` [m] (distance
in the head plane to the intended point), ``intended_velocity`` [m/s] (the intended, e.g. captured,
approach speed along the head normal) and ``velocity_ratio`` (``velocity`` / ``intended_velocity``);
NaN where unmatched or the intended speed is unknown."""
STRIKE_UNITS = {
    "time": "s", "x": "m", "y": "m", "r": "m", "theta": "rad", "world_x": "m", "world_y": "m", "world_z": "m",
    "velocity": "m/s", "peak_force": "N", "impulse": "N*s", "duration": "s", "intended_time": "s",
    "time_error": "s", "position_error": "m", "intended_velocity": "m/s",
}
"""Units of the physical columns of :data:`STRIKE_COLUMNS` (the others are counts, indices or labels)."""

MATCH_WINDOW = 0.1
"""Largest |onset − intended time| [s] for an event to match an intended strike (also capped at
half the spacing of the hand's intended strikes)."""


def strike_table(out, drums: list[Drum]):
    """Flatten a :class:`~warp_percussion.sim.simulator.SimOutput`'s events into a table.

    Returns ``(table, forces)``: a pandas DataFrame with :data:`STRIKE_COLUMNS` (the match columns
    unfilled) ordered by variant then onset, and the force windows (strike_count, window_length).
    """
    import pandas as pd

    variant = np.repeat(np.arange(out.event_count.size), out.event_count)
    first = np.cumsum(out.event_count) - out.event_count  # each variant's first row
    slot = np.arange(variant.size) - first[variant]
    e = out.events[variant, slot]
    forces = out.force_window[variant, slot].astype(np.float32)
    point = np.asarray(e["point"], dtype=np.float64).reshape(-1, 3)
    x, y = e["x"].astype(np.float64), e["y"].astype(np.float64)
    table = pd.DataFrame({
        "variant": variant.astype(np.int64),
        "hand": e["hand"].astype(np.int64),
        "surface": np.where(e["surface"] == 1, "rim", "head"),
        "time": e["onset"].astype(np.float64),
        "x": x,
        "y": y,
        "r": np.hypot(x, y),
        "theta": np.arctan2(y, x),
        "world_x": point[:, 0],
        "world_y": point[:, 1],
        "world_z": point[:, 2],
        "velocity": e["velocity"].astype(np.float64),
        "peak_force": e["peak_force"].astype(np.float64),
        "impulse": e["impulse"].astype(np.float64),
        "duration": e["duration"].astype(np.float64),
        "bounces": e["bounces"].astype(np.int64),
        "intended": np.full(variant.size, -1, np.int64),
        "intended_time": np.full(variant.size, np.nan),
        "time_error": np.full(variant.size, np.nan),
        "position_error": np.full(variant.size, np.nan),
        "intended_velocity": np.full(variant.size, np.nan),
        "velocity_ratio": np.full(variant.size, np.nan),
    })
    order = np.lexsort((table["time"].to_numpy(), table["variant"].to_numpy()))
    return table.iloc[order].reset_index(drop=True), forces[order]


def match_strikes(table, references: list[Reference], reference_index: np.ndarray, drums: list[Drum]):
    """Fill the match columns: each intended strike takes at most one event of the same hand and
    each event at most one intended strike, closest onsets first, within :data:`MATCH_WINDOW`."""
    table = table.copy()
    intended_col = table["intended"].to_numpy().copy()
    intended_time = table["intended_time"].to_numpy().copy()
    time_error = table["time_error"].to_numpy().copy()
    position_error = table["position_error"].to_numpy().copy()
    intended_velocity = table["intended_velocity"].to_numpy().copy()
    variants = table["variant"].to_numpy()
    hands = table["hand"].to_numpy()
    onsets = table["time"].to_numpy()
    xy = table[["x", "y"]].to_numpy()
    starts = np.searchsorted(variants, np.arange(len(reference_index) + 1))
    for v in range(len(reference_index)):
        rows = np.arange(starts[v], starts[v + 1])
        s = references[reference_index[v]].strikes
        if rows.size == 0 or s.count == 0:
            continue
        target_xy = drums[v].head_coordinates(s.position)[:, :2]
        for hand in np.unique(s.hand):
            want = np.flatnonzero(s.hand == hand)
            have = rows[hands[rows] == hand]
            if have.size == 0:
                continue
            spacing = np.diff(np.sort(s.time[want]))
            window = min(MATCH_WINDOW, 0.5 * spacing.min()) if spacing.size else MATCH_WINDOW
            gap = np.abs(onsets[have][:, None] - s.time[want][None, :])
            taken_rows, taken_want = set(), set()
            for flat in np.argsort(gap, axis=None, kind="stable"):
                i, j = np.unravel_index(flat, gap.shape)
                if gap[i, j] > window:
                    break
                if i in taken_rows or j in taken_want:
                    continue
                taken_rows.add(i)
                taken_want.add(j)
                row, k = have[i], want[j]
                intended_col[row] = k
                intended_time[row] = s.time[k]
                time_error[row] = onsets[row] - s.time[k]
                position_error[row] = float(np.linalg.norm(xy[row] - target_xy[k]))
                intended_velocity[row] = s.velocity[k]
    table["intended"] = intended_col
    table["intended_time"] = intended_time
    table["time_error"] = time_error
    table["position_error"] = position_error
    table["intended_velocity"] = intended_velocity
    table["velocity_ratio"] = table["velocity"].to_numpy() / intended_velocity
    return table
