"""Play's stages against numbers found another way: target speeds from the kit file's velocity maps by
hand, a note list's explicit limbs against the automatic sticking and the kernel's strikes, strikes
right at a segment seam counted by hand, and matching against a brute-force reading of its rule (a
strike on another piece is no note's). The bugs these catch are planted by benchmarks/mutants.py."""

from __future__ import annotations

import csv
import itertools
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from warp_percussion.bodies.kit import LIMBS, load_kit
from warp_percussion.pipeline.play import MATCH_WINDOW, PlayOptions, match_strikes, play, prepare_take
from warp_percussion.pipeline.take_tables import take_summary
from warp_percussion.score import read_score

ROOT = Path(__file__).resolve().parents[2]
ROCK = ROOT / "scenarios" / "kits" / "rock.toml"
DEFAULT_SPEEDS = {"slowest": 0.7, "fastest": 8.0, "exponent": 1.3}
"""A piece's velocity map where its table has none (docs/kit.md, "The velocity map")."""
KICK, SNARE, HIHAT, PEDAL, TOM_HIGH, TOM_FLOOR = 36, 38, 42, 44, 48, 43
"""General MIDI notes of the rock kit's pieces (44: the hi-hat pedal's chick)."""


def note_list(path: Path, rows) -> Path:
    """Write a CSV note list of ``rows`` = [(time [s], note, velocity[, limb name])]."""
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["time", "note", "velocity", "limb"][:len(rows[0])])
        writer.writerows(rows)
    return path


@pytest.fixture(scope="module")
def kit():
    return load_kit("rock")


def file_speeds(piece_names, velocity) -> np.ndarray:
    """Impact speeds [m/s] of MIDI ``velocity`` on the named pieces, by docs/kit.md's formula with the
    numbers of scenarios/kits/rock.toml (or the documented defaults), (n,)."""
    tables = tomllib.loads(ROCK.read_text())["pieces"]
    out = []
    for piece, v in zip(piece_names, velocity):
        m = {**DEFAULT_SPEEDS, **tables[piece].get("speed", {})}
        out.append(m["slowest"] + (m["fastest"] - m["slowest"]) * ((v - 1) / 126) ** m["exponent"])
    return np.array(out)


def test_target_speeds_are_the_kit_files_velocity_maps(tmp_path, kit):
    """Every piece of the rock kit at velocities 1..127: a note's target speed is the kit file's map."""
    notes = (KICK, SNARE, HIHAT, PEDAL, TOM_HIGH, 45, TOM_FLOOR, 49, 51)
    rows = [(0.3 * i, n, v) for i, (n, v) in enumerate(itertools.product(notes, (1, 2, 20, 64, 100, 126, 127)))]
    take = prepare_take(read_score(note_list(tmp_path / "notes.csv", rows)), kit)
    name = np.array(kit.piece_names)[take.piece]
    assert set(name) == set(tomllib.loads(ROCK.read_text())["pieces"])  # the hi-hat pedal's stop included
    np.testing.assert_allclose(take.target_speed, file_speeds(name, [r[2] for r in rows]), rtol=1e-12)


GROOVE = [(0.3 + 0.3 * k, HIHAT, 70 + 5 * (k % 2), "right_hand") for k in range(8)] + [
    (0.9, SNARE, 100, "left_hand"), (2.1, SNARE, 105, "left_hand"),
    (0.3, KICK, 90, "right_foot"), (1.5, KICK, 85, "right_foot"),
    (0.9, PEDAL, 60, "left_foot"), (2.1, PEDAL, 65, "left_foot"),
    (2.55, TOM_HIGH, 95, "left_hand"), (2.7, TOM_FLOOR, 80, "right_hand")]
"""Two bars at 100 bpm as a drummer plays them: the right hand crossed over to the hi-hat's eighths,
the left on the snare's backbeat with the pedal's chick, the kick on 1 and 3, a fill on two toms."""


@pytest.fixture(scope="module")
def groove(tmp_path_factory, kit):
    """The groove's note list without its limbs, played (one rehearsal pass), and the limbs it names."""
    folder = tmp_path_factory.mktemp("groove")
    score = read_score(note_list(folder / "groove.csv", [row[:3] for row in GROOVE]))
    (result,) = play([prepare_take(score, kit, name="groove")], kit, PlayOptions(passes=1, window=4.0))
    order = np.argsort([row[0] for row in GROOVE], kind="stable")  # the score's order (by time, stable)
    return result, np.array([LIMBS.index(GROOVE[i][3]) for i in order])


