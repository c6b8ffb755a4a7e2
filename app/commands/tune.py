"""`mlicut tune`: sweep the Task Monitor's tuning by replaying it on a campaign's logs.

    mlicut tune [--campaign DIR] [--sets N] [--seed S] [--out DIR] [--workers K]
                [--scheduler ADDRESS] [--estimator paper|kalman|both] [--fn-weight W]
                [--no-plot]

No re-simulation: every parameter set is replayed on the recorded monitor inputs
(``t, f_t, f_n, speed`` of each trial's ``monitor_on/log.csv``) and scored against the
same ground-truth labels as ``mlicut evaluate``. The replay is vectorized over parameter
sets (``mlicut.monitor.batch``: one pass per trial for all sets, bit-identical to TaskMonitor) and
the trials are spread over the same executors as evaluate (process pool, in-process with
``--workers 0``, or Dask with ``--scheduler``); 1000 sets over 22 trials take well under a
minute of CPU.

Parameter sets (``--sets N`` in all): set 0 is the campaign's own tuning (Table II unless
evaluate had ``--params``); then a sweep of one common anomaly threshold (obstruction =
tearing = sliding, 0.6-4.0 N) with the rest at set 0, which traces the classic FP-FN
trade-off curve; the rest are drawn at random (seeded) over the three thresholds, the
observability threshold, the window, both forgetting factors and the motion threshold.

Recommendation: among the sets that catch every hard obstruction the campaign labeled (if
none does, among all), the one minimising FP rate + W x FN rate (the paper's rates,
``--fn-weight`` W = 1 by default); ties go to the set closest to set 0. Written as
``params.toml``, usable with ``mlicut simulate --params`` and ``mlicut replay --params``.

Bias of replaying: the logs were recorded with set 0's aborts in the loop. After each of
its detections the cutter stopped, the operator backed off and resumed; a set that detects
later (or not at all) would in reality have kept cutting into the anomaly - more travel,
larger forces, a larger residual later on - and one that detects earlier would have
stopped sooner. The replay sees neither: it scores each set on motion shaped by set 0. A
tuned set's figures are therefore estimates near set 0 and optimistic for sets far from it
(a missed anomaly could only have grown); they are also fitted to these trials. Confirm a
recommendation in the loop on a fresh campaign:
``mlicut evaluate --seed 1 --params DIR/params.toml --estimator EST`` (EST the set's own:
evaluate's --estimator decides the estimator in the loop, not the file).

Writes DIR/tune.csv (every set: parameters, per-kind counts, rates), DIR/tune.json (the
summary), DIR/params.toml, DIR/tradeoff.png.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from mlicut.campaign_records import TrialFailure, TrialResult
from mlicut.options import Range

KINDS = ("bunching", "tearing", "sliding")
# Parameters the sweep varies, in tune.csv's column order.
SWEPT = ("obstruction_threshold", "tearing_threshold", "sliding_threshold",
         "observability_threshold", "window", "lambda_mu", "lambda_fc", "motion_threshold")
COMMON_THRESHOLDS = tuple(round(float(x), 2) for x in np.linspace(0.6, 4.0, 35))
WINDOWS = (50, 80, 100, 130, 160, 200, 260)  # samples (0.5-2.6 s at 100 Hz)
LAMBDAS = (0.95, 0.97, 0.98, 0.99, 0.995, 0.999)
MOTION_THRESHOLDS = (0.0005, 0.00075, 0.001, 0.0015)  # m/s
CHUNK = 250  # parameter sets per batch pass (memory: samples x CHUNK int8)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the tune options."""
    p.add_argument("--campaign", type=Path, default=None,
                   help="campaign folder written by `mlicut evaluate` (default: the newest "
                        "runs/campaign-*)")
    p.add_argument("--sets", type=int, default=1000, action=Range, lo=1, hi=100_000,
                   help="parameter sets to try, including the campaign's own (default 1000)")
    p.add_argument("--seed", type=int, default=0, action=Range, lo=0, hi=2**32 - 1,
                   help="seed of the random sets")
    p.add_argument("--out", type=Path, default=None, help="output folder (default CAMPAIGN/tune)")
    p.add_argument("--workers", type=int, default=None, action=Range, lo=0, hi=1024,
                   help="worker processes (default: all cores; 0 = in this process)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address")
    p.add_argument("--estimator", choices=("paper", "kalman", "both"), default=None,
                   help="estimator of the swept sets (default: the campaign's in-loop one; "
                        "both = every set with each)")
    p.add_argument("--fn-weight", type=float, default=1.0, action=Range, lo=0.0, hi=1000.0,
                   help="objective FP rate + W x FN rate (default W = 1)")
    p.add_argument("--no-plot", action="store_true", help="skip tradeoff.png")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--traces", type=int, default=None, metavar="N", action=Range, lo=1,
                   hi=100_000,
                   help="tune the robust detector on N randomized traces of the tune seeds "
                        "instead of a campaign's logs, and report the recommendation on "
                        "--eval-traces traces of the evaluation seeds (mlicut/tune_traces.py)")
    p.add_argument("--eval-traces", type=int, default=300, metavar="M", action=Range, lo=1,
                   hi=100_000,
                   help="evaluation-seed traces for the --traces report (default 300)")


