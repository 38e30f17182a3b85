"""A kit's sticking rules (its TOML's ``[sticking]``, docs/sticking.md "The kit's rules"): each rule
changes the limbs of a played score as it says, the left-handed kit leads with the left hand, a limb
that cannot reach its note is named so by sticking itself, and a bad rule is a UserError naming the
file, the key and what it expects, one line and exit 2 from ``warp-percussion play``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from warp_percussion.bodies.kit import KIT_DIR, load_kit
from warp_percussion.cli.main import main
from warp_percussion.core.errors import UserError
from warp_percussion.live.session import Session
from warp_percussion.performance.sticking import assign_limbs
from warp_percussion.pipeline.play import prepare_take
from warp_percussion.score.notes import LIMBS, Score, TempoMap

GROOVE = Path(__file__).resolve().parents[2] / "examples" / "groove.mid"
EIGHTH = 0.3
"""The groove's eighth note [s] (100 bpm)."""
STANDARD = [(k * EIGHTH, 42) for k in range(8)] + [(2 * EIGHTH, 38), (6 * EIGHTH, 38)]
"""Hi-hat eighths and the snare on 2 and 4 (TD-11 notes)."""


def _kit(tmp_path, sticking: str):
    """The rock kit with a ``[sticking]`` table appended."""
    path = tmp_path / "kit.toml"
    path.write_text((KIT_DIR / "rock.toml").read_text() + "\n[sticking]\n" + sticking)
    return load_kit(str(path))


def _limbs(kit, notes, limb=None):
    """Limb names and reasons of (time [s], TD-11 note) notes played on ``kit``, in the given order."""
    order = np.argsort([t for t, _ in notes], kind="stable")
    time = np.array([notes[i][0] for i in order])
    score = Score("rules", time, np.array([notes[i][1] for i in order], np.int16), np.full(len(notes), 80, np.int16),
                  np.array([(limb or [None] * len(notes))[i] for i in order], dtype=object), float(time.max()) + 0.5,
                  TempoMap.constant(), np.zeros(0), np.zeros(0, np.int16))
    take = prepare_take(score, kit, note_map="td11")
    back = np.argsort(order)
    return [LIMBS[k] if k >= 0 else None for k in take.limb[back]], list(take.reason[back])


def test_the_lead_hand_plays_the_hihat(tmp_path):
    """By default the right hand crosses over to the hi-hat and the left plays the snare; with
    ``lead_hand = "left_hand"`` (open-handed) the left rides the hi-hat and the right plays the snare."""
    default, _ = _limbs(load_kit("rock"), STANDARD)
    assert default == ["right_hand"] * 8 + ["left_hand"] * 2
    opened, reasons = _limbs(_kit(tmp_path, 'lead_hand = "left_hand"\n'), STANDARD)
    assert opened == ["left_hand"] * 8 + ["right_hand"] * 2 and set(reasons) == {None}


def test_the_left_handed_kit_leads_with_the_left_hand():
    """The mirrored rock kit: its hi-hat on the player's right, the left hand crosses over to it and
    the right plays the snare (the right-handed groove mirrored)."""
    limbs, _ = _limbs(load_kit("rock", left_handed=True), STANDARD)
    assert limbs == ["left_hand"] * 8 + ["right_hand"] * 2


def test_a_limb_per_piece_and_per_articulation(tmp_path):
    """``tom_mid = "left_hand"`` puts every mid-tom note on the left hand (by side it is the right's),
    ``snare.rim = "right_hand"`` the snare's rimshots on the right while its head notes stay left, and
    ``ride = "left_hand"`` leaves the ride unplayable: the left arm does not reach it (sticking's
    reason, ``"out of reach"``)."""
    notes = [(0.0, 45), (0.5, 45), (1.0, 38), (1.5, 40), (2.0, 38), (2.5, 51)]
    default, _ = _limbs(load_kit("rock"), notes)
    assert default == ["right_hand", "right_hand", "left_hand", "left_hand", "left_hand", "right_hand"]
    kit = _kit(tmp_path, '[sticking.limbs]\ntom_mid = "left_hand"\nsnare.rim = "right_hand"\nride = "left_hand"\n')
    limbs, reasons = _limbs(kit, notes)
    assert limbs == ["left_hand", "left_hand", "left_hand", "right_hand", "left_hand", None]
    assert reasons == [None] * 5 + ["out of reach"]
    # a note list's own limb column wins over the kit's rule
    limbs, _ = _limbs(kit, notes, limb=["right_hand"] + [None] * 5)
    assert limbs[:2] == ["right_hand", "left_hand"]


