"""Streamed replay (issue 10, item 5): chunks read, run and written; outputs bit-identical.

The oracle is the whole-trace pipeline of the library (read_trace, run_monitor,
write_monitor_csv, events_from_conditions, events_to_json), which does not chunk; the
streamed `mlicut replay` must write the same bytes with chunks so small (7 samples) that
every event, every merge gap and the slope window cross chunk borders.
"""

from __future__ import annotations

import json

import mlicut.cli as cli
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mlicut.domain import draw_trace
from mlicut.monitor import (
    MonitorParams,
    events_from_conditions,
    read_trace,
    run_monitor,
    score,
    write_labels,
    write_monitor_csv,
)
from mlicut.monitor.conditions import Condition
from mlicut.monitor.io import events_to_json, iter_trace
from mlicut.monitor.scoring import Event, EventBuilder


def _write_trace(path, cols, n=None):
    n = n or cols["t"].size
    cols = {k: np.asarray(v).tolist() for k, v in cols.items()}  # Python floats: repr
    with path.open("w") as f:
        f.write("t,f_t,f_n,speed,s,in_contact\n")
        for k in range(n):
            f.write(f"{cols['t'][k]!r},{cols['f_t'][k]!r},{cols['f_n'][k]!r},"
                    f"{cols['speed'][k]!r},{cols['s'][k]!r},{int(cols['in_contact'][k])}\n")
    return path


def _with_bad_samples(tr) -> dict[str, np.ndarray]:
    cols = {k: np.array(v, dtype=float) for k, v in tr.columns.items()}
    cols["f_t"][300] = np.nan
    cols["f_n"][301] = 1e308
    return cols


def _crosses_chunks(cols: dict[str, np.ndarray], estimator: str) -> bool:
    """Whether the monitor's events on `cols` include one longer than 7 samples and one
    merged across NORMAL samples: what the streamed replay must carry over chunk borders."""
    t = cols["t"]
    run = run_monitor(MonitorParams(estimator=estimator), t, cols["f_t"], cols["f_n"],
                      cols["speed"], cols["in_contact"] > 0.5, cols["s"])
    spans = [(t >= e.start) & (t <= e.end)
             for e in events_from_conditions(t, run.condition, merge_gap=0.5)]
    return (any(np.count_nonzero(m) > 7 for m in spans)
            and any(np.any(run.condition[m] == 0) for m in spans))


@pytest.fixture(scope="module")
def traced(tmp_path_factory):
    """A domain trace with anomalies, and a NaN sample and a 1e308 force in it: the first
    evaluation seed whose events cross chunk borders and merge with both monitors (a fixed
    seed stopped doing so when the detector's tuning changed)."""
    d = tmp_path_factory.mktemp("stream")
    for seed in range(50):
        tr = draw_trace(seed, "eval")
        cols = _with_bad_samples(tr)
        if _crosses_chunks(cols, "robust") and _crosses_chunks(cols, "paper"):
            break
    else:
        raise AssertionError("no evaluation trace among seeds 0-49 exercises the chunking")
    path = _write_trace(d / "trace.csv", cols)
    labels = d / "labels.csv"
    write_labels(labels, tr.labels)
    return path, labels, tr


def _oracle(path, labels, out, params, merge_gap=0.5, prior=3.0):
    trace = read_trace(path)
    run = run_monitor(params, trace.t, trace.f_t, trace.f_n, trace.speed, trace.in_contact,
                      trace.s)
    events = events_from_conditions(trace.t, run.condition, merge_gap=merge_gap)
    out.mkdir()
    write_monitor_csv(out / "monitor.csv", trace.t, run)
    summary = events_to_json(events, t=trace.t, run=run)
    summary["params"] = params.to_dict()
    from mlicut.monitor.io import read_labels, write_json

    write_json(out / "events.json", summary)
    write_json(out / "score.json", score(events, read_labels(labels), prior=prior).to_dict())
    return trace, run, events


@pytest.mark.parametrize("estimator", ["robust", "paper"])
def test_streamed_replay_is_bit_identical_to_the_whole_trace(traced, tmp_path, estimator):
    path, labels, _ = traced
    params = MonitorParams(estimator=estimator)
    trace, run, events = _oracle(path, labels, tmp_path / "whole", params)
    # The test is only worth it if runs and merges do cross the 7-sample borders.
    long_runs = [e for e in events
                 if np.count_nonzero((trace.t >= e.start) & (trace.t <= e.end)) > 7]
    assert long_runs, "no event spans a chunk border"
    merged = [e for e in events if np.any(run.condition[(trace.t >= e.start)
                                                         & (trace.t <= e.end)] == 0)]
    assert merged, "no event merged across NORMAL samples"
    assert np.count_nonzero(run.condition == int(Condition.FAULT)) >= 2
    for chunk in (7, 130, 1_000_000):
        out = tmp_path / f"chunk{chunk}"
        rc = cli.main(["replay", str(path), "--out", str(out), "--labels", str(labels),
                       "--estimator", estimator, "--chunk-rows", str(chunk), "--no-plot"])
        assert rc == 0
        for name in ("monitor.csv", "events.json", "score.json"):
            assert (out / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), \
                (chunk, name)


