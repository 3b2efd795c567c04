"""The files of a results folder (:mod:`bipedknee.study.folder`): JSON conversion, the tables,
the checks of a row file and the manifest's runs, against values written out by hand."""

import csv
import dataclasses
import hashlib
import json
import math

import numpy as np
import pytest

from bipedknee.exceptions import InvalidInput
from bipedknee.study import folder
from bipedknee.study.folder import (
    BOOL,
    INTEGER,
    NUMBER,
    OPTIONAL_TEXT,
    TEXT,
    BadRow,
    check_columns,
    check_gait_file,
    jsonable,
    load_rows,
    read_manifest,
    read_row_file,
    read_rows_file,
    recorded_runs,
    row_record,
    with_this_run,
    write_table,
)


@dataclasses.dataclass(frozen=True)
class _Motor:
    stall_torque: float
    no_load_speed: float


def test_jsonable_gives_plain_json_data():
    value = {
        "a": np.float64(0.25),
        "b": np.int64(3),
        "c": np.bool_(True),
        "d": (1.0, np.float32(0.5)),
        "e": np.array([[1.0, np.nan], [np.inf, -np.inf]]),
        "f": float("nan"),
        2: _Motor(150.0, np.float64(10.0)),
        "g": "text",
        "h": None,
    }
    expected = {
        "a": 0.25,
        "b": 3,
        "c": True,
        "d": [1.0, 0.5],
        "e": [[1.0, None], [None, None]],
        "f": None,
        "2": {"stall_torque": 150.0, "no_load_speed": 10.0},
        "g": "text",
        "h": None,
    }
    out = jsonable(value)
    assert out == expected
    assert type(out["a"]) is float and type(out["b"]) is int and type(out["c"]) is bool
    assert json.loads(json.dumps(out, allow_nan=False)) == expected  # strict JSON


def test_write_table_writes_every_column_of_every_row(tmp_path):
    columns = ("name", "x", "flag", "n")
    rows = [
        {"name": "a", "x": np.float64(1.5), "flag": True, "n": np.int64(2), "ignored": 1},
        {"name": "b", "x": float("nan"), "flag": False},  # no n: missing
    ]
    write_table(tmp_path, rows, columns)
    text = (tmp_path / "table.csv").read_text()
    assert text == "name,x,flag,n\na,1.5,True,2\nb,,False,\n"
    assert list(csv.DictReader(text.splitlines()))[1] == {
        "name": "b",
        "x": "",
        "flag": "False",
        "n": "",
    }
    table = json.loads((tmp_path / "table.json").read_text())
    assert table == [
        {"name": "a", "x": 1.5, "flag": True, "n": 2},
        {"name": "b", "x": None, "flag": False, "n": None},
    ]
    assert read_rows_file(tmp_path, "table.json") == table


def test_read_rows_file_refuses_what_is_not_a_table(tmp_path):
    (tmp_path / "table.json").write_text('{"a": 1}')
    with pytest.raises(folder.StudyError, match="not a JSON array of rows"):
        read_rows_file(tmp_path, "table.json")
    (tmp_path / "table.json").write_text("[1, 2")
    with pytest.raises(folder.StudyError, match="unreadable"):
        read_rows_file(tmp_path, "table.json")


KINDS = {"t": TEXT, "o": OPTIONAL_TEXT, "b": BOOL, "i": INTEGER, "x": NUMBER}


def _check(data, required=True):
    return check_columns(data, tuple(KINDS), KINDS.__getitem__, required)


def test_check_columns_converts_each_kind():
    row = _check({"t": "a", "o": None, "b": False, "i": 3, "x": 2})
    assert row == {"t": "a", "o": None, "b": False, "i": 3, "x": 2.0}
    assert type(row["i"]) is int and type(row["x"]) is float
    row = _check({"t": "a", "o": "g", "b": True, "i": None, "x": None})
    assert row["o"] == "g" and math.isnan(row["i"]) and math.isnan(row["x"])


@pytest.mark.parametrize(
    ("column", "value"),
    [
        ("t", None),
        ("t", 1),
        ("o", 1.0),
        ("b", 1),
        ("b", "true"),
        ("i", "3"),
        ("x", [1.0]),
        ("x", True),
        ("x", 10**400),  # an integer no float holds (JSON writes any number of digits)
        ("x", float("inf")),
    ],
)
def test_check_columns_refuses_a_value_of_another_kind(column, value):
    data = {"t": "a", "o": None, "b": False, "i": 3, "x": 2.0, column: value}
    with pytest.raises(BadRow, match=f"column {column} holds"):
        _check(data)