def test_the_times_of_the_rules(tmp_path):
    """``min_interval``: snare notes 0.15 s apart stay on one hand at the default 0.1 s and alternate
    at 0.2 s. ``foot_interval``: a kick 40 ms after a kick is too soon at the default 45 ms and a
    heel-toe double at 30 ms. ``double_interval`` = ``min_interval`` (no doubles): 32nds 37.5 ms apart,
    all played by alternating doubles by default, leave every third note without a hand."""
    rolls = [(k * 0.15, 38) for k in range(4)]
    assert _limbs(load_kit("rock"), rolls)[0] == ["left_hand"] * 4
    assert _limbs(_kit(tmp_path, "min_interval = 0.2\n"), rolls)[0] == ["left_hand", "right_hand"] * 2
    kicks = [(0.0, 36), (0.04, 36)]
    assert _limbs(load_kit("rock"), kicks) == (["right_foot", None], [None, "no free foot"])
    assert _limbs(_kit(tmp_path, "foot_interval = 0.03\n"), kicks)[0] == ["right_foot"] * 2
    sixteenths = [(k * 0.0375, 38) for k in range(6)]
    assert None not in _limbs(load_kit("rock"), sixteenths)[0]
    limbs, reasons = _limbs(_kit(tmp_path, "double_interval = 0.1\n"), sixteenths)
    assert limbs == ["left_hand", "right_hand", None] * 2 and reasons[2::3] == ["no free hand"] * 2


def test_a_live_session_starts_from_the_kits_rules(tmp_path):
    """A live session on a kit with ``[sticking]`` times starts from them (the rock kit's are the
    defaults), and ``set`` still changes them."""
    session = Session(_kit(tmp_path, "min_interval = 0.2\ndouble_interval = 0.05\n"))
    assert session.settings["sticking.min_interval"] == 0.2 and session.settings["sticking.double_interval"] == 0.05
    session.set("sticking.min_interval", 0.15)
    assert session.settings["sticking.min_interval"] == 0.15
    assert Session("rock").settings["sticking.min_interval"] == 0.1


def test_an_override_out_of_reach_gets_its_reason_from_sticking():
    """A limb override the ``allowed`` mask says cannot reach its note is unplayable, ``"out of reach"``,
    as sticking returns it (and the limb's time is not taken); a note list naming the right foot for a
    snare note gets the same reason in the take."""
    time = np.array([0.0, 0.05])
    piece = np.array(["snare", "snare"], dtype=object)
    allowed = np.array([[True, False, False, False], [True, True, False, False]])
    limb, reason = assign_limbs(time, piece, np.array(["head", "head"], dtype=object), np.array([0.05, 0.05]),
                                np.array(["left_hand", None], dtype=object), allowed=allowed)
    assert limb.tolist() == [-1, 1] and list(reason) == ["out of reach", None]
    limbs, reasons = _limbs(load_kit("rock"), [(0.0, 38), (0.5, 38)], limb=["right_foot", None])
    assert limbs == [None, "left_hand"] and reasons == ["out of reach", None]


BAD = [
    ('lead_hand = "middle"\n', "sticking.lead_hand", "right_hand, left_hand"),
    ("min_interval = -0.1\n", "sticking.min_interval", "positive number"),
    ("double_interval = 0.2\n", "sticking.double_interval", "at most min_interval"),
    ("alternate = false\n", "alternate", "known: double_interval"),
    ('[sticking.limbs]\ngong = "left_hand"\n', "sticking.limbs.gong", "the kit has kick, snare"),
    ('[sticking.limbs]\nsnare = "right_foot"\n', "sticking.limbs.snare", "right_hand, left_hand"),
    ('[sticking.limbs]\nsnare.flam = "left_hand"\n', "sticking.limbs.snare.flam", "expected one of head, rim"),
    ('limbs = "right_hand"\n', "sticking.limbs", "PIECE = limb"),
]


@pytest.mark.parametrize(("sticking", "key", "expected"), BAD, ids=[b[1] for b in BAD])
def test_a_bad_rule_names_the_file_the_key_and_what_it_expects(tmp_path, sticking, key, expected):
    """Each bad ``[sticking]`` entry is refused when the kit is read: the UserError names the kit file,
    the key and the values it expects."""
    with pytest.raises(UserError) as info:
        _kit(tmp_path, sticking)
    message = str(info.value)
    assert str(tmp_path / "kit.toml") in message and key in message and expected in message, message


def test_a_bad_rule_exits_2_from_the_cli_with_one_line(tmp_path, capsys):
    """``warp-percussion play groove.mid --kit bad.toml``: status 2, one line on stderr naming the kit
    file and the rule, no traceback, and no output folder."""
    path = tmp_path / "bad.toml"
    path.write_text((KIT_DIR / "rock.toml").read_text() + '\n[sticking]\nlead_hand = "middle"\n')
    out = tmp_path / "out"
    assert main(["--quiet", "play", str(GROOVE), "--kit", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "sticking.lead_hand" in err[0], err
    assert "Traceback" not in err[0] and not out.exists()
