"""Note maps: which kit piece and articulation a MIDI note number asks for (docs/score.md)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import UserError
from ..core.files import read_text

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

__all__ = ["ARTICULATIONS", "GM", "PIECES", "PIECE_ARTICULATIONS", "TD11", "TD11_ONLY", "NoteMap", "load_note_map"]

PIECE_ARTICULATIONS = {
    "kick": ("kick",),
    "snare": ("head", "rim", "cross_stick"),
    "hihat": ("closed", "open", "closed_edge", "open_edge", "pedal"),
    "tom_high": ("head", "rim"),
    "tom_mid": ("head", "rim"),
    "tom_floor": ("head", "rim"),
    "crash": ("bow", "edge", "bell"),
    "ride": ("bow", "edge", "bell"),
}
"""The rock kit's pieces and the articulations each can play; the first is the piece's default."""

PIECES = tuple(PIECE_ARTICULATIONS)
ARTICULATIONS = ("head", "rim", "cross_stick", "bow", "edge", "bell", "open", "closed", "open_edge", "closed_edge",
                 "pedal", "kick")
"""head; rim (rimshot: tip on the head and shaft on the rim); cross_stick (shaft across the rim);
a cymbal's bow, edge and bell; the hi-hat's bow struck open or closed, its edge open or closed, and
its pedal (the foot's chick); kick (the beater)."""


@dataclass(frozen=True)
class NoteMap:
    """Note number -> (piece, articulation).

    Attributes:
        name: ``"gm"``, ``"td11"``, or a TOML map's ``name`` (its path where it has none).
        pieces: Note number 0..127 -> (piece, articulation); notes not in it are unmapped.
    """

    name: str
    pieces: dict[int, tuple[str, str]]

    def apply(self, note: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[int, int]]:
        """Map notes (n,) to their pieces (n,) object (None where unmapped) and articulations (n,)
        object (None where unmapped); and the number of unmapped notes per note number."""
        note = np.asarray(note, np.int64)
        piece, articulation = np.full(128, None, dtype=object), np.full(128, None, dtype=object)
        mapped = np.zeros(128, bool)
        for number, (p, a) in self.pieces.items():
            piece[number], articulation[number], mapped[number] = p, a, True
        unmapped, counts = np.unique(note[~mapped[note]], return_counts=True)
        return piece[note], articulation[note], {int(k): int(c) for k, c in zip(unmapped, counts)}

    def note_for(self, piece: str, articulation: str | None = None) -> int | None:
        """The lowest note that plays ``piece`` with ``articulation`` (default: the piece's first,
        :data:`PIECE_ARTICULATIONS`), or None where the map has none."""
        wanted = articulation or PIECE_ARTICULATIONS.get(piece, (None,))[0]
        notes = [n for n, (p, a) in self.pieces.items() if p == piece and a == wanted]
        return min(notes) if notes else None


TD11 = NoteMap("td11", {
    36: ("kick", "kick"),
    38: ("snare", "head"), 40: ("snare", "rim"), 37: ("snare", "cross_stick"),
    48: ("tom_high", "head"), 50: ("tom_high", "rim"),
    45: ("tom_mid", "head"), 47: ("tom_mid", "rim"),
    43: ("tom_floor", "head"), 58: ("tom_floor", "rim"),
    46: ("hihat", "open"), 26: ("hihat", "open_edge"),
    42: ("hihat", "closed"), 22: ("hihat", "closed_edge"),
    44: ("hihat", "pedal"),
    49: ("crash", "bow"), 55: ("crash", "edge"), 57: ("crash", "bow"), 52: ("crash", "edge"),
    51: ("ride", "bow"), 59: ("ride", "edge"), 53: ("ride", "bell"),
})
"""The Roland TD-11 map of the Groove MIDI Dataset; both crashes onto the kit's one crash."""

GM = NoteMap("gm", {
    35: ("kick", "kick"), 36: ("kick", "kick"),
    37: ("snare", "cross_stick"), 38: ("snare", "head"), 40: ("snare", "head"),
    41: ("tom_floor", "head"), 43: ("tom_floor", "head"),
    45: ("tom_mid", "head"), 47: ("tom_mid", "head"),
    48: ("tom_high", "head"), 50: ("tom_high", "head"),
    42: ("hihat", "closed"), 44: ("hihat", "pedal"), 46: ("hihat", "open"),
    49: ("crash", "bow"), 52: ("crash", "edge"), 55: ("crash", "bow"), 57: ("crash", "bow"),
    51: ("ride", "bow"), 53: ("ride", "bell"), 59: ("ride", "bow"),
})
"""General MIDI level 1 percussion (channel 10), the notes a drum kit plays: both bass drums, side
stick, both snares (40, electric snare, is a second snare sound, not a rimshot), the six toms onto
three, the three hi-hats, crash 1 and 2, splash (55) onto the crash, Chinese cymbal (52) as the
crash's edge, ride 1 and 2 and the ride bell. Hand percussion (39, 54, 56, 58, 60-81) is unmapped."""

TD11_ONLY = (22, 26, 58)
"""Notes the TD-11 map defines and General MIDI does not (58 is GM's vibraslap)."""


def load_note_map(spec: str, note: np.ndarray | None = None) -> NoteMap:
    """The map ``spec`` names: ``"gm"``, ``"td11"``, a TOML file, or ``"auto"``: TD-11 when ``note``
    (the score's note numbers) holds a note of :data:`TD11_ONLY`, else GM."""
    if spec == "auto":
        if note is None:
            raise ValueError("load_note_map('auto') needs the score's notes")
        return TD11 if np.isin(np.asarray(note), TD11_ONLY).any() else GM
    if spec in ("gm", "td11"):
        return GM if spec == "gm" else TD11
    path = Path(spec)
    if path.suffix.lower() != ".toml" or not path.is_file():
        raise UserError(f"--map {spec!r}: expected auto, gm, td11 or a note map file (.toml)"
                        + (": no such file" if path.suffix.lower() == ".toml" else ""))
    return _read_toml(path)


def _read_toml(path: Path) -> NoteMap:
    """A user's note map: ``name = "..."`` (optional) and ``[notes]`` of ``NOTE = "piece"`` or
    ``NOTE = { piece = "...", articulation = "..." }``."""
    try:
        data = tomllib.loads(read_text(path, what="TOML note map"))
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: not valid TOML: {exc}") from None
    unknown = sorted(set(data) - {"name", "notes"})
    if unknown:
        raise UserError(f"{path}: unknown key {unknown[0]!r}; a note map has name and [notes]")
    name = data.get("name", str(path))
    if not isinstance(name, str) or not name:
        raise UserError(f"{path}: name = {name!r}; expected a non-empty string")
    notes = data.get("notes")
    if not isinstance(notes, dict) or not notes:
        raise UserError(f"{path}: no [notes] table; expected entries such as 36 = \"kick\"")
    pieces = {}
    for key, value in notes.items():
        where = f"{path}: notes.{key}"
        if not re.fullmatch(r"\d{1,3}", key) or int(key) > 127:
            raise UserError(f"{where}: expected a MIDI note number 0..127 as the key")
        if isinstance(value, str):
            value = {"piece": value}
        if not isinstance(value, dict):
            raise UserError(f"{where} = {value!r}: expected a piece name or {{ piece = ..., articulation = ... }}")
        extra = sorted(set(value) - {"piece", "articulation"})
        if extra:
            raise UserError(f"{where}: unknown key {extra[0]!r}; expected piece and articulation")
        piece = value.get("piece")
        if not isinstance(piece, str) or not piece:
            raise UserError(f"{where}: piece = {piece!r}; expected a piece name such as {', '.join(PIECES)}")
        allowed = PIECE_ARTICULATIONS.get(piece, ARTICULATIONS)
        articulation = value.get("articulation", allowed[0])
        if articulation not in allowed:
            raise UserError(f"{where}: articulation = {articulation!r}; expected one of {', '.join(allowed)}"
                            + (f" for the {piece}" if piece in PIECE_ARTICULATIONS else ""))
        pieces[int(key)] = (piece, articulation)
    return NoteMap(name, pieces)
