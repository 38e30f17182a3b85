"""The look-ahead planner's blends (live.session, docs/live.md "Figures"): groove.mid played as live plays it strikes
every note near its due time, the right hand's move from the floor tom up to the hi-hat included."""

from pathlib import Path

import numpy as np
import pytest

from warp_percussion.live.calibration import calibrate
from warp_percussion.live.session import Session, session_take
from warp_percussion.score.notelist import read_score
from warp_percussion.score.notemap import load_note_map

GROOVE = Path(__file__).resolve().parents[2] / "examples" / "groove.mid"


@pytest.fixture(scope="module")
def groove():
    """groove.mid's 64 notes through the live command's map, calibrated, played offline in 5 ms steps (as the live
    loop's chunks): the take and each struck note's strike − due time [s]."""
    score = read_score(GROOVE)
    session = Session("rock", latency=0.15, note_map=load_note_map("auto", score.note).name,
                      calibration=calibrate("rock", latency=0.15))
    for t, n, v in zip(score.time, score.note, score.velocity):
        session.note(int(n), int(v), time=float(t))
    for _ in range(int((score.time.max() + 0.5) / 0.005)):
        session.step(5)
    result, _ = session_take(session)
    return result, session.kit


def test_every_groove_note_is_struck_near_its_due_time(groove):
    """All 64 notes are struck (before the 40 % blend with its climb: 62, two soft hi-hat notes after the floor tom
    lost), the std of strike − due under 1.2 ms (before 1.9 ms) and none further than 5 ms off (before 12.8 ms)."""
    result, _ = groove
    assert result.take.score.time.size == 64 and np.all(result.note_strike >= 0)
    error = result.strikes["time"][result.note_strike] - result.take.score.time
    assert error.std() < 1.2e-3 and np.abs(error).max() < 5e-3, (error.std(), np.abs(error).max())


def test_the_hand_reaches_the_hihat_from_the_floor_tom(groove):
    """The right hand's first hi-hat note after a floor-tom stroke (0.77 m away, 0.32 s later, due 8.655 s) lands
    within 3 ms of its due time at about its target speed, and the two soft hi-hat notes after it are struck by
    the hi-hat (before: 12.8 ms late, the next two not struck: the blend from the floor tom's hold to the plan
    lasted 20 ms, the reference crossing 0.6 m in it)."""
    result, kit = groove
    take = result.take
    names = np.array([kit.pieces[k].name for k in take.piece])
    floor = np.flatnonzero(names == "tom_floor")
    after = [i for i in range(take.score.time.size) if names[i] == "hihat" and take.limb[i] == take.limb[floor[-1]]
             and take.score.time[i] > take.score.time[floor[-1]]][:3]
    assert abs(take.score.time[after[0]] - 8.655) < 0.01
    strike = result.note_strike[after]
    error = result.strikes["time"][strike] - take.score.time[after]
    assert np.all(result.strikes["piece"][strike] == "hihat") and abs(error[0]) < 3e-3, error
    speed = result.strikes["impact_speed"][strike[0]]
    assert 0.5 * take.target_speed[after[0]] < speed < 1.5 * take.target_speed[after[0]], speed
