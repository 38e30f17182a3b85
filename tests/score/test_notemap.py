"""Note maps: GM against the General MIDI level 1 percussion names, TD-11 against the Groove MIDI
Dataset's table, auto-detection, unmapped counts, and user TOML maps with their errors."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from warp_percussion.core.errors import UserError
from warp_percussion.score import GM, PIECES, TD11, load_note_map
from warp_percussion.score.notemap import PIECE_ARTICULATIONS

GMD_README = Path(__file__).resolve().parents[3] / "shared" / "gmd" / "README.md"  # ../shared beside the checkout

GM_PERCUSSION = [
    "Acoustic Bass Drum", "Bass Drum 1", "Side Stick", "Acoustic Snare", "Hand Clap", "Electric Snare",
    "Low Floor Tom", "Closed Hi-Hat", "High Floor Tom", "Pedal Hi-Hat", "Low Tom", "Open Hi-Hat", "Low-Mid Tom",
    "Hi-Mid Tom", "Crash Cymbal 1", "High Tom", "Ride Cymbal 1", "Chinese Cymbal", "Ride Bell", "Tambourine",
    "Splash Cymbal", "Cowbell", "Crash Cymbal 2", "Vibraslap", "Ride Cymbal 2", "Hi Bongo", "Low Bongo",
    "Mute Hi Conga", "Open Hi Conga", "Low Conga", "High Timbale", "Low Timbale", "High Agogo", "Low Agogo",
    "Cabasa", "Maracas", "Short Whistle", "Long Whistle", "Short Guiro", "Long Guiro", "Claves", "Hi Wood Block",
    "Low Wood Block", "Mute Cuica", "Open Cuica", "Mute Triangle", "Open Triangle",
]
"""General MIDI level 1 percussion key map, notes 35 to 81 (channel 10)."""


def gm_piece(name: str) -> str | None:
    """The kit piece a GM percussion sound's name asks for, by its words."""
    for words, piece in (("Bass Drum", "kick"), ("Snare", "snare"), ("Side Stick", "snare"),
                         ("Floor Tom", "tom_floor"), ("Low Tom", "tom_mid"), ("Low-Mid Tom", "tom_mid"),
                         ("Hi-Mid Tom", "tom_high"), ("High Tom", "tom_high"), ("Hi-Hat", "hihat"),
                         ("Crash", "crash"), ("Splash", "crash"), ("Chinese", "crash"), ("Ride", "ride")):
        if words in name:
            return piece
    return None


def test_gm_map_follows_the_general_midi_names():
    """Every GM percussion note a drum kit plays maps to the piece its name says; hand percussion and
    notes outside 35..81 stay unmapped; side stick is a cross-stick, pedal hi-hat the pedal, the bell the bell."""
    for number, name in enumerate(GM_PERCUSSION, start=35):
        assert GM.pieces.get(number, (None,))[0] == gm_piece(name), (number, name)
    assert set(GM.pieces) <= set(range(35, 82))
    assert GM.pieces[37] == ("snare", "cross_stick") and GM.pieces[44] == ("hihat", "pedal")
    assert GM.pieces[46] == ("hihat", "open") and GM.pieces[42] == ("hihat", "closed")
    assert GM.pieces[53] == ("ride", "bell")


@pytest.mark.skipif(not GMD_README.is_file(), reason="the shared Groove MIDI Dataset is not here")
def test_td11_map_follows_the_groove_midi_dataset_table():
    """Each note of the README's TD-11 table maps to the piece of its GMD class and the articulation
    its voice names (head, rim, cross-stick, bow/edge/bell, hi-hat open/closed, pedal)."""
    classes = {"bass drum": "kick", "snare": "snare", "high tom": "tom_high", "low-mid tom": "tom_mid",
               "high floor tom": "tom_floor", "open hi-hat": "hihat", "closed hi-hat": "hihat", "crash": "crash",
               "ride": "ride"}
    table = re.findall(r"^\| ([\d, ]+) \| ([^|]+) \| ([^|]+) \|$", GMD_README.read_text(), re.M)
    seen = set()
    for numbers, voices, gmd_class in table:
        voices = [v.strip() for v in voices.split(",")]
        for number, voice in zip(map(int, numbers.split(",")), voices):
            piece, articulation = TD11.pieces[number]
            assert piece == classes[gmd_class.strip()], (number, voice)
            if piece == "hihat" and voice != "hi-hat pedal":
                state = "open" if "open" in voices[0] else "closed"
                expected = state + ("_edge" if "edge" in voice else "")
            else:
                expected = next((a for w, a in (("cross-stick", "cross_stick"), ("rim", "rim"), ("edge", "edge"),
                                                ("bell", "bell"), ("bow", "bow"), ("pedal", "pedal"),
                                                ("kick", "kick")) if w in voice), "head")
            assert articulation == expected, (number, voice)
            seen.add(number)
    assert seen == set(TD11.pieces) and len(seen) == 22


