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
    each event at most one intended strike, closest onsets first, within :data:`MATCH_WINDOW`.

    Vectorised over the batch: an event's candidates are the intended strikes of its variant's
    reference and hand on either side of its onset (the window is at most half their spacing, so
    no other can be within it); only the greedy pass over those candidate pairs loops.
    """
    table = table.copy()
    variants = table["variant"].to_numpy()
    hands = table["hand"].to_numpy()
    onsets = table["time"].to_numpy()
    intended = np.full(len(table), -1, np.int64)
    intended_time, time_error, position_error, intended_velocity = (np.full(len(table), np.nan) for _ in range(4))
    strikes = [r.strikes for r in references]
    first = np.concatenate([[0], np.cumsum([s.count for s in strikes])])  # each reference's first strike
    if len(table) and first[-1]:
        # every reference's intended strikes in one list, ordered by (reference, hand, time)
        ref_of = np.repeat(np.arange(len(strikes)), np.diff(first))
        hand_of = np.concatenate([s.hand for s in strikes]).astype(np.int64)
        time_of = np.concatenate([s.time for s in strikes]).astype(np.float64)
        order = np.lexsort((time_of, hand_of, ref_of))
        group_of = ref_of[order] * (int(hand_of.max()) + 1) + hand_of[order]  # (reference, hand) groups
        group_start = np.searchsorted(group_of, np.arange(group_of[-1] + 2))
        spacing = np.diff(time_of[order])
        same = np.diff(group_of) == 0
        window = np.full(group_start.size - 1, MATCH_WINDOW)
        np.minimum.at(window, group_of[1:][same], 0.5 * spacing[same])
        # each event's neighbours below and above its onset within its group
        group = reference_index[variants].astype(np.int64) * (int(hand_of.max()) + 1) + hands
        valid = (hands <= hand_of.max()) & (group < group_start.size - 1)
        group = np.where(valid, group, 0)
        lo, hi = group_start[group], group_start[group + 1]
        key = time_of[order]
        span = max(float(key.max()), float(onsets.max()), 0.0) + 1.0  # (group, time) as one ascending number
        above = np.searchsorted(group_of * span + key, group * span + onsets)
        rows, cands = [], []
        for shift in (-1, 0):
            c = above + shift
            ok = valid & (c >= lo) & (c < hi)
            rows.append(np.flatnonzero(ok))
            cands.append(c[ok])
        rows, cands = np.concatenate(rows), np.concatenate(cands)
        gap = np.abs(onsets[rows] - key[cands])
        keep = gap <= window[group[rows]]
        rows, cands, gap = rows[keep], cands[keep], gap[keep]
        k_of = order[cands] - first[ref_of[order[cands]]]  # index within its reference
        taken_rows, taken = set(), set()
        for i in np.lexsort((k_of, rows, gap)):  # closest first; ties by event row, then strike
            row = int(rows[i])
            strike = (int(variants[row]), int(order[cands[i]]))  # one event per variant takes a strike
            if row in taken_rows or strike in taken:
                continue
            taken_rows.add(row)
            taken.add(strike)
            intended[row] = k_of[i]
        matched = np.flatnonzero(intended >= 0)
        strike = first[reference_index[variants[matched]]] + intended[matched]
        position = np.concatenate([s.position for s in strikes]).astype(np.float64)[strike]
        velocity = np.concatenate([s.velocity for s in strikes]).astype(np.float64)[strike]
        intended_time[matched] = time_of[strike]
        time_error[matched] = onsets[matched] - time_of[strike]
        target = _head_coordinates(drums, variants[matched], position)
        position_error[matched] = np.linalg.norm(table[["x", "y"]].to_numpy()[matched] - target[:, :2], axis=1)
        intended_velocity[matched] = velocity
    table["intended"] = intended
    table["intended_time"] = intended_time
    table["time_error"] = time_error
    table["position_error"] = position_error
    table["intended_velocity"] = intended_velocity
    table["velocity_ratio"] = table["velocity"].to_numpy() / intended_velocity
    return table


def _head_coordinates(drums: list[Drum], variants: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Head coordinates [m] of world ``points`` (k, 3) on the drums of ``variants`` (k,): one
    frame per distinct drum."""
    out = np.empty_like(points)
    drum_ids = np.array([id(d) for d in drums], dtype=np.int64)[variants]
    for drum_id in np.unique(drum_ids):
        members = np.flatnonzero(drum_ids == drum_id)
        out[members] = drums[variants[members[0]]].head_coordinates(points[members])
    return out