def test_check_columns_with_required_columns_names_the_missing_ones():
    with pytest.raises(BadRow, match=r"not a row \(no b, i, x\)"):
        _check({"t": "a", "o": None})
    # not required: a missing column is None, which a number column reads as NaN
    row = _check({"t": "a", "b": True}, required=False)
    assert row["o"] is None and math.isnan(row["x"])
    with pytest.raises(BadRow, match="column t holds None"):
        _check({}, required=False)


def test_a_long_value_is_cut_in_the_message():
    with pytest.raises(BadRow) as info:
        _check({"t": "a", "o": None, "b": True, "i": 3, "x": [1.0] * 100})
    assert info.value.reason == "column x holds " + repr([1.0] * 100)[:77] + "..."


def test_read_row_file_reads_json_objects_inside_the_folder(tmp_path):
    rows = tmp_path / "rows"
    rows.mkdir()
    (rows / "good.json").write_text('{"a": 1}')
    assert read_row_file(tmp_path, rows / "good.json") == {"a": 1}
    (rows / "list.json").write_text("[1]")
    with pytest.raises(BadRow, match="a JSON object was expected"):
        read_row_file(tmp_path, rows / "list.json")
    (rows / "cut.json").write_text('{"a": ')
    with pytest.raises(BadRow, match="unreadable"):
        read_row_file(tmp_path, rows / "cut.json")
    outside = tmp_path.parent / f"{tmp_path.name}_outside.json"
    outside.write_text('{"a": 2}')
    (rows / "link.json").symlink_to(outside)
    with pytest.raises(BadRow, match="a link that leads out of the folder"):
        read_row_file(tmp_path, rows / "link.json")


def test_check_gait_file_checks_place_presence_and_hash(tmp_path):
    (tmp_path / "gaits").mkdir()
    path = tmp_path / "gaits" / "g.json"
    path.write_text("gait")
    digest = hashlib.sha256(b"gait").hexdigest()
    assert check_gait_file(tmp_path, "gaits/g.json", digest) == path
    assert check_gait_file(tmp_path, "gaits/g.json", None) == path  # no hash recorded
    with pytest.raises(BadRow, match="hash differs"):
        check_gait_file(tmp_path, "gaits/g.json", "0" * 64)
    with pytest.raises(BadRow, match="is missing"):
        check_gait_file(tmp_path, "gaits/h.json", None)
    (tmp_path / "other.json").write_text("gait")
    with pytest.raises(BadRow, match="is missing"):  # inside the folder, not in gaits/
        check_gait_file(tmp_path, "other.json", None)
    with pytest.raises(BadRow, match="not inside the folder"):
        check_gait_file(tmp_path, "../g.json", None)


def test_load_rows_leaves_out_a_bad_row_with_one_line(tmp_path):
    (tmp_path / "rows").mkdir()
    for name, text in (("a", '{"v": 1}'), ("b", "nonsense"), ("c", '{"v": 3}')):
        (tmp_path / "rows" / f"{name}.json").write_text(text)
    notes = []
    rows = load_rows(tmp_path, lambda p: read_row_file(tmp_path, p)["v"], notes, "design")
    assert rows == [1, 3]
    assert notes == ["rows/b.json: unreadable (JSONDecodeError); the design is computed again"]


def test_row_record_holds_the_columns_then_the_extras_in_order():
    record = row_record({"a": np.float64(1.0), "b": math.nan, "c": 9}, ("a", "b"), h="x", d="y")
    assert list(record) == ["a", "b", "h", "d"]
    assert record == {"a": 1.0, "b": None, "h": "x", "d": "y"}


def test_the_manifest_is_read_inside_the_folder_and_keeps_the_last_runs(tmp_path, monkeypatch):
    assert read_manifest(tmp_path, "m.json") is None
    (tmp_path / "m.json").write_text('{"runs": [{"date": "1"}, 3, {"date": "2"}]}')
    manifest = read_manifest(tmp_path, "m.json")
    assert recorded_runs(manifest) == [{"date": "1"}, {"date": "2"}]  # not a run: left out
    assert recorded_runs(None) == [] and recorded_runs({"runs": "x"}) == []
    monkeypatch.setattr("bipedknee.study.report.provenance", lambda: {"date": "now"})
    runs = [{"date": str(k)} for k in range(folder.MAX_RECORDED_RUNS)]
    kept = with_this_run(runs)
    assert len(kept) == folder.MAX_RECORDED_RUNS
    assert kept[0] == {"date": "1"} and kept[-1] == {"date": "now"}
    outside = tmp_path.parent / f"{tmp_path.name}_manifest.json"
    outside.write_text("{}")
    (tmp_path / "link.json").symlink_to(outside)
    with pytest.raises(InvalidInput):
        read_manifest(tmp_path, "link.json")
