"""Layer 2 (beside :mod:`warp_percussion.bodies`): the music to play: MIDI files and note lists read
into a :class:`Score` (note times in seconds from the tempo map), MIDI written back, and note maps
onto the kit's pieces and articulations (docs/score.md)."""

from .midi import read_midi, write_midi
from .notelist import SUFFIXES, find_scores, read_note_list, read_score
from .notemap import ARTICULATIONS, GM, PIECES, TD11, NoteMap, load_note_map
from .notes import LIMBS, Score, TempoMap

__all__ = ["ARTICULATIONS", "GM", "LIMBS", "PIECES", "SUFFIXES", "TD11", "NoteMap", "Score", "TempoMap",
           "find_scores", "load_note_map", "read_midi", "read_note_list", "read_score", "write_midi"]
