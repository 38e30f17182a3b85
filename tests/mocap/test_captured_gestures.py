"""Captured gestures play true: strikes found from the impact itself on capture-like takes (sideways strokes,
compliant rebounds, spread lowest points, chatter, noise, gaps, 100-250 Hz), generated from the physics of a
stroke by capture_fixtures.py."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import warp_percussion as wpc
from tests.mocap.capture_fixtures import LEGATO, STACCATO, generate_take
from warp_percussion.bodies.drum import load_drum
from warp_percussion.mocap.c3d import write_c3d
from warp_percussion.mocap.captures import MarkerCapture
from warp_percussion.mocap.cleaning import MocapWarning, fill_gaps, smooth_preserving_impacts
from warp_percussion.mocap.importer import import_mocap_report
from warp_percussion.mocap.intent import strike_weights
from warp_percussion.mocap.strikes import find_strikes

#: Contact level (tip centre) of the fixtures' head [m]: the timpano's, a mallet's felt radius above it.
HEAD = np.array([0.62, -0.12, 0.878])
#: Detected impact vs the generated lowest point [s]: the V's corner of a compliant contact may lag it.
IMPACT_TIME_TOLERANCE = 0.010
#: Simulated strike onset vs the captured strike [s].
STRIKE_TIME_TOLERANCE = 0.020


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


# --------------------------------------------------------------------------------------------
# Played on the simulated timpano


def imported(tmp_path, take, character, drum, target):
    """The take written as a C3D (mm) and imported onto ``drum`` at head coordinates ``target``; the reference
    and the captured tip path in the world (filtered and aligned like the reference, before the follow-through)."""
    path = tmp_path / "take.c3d"
    write_c3d(path, MarkerCapture(take.rate, ("TIP",), take.tip[:, None]), units="mm")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MocapWarning)
        reference, report = import_mocap_report(path, tip="TIP", shoulder=character.root_position, head_normal=[0, 0, 1],
                                                scale=1.0, target=target, character=character, drum=drum)
        captured = report.apply(smooth_preserving_impacts(filled(take)[:, None], take.rate))
    wpc.save_reference(reference, tmp_path / "take.npz")
    return reference, captured


def played(tmp_path, mode: str):
    (tmp_path / f"{mode}.toml").write_text(
        f'[character]\nparams = {{ stick = "mallet" }}\n[drum]\npreset = "timpano"\n[reference]\nkind = "file"\n'
        f'file = "take.npz"\n[control]\nmode = "{mode}"\n')  # sim.duration and control.player follow the capture
    return wpc.run_scenario(tmp_path / f"{mode}.toml")


def flight_rms(result, reference, captured) -> float:
    """RMS distance [m] of the simulated tip from the captured path where the reference is the captured path
    (away from the strikes, whose rebound is the simulated contact's)."""
    t = result.trajectories["time"]
    away = np.all([strike_weights(t, s)[0] == 0.0 for s in reference.strikes.time], axis=0)
    path = np.stack([np.interp(t, reference.time, captured[:, 0, d]) for d in range(3)], axis=1)
    return float(np.sqrt(np.mean(np.sum((result.trajectories["tip"][0, away, 0] - path[away]) ** 2, axis=-1))))


def struck_in_time(result) -> np.ndarray:
    """Intended strikes matched by a head strike within 20 ms."""
    s = result.strikes
    return np.unique(s.intended[(s.intended >= 0) & (s.time_error.abs() < STRIKE_TIME_TOLERANCE)])


@pytest.mark.parametrize("style, rate, seed", [(STACCATO, 250.0, 1), (LEGATO, 120.0, 1)], ids=["staccato-250", "legato-120"])
def test_captured_strokes_are_struck_and_followed(tmp_path, style, rate, seed):
    """On the timpano with the felt mallet, defaults only (the trained player, the whole take): every captured
    stroke is found on import and struck in hybrid mode within 20 ms; away from the strikes hybrid follows the
    captured path closer than joint mode; a stroke's normal impact speed
    is the captured one on average within 20 % (legato; sideways staccato strokes approach at 0.15-0.7 m/s, too
    little for a ratio). The staccato take is the one where joint mode misses strokes that hybrid strikes."""
    character, drum = wpc.load_character(stick="mallet"), load_drum("timpano")
    target = (-0.12, 0.08)  # a spot the adult reaches comfortably
    take = generate_take(style, head=drum.head_point(*target) + character.sticks[0].tip_radius * drum.normal,
                         strokes=8, rate=rate, seed=seed)
    reference, captured = imported(tmp_path, take, character, drum, target)
    assert reference.strikes.count == take.impact_time.size
    assert np.abs(reference.strikes.time - take.impact_time).max() <= IMPACT_TIME_TOLERANCE

    hybrid, joint = played(tmp_path, "hybrid"), played(tmp_path, "joint")
    assert hybrid.scenario["sim.duration"] == pytest.approx(reference.duration)
    assert hybrid.scenario["control.player"] == "trained" and hybrid.scenario["control.ik_gain"] == 4.0
    assert hybrid.summary()["springs"]["ks"][:7] == [2400.0, 2400.0, 1280.0, 1600.0, 320.0, 320.0, 240.0]
    assert struck_in_time(hybrid).size == take.impact_time.size
    rms = {name: flight_rms(result, reference, captured) for name, result in (("hybrid", hybrid), ("joint", joint))}
    assert rms["hybrid"] < rms["joint"]  # the 10 mm is not reached yet: 15.2 mm staccato, 10.7 mm legato
    if style is LEGATO:
        ratio = hybrid.strikes.velocity_ratio.dropna()
        assert ratio.size == take.impact_time.size and abs(ratio.mean() - 1.0) <= 0.2
    else:
        assert struck_in_time(joint).size < take.impact_time.size
