"""Reading force traces and anomaly labels, writing the monitor's per-sample log.

Trace CSV (header row required, columns in any order, extra columns ignored):
``t`` (s), ``f_t`` (N, along the cut, positive opposing motion), ``f_n`` (N, positive in
compression), ``speed`` (m/s along the cut; negative while backing off), optional
``in_contact`` (0 or 1, as any number equal to them: "1", "1.0") and ``s`` (m, the blade's
position along the seam; the robust detector uses it for the cut front, and integrates the
speed without it). Cells "nan"/"inf" are
accepted: the monitor reports such samples as FAULT. Labels CSV: ``kind,start,end`` with
kind in bunching|tearing|sliding, times in s, end >= start.

Malformed content raises :class:`mlicut.monitor.errors.InputError` naming the file, the line
(1 = header) and the column.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import warnings
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from mlicut.monitor.conditions import ANOMALY_KINDS, Condition, Reason
from mlicut.monitor.errors import InputError
from mlicut.monitor.scoring import Event, Label
from mlicut.monitor.task_monitor import OUTPUT_FIELDS, MonitorRun

TRACE_COLUMNS = ("t", "f_t", "f_n", "speed")
LABEL_COLUMNS = ("kind", "start", "end")


class Trace(NamedTuple):
    """A force trace: float arrays, ``in_contact`` a bool array or None, ``s`` (m) or None."""

    t: np.ndarray
    f_t: np.ndarray
    f_n: np.ndarray
    speed: np.ndarray
    in_contact: np.ndarray | None
    s: np.ndarray | None = None


def _open_csv(path: Path):
    """The file opened for csv.reader; a byte-order mark (spreadsheet exports) is not part
    of the first name (utf-8-sig)."""
    try:
        return path.open(newline="", encoding="utf-8-sig")
    except OSError as e:
        raise InputError(f"cannot read file: {e.strerror}", path=path) from None


def _iter_rows(path: Path, required: Sequence[str]
               ) -> tuple[list[str], Iterator[tuple[int, list[str]]]]:
    """Header and an iterator over (line number, cells) of a CSV file, read as it goes;
    checks required columns and row widths."""
    f = _open_csv(path)
    rows = _guard(path, enumerate(csv.reader(f), start=1), f)
    try:
        _, header = _header(path, rows, required)
    except InputError:
        f.close()
        raise

    def body() -> Iterator[tuple[int, list[str]]]:
        with f:
            yield from _body(path, len(header), rows)

    return header, body()


def _header(path: Path, rows: Iterator[tuple[int, list[str]]], required: Sequence[str]
            ) -> tuple[int, list[str]]:
    """(line number, names) of the first non-blank row; every required column present."""
    first = next(((line, r) for line, r in rows if any(c.strip() for c in r)), None)
    if first is None:
        raise InputError("empty file: expected a header row", path=path, line=1)
    header_line, header = first[0], [h.strip() for h in first[1]]
    for col in required:
        if col not in header:
            raise InputError(f"missing column (header has: {', '.join(header)})", path=path,
                             line=header_line, field=col)
    return header_line, header


def _body(path: Path, width: int, rows: Iterator[tuple[int, list[str]]]
          ) -> Iterator[tuple[int, list[str]]]:
    """The non-blank rows, each `width` cells wide."""
    for line, r in rows:
        if not any(c.strip() for c in r):
            continue
        if len(r) != width:
            raise InputError(f"{len(r)} cells where the header has {width}", path=path,
                             line=line)
        yield line, r


def _guard(path: Path, rows: Iterator[tuple[int, list[str]]], f=None
           ) -> Iterator[tuple[int, list[str]]]:
    """`rows` with decoding and CSV errors as InputErrors (they surface while reading);
    closes `f`, if given, on such an error."""
    try:
        yield from rows
    except OSError as e:
        if f is not None:
            f.close()
        raise InputError(f"cannot read file: {e.strerror}", path=path) from None
    except (UnicodeDecodeError, csv.Error) as e:
        if f is not None:
            f.close()
        raise InputError(f"not a readable CSV file: {e}", path=path) from None


def _read_rows(path: Path, required: Sequence[str]
               ) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """Header and all (line number, cells) of a CSV file (see :func:`_iter_rows`)."""
    header, body = _iter_rows(path, required)
    return header, list(body)


def _number(cell: str, path: Path, line: int, col: str) -> float:
    try:
        return float(cell)
    except ValueError:
        raise InputError(f"not a number: {cell.strip()!r}", path=path, line=line,
                         field=col) from None


def read_trace(path: str | Path) -> Trace:
    """Read a trace CSV (see the module docstring) whole.

    Raises:
        InputError: missing column, ragged row, non-numeric cell, or an ``in_contact``
            cell other than 0/1; or a file with no samples.
    """
    chunks = list(iter_trace(path))
    if len(chunks) == 1:
        return chunks[0]
    return Trace(*(np.concatenate([getattr(c, k) for c in chunks])
                   if getattr(chunks[0], k) is not None else None for k in Trace._fields))


def iter_trace(path: str | Path, chunk_rows: int = 100_000) -> Iterator[Trace]:
    """Read a trace CSV in chunks of at most `chunk_rows` samples, as it goes (memory flat
    in the file's length); the chunks joined are :func:`read_trace`'s trace.

    Two readers give the same trace: numpy's C parser (``np.loadtxt``) takes each chunk of
    lines whole, and the cell-by-cell reader below (Python's ``float`` and the csv module)
    takes over from the first chunk the fast one refuses (a quoted cell, a text column, a
    ragged or malformed row, ...) to the end of the file, and names the bad line. Both
    parse a number to the correctly rounded float; numpy's took 0.15 s for 200 000 rows here,
    the csv module with float() 1.0 s.

    Raises:
        InputError: as :func:`read_trace`, when the reading reaches the bad line (chunks
            before it have been yielded).
    """
    if chunk_rows < 1:
        raise ValueError("chunk_rows must be >= 1")
    path = Path(path)
    try:
        # Universal newlines: the csv module's own files end their lines with \r\n.
        f = path.open(encoding="utf-8-sig")
    except OSError as e:
        raise InputError(f"cannot read file: {e.strerror}", path=path) from None
    with f:
        lines_of_f = _lines(path, f)
        rows = _guard(path, enumerate(csv.reader(lines_of_f), start=1))
        header_line, header = _header(path, rows, TRACE_COLUMNS)
        layout = _TraceLayout(header)
        line = header_line  # the last line read
        empty = True
        while lines := list(itertools.islice(lines_of_f, chunk_rows)):
            trace = layout.parse_fast(lines)
            if trace is None:  # the cell-by-cell reader, from these lines to the end
                body = _body(path, len(header), _guard(path, enumerate(
                    csv.reader(itertools.chain(lines, lines_of_f)), start=line + 1)))
                for trace in layout.parse_slow(path, body, chunk_rows):
                    empty = False
                    yield trace
                break
            line += len(lines)
            if trace.t.size:
                empty = False
                yield trace
        if empty:
            raise InputError("no samples after the header", path=path, line=2)


def _lines(path: Path, f) -> Iterator[str]:
    """The file's lines, with decoding errors as InputErrors."""
    try:
        yield from f  # (closing this generator closes the file: make one per file)
    except UnicodeDecodeError as e:
        raise InputError(f"not a readable CSV file: {e}", path=path) from None
    except OSError as e:
        raise InputError(f"cannot read file: {e.strerror}", path=path) from None


class _TraceLayout:
    """Where a trace CSV's columns are (from its header), and the two ways to read rows."""

    def __init__(self, header: list[str]) -> None:
        self.width = len(header)
        self.idx = [(c, header.index(c)) for c in TRACE_COLUMNS]
        self.ic = header.index("in_contact") if "in_contact" in header else -1
        self.is_ = header.index("s") if "s" in header else -1

    def _trace(self, cols: dict[str, Any], contact: Any, position: Any) -> Trace:
        return Trace(*(np.array(cols[c], dtype=float) for c in TRACE_COLUMNS),
                     np.array(contact, dtype=bool) if self.ic >= 0 else None,
                     np.array(position, dtype=float) if self.is_ >= 0 else None)

    def parse_fast(self, lines: list[str]) -> Trace | None:
        """The rows of `lines` by numpy's parser; None if it cannot take them all (the
        cell-by-cell reader then reads them, and finds what is wrong, if anything)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data": blank lines only
            try:
                a = np.loadtxt(lines, delimiter=",", comments=None, dtype=float, ndmin=2)
            except ValueError:
                return None
        if a.shape[0] and a.shape[1] != self.width:
            return None
        if not a.shape[0]:
            return None if any(s.strip() for s in lines) else self._trace(
                {c: [] for c in TRACE_COLUMNS}, [], [])
        contact = position = None
        if self.ic >= 0:
            v = a[:, self.ic]
            if not np.all((v == 0.0) | (v == 1.0)):
                return None
            contact = v == 1.0
        if self.is_ >= 0:
            position = a[:, self.is_]
        return self._trace({c: a[:, i] for c, i in self.idx}, contact, position)

    def parse_slow(self, path: Path, body: Iterator[tuple[int, list[str]]],
                   chunk_rows: int) -> Iterator[Trace]:
        """Chunks of (line number, cells) read cell by cell, every bad cell named."""
        while True:
            cols: dict[str, list[float]] = {c: [] for c in TRACE_COLUMNS}
            contact: list[bool] = []
            position: list[float] = []
            for line, r in itertools.islice(body, chunk_rows):
                for c, i in self.idx:
                    cols[c].append(_number(r[i], path, line, c))
                if self.is_ >= 0:
                    position.append(_number(r[self.is_], path, line, "s"))
                if self.ic >= 0:
                    contact.append(_contact(r[self.ic], path, line))
            if not cols["t"]:
                return
            yield self._trace(cols, contact, position)


def _contact(cell: str, path: Path, line: int) -> bool:
    """An in_contact cell: a number equal to 0 or 1 ("1", "1.0", " 0 ")."""
    try:
        v = float(cell)
    except ValueError:
        v = math.nan
    if v not in (0.0, 1.0):
        raise InputError(f"in_contact must be 0 or 1, got {cell.strip()!r}", path=path,
                         line=line, field="in_contact")
    return v == 1.0


def read_labels(path: str | Path) -> list[Label]:
    """Read a labels CSV ``kind,start,end`` (see the module docstring).

    Raises:
        InputError: missing column, unknown kind, non-numeric or non-finite time, end < start.
    """
    path = Path(path)
    header, body = _read_rows(path, LABEL_COLUMNS)
    ik, i0, i1 = (header.index(c) for c in LABEL_COLUMNS)
    labels = []
    for line, r in body:
        kind = r[ik].strip().lower()
        if kind not in ANOMALY_KINDS:
            raise InputError(f"unknown label kind {r[ik].strip()!r} (expected one of "
                             f"{', '.join(ANOMALY_KINDS)})", path=path, line=line, field="kind")
        start = _number(r[i0], path, line, "start")
        end = _number(r[i1], path, line, "end")
        for name, v in (("start", start), ("end", end)):
            if not math.isfinite(v):
                raise InputError(f"time must be finite, got {v}", path=path, line=line,
                                 field=name)
        if end < start:
            raise InputError(f"end {end} is before start {start}", path=path, line=line,
                             field="end")
        labels.append(Label(kind, start, end))
    return labels


def _atomic_text(path: str | Path):
    """Open a temporary file beside ``path`` for writing text; :func:`_commit` renames it
    into place, so a reader never sees a half-written file (a crash leaves ``path`` as it
    was and a ``.part`` file beside it)."""
    path = Path(path)
    return path.with_name(path.name + ".part").open("w", newline="")


def _commit(f) -> None:
    """Close the temporary file of :func:`_atomic_text` and rename it into place."""
    name = Path(f.name)
    f.close()
    os.replace(name, name.with_name(name.name[:-len(".part")]))


def write_labels(path: str | Path, labels: Iterable[Label]) -> None:
    """Write a labels CSV."""
    f = _atomic_text(path)
    with f:
        w = csv.writer(f)
        w.writerow(LABEL_COLUMNS)
        for lab in labels:
            w.writerow([lab.kind, repr(float(lab.start)), repr(float(lab.end))])
    _commit(f)


class MonitorCsv:
    """``monitor.csv`` written chunk by chunk: column t, then every :class:`MonitorOutput`
    field. Written to a temporary name; :meth:`commit` renames it into place.

    The condition is written as its word (NORMAL, BUNCHING, ...), the reason as its
    lower-case name (updated, not_moving, ...), booleans as 0/1, floats with full precision
    (repr: the shortest text that reads back to the same bits).
    """

    def __init__(self, path: str | Path) -> None:
        self._f = _atomic_text(path)
        csv.writer(self._f).writerow(("t", *OUTPUT_FIELDS))
        self._words = {"condition": {int(c): c.name for c in Condition},
                       "reason": {int(r): r.label for r in Reason}}
        # One row's format: %r is repr (the float's shortest exact text), the rest words.
        # The same text the csv module writes for these cells (none needs quoting), made
        # in one formatting call per chunk: a csv writer costs ~4 us per row more.
        specs = ["%r"] + ["%s" if n in self._words or n in ("updated", "abort") else "%r"
                          for n in OUTPUT_FIELDS]
        self._row = ",".join(specs) + "\r\n"

    def write(self, t: Sequence[float], run: MonitorRun) -> None:
        """Append the rows of one chunk (t in s, the monitor's outputs for it)."""
        columns: list[list[Any]] = [np.asarray(t, dtype=float).tolist()]
        for name in OUTPUT_FIELDS:
            a = getattr(run, name)
            if name in self._words:
                columns.append(list(map(self._words[name].__getitem__, a.tolist())))
            elif a.dtype == bool:
                columns.append(a.astype(np.uint8).tolist())
            else:
                columns.append(a.tolist())
        cells = tuple(itertools.chain.from_iterable(zip(*columns, strict=True)))
        self._f.write((self._row * len(columns[0])) % cells)

    def commit(self) -> None:
        """Close the file and rename it into place."""
        _commit(self._f)

    def discard(self) -> None:
        """Close and delete the temporary file (the run failed: nothing half-written)."""
        name = Path(self._f.name)
        self._f.close()
        name.unlink(missing_ok=True)


def write_monitor_csv(path: str | Path, t: Sequence[float], run: MonitorRun) -> None:
    """Write ``monitor.csv`` in one go (see :class:`MonitorCsv`)."""
    out = MonitorCsv(path)
    try:
        out.write(t, run)
    except BaseException:
        out.discard()
        raise
    out.commit()


def _finite(x: Any) -> Any:
    """``x`` with every NaN or infinite float replaced by None (JSON has no such numbers)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    return x


def write_json(path: str | Path, data: Any) -> None:
    """Write JSON, indented for reading; NaN and infinities become null. Written to a
    temporary name and renamed: never a half-written file."""
    text = json.dumps(_finite(data), indent=2, allow_nan=False) + "\n"
    f = _atomic_text(path)
    with f:
        f.write(text)
    _commit(f)


class RunCounts:
    """The run summary of ``events.json`` accumulated chunk by chunk (memory flat)."""

    def __init__(self) -> None:
        self.first_abort_time: float | None = None
        self.fault_samples = 0
        self.samples = 0
        self.updated_samples = 0

    def add(self, t: Sequence[float], run: MonitorRun) -> None:
        """Count one chunk (t in s, the monitor's outputs for it)."""
        t = np.asarray(t, dtype=float)
        if self.first_abort_time is None:
            ab = np.flatnonzero(run.abort)
            if ab.size:
                self.first_abort_time = float(t[ab[0]])
        self.fault_samples += int(np.count_nonzero(run.condition == int(Condition.FAULT)))
        self.samples += int(t.size)
        self.updated_samples += int(np.count_nonzero(run.updated))

    def to_json(self, events: Iterable[Event]) -> dict[str, Any]:
        """The content of ``events.json``: events, the first abort time and a summary."""
        return {"events": [e.to_dict() for e in events],
                "first_abort_time": self.first_abort_time,
                "fault_samples": self.fault_samples,
                "samples": self.samples,
                "updated_samples": self.updated_samples}


def events_to_json(events: Iterable[Event], *, t: Sequence[float],
                   run: MonitorRun) -> dict[str, Any]:
    """The content of ``events.json`` for a whole run (see :class:`RunCounts`)."""
    counts = RunCounts()
    counts.add(t, run)
    return counts.to_json(events)
