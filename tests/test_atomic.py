"""Whole-or-absent files (mjx_walk.atomic): a failed write leaves the old file and no temp file."""

import json

import numpy as np
import pytest

from mjx_walk import atomic


def test_json_safe_writes_null():
    assert atomic.json_safe({"a": float("nan"), "b": [1.0, float("inf")], "c": np.float32(2.5)}) == \
        {"a": None, "b": [1.0, None], "c": 2.5}


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temp(tmp_path):
    p = tmp_path / "m.json"
    atomic.write_json_atomic(p, {"x": 1})

    def boom(f):
        f.write(b"partial")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic.write_atomic(p, boom)
    assert json.loads(p.read_text()) == {"x": 1}
    assert sorted(q.name for q in tmp_path.iterdir()) == ["m.json"]


def test_the_temp_file_is_hidden_until_the_rename(tmp_path):
    p = tmp_path / "t.txt"
    seen = []
    atomic.write_atomic(p, lambda f: f.write(b"abc"), before_rename=lambda: seen.extend(
        q.name for q in tmp_path.iterdir()))
    assert p.read_bytes() == b"abc"
    assert len(seen) == 1 and seen[0].startswith(".t.txt.") and seen[0].endswith(".tmp")
    atomic.write_json_atomic(p, {"v": float("nan"), "k": (1, 2)})
    assert json.loads(p.read_text()) == {"v": None, "k": [1, 2]}


def test_write_csv_atomic_round_trips_through_the_csv_module(tmp_path):
    """Rows come back from csv.DictReader as written (NaN as an empty field), no temp file is
    left beside the table, and an empty table is refused rather than written headerless."""
    import csv
    import math

    rows = [{"variant": "paper (base)", "fell": False, "speed_err_max": 0.0125, "t_fall": math.nan},
            {"variant": "flat, foot", "fell": True, "speed_err_max": math.nan, "t_fall": 7.4}]
    path = tmp_path / "ab.csv"
    atomic.write_csv_atomic(path, rows)
    with open(path, newline="") as f:
        back = list(csv.DictReader(f))
    assert back == [{"variant": "paper (base)", "fell": "False", "speed_err_max": "0.0125", "t_fall": ""},
                    {"variant": "flat, foot", "fell": "True", "speed_err_max": "", "t_fall": "7.4"}]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ab.csv"]
    with pytest.raises(ValueError, match="no rows"):
        atomic.write_csv_atomic(tmp_path / "empty.csv", [])


def test_write_table_atomic_makes_the_folder_and_both_files(tmp_path):
    """STEM.csv holds the rows (read back by csv.DictReader), STEM.md the text; no temp files."""
    import csv

    stem = tmp_path / "new" / "ab_200s"
    atomic.write_table_atomic(stem, [{"variant": "paper", "fell": 0}], "| variant |\n")
    with open(str(stem) + ".csv", newline="") as f:
        assert list(csv.DictReader(f)) == [{"variant": "paper", "fell": "0"}]
    assert open(str(stem) + ".md").read() == "| variant |\n"
    assert sorted(p.name for p in (tmp_path / "new").iterdir()) == ["ab_200s.csv", "ab_200s.md"]
