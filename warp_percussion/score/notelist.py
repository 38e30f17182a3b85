"""Note lists (CSV, Parquet), and finding and reading any score by its suffix (docs/score.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.errors import UserError
from .midi import read_midi
from .notes import LIMBS, Score, TempoMap

__all__ = ["SUFFIXES", "find_scores", "read_note_list", "read_score"]

SUFFIXES = (".mid", ".midi", ".csv", ".parquet")
"""The suffixes of the scores :func:`read_score` reads (case-insensitive)."""

COLUMNS = ("time", "note", "velocity")
"""A note list's required columns: note-on time [s], MIDI note number 0..127, velocity 1..127."""


def _table(path: Path):
    """The file as a DataFrame, or a UserError saying why it cannot be read."""
    import pandas as pd

    try:
        if path.suffix.lower() == ".csv":
            return pd.read_csv(path, skipinitialspace=True)
        return pd.read_parquet(path)
    except (OSError, ValueError, pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: not a readable {path.suffix.lower()[1:].upper()} note list ({exc})") from None


def _shown(value) -> str:
    """A cell as an error message shows it: text quoted, numbers plain, a missing value as empty."""
    import pandas as pd

    return repr(value) if isinstance(value, str) else "empty" if pd.isna(value) else str(value)


def _choke(table, path: Path, row) -> np.ndarray:
    """The ``choke`` column, (n,) float64: 0 where a row is a note (empty, false, 0), seconds of hold
    where it is a number > 0, inf where it is true (a hold until its piece's next strike)."""
    import pandas as pd

    if "choke" not in table.columns:
        return np.zeros(len(table))
    column = table["choke"]
    if pd.api.types.is_bool_dtype(column):
        return np.where(column.fillna(False).to_numpy(bool), np.inf, 0.0)
    text = column.astype(str).str.strip().str.lower()
    value = pd.to_numeric(column, errors="coerce").to_numpy(np.float64)
    value = np.where(text == "true", np.inf, np.where(column.isna() | text.isin(["", "false"]), 0.0, value))
    bad = np.flatnonzero(~(value >= 0))
    if bad.size:
        raise UserError(f"{path}: column 'choke' at {row(bad[0])} is {_shown(column.iloc[bad[0]])}; expected "
                        "seconds of hold > 0, true (until the next strike), or false / 0 / empty for a note")
    return value


def read_note_list(path) -> Score:
    """Read a note list: columns ``time`` [s], ``note``, ``velocity`` and optionally ``limb`` (a name of
    :data:`LIMBS` or empty) and ``choke`` (a row whose ``choke`` is seconds of hold > 0, or true: until
    its piece's next strike, is a hand grabbing the piece of its ``note`` at its ``time``, not a note;
    its velocity may be empty). The rows may come in any order; the score is sorted by time (stable)
    and its tempo map is 120 bpm."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: {'expected a note list, found a folder' if path.is_dir() else 'no such file'}")
    table = _table(path)
    csv = path.suffix.lower() == ".csv"

    def row(i: int) -> str:  # where row i of the table sits in the file
        return f"line {i + 2}" if csv else f"row {i}"

    missing = [c for c in COLUMNS if c not in table.columns]
    if missing:
        raise UserError(f"{path}: no column(s) {', '.join(map(repr, missing))}; a note list has columns time [s], "
                        f"note, velocity and optionally limb and choke (found {', '.join(map(str, table.columns))})")
    choke = _choke(table, path, row)
    held = choke > 0
    if not len(table) or held.all():
        raise UserError(f"{path}: no notes (an empty note list)" if not len(table) else f"{path}: no notes (every row "
                        "is a choke)")
    values = {}
    for name, low, high, integral in (("time", 0.0, np.inf, False), ("note", 0, 127, True),
                                      ("velocity", 1, 127, True)):
        column = pd.to_numeric(table[name], errors="coerce").to_numpy(np.float64)
        bad = np.flatnonzero((~np.isfinite(column) | (column < low) | (column > high)
                              | (integral & (column != np.round(column)))) & ~(held & (name == "velocity")))
        if bad.size:
            expected = "a number >= 0 [s]" if name == "time" else f"an integer {low}..{high}"
            raise UserError(f"{path}: column {name!r} at {row(bad[0])} is {_shown(table[name].iloc[bad[0]])}; "
                            f"expected {expected}" + (f" ({bad.size} such rows)" if bad.size > 1 else ""))
        values[name] = column
    limb = np.full(len(table), None, dtype=object)
    if "limb" in table.columns:
        given = table["limb"].notna().to_numpy() & (table["limb"].astype(str).str.strip() != "").to_numpy()
        names = table["limb"].astype(str).str.strip().to_numpy(dtype=object)
        bad = np.flatnonzero(given & ~np.isin(names, LIMBS))
        if bad.size:
            raise UserError(f"{path}: column 'limb' at {row(bad[0])} is {_shown(table['limb'].iloc[bad[0]])}; expected one "
                            f"of {', '.join(LIMBS)} or empty")
        limb[given] = names[given]
    order = np.argsort(values["time"], kind="stable")
    notes, chokes = order[~held[order]], order[held[order]]
    time = values["time"][notes]
    return Score(source=str(path), time=time, note=values["note"][notes].astype(np.int16),
                 velocity=values["velocity"][notes].astype(np.int16), limb=limb[notes],
                 duration=float(values["time"].max()), tempo_map=TempoMap.constant(), pedal_time=np.zeros(0),
                 pedal_value=np.zeros(0, np.int16), choke_time=values["time"][chokes],
                 choke_until=values["time"][chokes] + choke[chokes], choke_note=values["note"][chokes].astype(np.int16))


def read_score(path, *, channel: int | None = 9) -> Score:
    """Read a MIDI file (``.mid``, ``.midi``: notes on 0-based ``channel``, None for all) or a note list
    (``.csv``, ``.parquet``), by its suffix."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise UserError(f"{path}: unknown kind of score {path.suffix!r}; expected {', '.join(SUFFIXES)}")
    return read_midi(path, channel=channel) if suffix in (".mid", ".midi") else read_note_list(path)


def find_scores(path) -> list[Path]:
    """The scores a path names: a file, or every file with a suffix of :data:`SUFFIXES` under a folder
    (recursive, sorted). Two that would play into one output folder (the same path under the folder
    without its suffix: ``a.mid`` and ``a.csv``) are refused."""
    path = Path(path)
    if path.is_file():
        if path.suffix.lower() not in SUFFIXES:
            raise UserError(f"{path}: unknown kind of score {path.suffix!r}; expected {', '.join(SUFFIXES)}")
        return [path]
    if not path.is_dir():
        raise UserError(f"{path}: no such file or folder")
    found = sorted(p for p in path.rglob("*") if p.suffix.lower() in SUFFIXES and p.is_file())
    if not found:
        raise UserError(f"{path}: no scores in this folder (no file ending {', '.join(SUFFIXES)})")
    seen = {}
    for score in found:
        key = score.relative_to(path).with_suffix("")
        if key in seen:
            raise UserError(f"{seen[key]} and {score} would play into one output folder ({key}); rename one")
        seen[key] = score
    return found
