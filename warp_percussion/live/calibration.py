"""The live planner's calibration: each kit piece's time shift, learned from a short offline session
(docs/live.md "Calibration").

A live session cannot rehearse a note before it plays it, as ``play`` does; the body's lag and its speed
error are, though, mostly the piece's (the hi-hat high up lands early, the kick's pedal late). So a
calibration clip (:func:`calibration_clip`: six bars of a rock groove, the hi-hat in 8ths, 16ths and
triplets, on the ride, a tom fill, a loud one, each other piece and the hi-hat's pedal alone; not the music to be
played) is
played offline by a :class:`~warp_percussion.live.session.Session` as the live mode plays
(the same planner, latency and step), and each piece's strike − due times are fitted as ``a + b / v`` of the
note's target speed ``v`` [m/s] (soft strokes fall longer: the groove's soft hi-hat lands 4-6 ms early, a loud
one 1-2 ms): the piece's shift; a second pass with them applied adds its residuals (as a rehearsal's second
play). Cached per process by kit, mode,
latency and step. A speed scale learned the same way (median impact / target speed) made groove.mid's
speeds worse (median |ratio − 1| 0.041 → 0.078: the speed error follows the velocity and the context, not
the piece), so none is applied.
"""

from __future__ import annotations

import numpy as np

from ..bodies.kit import Kit, load_kit
from .session import MIN_SPEED, Session, session_take

__all__ = ["calibrate", "calibration_clip"]

BAR = 2.0
"""Seconds of one bar of the clip (120 bpm)."""
GROOVE = (
    # (piece, beats in the bar [1/8], velocities in turn): a rock groove at two dynamics, in 16ths and triplets,
    # on the ride, a tom fill, the toms and the crash at 127 and soft (the speeds of a loud fill, for the toms' b)
    [("hihat", range(8), (100, 70)), ("kick", (0, 4), (110,)), ("snare", (2, 6), (120,)), ("crash", (0,), (100,))],
    [("hihat", np.arange(0, 8, 0.5), (25, 8, 45, 12)), ("kick", (0, 3, 4), (80, 40)), ("snare", (2, 5.5, 6), (70, 25))],
    [("hihat", np.arange(0, 8, 2 / 3), (35, 15, 60)), ("kick", (0, 4), (100,)), ("snare", (2, 6), (110,))],
    [("ride", range(8), (90, 30)), ("kick", (0, 4, 5), (100, 55)), ("snare", (2, 3.5, 6), (105, 30))],
    [("tom_high", (0, 0.5), (90, 40)), ("tom_mid", (1, 1.5, 2), (95, 35, 85)), ("tom_floor", (3, 3.5, 4), (100, 45)),
     ("snare", (5, 5.5, 6, 6.5), (110, 20)), ("kick", (0, 4), (100,)), ("crash", (7,), (110,))],
    [("tom_high", (0, 0.75, 1.5), (127, 50)), ("tom_mid", (2, 2.75, 3.5), (127, 50)),
     ("tom_floor", (4, 4.75, 5.5), (127, 50)), ("crash", (3, 7), (127, 60)), ("kick", (0, 4, 6), (110,))],
)
"""The clip's bars where the kit has these pieces (the rock kit's names)."""
PASSES = 2
"""Offline plays: the first unrehearsed, the next with the calibration so far (their residuals added)."""
OUTLIER = 0.005
"""Errors further than this [s] from a piece's median are left out of its fit (a stroke that missed its note)."""

CHUNK_S = 0.005
"""Seconds of one offline step of the calibration: about a live block's (notes are planned between steps, so a
longer step would leave the strokes less time than live leaves them)."""


def calibration_clip(kit: Kit) -> list[tuple[float, str, int, str | None]]:
    """(time [s], piece, velocity, articulation) notes: the bars of :data:`GROOVE` on the pieces the kit has, then
    every other played piece of the kit alone and each stop (the hi-hat's pedal) on its own, four notes a bar at two
    velocities (a stop's eight, in 8ths at four: its fit spans the soft chicks too; articulation None: the piece's
    first)."""
    names = [p.name for p in kit.pieces if p.kind != "stop"]
    notes = []
    bars = [[part for part in bar if part[0] in names] for bar in GROOVE]
    bars = [bar for bar in bars if bar]
    for b, bar in enumerate(bars):
        for piece, beats, velocities in bar:
            notes += [(0.1 + BAR * (b + k / 8), piece, velocities[i % len(velocities)], None)
                      for i, k in enumerate(beats)]
    others = [(n, None, 4, (100, 60)) for n in names if not any(part[0] == n for bar in bars for part in bar)]
    others += [(p.reported, "pedal", 8, (100, 60, 25, 40)) for p in kit.pieces if p.kind == "stop"]
    for b, (piece, articulation, count, velocities) in enumerate(others, start=len(bars)):
        notes += [(0.1 + BAR * (b + k / count), piece, velocities[k % len(velocities)], articulation)
                  for k in range(count)]
    return sorted(notes, key=lambda n: n[:2])


def calibrate(kit: str | Kit = "rock", *, latency: float = 0.15, mode: str = "lookahead", dt: float = 1.0e-3,
              device=None) -> dict:
    """Kit piece name → ``(a, b)``: the time shift ``a + b / v`` [s] of a stroke at target speed ``v`` [m/s], for
    :class:`~warp_percussion.live.session.Session`'s ``calibration``."""
    kit = kit if isinstance(kit, Kit) else load_kit(kit)
    key = (kit.source, kit.name, float(latency), mode, float(dt), str(device))
    if key not in _CACHE:
        _CACHE[key] = _calibrate(kit, latency, mode, dt, device)
    return dict(_CACHE[key])


_CACHE: dict[tuple, dict] = {}
"""Calibrations computed in this process, by (kit file, kit name, latency, mode, step, device)."""


def _calibrate(kit: Kit, latency: float, mode: str, dt: float, device) -> dict:
    clip = calibration_clip(kit)
    end = max(n[0] for n in clip) + latency + 0.3
    calibration: dict[str, tuple[float, float]] = {}
    for _ in range(PASSES):
        session = Session(kit, latency=latency, mode=mode, dt=dt, device=device, calibration=calibration)
        for time, piece, velocity, articulation in clip:
            session.schedule(time, piece, velocity, articulation)
        for _ in range(int(np.ceil(end / CHUNK_S))):
            session.step(int(round(CHUNK_S / dt)))
        result, _ = session_take(session)
        struck = result.note_strike >= 0
        index = result.note_strike[struck]
        names = np.array([kit.pieces[k].name for k in result.take.piece[struck]], dtype=object)
        error = result.strikes["time"][index] - result.take.score.time[struck]
        speed = result.take.target_speed[struck]
        for name in np.unique(names):
            a, b = _fit(error[names == name], speed[names == name])
            a0, b0 = calibration.get(name, (0.0, 0.0))
            calibration[name] = (a0 + a, b0 + b)
    return calibration


def _fit(error: np.ndarray, speed: np.ndarray) -> tuple[float, float]:
    """``(a, b)`` [s, s·m/s] of ``error ≈ a + b / speed`` by least squares over the errors within
    :data:`OUTLIER` of their median (b = 0 where the speeds hardly differ or the notes are few)."""
    keep = np.abs(error - np.median(error)) <= OUTLIER
    error, inverse = error[keep], 1.0 / np.maximum(speed[keep], MIN_SPEED)
    if error.size < 4 or inverse.std() < 0.05:
        return float(np.median(error)), 0.0
    b, a = np.polyfit(inverse, error, 1)
    return float(a), float(b)