def test_apply_counts_unmapped_notes_and_auto_picks_the_map():
    """apply gives pieces and articulations per note (None where unmapped) and counts the unmapped per
    note number; auto takes TD-11 only for a file with 22, 26 or 58."""
    note = np.array([36, 38, 39, 58, 39, 81, 42])
    piece, articulation, unmapped = GM.apply(note)
    assert list(piece) == ["kick", "snare", None, None, None, None, "hihat"]
    assert list(articulation) == ["kick", "head", None, None, None, None, "closed"]
    assert unmapped == {39: 2, 58: 1, 81: 1}
    assert TD11.apply(note)[2] == {39: 2, 81: 1}
    assert load_note_map("auto", note).name == "td11"
    assert load_note_map("auto", np.array([36, 38, 42, 46])).name == "gm"
    assert load_note_map("auto", np.array([22])) is TD11 and load_note_map("gm") is GM
    assert all(piece in PIECES and a in PIECE_ARTICULATIONS[piece]
               for m in (GM, TD11) for piece, a in m.pieces.values())


def test_a_user_toml_map(tmp_path):
    """A TOML map: a piece alone takes its default articulation, a table names both; a piece the
    rock kit does not have is kept for the kit to judge."""
    path = tmp_path / "kit.toml"
    path.write_text('name = "my-kit"\n[notes]\n36 = "kick"\n38 = { piece = "snare", articulation = "rim" }\n'
                    '42 = "hihat"\n60 = "cowbell"\n')
    note_map = load_note_map(str(path))
    assert note_map.name == "my-kit"
    assert note_map.pieces == {36: ("kick", "kick"), 38: ("snare", "rim"), 42: ("hihat", "closed"),
                               60: ("cowbell", "head")}
    path.write_text('[notes]\n51 = "ride"\n')
    assert load_note_map(str(path)).name == str(path)


@pytest.mark.parametrize("text, message", [
    ('[notes]\nkick = "kick"\n', "notes.kick: expected a MIDI note number 0..127"),
    ('[notes]\n128 = "kick"\n', "notes.128: expected a MIDI note number 0..127"),
    ('[notes]\n38 = { piece = "snare", articulation = "bell" }\n',
     "notes.38: articulation = 'bell'; expected one of head, rim, cross_stick for the snare"),
    ('[notes]\n60 = { piece = "gong", articulation = "smash" }\n', "notes.60: articulation = 'smash'"),
    ('[notes]\n38 = 5\n', "notes.38 = 5: expected a piece name"),
    ('[notes]\n38 = { piece = 5 }\n', "notes.38: piece = 5; expected a piece name"),
    ('[notes]\n38 = { piece = "snare", hand = "left" }\n', "notes.38: unknown key 'hand'"),
    ('kit = "rock"\n[notes]\n36 = "kick"\n', "unknown key 'kit'"),
    ('name = "x"\n', "no [notes] table"),
    ('[notes\n', "not valid TOML"),
])
def test_bad_toml_maps_name_file_and_key(tmp_path, text, message):
    """Bad keys, notes outside 0..127, articulations a piece cannot play or that do not exist, pieces
    that are not strings, unknown keys, no notes, bad TOML: a UserError naming the file and the key."""
    path = tmp_path / "map.toml"
    path.write_text(text)
    with pytest.raises(UserError) as error:
        load_note_map(str(path))
    assert str(error.value).startswith(f"{path}: ") and message in str(error.value), error.value


def test_unknown_map_names_are_refused(tmp_path):
    """A map that is neither auto, gm, td11 nor a TOML file is refused, naming what is expected."""
    with pytest.raises(UserError, match="--map 'roland': expected auto, gm, td11 or a note map file"):
        load_note_map("roland")
    with pytest.raises(UserError, match="no such file"):
        load_note_map(str(tmp_path / "absent.toml"))


def test_a_pieces_note_is_its_general_midi_note():
    """note_for gives the lowest GM note that plays a piece with its default articulation, the notes
    General MIDI level 1 names: Acoustic Bass Drum 35, Acoustic Snare 38, Closed Hi-Hat 42, Pedal
    Hi-Hat 44, Hi-Mid Tom 48, Low Tom 45, Low Floor Tom 41, Crash Cymbal 1 49, Ride Cymbal 1 51."""
    from warp_percussion.score.notemap import GM

    named = {"kick": 35, "snare": 38, "hihat": 42, "tom_high": 48, "tom_mid": 45, "tom_floor": 41, "crash": 49,
             "ride": 51}
    assert {piece: GM.note_for(piece) for piece in named} == named
    assert GM.note_for("hihat", "pedal") == 44 and GM.note_for("timpani_32") is None
