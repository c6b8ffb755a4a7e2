"""monitor/io.py's readers: every error names its file, line and field exactly; a trace read
whole equals its chunks; a failed monitor.csv leaves nothing behind.

Written against the surviving mutants of monitor/io.py (`.ci/mutation monitor/io.py`): the
behaviour tests checked that a bad file is refused, not what the one-line error says.
"""

from __future__ import annotations

import numpy as np
import pytest
from mlicut.monitor import Condition, MonitorParams
from mlicut.monitor.errors import InputError
from mlicut.monitor.io import (
    MonitorCsv,
    iter_trace,
    read_labels,
    read_trace,
    write_monitor_csv,
)
from mlicut.monitor.scoring import Label
from mlicut.monitor.task_monitor import run_monitor

HEADER = "kind,start,end\n"


@pytest.mark.parametrize(("body", "message", "line", "field"), [
    ("wobble,1,2\n", "unknown label kind 'wobble' (expected one of bunching, tearing, "
     "sliding)", 2, "kind"),
    ("bunching,x,2\n", "not a number: 'x'", 2, "start"),
    ("bunching,1,y\n", "not a number: 'y'", 2, "end"),
    ("bunching,nan,2\n", "time must be finite, got nan", 2, "start"),
    ("bunching,1,inf\n", "time must be finite, got inf", 2, "end"),
    ("bunching,1,2\n\nsliding,3,2.5\n", "end 2.5 is before start 3.0", 4, "end"),
    ("bunching,1,2,3\n", "4 cells where the header has 3", 2, None),
])
def test_a_bad_label_is_named_by_file_line_and_field(tmp_path, body, message, line, field):
    path = tmp_path / "labels.csv"
    path.write_text(HEADER + body)
    with pytest.raises(InputError) as e:
        read_labels(path)
    assert (e.value.path, e.value.line, e.value.field) == (path, line, field)
    assert str(e.value) == f"{path}:{line}: " + (f"'{field}': " if field else "") + message


def test_labels_read_with_a_bom_padding_and_a_zero_length_label(tmp_path):
    path = tmp_path / "labels.csv"
    path.write_bytes("\ufeffkind , start,end\n Bunching ,1.5, 1.5\nsliding,2,3\n".encode())
    assert read_labels(path) == [Label("bunching", 1.5, 1.5), Label("sliding", 2.0, 3.0)]


@pytest.mark.parametrize(("data", "line", "field", "start"), [
    (b"", 1, None, "empty file"),
    (b"kind,begin,end\n", 1, "start", "missing column (header has: kind, begin, end)"),
    (b"kind,start,end\nbunching,1,\xff\n", None, None, "not a readable CSV file"),
])
def test_an_unreadable_labels_file_is_named(tmp_path, data, line, field, start):
    path = tmp_path / "labels.csv"
    path.write_bytes(data)
    with pytest.raises(InputError) as e:
        read_labels(path)
    assert (e.value.path, e.value.line, e.value.field) == (path, line, field)
    assert str(e.value).startswith(f"{path}" + (f":{line}" if line else "") +
                                   (f": '{field}'" if field else "") + ": " + start)


def test_a_missing_labels_file_is_named(tmp_path):
    with pytest.raises(InputError, match="cannot read file") as e:
        read_labels(tmp_path / "none.csv")
    assert e.value.path == tmp_path / "none.csv"


@pytest.mark.parametrize(("cell_col", "field"), [(1, "f_t"), (2, "f_n"), (5, "s")])
def test_a_bad_trace_cell_is_named_by_its_column(tmp_path, cell_col, field):
    rows = [["0.01", "5.5", "3.0", "0.004", "1", "0.0", "ok"]] * 3
    rows = [list(r) for r in rows]
    rows[2][cell_col] = "oops"
    path = tmp_path / "t.csv"
    path.write_text("t,f_t,f_n,speed,in_contact,s,note\n"
                    + "".join(",".join(r) + "\n" for r in rows))
    with pytest.raises(InputError) as e:
        read_trace(path)
    assert (e.value.path, e.value.line, e.value.field) == (path, 4, field)
    assert str(e.value).endswith("not a number: 'oops'")


