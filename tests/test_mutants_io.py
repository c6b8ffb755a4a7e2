"""monitor/io.py's readers: every error names its file, line and field exactly; a trace read
whole equals its chunks; a failed monitor.csv leaves nothing behind.

Written against the surviving mutants of monitor/io.py (`.ci/mutation monitor/io.py`): the
behaviour tests checked that a bad file is refused, not what the one-line error says.
"""

from __future__ import annotations

import numpy as np
import pytest
from mlicut.monitor import MonitorParams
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
    assert start in str(e.value)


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
