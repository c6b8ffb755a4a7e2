"""`mlicut evaluate`: the paper's evaluation campaign (Section IV, Tables III-V) in simulation.

    mlicut evaluate [--trials N] [--seed S] [--out DIR] [--workers K] [--scheduler ADDRESS]
                    [--estimator robust|paper|kalman|all|both] [--params P.toml] [--no-compare]
                    [--max-duration S] [--faults] [--no-progress]

Designs N trials after the paper (22 by default: 9 under force control at 3 N, 4 of them
with set-point excitation, 13 without; both cutting strategies; 56 bunching-type, 21
tearing and 22 slipping anomalies, gradual bunching, sinking, hard obstructions and slow
cuts near the motion threshold), runs them in a process pool (or on Dask with
``--scheduler``), scores them against the simulation's ground truth with the paper's
protocol and writes DIR/campaign.json, DIR/tables.txt, DIR/campaign.png and a folder per
trial (scenario.toml to re-run it alone, monitor_on/ and monitor_off/ run folders,
trial.json). See app/campaign.py for the definitions (steady state, completed, the
truncated monitor-off runs) and for why ``--estimator both`` replays kalman on the logs
instead of re-simulating. ``--faults`` appends one trial per sensor fault after the others
(their own table: whether the gate held within 20 ms of the fault's onset; the paper
trials and their tables are unchanged).

Exit code 0; 1 if some trial failed (reported with its seed; the rest is written).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from mlicut.campaign_records import CampaignTables
from mlicut.diagrams.scenario import SEED_MAX
from mlicut.options import Range

# The targets of the detection issue (the paper's own figures were FP 10 %, FN 4 %).
TARGET_FP = 0.05
TARGET_FN = 0.02
TARGET_TRAVEL_MM = 2.0  # after each onset, in the loop
TARGET_TRAVEL_GRADUAL_MM = 5.0  # gradual pile-ups


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the evaluate options."""
    p.add_argument("--trials", type=int, default=22, action=Range, lo=1, hi=10000,
                   help="number of trials (default 22)")
    p.add_argument("--seed", type=int, default=0, action=Range, lo=0, hi=SEED_MAX,
                   help="campaign seed (default 0)")
    p.add_argument("--out", type=Path, default=None,
                   help="campaign folder (default: a fresh runs/campaign-<time>/)")
    p.add_argument("--workers", type=int, default=None, action=Range, lo=0, hi=1024,
                   help="worker processes (default: all cores; 0 = in this process)")
    p.add_argument("--scheduler", default=None,
                   help="Dask scheduler address (tcp://host:port): run the trials there; "
                        "it must answer within 10 s (a lost worker's trial is re-run "
                        "elsewhere)")
    p.add_argument("--estimator", choices=("robust", "paper", "kalman", "all", "both"),
                   default="robust",
                   help="monitor in the loop (default robust); all = robust in the loop, "
                        "paper and kalman replayed on the same logs; both = paper in the "
                        "loop, kalman replayed")
    p.add_argument("--params", type=Path, default=None,
                   help="monitor parameters TOML for every trial (e.g. from `mlicut tune`)")
    p.add_argument("--no-compare", action="store_true",
                   help="skip the monitor-off runs (and the on/off table)")
    p.add_argument("--max-duration", type=float, default=None, action=Range, gt=5.0,
                   hi=3600.0, unit="s",
                   help="cap on each trial's simulated time (s, default: the campaign "
                        "design's mlicut.campaign.MAX_DURATION)")
    p.add_argument("--faults", action="store_true",
                   help="append one trial per sensor fault (dropout, stuck, NaN burst, "
                        "saturation, bias step) after the others; a fault the gate does not "
                        "hold within 20 ms is a failure in the tables")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--bag", action="store_true",
                   help="also write each trial's monitored run as a ROS 2 MCAP bag, "
                        "trial-*/monitor_on.mcap (needs mlicut[ros])")


def _ok(x: float | None, limit: float) -> str:
    return "n/a" if x is None or math.isnan(x) else ("met" if x <= limit else "NOT met")