# --- parameter sets ---------------------------------------------------------------------

def parameter_sets(base: dict[str, Any], n: int, seed: int = 0,
                   estimators: Sequence[str] = ("paper",)) -> list[dict[str, Any]]:
    """`n` MonitorParams dicts per estimator: base, the common-threshold sweep, random sets.

    Deterministic in (base, n, seed, estimators). Each dict holds every field, plus
    ``"family"`` (base | common | random) which MonitorParams does not take.
    """
    from mlicut.monitor import MonitorParams

    rng = np.random.default_rng([int(seed), 0x74756E])
    out: list[dict[str, Any]] = []
    for est in estimators:
        b = MonitorParams.from_dict(base).replace(estimator=est).to_dict()
        sets = [dict(b, family="base")]
        for thr in COMMON_THRESHOLDS[:max(0, n - 1)]:
            sets.append(dict(b, obstruction_threshold=thr, tearing_threshold=thr,
                             sliding_threshold=thr, family="common"))
        r = np.random.default_rng(rng.integers(2**63))
        while len(sets) < n:
            sets.append(dict(
                b, family="random",
                obstruction_threshold=round(float(r.uniform(0.8, 3.5)), 3),
                tearing_threshold=round(float(r.uniform(0.8, 3.5)), 3),
                sliding_threshold=round(float(r.uniform(0.8, 3.5)), 3),
                observability_threshold=round(float(math.exp(r.uniform(math.log(0.05),
                                                                       math.log(1.0)))), 4),
                window=int(r.choice(WINDOWS)),
                lambda_mu=float(r.choice(LAMBDAS)),
                lambda_fc=float(r.choice(LAMBDAS)),
                motion_threshold=float(r.choice(MOTION_THRESHOLDS))))
        out.extend(sets[:n])
    return out


def _params(d: dict[str, Any]):
    from mlicut.monitor import MonitorParams

    return MonitorParams(**{k: v for k, v in d.items() if k != "family"})


# --- one trial (runs in a worker) --------------------------------------------------------

@dataclass(frozen=True)
class ReplayCounts:
    """What replaying every parameter set on one trial's log gave (`tune_trial`)."""

    index: int  # the trial's index in the campaign
    seed: int | None  # its scenario's seed
    counts: list[list[list[int]]]  # (sets, 3 kinds, 3): [labeled, FP, FN] per kind
    hard_caught: list[int]  # per set, hard obstructions caught
    hard_total: int  # hard obstructions labeled in the trial
    samples: int  # samples replayed
    task_wall_s: float | None = None  # s, the task in its worker

    status = "ok"

    def with_task_wall(self, seconds: float) -> ReplayCounts:
        """A copy with the task's wall time (s) (`mlicut.campaign.execute`)."""
        return replace(self, task_wall_s=seconds)


