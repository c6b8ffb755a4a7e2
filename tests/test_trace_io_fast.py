"""The fast trace reader and monitor.csv writer against the csv module and float().

`iter_trace` reads each chunk with numpy's parser and hands the rest of the file to a
cell-by-cell reader from the first chunk numpy refuses; `MonitorCsv` formats a chunk in one
call. The oracle here is the plain way: the csv module and Python's float() for reading,
csv.writer with repr() for writing.
"""

from __future__ import annotations

import csv
import io
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mlicut.monitor import Condition, Reason
from mlicut.monitor.errors import InputError
from mlicut.monitor.io import TRACE_COLUMNS, MonitorCsv, iter_trace
from mlicut.monitor.task_monitor import OUTPUT_FIELDS, MonitorRun

FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)


def _spell(x: float, how: int) -> str:
    """A few of the ways a logger writes a number; all read back by float()."""
    if math.isnan(x):
        return ("nan", "NaN", " nan ")[how % 3]
    if math.isinf(x):
        return ("inf" if x > 0 else "-inf") if how % 2 else ("Infinity" if x > 0 else "-inf")
    return (repr(x), f"{x:.6e}", f" {x!r}", f"{x:+.3f}", f"{x:.17g} ")[how % 5]


@st.composite
def trace_files(draw) -> tuple[str, list[str]]:
    """CSV text with the trace columns in any order (and maybe in_contact, s, a text
    column), numbers spelled several ways, blank lines, CRLF or a BOM; and its header."""
    names = list(TRACE_COLUMNS)
    if draw(st.booleans()):
        names.append("in_contact")
    if draw(st.booleans()):
        names.append("s")
    if draw(st.booleans()):
        names.append("note")
    names = draw(st.permutations(names))
    n = draw(st.integers(1, 40))
    rows = []
    for _ in range(n):
        row = []
        for c in names:
            if c == "in_contact":
                row.append(draw(st.sampled_from(["0", "1", "1.0", " 0", "0.0"])))
            elif c == "note":
                row.append(draw(st.sampled_from(["ok", "7", "", "x y"])))
            else:
                row.append(_spell(draw(FLOATS), draw(st.integers(0, 4))))
        rows.append(",".join(row))
    for _ in range(draw(st.integers(0, 3))):  # blank lines anywhere in the body
        rows.insert(draw(st.integers(0, len(rows))), "")
    end = "\r\n" if draw(st.booleans()) else "\n"
    bom = "\ufeff" if draw(st.booleans()) else ""
    return bom + end.join([",".join(names), *rows]) + end, list(names)


def _oracle(text: str, names: list[str]) -> dict[str, np.ndarray]:
    """The trace by the csv module and float(), row by row."""
    rows = [r for r in csv.reader(io.StringIO(text.lstrip("\ufeff"), newline=""))
            if any(c.strip() for c in r)][1:]
    out = {c: np.array([float(r[names.index(c)]) for r in rows]) for c in TRACE_COLUMNS}
    if "in_contact" in names:
        out["in_contact"] = np.array([float(r[names.index("in_contact")]) == 1.0
                                      for r in rows])
    if "s" in names:
        out["s"] = np.array([float(r[names.index("s")]) for r in rows])
    return out


@settings(max_examples=150, deadline=None)
@given(trace_files(), st.integers(1, 12))
def test_the_fast_reader_gives_what_csv_and_float_give(tmp_path_factory, file, chunk_rows):
    text, names = file
    path = tmp_path_factory.mktemp("t") / "trace.csv"
    path.write_bytes(text.encode())
    chunks = list(iter_trace(path, chunk_rows))
    assert all(0 < c.t.size <= chunk_rows for c in chunks)
    want = _oracle(text, names)
    for name in (*TRACE_COLUMNS, "in_contact", "s"):
        got = [getattr(c, name) for c in chunks]
        if name not in want:
            assert all(g is None for g in got)
            continue
        got = np.concatenate(got)
        assert got.dtype == want[name].dtype
        # Bit for bit, NaN included.
        assert got.tobytes() == want[name].tobytes(), name


