"""The sweep/benchmark CSV (experiments/records.py) value by value: every type round
trips, the parsing rules, older schemas migrated, renamed columns, custom keys, and the
exact errors (issue 15: written for the mutation run of records and resume)."""

from __future__ import annotations

import csv
import math
import re

import pytest

from gym_transfer.experiments.records import (
    COLUMNS,
    KEY_COLUMNS,
    RENAMED_COLUMNS,
    _parse,
    append_rows,
    finished_keys,
    read_rows,
    run_key,
)

SCHEMA = {  # a benchmark-like table: its own columns and identity
    "pair": (str, "task pair"),
    "n": (int, "samples"),
    "seed": (int, "seed"),
    "score": (float, "a number"),
    "ok": (bool, "a flag"),
    "error": (str, "empty or the exception"),
}
KEY = ("pair", "n", "seed")


def _lines(path):
    with path.open(newline="") as fh:
        return list(csv.reader(fh))


def test_every_type_round_trips_and_is_written_as_documented(tmp_path):
    path = tmp_path / "deep" / "dir" / "rows.csv"  # parents are created
    rows = [
        {"pair": 'a,"b"', "n": 3, "seed": 0, "score": 0.1 + 0.2, "ok": True, "error": ""},
        {"pair": "c", "n": 4, "seed": 1, "score": math.nan, "ok": False, "error": "boom"},
        {"pair": "d", "n": 5, "seed": 2},  # missing keys are written empty
    ]
    append_rows(path, rows[:1], schema=SCHEMA)
    append_rows(path, rows[1:], schema=SCHEMA)
    assert _lines(path) == [
        list(SCHEMA),  # one header, in the schema's order
        ['a,"b"', "3", "0", repr(0.1 + 0.2), "1", ""],
        ["c", "4", "1", "", "0", "boom"],
        ["d", "5", "2", "", "", ""],
    ]
    back = read_rows(path, schema=SCHEMA, key=KEY)
    assert back[0] == rows[0] and back[0]["score"] == 0.30000000000000004  # repr: every digit kept
    assert math.isnan(back[1]["score"]) and {k: v for k, v in back[1].items() if k != "score"} == {
        "pair": "c", "n": 4, "seed": 1, "ok": False, "error": "boom"}
    assert math.isnan(back[2]["score"]) and back[2]["ok"] is False and back[2]["error"] == ""
    assert [type(back[0][c]) for c in SCHEMA] == [str, int, int, float, bool, str]
    assert finished_keys(path, schema=SCHEMA, key=KEY) == {('a,"b"', 3, 0), ("d", 5, 2)}


def test_parsing_rules():
    assert [_parse(t, bool) for t in ("1", "True", "true", "0", "False", "yes", "")] == [
        True, True, True, False, False, False, False]
    assert _parse("3.0", int) == 3 and type(_parse("3.0", int)) is int
    assert math.isnan(_parse("", int)) and math.isnan(_parse("", float))
    assert _parse("", str) == "" and _parse("x", str) == "x" and _parse("2.5", float) == 2.5


def test_latest_only_keeps_the_last_row_of_each_key_in_first_seen_order(tmp_path):
    path = tmp_path / "rows.csv"
    append_rows(path, [
        {"pair": "p", "n": 1, "seed": 0, "score": 1.0, "error": "failed"},
        {"pair": "p", "n": 1, "seed": 1, "score": 2.0},
        {"pair": "p", "n": 1, "seed": 0, "score": 3.0},  # the retry
    ], schema=SCHEMA)
    latest = read_rows(path, schema=SCHEMA, key=KEY)
    assert [(r["seed"], r["score"]) for r in latest] == [(0, 3.0), (1, 2.0)]
    assert len(read_rows(path, schema=SCHEMA, key=KEY, latest_only=False)) == 3
    # another key: all rows share pair "p", so one remains
    assert [r["score"] for r in read_rows(path, schema=SCHEMA, key=("pair",))] == [3.0]
    assert finished_keys(path, schema=SCHEMA, key=KEY) == {("p", 1, 0), ("p", 1, 1)}
    assert run_key({"method": "m", "n_samples": "7", "seed": 2.0}) == ("m", 7, 2)  # typed
    assert run_key({"pair": "p", "n": 1, "seed": 0}, KEY) == ("p", 1, 0)
    assert KEY_COLUMNS == ("method", "n_samples", "seed")


def test_an_older_schema_is_migrated_on_the_next_append(tmp_path):
    path = tmp_path / "rows.csv"
    old = {k: SCHEMA[k] for k in ("pair", "n", "seed", "score")}
    append_rows(path, [{"pair": "p", "n": 1, "seed": 0, "score": 1.5}], schema=old)
    assert _lines(path)[0] == ["pair", "n", "seed", "score"]
    append_rows(path, [{"pair": "p", "n": 2, "seed": 0, "ok": True}], schema=SCHEMA)
    # the old row keeps its values; its new columns are read as missing (a bool as False)
    assert _lines(path) == [list(SCHEMA), ["p", "1", "0", "1.5", "0", ""], ["p", "2", "0", "", "1", ""]]


def test_renamed_columns_are_read_under_their_new_names(tmp_path):
    path = tmp_path / "old.csv"
    old_name, new_name = next(iter(RENAMED_COLUMNS.items()))
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows([["method", "n_samples", "seed", old_name], ["m", "10", "0", "0.25"]])
    (row,) = read_rows(path)
    assert row[new_name] == 0.25 and old_name not in row and list(row) == list(COLUMNS)


def test_errors_are_exact(tmp_path):
    path = tmp_path / "rows.csv"
    with pytest.raises(ValueError, match=re.escape("Row has columns outside the CSV schema: ['a', 'b'].")):
        append_rows(path, [{"pair": "p", "n": 1, "seed": 0}, {"b": 1, "a": 2}], schema=SCHEMA)
    assert not path.exists()  # nothing written: the check comes first
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows([["pair", "score"], ["p", "1"]])
    with pytest.raises(ValueError, match=re.escape(f"{path} is not a sweep CSV: it lacks columns ['n', 'seed'].")):
        read_rows(path, schema=SCHEMA, key=KEY)
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows([list(SCHEMA), ["p", "1", "0", "1.0", "1", ""], ["p", "x", "0", "", "", ""]])
    msg = f"{path} is not a valid sweep CSV: line 3, column 'n' holds 'x', not an integer."
    with pytest.raises(ValueError, match=re.escape(msg)):
        read_rows(path, schema=SCHEMA, key=KEY)
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows([list(SCHEMA), ["p", "1", "0", "high", "", ""]])
    with pytest.raises(ValueError, match=re.escape("column 'score' holds 'high', not a number.")):
        read_rows(path, schema=SCHEMA, key=KEY)
    assert read_rows(tmp_path / "missing.csv") == [] and finished_keys(tmp_path / "missing.csv") == set()
    (tmp_path / "empty.csv").write_text("")
    append_rows(tmp_path / "empty.csv", [{"pair": "p", "n": 1, "seed": 0}], schema=SCHEMA)  # header written
    assert _lines(tmp_path / "empty.csv")[0] == list(SCHEMA)