def tune_trial(task: dict[str, Any]) -> ReplayCounts:
    """Replay every parameter set on one trial's log; per set the per-kind counts.

    Task keys: ``index``, ``seed``, ``log`` (path to log.csv with t, f_t, f_n, speed),
    ``labels`` (the trial's TrialLabels), ``params`` (dicts).
    """
    from mlicut.campaign import PRIOR, label_hits
    from mlicut.monitor.batch import run_monitor_batch
    from mlicut.monitor.scoring import events_from_conditions, score
    from mlicut.run_log import read_log

    log = read_log(Path(task["log"]))
    t = log["t"]
    labels = [lab.label for lab in task["labels"]]
    hard = np.array([lab.mechanism == "hard_obstruction" for lab in task["labels"]],
                    dtype=bool)
    params = [_params(d) for d in task["params"]]
    counts = np.zeros((len(params), 3, 3), dtype=np.int32)
    hard_caught = np.zeros(len(params), dtype=np.int32)
    for a in range(0, len(params), CHUNK):
        chunk = params[a:a + CHUNK]
        cond = run_monitor_batch(chunk, t, log["f_t"], log["f_n"], log["speed"]).condition
        for j in range(len(chunk)):
            events = events_from_conditions(t, cond[:, j])
            sc = score(events, labels, prior=PRIOR)
            for q, k in enumerate(KINDS):
                ks = sc.kinds[k]
                counts[a + j, q] = (ks.labeled, ks.false_positives, ks.false_negatives)
            if hard.any():
                hits = np.array(label_hits(events, labels), dtype=bool)
                hard_caught[a + j] = int(hits[hard].sum())
    return ReplayCounts(index=task["index"], seed=task.get("seed"), counts=counts.tolist(),
                        hard_caught=hard_caught.tolist(), hard_total=int(hard.sum()),
                        samples=int(len(t)))


# --- aggregation ------------------------------------------------------------------------

def aggregate(sets: list[dict[str, Any]],
              results: Sequence[ReplayCounts | TrialFailure]) -> dict[str, Any]:
    """Sum the per-trial counts: per set, per kind counts, FP/FN rates, hard obstructions."""
    ok = [r for r in results if isinstance(r, ReplayCounts)]
    counts = np.zeros((len(sets), 3, 3), dtype=np.int64)
    hard_caught = np.zeros(len(sets), dtype=np.int64)
    hard_total = 0
    for r in ok:
        counts += np.asarray(r.counts, dtype=np.int64)
        hard_caught += np.asarray(r.hard_caught, dtype=np.int64)
        hard_total += r.hard_total
    labeled = counts[:, :, 0].sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        fp_rate = np.where(labeled > 0, counts[:, :, 1].sum(axis=1) / labeled, np.nan)
        fn_rate = np.where(labeled > 0, counts[:, :, 2].sum(axis=1) / labeled, np.nan)
    return {"counts": counts, "fp_rate": fp_rate, "fn_rate": fn_rate,
            "hard_caught": hard_caught, "hard_total": hard_total, "trials": len(ok),
            "failed": [r for r in results if isinstance(r, TrialFailure)]}


def pareto_front(fp: np.ndarray, fn: np.ndarray) -> list[int]:
    """Indices of the sets no other set beats on both FP and FN rate, by FP rate."""
    order = np.lexsort((fn, fp))
    front, best_fn = [], math.inf
    for i in order:
        if np.isnan(fp[i]) or np.isnan(fn[i]):
            continue
        if fn[i] < best_fn:
            front.append(int(i))
            best_fn = fn[i]
    return front


def _distance(sets: list[dict[str, Any]], base: dict[str, Any]) -> np.ndarray:
    """Normalised distance of each set from the base set (the tie-break)."""
    scale = {"obstruction_threshold": 1.0, "tearing_threshold": 1.0, "sliding_threshold": 1.0,
             "observability_threshold": 0.3, "window": 100.0, "lambda_mu": 0.02,
             "lambda_fc": 0.02, "motion_threshold": 0.0005}
    return np.array([math.sqrt(sum(((s[k] - base[k]) / v) ** 2 for k, v in scale.items()))
                     for s in sets])


