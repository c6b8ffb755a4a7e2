"""`mlicut bench campaign`: wall time of the default 22-trial campaign on this machine.

Runs ``mlicut evaluate`` with the defaults (22 trials, seed 0, paper estimator, monitor-off
comparison runs included) in a process pool of ``--workers`` (default: all cores) into a
temporary folder (or ``--out``), and reports the wall time, trials per minute and trials
per minute per worker against the goal of the whole campaign in <= 3 minutes.
No pydrake at import time (the parser imports this module).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from mlicut.diagrams.scenario import SEED_MAX
from mlicut.options import Range

GOAL_S = 180.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `mlicut bench campaign`."""
    parser.add_argument("--trials", type=int, default=22, action=Range, lo=1, hi=10000,
                        help="trials (default 22)")
    parser.add_argument("--workers", type=int, default=None, action=Range, lo=0, hi=1024,
                        help="worker processes (default: all cores)")
    parser.add_argument("--seed", type=int, default=0, action=Range, lo=0, hi=SEED_MAX,
                        help="campaign seed")
    parser.add_argument("--out", type=Path, default=None,
                        help="keep the campaign here (default: a temporary folder)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; returns the exit code."""
    from mlicut.campaign import default_workers, run_campaign
    from mlicut.commands.bench import verdict

    workers = args.workers or default_workers()
    with tempfile.TemporaryDirectory(prefix="mlicut-bench-") as tmp:
        out = args.out or Path(tmp) / "campaign"
        res = run_campaign(out, trials=args.trials, seed=args.seed, workers=workers,
                           show_progress=not args.json)
    sims = [(r.timing.on_wall_s or 0.0) + (r.timing.off_wall_s or 0.0) for r in res.results]
    fig = {
        "trials": len(res.results), "failed": len(res.tables.failed),
        "workers": workers, "wall_s": round(res.wall_s, 2),
        "trials_per_min": round(60.0 * len(res.results) / res.wall_s, 2),
        "trials_per_min_per_worker": round(60.0 * len(res.results) / res.wall_s / workers, 2),
        "simulated_s_monitor_on": res.doc.timing.simulated_s,
        "simulation_wall_s_sum": round(sum(sims), 1),
        "goal_s": GOAL_S, "goal_met": res.wall_s <= GOAL_S,
    }
    if args.json:
        print(json.dumps(fig, indent=2))
        return 0
    print(f"campaign of {fig['trials']} trials ({fig['failed']} failed) on {workers} workers: "
          f"{fig['wall_s']:.1f} s wall (goal <= {GOAL_S:.0f} s: "
          f"{verdict(fig['goal_met'])})")
    print(f"  {fig['trials_per_min']:.2f} trials/min, {fig['trials_per_min_per_worker']:.2f} "
          f"trials/min/worker; {fig['simulated_s_monitor_on']:.0f} s simulated with the "
          f"monitor + the monitor-off runs; {fig['simulation_wall_s_sum']:.0f} s of "
          f"simulation wall time summed over the workers")
    return 0
