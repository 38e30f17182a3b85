"""Note lists (CSV written by the csv module, Parquet by pyarrow), their validation, read_score's
dispatch and find_scores over a folder."""

from __future__ import annotations

import csv

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from warp_percussion.core.errors import UserError
from warp_percussion.score import find_scores, read_note_list, read_score
from warp_percussion.score.notelist import SUFFIXES


def write_csv(path, rows, header=("time", "note", "velocity", "limb")):
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)
    return path


ROWS = [(0.5, 38, 90, "left_hand"), (0.0, 36, 110, ""), (0.25, 42, 60, "right_hand"), (0.25, 44, 40, "")]


def test_csv_and_parquet_give_one_score_sorted_by_time(tmp_path):
    """A CSV and a Parquet file of the same rows (in any order) give the same score, sorted by time
    (stable: of two notes at 0.25 s the first row stays first), limbs kept, 120 bpm."""
    a = read_note_list(write_csv(tmp_path / "a.csv", ROWS))
    time, note, velocity, limb = zip(*ROWS)
    table = pa.table({"time": time, "note": pa.array(note, pa.int8()), "velocity": velocity,
                      "limb": [x or None for x in limb]})
    pq.write_table(table, tmp_path / "b.parquet")
    b = read_score(tmp_path / "b.parquet")
    for score in (a, b):
        np.testing.assert_array_equal(score.time, [0.0, 0.25, 0.25, 0.5])
        assert list(score.note) == [36, 42, 44, 38] and list(score.velocity) == [110, 60, 40, 90]
        assert list(score.limb) == [None, "right_hand", None, "left_hand"]
        assert score.duration == 0.5 and score.tempo_map.tempo[0] == 500_000 and len(score.pedal_time) == 0
    no_limb = read_note_list(write_csv(tmp_path / "c.csv", [r[:3] for r in ROWS], header=("time", "note", "velocity")))
    assert list(no_limb.limb) == [None] * 4


@pytest.mark.parametrize("header, row, message", [
    (("time", "velocity"), (0.1, 90), "no column(s) 'note'"),
    (("time", "note", "velocity"), (0.1, 38, ""), "column 'velocity' at line 3 is empty; expected an integer 1..127"),
    (("time", "note", "velocity"), (-0.1, 38, 90), "column 'time' at line 3 is -0.1; expected a number >= 0"),
    (("time", "note", "velocity"), (0.1, 38, 128), "column 'velocity' at line 3 is 128"),
    (("time", "note", "velocity"), (0.1, 38, 0), "column 'velocity' at line 3 is 0"),
    (("time", "note", "velocity"), (0.1, 38.5, 90), "column 'note' at line 3 is 38.5; expected an integer 0..127"),
    (("time", "note", "velocity"), ("soon", 38, 90), "column 'time' at line 3 is 'soon'"),
    (("time", "note", "velocity", "limb"), (0.1, 38, 90, "right_knee"), "column 'limb' at line 3 is 'right_knee'; "
                                                                        "expected one of right_hand, left_hand"),
])
def test_bad_note_lists_name_file_line_and_value(tmp_path, header, row, message):
    """A missing column, NaN, a negative time, a velocity outside 1..127, a fractional note, text, an
    unknown limb: a UserError naming the file, the line and what was expected."""
    first = (0.0, 36, 100, "right_foot")[: len(header)]
    path = write_csv(tmp_path / "bad.csv", [first, row], header=header)
    with pytest.raises(UserError) as error:
        read_note_list(path)
    assert str(error.value).startswith(f"{path}: ") and message in str(error.value), error.value


def test_bad_parquet_and_empty_lists(tmp_path):
    """A Parquet file's bad row is named by its row number; an empty list and a damaged file are refused."""
    pq.write_table(pa.table({"time": [0.0, np.nan], "note": [36, 38], "velocity": [100, 90]}), tmp_path / "a.parquet")
    with pytest.raises(UserError, match="a.parquet: column 'time' at row 1 is empty"):
        read_note_list(tmp_path / "a.parquet")
    with pytest.raises(UserError, match="empty.csv: no notes"):
        read_note_list(write_csv(tmp_path / "empty.csv", []))
    (tmp_path / "junk.parquet").write_bytes(b"not parquet at all")
    with pytest.raises(UserError, match="junk.parquet: not a readable PARQUET note list"):
        read_note_list(tmp_path / "junk.parquet")
    with pytest.raises(UserError, match="take.txt: unknown kind of score '.txt'"):
        read_score(tmp_path / "take.txt")


def test_find_scores_walks_a_folder_and_refuses_shared_outputs(tmp_path):
    """Every score under a folder (recursive, sorted, suffixes in any case), other files ignored; a
    file alone; two inputs that would share an output folder refused naming both; an empty folder refused."""
    for name in ("b/take.MID", "a.csv", "b/c/d.parquet", "b/notes.txt", "z.midi"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(b"")
    found = find_scores(tmp_path)
    assert [p.relative_to(tmp_path).as_posix() for p in found] == ["a.csv", "b/c/d.parquet", "b/take.MID", "z.midi"]
    assert all(p.suffix.lower() in SUFFIXES for p in found)
    assert find_scores(tmp_path / "a.csv") == [tmp_path / "a.csv"]
    (tmp_path / "b" / "take.csv").write_bytes(b"")
    with pytest.raises(UserError, match=r"take.MID and .*take.csv would play into one output folder \(b/take\)"):
        find_scores(tmp_path)
    (tmp_path / "empty").mkdir()
    with pytest.raises(UserError, match="empty: no scores in this folder"):
        find_scores(tmp_path / "empty")
    with pytest.raises(UserError, match="no such file or folder"):
        find_scores(tmp_path / "absent")
