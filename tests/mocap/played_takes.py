"""Capture-like takes played on the simulated timpano, as the tests and benchmarks/capture_figures.py play
them: each take written as a C3D file (mm), imported with ``import-mocap``'s pipeline and run in both modes
with the defaults."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import warp_percussion as wpc
from tests.mocap.capture_fixtures import (
    LEGATO,
    PREPARED_BOUNCING,
    PREPARED_LEGATO,
    PREPARED_STACCATO,
    STACCATO,
    generate_take,
)
from warp_percussion.bodies.drum import load_drum
from warp_percussion.mocap.c3d import write_c3d
from warp_percussion.mocap.captures import MarkerCapture
from warp_percussion.mocap.cleaning import MocapWarning, fill_gaps, smooth_preserving_impacts
from warp_percussion.mocap.importer import import_mocap_report
from warp_percussion.mocap.intent import line_weight

#: Simulated strike onset vs the captured strike [s].
STRIKE_TIME_TOLERANCE = 0.020


def filled(take) -> np.ndarray:
    """The take's marker with its gaps filled, as a reader would give it, shape (frames, 3)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MocapWarning)
        return fill_gaps(take.tip[:, None], take.rate, names=["tip"], max_gap=10, source="fixture")[:, 0]



def imported(tmp_path, take, character, drum, target, shoulder_error=None):
    """The take written as a C3D (mm) and imported onto ``drum`` at head coordinates ``target``; the reference
    and the captured tip path in the world (filtered and aligned like the reference, before the follow-through).
    With ``shoulder_error`` [m] the shoulder is given that far off and the scale is estimated from it."""
    path = tmp_path / "take.c3d"
    write_c3d(path, MarkerCapture(take.rate, ("TIP",), take.tip[:, None]), units="mm")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MocapWarning)
        guessed = shoulder_error is not None
        reference, report = import_mocap_report(path, tip="TIP", shoulder=character.root_position + (
            shoulder_error if guessed else 0.0), head_normal=[0, 0, 1], scale=None if guessed else 1.0, target=target,
            character=character, drum=drum)
        captured = report.apply(smooth_preserving_impacts(filled(take)[:, None], take.rate))
    wpc.save_reference(reference, tmp_path / "take.npz")
    return reference, captured


def scenario_file(tmp_path, mode: str):
    """A scenario playing the imported take.npz on the timpano with the felt mallet in ``mode``, defaults otherwise."""
    (tmp_path / f"{mode}.toml").write_text(
        f'[character]\nparams = {{ stick = "mallet" }}\n[drum]\npreset = "timpano"\n[reference]\nkind = "file"\n'
        f'file = "take.npz"\n[control]\nmode = "{mode}"\n')  # sim.duration and control.player follow the capture
    return tmp_path / f"{mode}.toml"


def played(tmp_path, mode: str):
    """The imported take played in ``mode`` with the defaults."""
    return wpc.run_scenario(scenario_file(tmp_path, mode))


def free_rms(result, reference, captured) -> float:
    """RMS distance [m] of the simulated tip from the captured path (aligned, filtered) away from the contacts:
    wherever the reference is not the approach line through the head (the level shift that carries each
    stroke to the simulated head counts as error)."""
    t = result.trajectories["time"]
    free = np.all([line_weight(t, s) == 0.0 for s in reference.strikes.time], axis=0)
    path = np.stack([np.interp(t, reference.time, captured[:, 0, d]) for d in range(3)], axis=1)
    return float(np.sqrt(np.mean(np.sum((result.trajectories["tip"][0, free, 0] - path[free]) ** 2, axis=-1))))


def struck_in_time(result) -> np.ndarray:
    """Intended strikes matched by a head strike within 20 ms."""
    s = result.strikes
    return np.unique(s.intended[(s.intended >= 0) & (s.time_error.abs() < STRIKE_TIME_TOLERANCE)])


def extra_strikes(result) -> int:
    """Strike events the capture does not have: matched to no intended strike, or a second for one."""
    s = result.strikes
    return int((s.intended < 0).sum() + s[s.intended >= 0].duplicated(["variant", "intended"]).sum())


FIXTURES = {"staccato-250": (STACCATO, 250.0, 1), "staccato-100": (STACCATO, 100.0, 2),
            "legato-250": (LEGATO, 250.0, 3), "legato-120": (LEGATO, 120.0, 4)}
"""The four capture-like takes played on the timpano (style, capture rate [Hz], seed)."""
PREPARED = {"prepared-staccato-250": (PREPARED_STACCATO, 250.0, 5), "prepared-legato-250": (PREPARED_LEGATO, 250.0, 6),
            "prepared-bouncing-250": (PREPARED_BOUNCING, 250.0, 7)}
"""Takes at the real ones' pace (4-8 strokes per 10 s, each prepared from rest; the bouncing one's mallet
coming back toward the head after each rebound), played as the real takes were imported: the shoulder
guessed (:data:`SHOULDER_GUESS` off), so the scale is estimated."""
#: How far the guessed shoulder of a :data:`PREPARED` take lies from the true one [m] (the reach ratio then
#: scales the take by about 1.09).
SHOULDER_GUESS = np.array([0.10, 0.0, 0.0])


@dataclass
class Played:
    """A fixture take imported and played in both modes with the defaults, from files in ``folder``."""

    take: object
    reference: object
    captured: np.ndarray
    hybrid: object
    joint: object
    folder: Path


def play_take(folder, style, rate, seed, shoulder_error=None) -> Played:
    """Generate, import (:func:`imported`) and play one take on the timpano with the felt mallet, defaults only."""
    character, drum = wpc.load_character(stick="mallet"), load_drum("timpano")
    target = (-0.12, 0.08)  # a spot the adult reaches comfortably
    take = generate_take(style, head=drum.head_point(*target) + character.sticks[0].tip_radius * drum.normal,
                         strokes=8, rate=rate, seed=seed, lead_in=1.0 if style.lift else 0.4)
    reference, captured = imported(folder, take, character, drum, target, shoulder_error)
    return Played(take, reference, captured, played(folder, "hybrid"), played(folder, "joint"), folder)