def test_iter_trace_chunks_join_to_read_trace(traced):
    path, _, _ = traced
    whole = read_trace(path)
    chunks = list(iter_trace(path, 333))
    assert max(c.t.size for c in chunks) == 333
    for name in whole._fields:
        np.testing.assert_array_equal(np.concatenate([getattr(c, name) for c in chunks]),
                                      getattr(whole, name))


def test_bad_line_mid_file_leaves_no_monitor_csv(traced, tmp_path, capsys):
    path, _, _ = traced
    lines = path.read_text().splitlines()
    lines[60] = lines[60].replace(",", ",x", 1)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    assert cli.main(["replay", str(bad), "--out", str(out), "--chunk-rows", "7"]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:61" in err and len(err.strip().splitlines()) == 1
    assert not list(out.iterdir())  # no monitor.csv, no .part, no events.json


def test_streamed_report_is_drawn(traced, tmp_path):
    path, _, _ = traced
    out = tmp_path / "out"
    assert cli.main(["replay", str(path), "--out", str(out), "--chunk-rows", "50"]) == 0
    assert (out / "report.png").stat().st_size > 0


# --- the event builder against the definition, any chunking ---------------------------------

def _reference_events(t, cond, gap):
    """The module docstring's definition, sample by sample (an independent oracle)."""
    events = []
    for code, kind in ((1, "bunching"), (2, "tearing"), (3, "sliding")):
        merged = []
        k = 0
        while k < len(cond):
            if cond[k] != code:
                k += 1
                continue
            j = k
            while j + 1 < len(cond) and cond[j + 1] == code:
                j += 1
            if merged and t[k] - merged[-1][1] < gap:
                merged[-1][1] = t[j]
            else:
                merged.append([t[k], t[j]])
            k = j + 1
        events += [Event(kind, a, b) for a, b in merged]
    return sorted(events, key=lambda e: (e.start, e.kind))


@settings(max_examples=200, derandomize=True, deadline=None)
@given(st.lists(st.integers(0, 4), max_size=60), st.lists(st.integers(1, 9), max_size=20),
       st.sampled_from([0.0, 0.015, 0.05, 0.5]))
def test_event_builder_any_chunking_matches_the_definition(cond, cuts, gap):
    t = [0.01 * k for k in range(len(cond))]
    builder = EventBuilder(gap)
    k = 0
    for c in cuts:
        builder.add(t[k:k + c], cond[k:k + c])
        k += c
    builder.add(t[k:], cond[k:])
    assert builder.events() == _reference_events(t, cond, gap)


def test_events_json_counts_are_chunk_independent(traced):
    from mlicut.monitor.io import RunCounts

    path, _, _ = traced
    trace = read_trace(path)
    params = MonitorParams()
    run = run_monitor(params, trace.t, trace.f_t, trace.f_n, trace.speed, trace.in_contact,
                      trace.s)
    counts = RunCounts()
    for a in range(0, trace.t.size, 11):
        part = type(run)(*(x[a:a + 11] for x in run))
        counts.add(trace.t[a:a + 11], part)
    whole = events_to_json([], t=trace.t, run=run)
    assert json.dumps(counts.to_json([])) == json.dumps(whole)


def test_bench_replay_small(capsys):
    """`mlicut bench replay` runs and reports its figures (no timing asserted)."""
    assert cli.main(["bench", "replay", "--rows", "3000", "--json"]) == 0
    fig = json.loads(capsys.readouterr().out)
    assert fig["rows"] == 3000 and fig["samples_per_s"] > 0 and fig["peak_rss_mb"] > 0
    assert fig["events"] == 0  # 30 s of trace: the first bunching is at 58 s
    stages = fig["stage_us_per_sample"]
    assert set(stages) == {"read", "monitor", "write", "repr"}
    assert all(v > 0 for v in stages.values())


def test_bench_trace_has_the_bunchings_it_promises(tmp_path):
    from mlicut.bench_replay import write_trace

    write_trace(tmp_path / "t.csv", 12_000)
    tr = read_trace(tmp_path / "t.csv")
    assert tr.t.size == 12_000 and tr.t[-1] == pytest.approx(119.99)
    high = tr.t[tr.f_t - (0.5 * tr.f_n + 4.0) > 3.0]  # 5 N above the model, noise 0.1 N
    assert np.all(high % 60.0 > 58.0)
    assert {int(x // 60) for x in high} == {0, 1}
    assert high.size == pytest.approx(2 * 199, abs=4)  # 2 s at 100 Hz, twice
