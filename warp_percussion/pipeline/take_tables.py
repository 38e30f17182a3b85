"""A played take's tables: one row per note, one per strike, and the take's figures (docs/play.md §5)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..score.notes import LIMBS

if TYPE_CHECKING:  # the tables read a played take; play builds them (no import cycle at run time)
    from ..bodies.kit import Kit
    from .play import TakeResult

__all__ = ["MATCH_WINDOW", "SPEED_TOLERANCE", "motion_table", "notes_table", "per_note", "strikes_table",
           "take_summary"]

MATCH_WINDOW = 0.010
"""A strike matches a note of the same piece within this [s] (the onset F1's window)."""

SPEED_TOLERANCE = 0.10
"""A note's impact speed is on target within this relative error."""


def per_note(values: np.ndarray, note_strike: np.ndarray) -> np.ndarray:
    """A strikes column ``values`` (k,) at each note's strike ``note_strike`` (n,) (−1: none): (n,)
    float64, NaN where a note has no strike."""
    out = np.full(note_strike.shape[0], np.nan)
    has = note_strike >= 0
    out[has] = values[note_strike[has]]
    return out


def strikes_table(result: TakeResult):
    """``strikes.parquet``'s rows: every strike of the take (pandas DataFrame)."""
    import pandas as pd

    s = result.strikes
    note_index = np.full(s["time"].shape[0], -1, np.int64)
    has = result.note_strike >= 0
    own = result.take.leading
    note_index[result.note_strike[has & own]] = np.flatnonzero(has & own)
    return pd.DataFrame({
        "time": s["time"], "piece": s["piece"].astype(str), "limb": np.array(LIMBS)[s["limb"]],
        "impact_speed": s["impact_speed"], "x": s["x"], "y": s["y"], "z": s["z"], "peak_force": s["peak_force"],
        "impulse": s["impulse"], "duration": s["duration"], "bounces": s["bounces"], "rim": s["rim"],
        "note_index": pd.array(np.where(note_index >= 0, note_index, None), dtype="Int64"),
    })


def notes_table(result: TakeResult):
    """``notes.parquet``'s rows: one per input note (pandas DataFrame)."""
    import pandas as pd

    t, s = result.take, result.strikes
    has = result.note_strike >= 0
    strike_time = per_note(s["time"], result.note_strike)
    impact = per_note(s["impact_speed"], result.note_strike)
    limb = np.array(list(LIMBS) + [None], dtype=object)[t.limb]
    return pd.DataFrame({
        "time": t.score.time, "note": t.score.note.astype(np.int64), "velocity": t.score.velocity.astype(np.int64),
        "piece": pd.array(t.piece_name, dtype="string"), "articulation": pd.array(t.articulation, dtype="string"),
        "limb": pd.array(limb, dtype="string"), "played": has,
        "strike_time": strike_time, "time_error": strike_time - t.score.time,
        "target_speed": np.where(t.piece >= 0, t.target_speed, np.nan), "impact_speed": impact,
        "reason": pd.array(np.where(has, None, np.where(t.reason == None, "no strike", t.reason)),  # noqa: E711
                           dtype="string"),
    })


def take_summary(result: TakeResult) -> dict:
    """A take's counts and figures (``summary.json``): precision / recall / F1 of strikes against
    notes at ±10 ms (same piece, one to one: each note's own stroke's strike), timing and speed errors."""
    t, s = result.take, result.strikes
    stroke = t.leading  # notes merged into one stroke count once
    has = result.note_strike >= 0
    error = per_note(s["time"], result.note_strike) - t.score.time
    hit = stroke & has & (np.abs(np.nan_to_num(error, nan=1.0)) <= MATCH_WINDOW)
    notes, strikes = int(stroke.sum()), int(s["time"].shape[0])
    tp = int(hit.sum())
    precision = tp / strikes if strikes else 0.0
    recall = tp / notes if notes else 0.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    speed_error = per_note(s["impact_speed"], result.note_strike) / t.target_speed - 1.0
    within = stroke & has & (np.abs(np.nan_to_num(speed_error, nan=1.0)) <= SPEED_TOLERANCE)
    abs_error, abs_speed = np.abs(error[stroke & has]), np.abs(speed_error[stroke & has])
    reasons = t.reason[stroke & (t.limb < 0)]
    unplayable = {str(r): int(c) for r, c in zip(*np.unique(reasons.astype(str), return_counts=True))} if len(
        reasons) else {}

    def q(values, p):
        return float(np.percentile(values, p)) if values.size else None

    return {
        "take": t.name, "source": t.score.source, "note_map": t.map_name, "duration": float(t.score.duration),
        "notes": int(t.count), "strokes": notes, "played": int((stroke & (t.limb >= 0)).sum()),
        "struck": int((stroke & has).sum()), "matched": tp, "strikes": strikes, "extra": strikes - int((stroke & has).sum()),
        "unplayable": unplayable, "unplayable_count": int(sum(unplayable.values())),
        "unmapped": {str(k): v for k, v in sorted(t.unmapped.items())},
        "chokes": int(t.chokes.held.sum()), "unplayable_chokes": int((t.chokes.reason == "unplayable-choke").sum()),
        "ignored_chokes": {str(k): v for k, v in t.chokes.count("not a cymbal").items()},
        "precision": precision, "recall": recall, "f1": f1,
        "median_abs_time_error": q(abs_error, 50), "p95_abs_time_error": q(abs_error, 95),
        "median_abs_speed_error": q(abs_speed, 50), "p95_abs_speed_error": q(abs_speed, 95),
        "speed_within_10_percent": float(within.sum() / notes) if notes else 0.0,
        "stick_crossings": int(result.stick_crossings),
        "stick_clearance": float(result.stick_clearance) if np.isfinite(result.stick_clearance) else None,
        "rehearsal": result.passes,
    }


def motion_table(result: TakeResult, kit: Kit):
    """``motion.parquet``'s rows: the take's joint angles [rad], each limb's tip [m] and each plate's
    tilt [rad] at the motion rate (pandas DataFrame: ``time``, one column per joint, ``<limb>_x/_y/_z``,
    ``<plate>_tilt_u/_tilt_v``: the angles about the plate's rest axes u and v, docs/play.md "Options")."""
    import pandas as pd

    m = result.motion
    columns = {"time": m["time"]}
    columns.update({name: m["q"][:, i] for i, name in enumerate(kit.character.joint_names)})
    for limb, name in enumerate(LIMBS[: m["tip"].shape[1]]):
        for axis, suffix in enumerate("xyz"):
            columns[f"{name}_{suffix}"] = m["tip"][:, limb, axis]
    for p, piece in enumerate(kit.pieces):
        if piece.drum.plate_inertia > 0.0:
            for axis, suffix in enumerate("uv"):
                columns[f"{piece.name}_tilt_{suffix}"] = m["tilt"][:, p, axis]
    return pd.DataFrame(columns)