def test_the_sticking_plays_the_groove_with_the_limbs_a_drummer_names(tmp_path, kit, groove):
    """The automatic sticking gives each note the limb the note list names (a hand-written
    assignment); read with its limb column the take keeps them; the kernel strikes every note with
    that limb on its piece within 10 ms, and no limb strikes a piece the list does not give it. After
    one rehearsal pass the hands and the pedal strike within 2 % of the kit file's speeds (the kick's
    beater is left out: it reaches 0.6-0.7 of its target after one pass, 1-3 N of peak force)."""
    result, limbs = groove
    assert result.take.limb.tolist() == limbs.tolist()
    given = prepare_take(read_score(note_list(tmp_path / "given.csv", GROOVE)), kit)
    assert given.limb.tolist() == limbs.tolist()
    s, take = result.strikes, result.take
    assert np.all(result.note_strike >= 0), take.score.time[result.note_strike < 0]
    assert np.all(s["limb"][result.note_strike] == limbs)
    assert np.all(np.abs(s["time"][result.note_strike] - take.score.time) <= MATCH_WINDOW)
    pairs = set(zip(limbs.tolist(), take.piece_name.tolist()))
    assert set(zip(s["limb"].tolist(), s["piece"].tolist())) <= pairs
    speed = s["impact_speed"][result.note_strike] / file_speeds(np.array(kit.piece_names)[take.piece],
                                                                take.score.velocity)
    assert np.all(np.abs(speed[limbs != 2] - 1.0) < 0.02), speed


def test_a_loud_floor_tom_stroke_clears_the_ride(tmp_path, kit):
    """A floor tom note at velocity 127 from the ready posture: one strike, on the floor tom, near its
    time and speed; the stick's preparation (louder strokes start higher) does not touch the ride."""
    score = read_score(note_list(tmp_path / "floor.csv", [(0.3, TOM_FLOOR, 127)]))
    (result,) = play([prepare_take(score, kit)], kit, PlayOptions(passes=0, window=4.0))
    s = result.strikes
    assert s["piece"].tolist() == ["tom_floor"] and abs(s["time"][0] - 0.3) <= MATCH_WINDOW
    assert abs(s["impact_speed"][0] / result.take.target_speed[0] - 1.0) < 0.2


def test_a_strike_on_another_piece_is_no_notes(groove):
    """The groove's kernel strikes with the right hand's hi-hat strikes relabelled as the ride's (as
    if the stick had landed there): the hi-hat's hand notes lose their strikes and every other note
    keeps its own; the F1 counts them as misses and the relabelled strikes as extra, by hand."""
    result, limbs = groove
    take, s = result.take, result.strikes
    moved = (s["piece"] == "hihat") & (s["limb"] == 0)
    assert moved.sum() >= 8
    strikes = {**s, "piece": np.where(moved, "ride", s["piece"])}
    note_strike = match_strikes(take, strikes)
    lost = (take.piece_name == "hihat") & (limbs == 0)
    np.testing.assert_array_equal(note_strike[lost], -1)
    np.testing.assert_array_equal(note_strike[~lost], result.note_strike[~lost])
    tp = int((~lost).sum())  # every note is its own stroke here, each struck within 10 ms
    precision, recall = tp / s["time"].size, tp / take.count
    summary = take_summary(replace(result, strikes=strikes, note_strike=note_strike))
    assert summary["matched"] == tp and summary["extra"] == s["time"].size - tp
    assert summary["f1"] == pytest.approx(2 * precision * recall / (precision + recall), rel=1e-12)


def brute_force_match(time, limb, piece, stroke, strikes) -> np.ndarray:
    """docs/play.md's rule, one strike and one note at a time: a strike belongs to the stroke of its
    limb nearest in time (the earlier one on a tie) when it is on that stroke's piece; a stroke takes
    the nearest of its strikes; merged notes share it."""
    n = time.shape[0]
    best = np.full(n, -1)
    for j in range(strikes["time"].shape[0]):
        mine = [i for i in range(n) if limb[i] == strikes["limb"][j] and limb[i] >= 0 and stroke[i] == i]
        if not mine:
            continue
        i = min(mine, key=lambda i: (abs(time[i] - strikes["time"][j]), time[i]))
        if piece[i] == strikes["piece"][j] and (
                best[i] < 0 or abs(strikes["time"][j] - time[i]) < abs(strikes["time"][best[i]] - time[i])):
            best[i] = j
    return best[stroke]