def test_a_bad_cell_after_fast_chunks_is_named_with_its_line(tmp_path):
    """The cell-by-cell reader takes over mid-file and still counts lines from the top
    (blank lines and the header included)."""
    lines = ["t,f_t,f_n,speed,in_contact", ""]
    lines += [f"{0.01 * k!r},5.0,3.0,0.004,1" for k in range(30)]
    lines[25] = "0.23,5.0,3.0,0.004,2"  # line 26 of the file: in_contact 2
    path = tmp_path / "t.csv"
    path.write_text("\r\n".join(lines) + "\r\n")
    it = iter_trace(path, 5)
    got = [next(it) for _ in range(4)]  # lines 2-21 by numpy's, 5 lines at a time
    assert [c.t.size for c in got] == [4, 5, 5, 5]  # (line 2 is blank)
    with pytest.raises(InputError, match=r"in_contact must be 0 or 1, got '2'") as e:
        next(it)
    assert e.value.line == 26 and e.value.field == "in_contact"


def test_in_contact_one_point_zero_is_one_on_both_readers(tmp_path):
    """A logger writing 1.0 for true: both readers read it as in contact ("note" is a text
    column, which only the cell-by-cell reader takes)."""
    fast = tmp_path / "a.csv"
    fast.write_text("t,f_t,f_n,speed,in_contact\n0,1,2,0,1.0\n0.01,1,2,0,0\n")
    slow = tmp_path / "b.csv"
    slow.write_text("t,f_t,f_n,speed,in_contact,note\n0,1,2,0,1.0,a\n0.01,1,2,0,0,b\n")
    for p in (fast, slow):
        (tr,) = iter_trace(p)
        assert tr.in_contact.tolist() == [True, False]


def _run(n: int, rng: np.random.Generator) -> tuple[np.ndarray, MonitorRun]:
    conds = np.array([int(c) for c in Condition], dtype=np.int8)
    reasons = np.array([int(r) for r in Reason], dtype=np.int8)
    special = np.array([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, 5e-324, 1e16])

    def floats() -> np.ndarray:
        x = rng.normal(0, 10, n)
        pick = rng.random(n) < 0.2
        x[pick] = rng.choice(special, pick.sum())
        return x

    cols = {}
    for name in OUTPUT_FIELDS:
        if name == "condition":
            cols[name] = rng.choice(conds, n)
        elif name == "reason":
            cols[name] = rng.choice(reasons, n)
        elif name in ("updated", "abort"):
            cols[name] = rng.random(n) < 0.5
        else:
            cols[name] = floats()
    return floats(), MonitorRun(**cols)


def test_monitor_csv_is_the_text_csv_writer_and_repr_write(tmp_path):
    rng = np.random.default_rng(3)
    out = MonitorCsv(tmp_path / "monitor.csv")
    want = io.StringIO(newline="")
    w = csv.writer(want)
    w.writerow(("t", *OUTPUT_FIELDS))
    for n in (0, 1, 57, 300):  # chunks, an empty one too
        t, run = _run(n, rng)
        out.write(t, run)
        for k in range(n):
            row = [repr(float(t[k]))]
            for name in OUTPUT_FIELDS:
                v = getattr(run, name)[k]
                row.append(Condition(v).name if name == "condition" else
                           Reason(v).label if name == "reason" else
                           ("1" if v else "0") if name in ("updated", "abort") else
                           repr(float(v)))
            w.writerow(row)
    out.commit()
    assert (tmp_path / "monitor.csv").read_bytes() == want.getvalue().encode()


def test_monitor_csv_refuses_columns_of_unequal_length(tmp_path):
    t, run = _run(5, np.random.default_rng(0))
    out = MonitorCsv(tmp_path / "monitor.csv")
    with pytest.raises(ValueError):
        out.write(t[:4], run)
    out.discard()
    assert not list(tmp_path.iterdir())


def test_numpy_takes_plain_numeric_chunks_and_refuses_the_rest():
    """The speed is in the fast path: it must take what it can (else every file would be
    read cell by cell, correctly but several times slower) and refuse what it cannot."""
    from mlicut.monitor.io import _TraceLayout

    layout = _TraceLayout(["t", "f_t", "f_n", "speed", "in_contact"])
    tr = layout.parse_fast(["0,5.5,3,0.004,1\n", "\n", "0.01,nan,3,-inf,0\n"])
    assert tr is not None and tr.in_contact.tolist() == [True, False]
    assert np.isnan(tr.f_t[1]) and tr.speed[1] == -math.inf
    for bad in (["0,5.5,3,0.004,x\n"], ["0,5.5,3,0.004\n"], ["0,5.5,3,0.004,1,2\n"],
                ["0,5.5,3,0.004,0.5\n"], ['0,"5.5",3,0.004,1\n'], [" \n", "0,1,2,3\n"]):
        assert layout.parse_fast(bad) is None, bad
    assert layout.parse_fast(["\n", "\n"]).t.size == 0  # blank lines only: no samples
