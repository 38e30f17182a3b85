"""The two sticks kept apart: the planner's rules on hand-made strokes (a crossing right hand lowers
the left hand's strokes, two hands on one drum aim side by side), and in the simulation the sticks'
shafts stay at least a shaft diameter apart, measured by an independent distance (scipy's rotations
rebuild each stick from its body's recorded pose; the distance is sampled along one stick and
projected onto the other) that also agrees with the closest approach the take reports."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from warp_percussion.bodies.kit import load_kit
from warp_percussion.performance.clearance import CROSSED_HEIGHT, HAND_SPREAD, keep_apart
from warp_percussion.performance.strokes import Strokes, preparation_height
from warp_percussion.pipeline.play import PlayOptions, play, prepare_take
from warp_percussion.score import read_score

from ..pipeline.test_play import write_midi

ROOT = Path(__file__).resolve().parents[2]
GROOVE = ROOT / "tests" / "data" / "gmd" / "groove_rock_93.mid"  # the bundled groove (examples/groove.mid)
READY = np.array([[0.3, -0.2, 0.9], [0.3, 0.2, 0.9], [0.5, -0.1, 0.3], [0.4, 0.3, 0.1]])
"""Rest tips of a right-handed player (the right hand at −y)."""
HIHAT, SNARE, RIDE = [0.27, 0.28, 0.86], [0.38, 0.05, 0.66], [0.5, -0.5, 1.0]


def _strokes(rows) -> Strokes:
    """Strokes of (time [s], limb, point, speed [m/s]) rows, sorted by limb then time, normals up."""
    rows = sorted(rows, key=lambda r: (r[1], r[0]))
    speed = np.array([r[3] for r in rows])
    limb = np.array([r[1] for r in rows])
    return Strokes(time=np.array([r[0] for r in rows]), limb=limb, point=np.array([r[2] for r in rows], float),
                   normal=np.tile([0.0, 0.0, 1.0], (len(rows), 1)), speed=speed,
                   height=preparation_height(speed, limb >= 2))


def test_a_crossing_right_hand_lowers_the_left_hands_strokes_only():
    """Right on the hi-hat (across) and left on loud snare backbeats: the left's strokes start from at
    most CROSSED_HEIGHT instead of 0.39 m; the right's keep their heights. With the right on the ride
    (not across) the left keeps its full height."""
    hats = [(0.25 * k, 0, HIHAT, 3.0) for k in range(8)]
    snares = [(0.5, 1, SNARE, 8.0), (1.5, 1, SNARE, 8.0)]
    planned = _strokes(hats + snares)
    kept = keep_apart(planned, READY)
    left, right = planned.limb == 1, planned.limb == 0
    assert planned.height[left] == pytest.approx(0.39)
    assert kept.height[left] == pytest.approx(CROSSED_HEIGHT)
    assert np.array_equal(kept.height[right], planned.height[right])
    rides = _strokes([(0.25 * k, 0, RIDE, 3.0) for k in range(8)] + snares)
    assert np.array_equal(keep_apart(rides, READY).height, rides.height)


def test_two_hands_on_one_drum_aim_side_by_side_on_its_surface():
    """A roll shared by both hands on a tilted snare: each hand's aim point moves HAND_SPREAD / 2 toward
    its own side along the surface (the aim stays in the head's plane), the feet's do not move."""
    tilt = np.deg2rad(6.0)
    normal = np.array([np.sin(tilt), 0.0, np.cos(tilt)])
    rows = [(0.1 * k, k % 2, SNARE, 3.0) for k in range(6)] + [(0.3, 2, [0.53, -0.12, 0.3], 2.0)]
    planned = _strokes(rows)
    planned = Strokes(planned.time, planned.limb, planned.point, np.tile(normal, (7, 1)), planned.speed, planned.height)
    kept = keep_apart(planned, READY)
    moved = kept.point - planned.point
    assert np.abs(moved @ normal).max() < 1e-12  # along the surface
    right, left = planned.limb == 0, planned.limb == 1
    assert np.linalg.norm(moved[right], axis=1) == pytest.approx(0.5 * HAND_SPREAD)
    assert np.all(moved[right, 1] < 0) and np.all(moved[left, 1] > 0)  # the right hand toward −y, its side
    assert np.linalg.norm(kept.point[right][0] - kept.point[left][0]) == pytest.approx(HAND_SPREAD)
    assert np.array_equal(kept.point[planned.limb == 2], planned.point[planned.limb == 2])


@pytest.fixture(scope="module")
def kit():
    return load_kit("rock")


def _stick_segments(kit, motion) -> tuple[np.ndarray, np.ndarray]:
    """Each hand's stick (butt, tip) [m], (f, 2, 3) each, rebuilt from the recorded body poses with
    scipy's rotations (quaternions x, y, z, w) and the sticks' points in their bodies' frames."""
    butts, tips = [], []
    for h in (0, 1):
        stick = kit.character.sticks[h]
        rot = Rotation.from_quat(motion["body_rot"][:, stick.body].astype(np.float64))
        origin = motion["body_pos"][:, stick.body].astype(np.float64)
        butts.append(origin + rot.apply(stick.butt))
        tips.append(origin + rot.apply(stick.tip))
    return np.stack(butts, axis=1), np.stack(tips, axis=1)


def _axis_distance(a0, a1, b0, b1, samples: int = 801) -> np.ndarray:
    """Least distance [m] between segments a0–a1 and b0–b1 (f, 3) each -> (f,): ``samples`` points
    along the first, each projected onto the second (clamped), the nearest kept. The distance along
    the first segment is convex, so the sampled least distance errs by at most half a sample
    spacing (0.25 mm on a 0.4 m stick)."""
    s = np.linspace(0.0, 1.0, samples)[None, :, None]
    p = a0[:, None] + s * (a1 - a0)[:, None]  # (f, samples, 3)
    d = (b1 - b0)[:, None]
    t = np.clip(np.sum((p - b0[:, None]) * d, axis=-1) / np.sum(d * d, axis=-1), 0.0, 1.0)[..., None]
    return np.linalg.norm(p - (b0[:, None] + t * d), axis=-1).min(axis=1)


def _played(kit, path, **options):
    (result,) = play([prepare_take(read_score(path), kit, name=Path(path).stem)], kit,
                     PlayOptions(motion_rate=1000.0, **options))
    butt, tip = _stick_segments(kit, result.motion)
    # the rebuilt tips are the recorded ones: the poses and the sticks are read right
    assert np.abs(tip - result.motion["tip"][:, :2]).max() < 1e-4
    return result, _axis_distance(butt[:, 0], tip[:, 0], butt[:, 1], tip[:, 1])


def test_the_right_stick_rides_over_a_left_hand_snare_passage(kit, tmp_path):
    """The right hand crosses to the hi-hat (8ths, 120 bpm) over the left hand's snare: ff backbeats
    (which start from 0.39 m uncrossed) and a 16th-note run, in one segment. At every simulation step
    the two shafts stay at least a shaft diameter apart; the take reports no crossing and the closest
    approach that the independent distance finds (within 1 mm); every note is struck within 10 ms."""
    notes = [(0.5 + 0.25 * k, 42, 90) for k in range(13)]
    notes += [(1.0, 38, 127), (2.0, 38, 127), (3.0, 38, 127)]
    notes += [(2.375 + 0.125 * k, 38, 70) for k in range(4)]  # the left's 16ths between backbeats
    path = write_midi(tmp_path / "crossed.mid", notes)
    result, distance = _played(kit, path, passes=2)
    diameter = 2.0 * kit.character.sticks[0].radius
    assert distance.min() >= diameter, (distance.min(), result.motion["time"][np.argmin(distance)])
    assert result.stick_crossings == 0
    assert result.stick_clearance == pytest.approx(distance.min() - diameter, abs=1e-3)
    take = result.take
    assert set(take.limb[take.piece_name == "hihat"]) == {0} and set(take.limb[take.piece_name == "snare"]) == {1}
    error = result.strikes["time"][result.note_strike] - take.score.time
    assert np.all(result.note_strike >= 0) and np.abs(error).max() < 0.01


def test_the_groove_reports_the_crossings_an_independent_distance_finds(kit):
    """The bundled groove at every step: the episodes where the shafts come closer than a diameter, by
    the independent distance, are the take's reported crossings, and its closest approach is the
    reported one (within 1 mm). Its hi-hat and snare groove (the first 8.3 s; 30 crossings before
    the planner kept the left stick under the right) has none; the one left is the left hand's
    move from a crash at 8.37 s down under the right stick to the snare at 9.03 s, which no height
    can clear (its stick has to pass from above the right stick to below it)."""
    result, distance = _played(kit, GROOVE)
    diameter = 2.0 * kit.character.sticks[0].radius
    touching = distance < diameter
    episodes = int(np.count_nonzero(touching[1:] & ~touching[:-1]) + touching[0])
    assert result.stick_crossings == episodes
    assert result.stick_clearance == pytest.approx(distance.min() - diameter, abs=1e-3)
    time = result.motion["time"]
    assert distance[time < 8.3].min() >= diameter
    assert episodes <= 1 and not touching[(time < 8.37) | (time > 9.03)].any()