def test_matching_follows_its_rule_on_random_strikes(tmp_path, kit):
    """Random scores (merged notes, unplayable ones) and random strikes of every limb on the notes'
    pieces and on others, extra ones among them: the match is the brute-force reading of the rule."""
    rng = np.random.default_rng(26)
    notes = np.array([KICK, SNARE, HIHAT, PEDAL, TOM_HIGH, TOM_FLOOR, 49, 51])
    for trial in range(20):
        n = 40
        time = np.round(np.sort(rng.uniform(0.0, 4.0, n)), 4)
        time[5] = time[4]  # a note on one piece twice at once (merged) or two pieces together
        rows = list(zip(time, rng.choice(notes, n), rng.integers(1, 128, n)))
        take = prepare_take(read_score(note_list(tmp_path / f"take{trial}.csv", rows)), kit)
        lead = np.flatnonzero(take.played & (take.stroke == np.arange(n)))
        k = 60
        near = rng.choice(lead, k)
        pieces = np.array(kit.reported_names, dtype=object)
        strikes = {"time": take.score.time[near] + rng.normal(0.0, 0.02, k),
                   "limb": np.where(rng.random(k) < 0.9, take.limb[near], rng.integers(0, 4, k)),
                   "piece": np.where(rng.random(k) < 0.8, take.piece_name[near], rng.choice(pieces, k))}
        order = np.argsort(strikes["time"])  # a strike table is sorted by time
        strikes = {key: value[order] for key, value in strikes.items()}
        expected = brute_force_match(take.score.time, take.limb, take.piece_name, take.stroke, strikes)
        np.testing.assert_array_equal(match_strikes(take, strikes), expected)
        assert (expected >= 0).sum() > n // 3  # random places at 10 notes/s: some exceed a hand's travel


def test_strikes_at_a_segment_seam_are_counted_once(tmp_path, kit):
    """Notes just before each seam of 1 s windows, just after it and late in the tail that the
    earlier segment also simulates: each note has exactly one strike of its piece and limb within
    10 ms (a hand count), and the take cut at the seams strikes as the take in one window: nine in
    ten within 0.05 ms (onsets are interpolated inside the sub-step), all within 0.5 ms (the high
    tom 0.11 s after the second seam is 0.42 ms apart: the arms' null-space posture after a seam,
    docs/play.md §3)."""
    rows = [(0.4, SNARE, 90), (0.4, HIHAT, 80)]
    for seam in (1.0, 2.0):
        rows += [(seam - 0.003, SNARE, 100), (seam + 0.001, KICK, 90), (seam + 0.002, HIHAT, 85),
                 (seam + 0.11, TOM_HIGH, 95), (seam + 0.5, HIHAT, 80)]
    take = prepare_take(read_score(note_list(tmp_path / "seams.csv", rows)), kit)
    assert np.all(take.played)
    split, whole = (play([take], kit, PlayOptions(passes=1, window=w))[0] for w in (1.0, 4.0))
    s = split.strikes
    for i in range(take.count):
        near = np.abs(s["time"] - take.score.time[i]) <= MATCH_WINDOW
        assert np.sum(near & (s["limb"] == take.limb[i]) & (s["piece"] == take.piece_name[i])) == 1, i
    after = (s["time"] % 1.0 < 0.12) & (s["time"] > 0.9)  # in an earlier segment's tail
    before = (s["time"] % 1.0 > 0.99)
    assert after.sum() >= 6 and before.sum() >= 2
    assert s["time"].shape == whole.strikes["time"].shape
    apart = np.abs(s["time"] - whole.strikes["time"])
    assert np.mean(apart < 5.0e-5) >= 0.9 and apart.max() < 5.0e-4, apart
    assert np.array_equal(s["piece"], whole.strikes["piece"]) and np.array_equal(s["limb"], whole.strikes["limb"])
