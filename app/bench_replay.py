"""`mlicut bench replay`: a streamed `mlicut replay` of a long generated trace.

Generates a 100 Hz trace of ``--rows`` samples (default 5 million, 13.9 hours) into a
temporary folder - force control at 3 N with a slowly varying normal force, sensor noise,
and a 2 s bunching every 60 s so that the event path works too - then runs
``mlicut replay TRACE --out DIR --no-plot`` on it in a child process and prints the rows,
the samples per second end to end (wall time of the child: start-up, reading, the monitor,
writing monitor.csv and events.json) and the child's peak resident memory
(``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss``), against the issue's targets:
>= 200 000 samples/s and <= 300 MB for 5 million rows.

Then, in this process on the trace's first ``STAGE_ROWS`` rows, where the time goes: the
reading, the monitor, the writing of monitor.csv, and within the writing the bare repr()
of its float cells (the shortest exact text of a float, which monitor.csv promises). The
target's budget is 5 us per sample for all of it.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from mlicut.options import Range

TARGET_RATE = 200_000.0  # samples/s end to end
TARGET_RSS_MB = 300.0  # for 5 million rows
GEN_CHUNK = 200_000  # rows generated and written at a time
STAGE_ROWS = 100_000  # rows of the per-stage breakdown


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `mlicut bench replay`."""
    p.add_argument("--rows", type=int, default=5_000_000, action=Range, lo=1000,
                   hi=50_000_000, help="samples in the generated trace (default 5 million)")
    p.add_argument("--estimator", choices=("robust", "paper", "kalman"), default="robust")
    p.add_argument("--chunk-rows", type=int, default=None, action=Range, lo=1,
                   hi=10_000_000, help="passed to replay (default: replay's own)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")


def write_trace(path: Path, rows: int, seed: int = 0) -> None:
    """A synthetic 100 Hz trace (columns t, f_t, f_n, speed, in_contact), `rows` long."""
    rng = np.random.default_rng(seed)
    with path.open("w") as f:
        f.write("t,f_t,f_n,speed,in_contact\n")
        for a in range(0, rows, GEN_CHUNK):
            k = np.arange(a, min(rows, a + GEN_CHUNK))
            t = 0.01 * k
            f_n = 3.0 + 0.8 * np.sin(2 * np.pi * t / 7.0) + rng.normal(0, 0.08, k.size)
            bunch = np.where((t % 60.0) > 58.0, 5.0, 0.0)
            f_t = 0.5 * f_n + 4.0 + bunch + rng.normal(0, 0.08, k.size)
            speed = 0.005 + rng.normal(0, 5e-5, k.size)
            np.savetxt(f, np.column_stack([t, f_t, f_n, speed, np.ones(k.size)]),
                       fmt=("%.2f", "%.5f", "%.5f", "%.7f", "%d"), delimiter=",")


def run(args: argparse.Namespace) -> int:
    """Generate, replay, report; returns the exit code."""
    from mlicut.commands.bench import verdict

    with tempfile.TemporaryDirectory(prefix="mlicut-bench-replay-") as tmp:
        trace = Path(tmp) / "trace.csv"
        t0 = time.perf_counter()
        write_trace(trace, args.rows)
        gen_s = time.perf_counter() - t0
        cmd = [sys.executable, "-m", "mlicut.cli", "replay", str(trace), "--out",
               str(Path(tmp) / "out"), "--no-plot", "--estimator", args.estimator]
        if args.chunk_rows is not None:
            cmd += ["--chunk-rows", str(args.chunk_rows)]
        t0 = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if done.returncode != 0:
            print(done.stderr, file=sys.stderr)
            return done.returncode
        rss_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0  # KiB
        events = json.loads((Path(tmp) / "out" / "events.json").read_text())
        stages = stage_costs(trace, args.estimator, Path(tmp) / "stage.csv")
    rate = args.rows / wall
    figures = {"rows": args.rows, "estimator": args.estimator, "wall_s": round(wall, 2),
               "samples_per_s": round(rate), "peak_rss_mb": round(rss_mb, 1),
               "events": len(events["events"]), "trace_generation_s": round(gen_s, 2),
               "stage_us_per_sample": {k: round(v, 2) for k, v in stages.items()}}
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    print(f"mlicut replay (streamed, {args.estimator}, --no-plot) of a generated "
          f"{args.rows}-row trace: {wall:.1f} s wall, {rate:,.0f} samples/s (target >= "
          f"{TARGET_RATE:,.0f}: {verdict(rate >= TARGET_RATE)}), peak RSS {rss_mb:.0f} MB "
          f"(target <= {TARGET_RSS_MB:.0f} for 5M rows: {verdict(rss_mb <= TARGET_RSS_MB)}); "
          f"{len(events['events'])} events")
    print(f"  per sample, in process over the first {STAGE_ROWS:,} rows: read "
          f"{stages['read']:.2f} us, monitor {stages['monitor']:.2f} us, write "
          f"{stages['write']:.2f} us (of which repr() of its float cells "
          f"{stages['repr']:.2f} us); the target allows 1e6 / {TARGET_RATE:,.0f} = "
          f"{1e6 / TARGET_RATE:.1f} us for everything")
    return 0


def stage_costs(trace: Path, estimator: str, scratch: Path) -> dict[str, float]:
    """Microseconds per sample of each stage of a replay (see the module docstring)."""
    import itertools

    from mlicut.monitor.io import MonitorCsv, iter_trace
    from mlicut.monitor.params import MonitorParams
    from mlicut.monitor.task_monitor import OUTPUT_FIELDS, run_monitor

    t0 = time.perf_counter()
    tr = next(iter_trace(trace, STAGE_ROWS))
    t1 = time.perf_counter()
    run = run_monitor(MonitorParams(estimator=estimator), tr.t, tr.f_t, tr.f_n, tr.speed,
                      tr.in_contact, tr.s)
    t2 = time.perf_counter()
    out = MonitorCsv(scratch)
    out.write(tr.t, run)
    out.commit()
    t3 = time.perf_counter()
    floats = [tr.t.tolist()] + [getattr(run, f).tolist() for f in OUTPUT_FIELDS
                                if getattr(run, f).dtype == np.float64]
    t4 = time.perf_counter()
    for _ in map(repr, itertools.chain.from_iterable(floats)):
        pass
    t5 = time.perf_counter()
    n = tr.t.size / 1e6
    return {"read": (t1 - t0) / n, "monitor": (t2 - t1) / n, "write": (t3 - t2) / n,
            "repr": (t5 - t4) / n}
