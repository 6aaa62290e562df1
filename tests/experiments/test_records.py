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


# --- session 5, from the survivors of mutmut's run of records (each run against its mutant) ---


def test_a_file_of_one_stray_byte_becomes_a_clean_csv(tmp_path):
    # a 1-byte file (a stray newline) has a header row [] that is not the schema: it is migrated
    # (to a header alone), not appended to after the byte
    path = tmp_path / "rows.csv"
    path.write_bytes(b"\n")
    append_rows(path, [{"pair": "p", "n": 1, "seed": 0, "score": 2.5}], schema=SCHEMA)
    assert path.read_bytes() == b"pair,n,seed,score,ok,error\r\np,1,0,2.5,,\r\n"
    assert [r["score"] for r in read_rows(path, schema=SCHEMA, key=KEY)] == [2.5]


def test_migrating_an_older_schema_keeps_every_row(tmp_path):
    # the rewrite reads the old file with key=() and latest_only=False: read latest-only with
    # no key, every row would share the empty key and only the last would be kept
    path = tmp_path / "rows.csv"
    old = {k: SCHEMA[k] for k in ("pair", "n", "seed", "score", "error")}
    append_rows(path, [
        {"pair": "p", "n": 1, "seed": 0, "score": 1.0, "error": "failed"},
        {"pair": "q", "n": 2, "seed": 1, "score": 2.0},
        {"pair": "p", "n": 1, "seed": 0, "score": 3.0},  # the retry of the first
    ], schema=old)
    append_rows(path, [{"pair": "r", "n": 3, "seed": 2, "score": 4.0}], schema=SCHEMA)
    every = read_rows(path, schema=SCHEMA, key=KEY, latest_only=False)
    assert [(r["pair"], r["score"], r["error"]) for r in every] == [
        ("p", 1.0, "failed"), ("q", 2.0, ""), ("p", 3.0, ""), ("r", 4.0, "")]


def test_text_with_line_breaks_round_trips_exactly(tmp_path):
    # the file is read with newline="" (as the csv module requires): universal newlines would
    # turn a quoted \r\n or \r into \n
    path = tmp_path / "rows.csv"
    texts = ["Traceback:\r\n  line 1", "a\rb", "c\nd", "e\r\n\r\nf"]
    append_rows(path, [{"pair": t, "n": i, "seed": 0, "error": t} for i, t in enumerate(texts)], schema=SCHEMA)
    back = read_rows(path, schema=SCHEMA, key=KEY)
    assert [(r["pair"], r["error"]) for r in back] == [(t, t) for t in texts]
    assert finished_keys(path, schema=SCHEMA, key=KEY) == set()  # each holds an error


def test_todays_file_reads_its_renamed_columns_and_prefers_them_to_old_names(tmp_path):
    path = tmp_path / "rows.csv"
    row = {"method": "m", "n_samples": 10, "seed": 0,
           **{new: 0.125 * (i + 1) for i, new in enumerate(RENAMED_COLUMNS.values())}}
    append_rows(path, [row])
    (back,) = read_rows(path)
    assert {c: back[c] for c in RENAMED_COLUMNS.values()} == {
        "diag_distinct_fraction": 0.125, "diag_box_spread_mean": 0.25, "diag_box_spread_min": 0.375,
        "diag_pool_share": 0.5}
    # a file holding both an old name and today's name: today's column is read
    old_name, new_name = next(iter(RENAMED_COLUMNS.items()))
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows([["method", "n_samples", "seed", old_name, new_name], ["m", "10", "0", "0.25", "0.75"]])
    (back,) = read_rows(path)
    assert back[new_name] == 0.75


def test_a_schema_type_outside_the_four_is_named_by_its_name_in_the_error(tmp_path):
    import numpy as np

    path = tmp_path / "rows.csv"
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows([["pair", "n", "seed", "x"], ["p", "1", "0", "abc"]])
    schema = {"pair": (str, ""), "n": (int, ""), "seed": (int, ""), "x": (np.float32, "")}
    msg = f"{path} is not a valid sweep CSV: line 2, column 'x' holds 'abc', not float32."
    with pytest.raises(ValueError, match=re.escape(msg)):
        read_rows(path, schema=schema, key=KEY)


def test_non_ascii_text_round_trips_under_an_ascii_locale(tmp_path):
    # append_rows and read_rows use UTF-8 as _rewrite (atomic_write) does, whatever the locale:
    # with the locale's encoding, an ASCII locale could not append "χ", and a file migrated by
    # _rewrite (UTF-8) would be read back as mojibake under a Latin-1 one
    import os
    import subprocess
    import sys

    path = tmp_path / "rows.csv"
    text = "χ → TrLSPI: ‖w‖ = ∞"
    script = (
        "import sys\n"
        "from gym_transfer.experiments.records import append_rows, read_rows\n"
        "schema = {'pair': (str, ''), 'n': (int, ''), 'seed': (int, ''), 'error': (str, '')}\n"
        "path, text = sys.argv[1], sys.argv[2].encode('ascii').decode('unicode_escape')\n"
        "append_rows(path, [{'pair': text, 'n': 1, 'seed': 0, 'error': text}], schema=schema)\n"
        "row, = read_rows(path, schema=schema, key=('pair', 'n', 'seed'))\n"
        "assert row['pair'] == row['error'] == text, row\n"
        "import locale; print(locale.getpreferredencoding(False))\n"
    )
    env = {**os.environ, "LC_ALL": "C", "LANG": "C", "PYTHONCOERCECLOCALE": "0", "PYTHONUTF8": "0"}
    arg = text.encode("unicode_escape").decode("ascii")
    out = subprocess.run([sys.executable, "-X", "utf8=0", "-c", script, str(path), arg],
                         env=env, capture_output=True, text=True, encoding="utf-8")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().lower() in ("ansi_x3.4-1968", "ascii", "us-ascii")  # the locale really was ASCII
    assert path.read_bytes().decode("utf-8").splitlines()[1].startswith(text)
