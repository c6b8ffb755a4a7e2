"""Score a monitor on a directory of independent traces (``<seed>.csv`` and
``<seed>.labels.csv``, the formats of ``mlicut replay``), after the paper: events merged
within 0.5 s, a detection up to 3 s before a label's start counts.

    python docs/independent/score.py DIR [--estimator robust|paper|kalman] [--merge-slips]
        [--no-flags] [--workers 2] [--first A --last B]

``--merge-slips`` scores tearing and sliding as one kind (a loss of cutting force): the
generators here label a slip under the tension strategy "sliding", where the paper's
Table I (and every monitor of this package) reads any loss with F_n < 0 as TEARING.
``--no-flags`` withholds the contact flag and the blade position (contact from |F_n|,
position from the integrated speed).
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from mlicut.monitor import (
    Condition,
    MonitorParams,
    Score,
    events_from_conditions,
    read_labels,
    read_trace,
    run_monitor,
    score,
)


def score_trace(path: Path, estimator: str, merge: bool, flags: bool) -> Score:
    """The score of a fresh monitor on one trace."""
    tr = read_trace(path)
    labels = read_labels(path.with_name(path.stem + ".labels.csv"))
    run = run_monitor(MonitorParams(estimator=estimator), tr.t, tr.f_t, tr.f_n, tr.speed,
                      tr.in_contact if flags else None, tr.s if flags else None)
    cond = run.condition
    if merge:
        cond = np.where(cond == int(Condition.TEARING), int(Condition.SLIDING), cond)
        labels = [lab._replace(kind="sliding") if lab.kind == "tearing" else lab
                  for lab in labels]
    return score(events_from_conditions(tr.t, cond), labels)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", type=Path)
    ap.add_argument("--estimator", default="robust", choices=("robust", "paper", "kalman"))
    ap.add_argument("--merge-slips", action="store_true")
    ap.add_argument("--no-flags", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--first", type=int, default=None)
    ap.add_argument("--last", type=int, default=None, help="exclusive")
    a = ap.parse_args(argv)
    files = sorted((f for f in a.dir.glob("*.csv") if not f.name.endswith(".labels.csv")),
                   key=lambda f: int(f.stem))
    files = [f for f in files if (a.first is None or int(f.stem) >= a.first)
             and (a.last is None or int(f.stem) < a.last)]
    if not files:
        print(f"no traces in {a.dir}", file=sys.stderr)
        return 2
    n = len(files)
    with ProcessPoolExecutor(a.workers) as ex:
        scores = list(ex.map(score_trace, files, [a.estimator] * n, [a.merge_slips] * n,
                             [not a.no_flags] * n, chunksize=4))
    total = Score.combine(scores)
    print(f"{a.dir}: {n} traces, {total.labeled} labels, {a.estimator}"
          f"{', slips merged' if a.merge_slips else ''}{', no flags' if a.no_flags else ''}: "
          f"FP {total.false_positives} ({100 * total.fp_rate:.1f} %), "
          f"FN {total.false_negatives} ({100 * total.fn_rate:.1f} %)")
    for kind, ks in total.kinds.items():
        if ks.labeled or ks.false_positives:
            print(f"  {kind}: {ks.labeled} labels, FP {ks.false_positives}, "
                  f"FN {ks.false_negatives}, mean delay {ks.mean_delay:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