def recommend(sets: list[dict[str, Any]], agg: dict[str, Any], fn_weight: float = 1.0,
              base_index: int = 0) -> tuple[int, bool]:
    """(index of the recommended set, whether it catches every hard obstruction)."""
    # (sum FP + W sum FN) / sum labeled: the rates' objective, and still meaningful (FP
    # counts) on a campaign with no labels.
    c = agg["counts"]
    obj = ((c[:, :, 1].sum(axis=1) + fn_weight * c[:, :, 2].sum(axis=1))
           / np.maximum(c[:, :, 0].sum(axis=1), 1))
    all_hard = agg["hard_caught"] >= agg["hard_total"]
    pool = np.flatnonzero(all_hard) if all_hard.any() else np.arange(len(sets))
    dist = _distance(sets, sets[base_index])
    best = min(pool, key=lambda i: (round(float(obj[i]), 12), dist[i], i))
    return int(best), bool(all_hard[best])


# --- output -----------------------------------------------------------------------------

def _row(i: int, s: dict[str, Any], agg: dict[str, Any]) -> dict[str, Any]:
    c = agg["counts"][i]
    row: dict[str, Any] = {"set": i, "family": s["family"], "estimator": s["estimator"]}
    row.update({k: s[k] for k in SWEPT})
    for q, k in enumerate(KINDS):
        row[f"{k}_labeled"], row[f"{k}_fp"], row[f"{k}_fn"] = (int(x) for x in c[q])
    row["fp_rate"] = float(agg["fp_rate"][i])
    row["fn_rate"] = float(agg["fn_rate"][i])
    row["hard_caught"] = int(agg["hard_caught"][i])
    row["hard_total"] = int(agg["hard_total"])
    return row


def _pct(x: float) -> str:
    return "  n/a" if x is None or math.isnan(x) else f"{100 * x:4.0f}%"


def format_rows(rows: list[dict[str, Any]], title: str) -> str:
    """A text table of some sets (the trade-off table)."""
    lines = [title,
             f"  {'set':>4s} {'family':>7s} {'est':>6s} {'obst':>5s} {'tear':>5s} {'slide':>5s}"
             f" {'obs':>5s} {'win':>4s} {'l_mu':>5s} {'l_fc':>5s} {'motion':>7s}"
             f" {'FP':>5s} {'FN':>5s} {'hard':>5s}"]
    for r in rows:
        lines.append(
            f"  {r['set']:4d} {r['family']:>7s} {r['estimator']:>6s}"
            f" {r['obstruction_threshold']:5.2f} {r['tearing_threshold']:5.2f}"
            f" {r['sliding_threshold']:5.2f} {r['observability_threshold']:5.2f}"
            f" {r['window']:4d} {r['lambda_mu']:5.3f} {r['lambda_fc']:5.3f}"
            f" {r['motion_threshold']:7.5f} {_pct(r['fp_rate'])} {_pct(r['fn_rate'])}"
            f" {r['hard_caught']:2d}/{r['hard_total']:<2d}")
    return "\n".join(lines)


def write_params_toml(path: Path, s: dict[str, Any], note: str) -> None:
    """The recommended set as a top-level-keys TOML file (MonitorParams.from_toml reads it)."""
    from mlicut.campaign import to_toml

    doc = {k: v for k, v in s.items() if k != "family" and v is not None}
    path.write_text(to_toml(doc, header=note))


