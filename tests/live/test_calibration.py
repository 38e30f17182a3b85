"""The live planner's calibration (live.calibration): each piece's lag taken out of its clip; an empty session's take
sounds (silence)."""

from pathlib import Path

import numpy as np
import pytest

from warp_percussion.live.calibration import calibrate, calibration_clip
from warp_percussion.live.session import Session, session_take
from warp_percussion.outputs.takes import take_audio
from warp_percussion.score.notelist import read_score

GROOVE = Path(__file__).resolve().parents[2] / "examples" / "groove.mid"


def _errors(calibration, notes, seconds):
    """Each struck note's strike − due time [s] and its kit piece's name, and the share of notes struck, of ``notes``
    ((time, piece, velocity, articulation)) played for ``seconds`` in steps of 5 ms."""
    session = Session("rock", latency=0.15, calibration=calibration)
    for t, piece, velocity, articulation in notes:
        session.schedule(t, piece, velocity, articulation)
    for _ in range(int(seconds / 0.005)):
        session.step(5)
    result, _ = session_take(session)
    has = result.note_strike >= 0
    error = result.strikes["time"][result.note_strike[has]] - result.take.score.time[has]
    return error, np.array([session.kit.pieces[k].name for k in result.take.piece[has]]), has.mean()


@pytest.fixture(scope="module")
def calibration():
    return calibrate("rock", latency=0.15)


def test_calibration_covers_the_kit_and_stays_small(calibration):
    """Every played piece of the rock kit and the hi-hat's pedal has a shift of a few milliseconds at any velocity,
    learned from a clip that is not the groove (its notes are none of the groove's)."""
    from warp_percussion.bodies.kit import load_kit

    kit = load_kit("rock")
    assert set(calibration) == {p.name for p in kit.pieces}
    speeds = {p.name: p.speeds.speed(np.array([20, 64, 127])) for p in kit.pieces}
    for name, (a, b) in calibration.items():  # the shift at soft, middle and loud speeds
        assert np.all(np.abs(a + b / speeds[name]) < 0.01), (name, a, b)
    clip = {(round(t, 4), p) for t, p, _, _ in calibration_clip(kit)}
    score = read_score(GROOVE)
    assert len(clip) > 40 and not {round(float(t), 4) for t in score.time} & {t for t, _ in clip}


def test_calibration_takes_each_pieces_lag_out_of_its_clip(calibration):
    """Played again with its calibration, the clip strikes every note it struck unrehearsed, the p95 |strike − due|
    falls to under half (unrehearsed 5.5 ms, calibrated 1.5 ms), the spread too, and the pieces that lagged most
    (hi-hat 2.5 ms on average, its pedal 4.1, kick, snare, crash 1.5-1.8) lag less on average: the shifts have the right
    sign and size (the ride, 1.5 ms unrehearsed, 1.0 calibrated, and the toms, under 1.6, are left out). (On other
    music: docs/live.md.)"""
    from warp_percussion.bodies.kit import load_kit

    clip = calibration_clip(load_kit("rock"))
    seconds = clip[-1][0] + 0.5
    raw_error, raw_piece, raw_struck = _errors(None, clip, seconds)
    error, piece, struck = _errors(calibration, clip, seconds)
    assert struck >= raw_struck
    assert np.percentile(np.abs(error), 95) < 0.5 * np.percentile(np.abs(raw_error), 95)
    assert error.std() < 0.5 * raw_error.std()
    for p in ("hihat", "hihat_pedal", "kick", "snare", "crash"):
        assert np.abs(error[piece == p]).mean() < 0.6 * np.abs(raw_error[raw_piece == p]).mean(), p


def test_an_empty_session_sounds_silence():
    """A session with no strike gives a take whose strike table is empty: take_audio makes its silence (it used to
    fail on the empty table)."""
    session = Session("rock")
    session.step(20)
    result, _ = session_take(session)
    assert result.strikes["time"].size == 0
    audio = take_audio(result, session.kit, sample_rate=session.sample_rate)
    assert audio.mix.shape[1] == 2 and audio.mix.shape[0] > 0 and not np.any(audio.mix)