def targets_text(tables: CampaignTables) -> list[str]:
    """Lines comparing the campaign with the detection issue's targets: per estimator FP,
    FN and hard obstructions; for the monitor in the loop also every cut finished and the
    travel after each onset; with fault trials, every fault held within 20 ms."""
    lines = []
    for est, t3 in tables.table3.items():
        fp, fn = t3.score.fp_rate, t3.score.fn_rate  # NaN with no labels
        hard_ok = t3.hard_obstructions_caught == t3.hard_obstructions
        hard = ("n/a (none labeled)" if not t3.hard_obstructions
                else "met" if hard_ok else "NOT met")
        lines.append(
            f"targets ({est}): FP rate {'-' if math.isnan(fp) else f'{100 * fp:.0f}%'} <= "
            f"{100 * TARGET_FP:g}% {_ok(fp, TARGET_FP)}; FN rate "
            f"{'-' if math.isnan(fn) else f'{100 * fn:.0f}%'} <= {100 * TARGET_FN:g}% "
            f"{_ok(fn, TARGET_FN)}; hard obstructions {t3.hard_obstructions_caught}/"
            f"{t3.hard_obstructions} {hard}")
    counts = tables.counts
    done = counts.finished == counts.ok
    lines.append(f"targets (in the loop): cuts finished {counts.finished} of "
                 f"{counts.ok} {'met' if done else 'NOT met'}")
    for mech, mm in sorted(tables.travel_after_onset_mm.items()):
        limit = TARGET_TRAVEL_GRADUAL_MM if mech == "gradual" else TARGET_TRAVEL_MM
        lines.append(f"targets (in the loop): travel after onset, {mech}: max "
                     f"{max(mm):.1f} mm <= {limit:g} mm {_ok(max(mm), limit)}")
    if tables.faults:
        held = sum(f.record.held for f in tables.faults)
        n = len(tables.faults)
        lines.append(f"targets (sensor faults): held within "
                     f"{1000 * tables.faults[0].record.limit_s:g} ms {held} of {n} "
                     f"{'met' if held == n else 'NOT met'}")
    return lines


def run(args: argparse.Namespace) -> int:
    """Run the campaign; returns the exit code."""
    from mlicut.campaign import MAX_DURATION, format_report, run_campaign
    from mlicut.monitor import MonitorParams

    if args.max_duration is None:
        args.max_duration = MAX_DURATION
    if args.scheduler is not None:
        from mlicut.campaign import check_scheduler

        check_scheduler(args.scheduler)  # at once, not after designing and writing
    if args.bag:
        from mlicut.bags import require_rosbags

        require_rosbags()  # before any trial runs
    overrides = {}
    if args.params is not None:
        overrides = {k: v for k, v in MonitorParams.from_toml(args.params).to_dict().items()
                     if v is not None}
        # --estimator decides the estimator, whatever the file says.
        overrides.pop("estimator", None)
    from mlicut.commands.simulate import default_out_dir

    out = args.out or default_out_dir("campaign")
    where = f"Dask at {args.scheduler}" if args.scheduler else (
        "this process" if args.workers == 0 else
        f"{args.workers or 'all'} worker processes")
    extra = " + the sensor-fault trials" if args.faults else ""
    print(f"campaign: {args.trials} trials{extra} (seed {args.seed}, {args.estimator} "
          f"estimator) on "
          f"{where} into {out}/", file=sys.stderr)
    res = run_campaign(out, trials=args.trials, seed=args.seed, workers=args.workers,
                       scheduler=args.scheduler, estimator=args.estimator,
                       monitor_overrides=overrides, compare=not args.no_compare,
                       show_progress=not args.no_progress, max_duration=args.max_duration,
                       bag=args.bag, faults=args.faults)
    print(format_report(res.tables))
    print()
    for line in targets_text(res.tables):
        print(line)
    print(f"{len(res.results)} trials ({res.doc.timing.simulated_s:.0f} s simulated with "
          f"the monitor) in "
          f"{res.wall_s:.1f} s wall")
    print(f"wrote {out}/ (campaign.json, tables.txt, campaign.png, trial-*/)")
    return 1 if res.tables.failed else 0