@pytest.mark.parametrize("columns", ["t,f_t,f_n,speed", "t,f_t,f_n,speed,in_contact,s"])
def test_a_trace_longer_than_a_chunk_reads_whole_as_numpy_reads_it(tmp_path, columns):
    """read_trace joins iter_trace's chunks (100 000 samples each): the optional columns
    are joined too, or stay None."""
    n = 100_003
    k = np.arange(n)
    data = np.column_stack([0.01 * k, 5 + np.sin(k), 3 + np.cos(k), 0.004 + 0 * k, k % 2,
                            4e-5 * k])[:, :len(columns.split(","))]
    path = tmp_path / "t.csv"
    np.savetxt(path, data, delimiter=",", header=columns, comments="", fmt="%.17g")
    tr = read_trace(path)
    assert [c.t.size for c in iter_trace(path)] == [100_000, 3]
    for i, name in enumerate(("t", "f_t", "f_n", "speed")):
        assert getattr(tr, name).tobytes() == data[:, i].tobytes()
    if "in_contact" in columns:
        assert tr.in_contact.tolist() == (data[:, 4] == 1).tolist()
        assert tr.s.tobytes() == data[:, 5].tobytes()
    else:
        assert tr.in_contact is None and tr.s is None


def test_discarding_a_monitor_csv_twice_is_harmless(tmp_path):
    out = MonitorCsv(tmp_path / "monitor.csv")
    out.discard()
    out.discard()
    assert not list(tmp_path.iterdir())


def test_write_monitor_csv_keeps_nothing_when_it_fails(tmp_path):
    run = run_monitor(MonitorParams(), [0.01, 0.02], [5.5, 5.5], [3.0, 3.0], [0.004, 0.004])
    with pytest.raises(ValueError):
        write_monitor_csv(tmp_path / "monitor.csv", [0.01], run)  # t shorter than the run
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(("text", "line", "message"), [
    ("t,f_t,f_n,speed\n", 2, "no samples after the header"),
    ("t,f_t,f_n,speed\n   \n", 2, "no samples after the header"),  # whitespace only
    ("t,f_t,speed\n0,1,2\n", 1, "missing column (header has: t, f_t, speed)"),
])
def test_a_trace_without_samples_or_columns_is_named(tmp_path, text, line, message):
    path = tmp_path / "t.csv"
    path.write_text(text)
    with pytest.raises(InputError) as e:
        read_trace(path)
    assert (e.value.path, e.value.line) == (path, line)
    assert str(e.value).endswith(message)


@pytest.mark.parametrize("data", [b"t,f_t,f_n,speed\n0,1,2,3\n\xff,1,2,3\n"])
def test_an_unreadable_trace_is_named(tmp_path, data):
    path = tmp_path / "t.csv"
    path.write_bytes(data)
    with pytest.raises(InputError, match="not a readable CSV file") as e:
        read_trace(path)
    assert e.value.path == path


def test_a_missing_trace_and_a_bad_chunk_size_are_named(tmp_path):
    with pytest.raises(InputError, match="cannot read file") as e:
        read_trace(tmp_path / "none.csv")
    assert e.value.path == tmp_path / "none.csv"
    with pytest.raises(ValueError, match=r"^chunk_rows must be >= 1$"):
        next(iter_trace(tmp_path / "none.csv", 0))


@pytest.mark.parametrize("first", ["s", "in_contact"])
def test_the_optional_columns_are_read_in_the_first_place_too(tmp_path, first):
    """The cell-by-cell reader (a text column makes numpy refuse the chunk), with s or
    in_contact as the first column; integers read as floats, the flag as bools."""
    other = "in_contact" if first == "s" else "s"
    path = tmp_path / "t.csv"
    path.write_text(f"{first},t,f_t,f_n,speed,{other},note\n"
                    "1,0,5,3,0,0,a\n0,1,6,3,0,1,b\n")
    (tr,) = iter_trace(path)
    assert tr.t.dtype == tr.f_t.dtype == tr.s.dtype == np.float64
    assert tr.in_contact.dtype == np.bool_
    s, contact = ([1.0, 0.0], [False, True]) if first == "s" else ([0.0, 1.0], [True, False])
    assert tr.s.tolist() == s and tr.in_contact.tolist() == contact
    bad = tmp_path / "b.csv"
    bad.write_text(f"{first},t,f_t,f_n,speed,{other},note\n"
                   + ("1,0,5,3,0,0.5,a\n" if first == "s" else "0.5,0,5,3,0,0,a\n"))
    with pytest.raises(InputError) as e:
        read_trace(bad)
    assert (e.value.path, e.value.line, e.value.field) == (bad, 2, "in_contact")