def plot_tradeoff(path: Path, sets: list[dict[str, Any]], agg: dict[str, Any],
                  front: list[int], best: int) -> None:
    """tradeoff.png: FP vs FN rate of every set, the Pareto front, the common sweep."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fp, fn = 100 * agg["fp_rate"], 100 * agg["fn_rate"]
    fam = np.array([s["family"] for s in sets])
    est = np.array([s["estimator"] for s in sets])
    fig, ax = plt.subplots(figsize=(7.5, 6))
    for e, colour in (("paper", "tab:blue"), ("kalman", "tab:green")):
        m = (fam == "random") & (est == e)
        if m.any():
            ax.scatter(fp[m], fn[m], s=8, alpha=0.35, color=colour, label=f"random ({e})")
        c = np.flatnonzero((fam == "common") & (est == e))
        if len(c):
            ax.plot(fp[c], fn[c], "-o", ms=3, color=colour, lw=1,
                    label=f"common threshold 0.6-4 N ({e})")
    ax.plot(fp[front], fn[front], "k--", lw=1, label="Pareto front")
    for i in np.flatnonzero(fam == "base"):
        ax.scatter([fp[i]], [fn[i]], marker="s", s=60, color="red",
                   label=f"campaign's set ({sets[i]['estimator']})", zorder=5)
    ax.scatter([fp[best]], [fn[best]], marker="*", s=180, color="gold", edgecolor="k",
               label="recommended", zorder=6)
    ax.axvline(10, color="0.7", lw=0.8)
    ax.axhline(4, color="0.7", lw=0.8)
    ax.set_xlabel("false positive rate (% of labeled)")
    ax.set_ylabel("false negative rate (% of labeled)")
    ax.set_title("Task Monitor tuning: FP-FN trade-off (replayed on the campaign's logs)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def newest_campaign() -> Path | None:
    """The most recent runs/campaign-*/ with a campaign.json, if any."""
    found = sorted(Path("runs").glob("campaign-*/campaign.json"),
                   key=lambda p: p.stat().st_mtime)
    return found[-1].parent if found else None


def tune(campaign_dir: Path, out: Path, *, n_sets: int = 1000, seed: int = 0,
         estimator: str | None = None, fn_weight: float = 1.0, workers: int | None = None,
         scheduler: str | None = None, plot: bool = True,
         show_progress: bool = True) -> dict[str, Any]:
    """Run the sweep on a campaign folder and write the outputs (module docstring)."""
    from mlicut.campaign import IN_LOOP_AND_REPLAYED, Progress, execute, load_campaign
    from mlicut.monitor.errors import InputError
    from mlicut.run_log import json_safe

    doc = load_campaign(campaign_dir)
    # The estimator in the loop: "all" flew the robust detector, "both" the paper's.
    loop_est = IN_LOOP_AND_REPLAYED.get(doc.design.estimator, (doc.design.estimator,))[0]
    base = dict(doc.design.monitor_overrides)
    base["estimator"] = loop_est
    ests = {"both": ("paper", "kalman"), None: (loop_est,)}.get(estimator, (estimator,))
    sets = parameter_sets(base, n_sets, seed, ests)
    trials = [r for r in doc.results if isinstance(r, TrialResult) and r.log]
    if not trials:
        raise InputError("no completed trials with a log in this campaign",
                         path=Path(campaign_dir))
    tasks = []
    for r in trials:
        log = Path(campaign_dir) / r.log
        if not log.is_file():
            raise InputError("log of a completed trial is missing", path=log)
        tasks.append({"index": r.index, "seed": r.seed, "log": str(log),
                      "labels": r.labels, "params": sets})
    t0 = time.perf_counter()
    results = execute(tune_trial, tasks, workers=workers, scheduler=scheduler,
                      progress=Progress(len(tasks), "trials replayed", enabled=show_progress))
    wall = time.perf_counter() - t0
    agg = aggregate(sets, results)
    base_idx = [i for i, s in enumerate(sets) if s["family"] == "base"]
    best, all_hard = recommend(sets, agg, fn_weight, base_index=base_idx[0])
    front = pareto_front(agg["fp_rate"], agg["fn_rate"])
    rows = [_row(i, s, agg) for i, s in enumerate(sets)]

    out.mkdir(parents=True, exist_ok=True)
    with (out / "tune.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    note = (f"Task Monitor parameters recommended by `mlicut tune` on {campaign_dir}\n"
            f"(set {best}: FP rate {_pct(rows[best]['fp_rate']).strip()}, FN rate "
            f"{_pct(rows[best]['fn_rate']).strip()}, hard obstructions "
            f"{rows[best]['hard_caught']}/{rows[best]['hard_total']}, replayed on "
            f"{agg['trials']} trials;\nreplay figures are biased: the logs carry the "
            f"campaign's own aborts - confirm with mlicut evaluate --params).\n"
            f"Use: mlicut simulate --params FILE, mlicut replay --params FILE")
    write_params_toml(out / "params.toml", sets[best], note)
    summary = {
        "campaign": str(campaign_dir), "sets": len(sets), "trials": agg["trials"],
        "failed": [{"index": r.index, "error": r.error} for r in agg["failed"]],
        "fn_weight": fn_weight, "seed": seed, "wall_s": round(wall, 2),
        "base": [rows[i] for i in base_idx], "recommended": rows[best],
        "recommended_catches_all_hard": all_hard,
        "pareto_front": [rows[i] for i in front],
        "bias_note": "replayed on logs recorded with the campaign's own aborts in the loop; "
                     "see `mlicut tune --help` / app/commands/tune.py",
    }
    (out / "tune.json").write_text(json.dumps(json_safe(summary), indent=1) + "\n")
    if plot:
        plot_tradeoff(out / "tradeoff.png", sets, agg, front, best)
    summary["rows"] = rows
    return summary


def run(args: argparse.Namespace) -> int:
    """Run the tuner; returns the exit code."""
    from mlicut.monitor.errors import InputError

    if args.scheduler is not None:
        from mlicut.campaign import check_scheduler

        check_scheduler(args.scheduler)
    if args.traces is not None:
        from mlicut.tune_traces import tune_on_traces

        sets = args.sets if args.sets != 1000 else 40  # the campaign default is too many here
        tune_on_traces(args.out or Path("runs") / "tune-traces", n_sets=sets,
                       n_traces=args.traces, n_eval=args.eval_traces, seed=args.seed,
                       fn_weight=args.fn_weight)
        return 0
    campaign = args.campaign or newest_campaign()
    if campaign is None:
        raise InputError("no campaign given and none under runs/; run `mlicut evaluate` "
                         "first", field="--campaign")
    out = args.out or Path(campaign) / "tune"
    s = tune(Path(campaign), out, n_sets=args.sets, seed=args.seed, estimator=args.estimator,
             fn_weight=args.fn_weight, workers=args.workers, scheduler=args.scheduler,
             plot=not args.no_plot, show_progress=not args.no_progress)
    print(f"{s['sets']} parameter sets replayed on {s['trials']} trials of {campaign} in "
          f"{s['wall_s']:.1f} s")
    for f in s["failed"]:
        print(f"  trial {f['index']} FAILED to replay: {f['error']}")
    print(format_rows(s["base"], "campaign's own set(s) (replayed):"))
    print(format_rows([s["recommended"]],
                      f"recommended (min FP + {s['fn_weight']:g} x FN"
                      + (", catches every hard obstruction" if s["recommended_catches_all_hard"]
                         else ", NO set catches every hard obstruction") + "):"))
    print(format_rows(s["pareto_front"][:15], "FP-FN trade-off (Pareto front):"))
    print("note: replayed on logs recorded with the campaign's own aborts in the loop, so "
          "figures for sets far from it are optimistic; confirm with\n"
          f"  mlicut evaluate --seed {int(s['seed']) + 1} --params {out / 'params.toml'}"
          # evaluate's --estimator (default paper) decides the estimator in the loop,
          # whatever the file says: name the recommended set's own.
          f" --estimator {s['recommended']['estimator']}")
    print(f"wrote {out}/ (tune.csv, tune.json, params.toml"
          + ("" if args.no_plot else ", tradeoff.png") + ")")
    return 0 if not s["failed"] else 1