def test_run_counts_against_numpy_and_events_json_text(tmp_path):
    from mlicut.monitor.io import RunCounts, write_json

    rng = np.random.default_rng(5)
    t = np.arange(50) * 0.01
    run = run_monitor(MonitorParams(), t, 5.5 + rng.normal(0, 0.1, 50), [3.0] * 50,
                      [0.004] * 50)
    cond = run.condition.copy()
    cond[[10, 20]] = int(Condition.FAULT)
    run = run._replace(condition=cond, abort=np.arange(50) >= 30)
    counts = RunCounts()
    counts.add(t[:25], run._replace(**{k: getattr(run, k)[:25] for k in run._fields}))
    counts.add(t[25:], run._replace(**{k: getattr(run, k)[25:] for k in run._fields}))
    d = counts.to_json([])
    assert d == {"events": [], "first_abort_time": t[30], "fault_samples": 2,
                 "samples": 50, "updated_samples": int(np.count_nonzero(run.updated))}
    write_json(tmp_path / "e.json", {"a": [1.5, float("nan")], "b": {"c": float("inf")},
                                     "d": (float("-inf"), 2)})
    assert (tmp_path / "e.json").read_text() == (
        '{\n  "a": [\n    1.5,\n    null\n  ],\n  "b": {\n    "c": null\n  },\n'
        '  "d": [\n    null,\n    2\n  ]\n}\n')


def test_monitor_csv_writes_integer_times_as_floats_via_a_part_file(tmp_path):
    from mlicut.monitor.io import _atomic_text

    f = _atomic_text(tmp_path / "x.csv")
    assert f.name.endswith("x.csv.part")
    f.close()
    run = run_monitor(MonitorParams(), [0.0, 1.0], [5.5, 5.5], [3.0, 3.0], [0.004, 0.004])
    write_monitor_csv(tmp_path / "monitor.csv", [0, 1], run)
    rows = (tmp_path / "monitor.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["0.0", "1.0"]


def test_rows_numpy_would_misread_go_to_the_cell_by_cell_reader(tmp_path):
    """A '#' is not a comment, and a ragged row after a text column is named."""
    path = tmp_path / "t.csv"
    path.write_text("t,f_t,f_n,speed\n0,5,3,0.004\n0.01,5,3,0.004#x\n")
    with pytest.raises(InputError, match="not a number: '0.004#x'") as e:
        read_trace(path)
    assert (e.value.path, e.value.line, e.value.field) == (path, 3, "speed")
    path.write_text("t,f_t,f_n,speed,note\n0,5,3,0.004," + "x" * 200_000 + "\n")
    with pytest.raises(InputError, match="not a readable CSV file") as e:  # csv's limit
        read_trace(path)
    assert e.value.path == path
    path.write_text("t,f_t,f_n,speed," + "x" * 200_000 + "\n0,5,3,0.004,a\n")  # in the header
    with pytest.raises(InputError, match="not a readable CSV file") as e:
        read_trace(path)
    assert e.value.path == path
    path.write_text("t,f_t,f_n,speed,note\n0,5,3,0.004,a\n0.01,5,3,0.004\n")
    with pytest.raises(InputError, match="4 cells where the header has 5") as e:
        read_trace(path)
    assert (e.value.path, e.value.line) == (path, 3)


def test_in_contact_as_the_first_column_on_numpy_s_reader(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("in_contact,t,f_t,f_n,speed\n1,0,5,3,0\n0,0.01,5,3,0\n")
    (tr,) = iter_trace(path)
    assert tr.in_contact.dtype == np.bool_ and tr.in_contact.tolist() == [True, False]

