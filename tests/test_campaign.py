"""The evaluation campaign: design, executors (process pool vs Dask), failures, tables, CLI."""

from __future__ import annotations

import json
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mlicut.campaign import (
    MAX_DURATION,
    MIN_UPDATES,
    PAPER_TRIALS,
    build_tables,
    design_trials,
    format_report,
    run_campaign,
    scenario_to_dict,
    scheduled_counts,
    steady_state,
    to_toml,
)
from mlicut.campaign_records import (
    IN_THE_LOOP,
    CampaignRecord,
    CampaignTables,
    EstimatorResult,
    EstimatorTotals,
    FailedTrial,
    SteadyState,
    TravelAfterOnset,
    TrialFailure,
    TrialResult,
    TrialSpec,
    TrialTiming,
    UnfinishedTrial,
)
from mlicut.diagrams.scenario import scenario_from_dict
from mlicut.monitor.errors import InputError
from mlicut.monitor.scoring import Score
from mlicut.run_log import json_safe

FIXTURES = Path(__file__).parent / "fixtures"
# Written by main before the results were typed (cc26de1):
#   mlicut evaluate --trials 2 --workers 0 --no-compare --max-duration 8
OLD_CAMPAIGN = FIXTURES / "campaign-main-2-trials.json"


def trial_result(index: int = 0, *, steady: SteadyState | None = None,
                 score: Score | None = None, **fields) -> TrialResult:
    """A hand-made completed trial: one robust estimator in the loop, no labels, a
    finished cut; `fields` override any TrialResult field."""
    est = EstimatorResult(score=score or Score(), events=(), label_detected=(),
                          hard_obstructions=0, hard_obstructions_caught=0,
                          steady=steady or SteadyState(0, None, None, None),
                          source=IN_THE_LOOP, replay_agreement=1.0)
    base = dict(index=index, seed=index + 1, name=f"trial-{index:02d}", category="fc",
                force_control=True, excitation=False, strategy="compression", flavour="",
                duration_s=40.0, scheduled=(), labels=(), estimators={"robust": est},
                cut_progress_m=0.16, planned_end_m=0.16, aborts=0,
                log=f"trial-{index:02d}/monitor_on/log.csv", timing=TrialTiming(),
                not_reached=(), finished=True, completed=True, unfinished_reason=None,
                travel_after_onset_mm=(), on_off=None)
    return TrialResult(**(base | fields))

# --- design (no simulation) ---------------------------------------------------------------

def test_default_design_follows_the_paper():
    specs = design_trials()
    assert len(specs) == PAPER_TRIALS
    assert sum(s.force_control for s in specs) == 9
    assert sum(s.force_control and s.excitation for s in specs) == 4
    assert all(s.scenario.cut.excitation == s.excitation for s in specs)
    assert {s.strategy for s in specs} == {"compression", "tension"}
    counts = scheduled_counts(specs)
    # Exactly the paper's 56 / 21 / 22 and the design's 5 hard obstructions, once the
    # anomalies dropped to fit the duration cap (each named in a note) are added back.
    dropped = {"bunching": 0, "tearing": 0, "sliding": 0, "hard_obstruction": 0}
    scored = {"bunching": "bunching", "sinking": "bunching", "hard_obstruction": "bunching",
              "tearing": "tearing", "slipping": "sliding"}
    for sp in specs:
        for n in sp.notes:
            if n.startswith("dropped"):
                for kind in n[n.index("(") + 1:n.index(")")].split(", "):
                    dropped[scored[kind]] += 1
                    dropped["hard_obstruction"] += kind == "hard_obstruction"
    assert counts["tearing"] + dropped["tearing"] == 21
    assert counts["sliding"] + dropped["sliding"] == 22
    assert counts["bunching"] + dropped["bunching"] == 56
    assert counts["hard_obstruction"] + dropped["hard_obstruction"] == 5
    assert sum(dropped.values()) <= 10  # the cap costs a few, not the design
    kinds = [a for s in specs for a in s.scenario.anomalies]
    assert any(a.kind == "bunching" and a.onset == "gradual" for a in kinds)
    assert any(a.kind == "sinking" for a in kinds)
    assert any(s.scenario.cut.speed < 0.002 for s in specs)  # near the motion threshold
    # Tearing only where F_n < 0 can show it, slipping only where F_n > 0.
    for s in specs:
        for a in s.scenario.anomalies:
            if a.kind == "tearing":
                assert s.strategy == "tension"
            if a.kind == "slipping":
                assert s.strategy == "compression"
    assert all(s.scenario.duration <= MAX_DURATION for s in specs)
    assert sum(s.scenario.duration for s in specs) <= 22 * MAX_DURATION


def test_design_is_deterministic_and_per_trial():
    a, b = design_trials(22, seed=3), design_trials(22, seed=3)
    assert a == b
    # Trial i does not depend on how many trials are designed (no shared RNG).
    assert design_trials(5, seed=3)[4] == a[4]
    assert design_trials(22, seed=4)[4] != a[4]
    assert len({s.seed for s in a}) == len(a)


def test_scenario_toml_round_trip():
    spec = design_trials(3, seed=1)[1]
    text = to_toml(scenario_to_dict(spec.scenario), header="a trial")
    back = scenario_from_dict(tomllib.loads(text), source="x")
    assert back == replace(spec.scenario, source="x")


def test_steady_state_definition():
    n = 300
    mu = np.linspace(1.0, 0.5, n)
    fc = np.linspace(2.0, 4.0, n)
    updated = np.zeros(n)
    updated[::2] = 1  # 150 updates
    st = steady_state(mu, fc, updated)
    tail = np.flatnonzero(updated)[-50:]
    assert st.updates == 150
    assert st.mu == pytest.approx(np.median(mu[tail]))
    assert st.ft_3n == pytest.approx(3.0 * st.mu + st.fc)
    few = np.zeros(n)
    few[:MIN_UPDATES - 1] = 1
    assert steady_state(mu, fc, few).mu is None


# --- a small campaign through both executors ---------------------------------------------

def _small_specs():
    """Two short trials (~9 s simulated, one anomaly each) and one whose scenario raises."""
    specs = design_trials(3, seed=0, max_duration=9.0, max_anomalies=1)
    bad = specs[2]
    bad = replace(bad, scenario=replace(bad.scenario,
                                        cut=replace(bad.scenario.cut, seam="no_such_seam")))
    return [specs[0], specs[1], bad]


def _strip_timing(results):
    # Tracebacks hold paths of the worker's interpreter, which may differ.
    return [replace(r, timing=TrialTiming(), **({"traceback": ""} if r.status != "ok" else {}))
            for r in results]


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory):
    from dask.distributed import LocalCluster

    specs = _small_specs()
    base = tmp_path_factory.mktemp("campaign")
    pool = run_campaign(base / "pool", specs=specs, workers=2, estimator="both",
                        show_progress=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        dask = run_campaign(base / "dask", specs=specs, scheduler=cluster.scheduler_address,
                            estimator="both", show_progress=False, plots=False)
    return pool, dask


def test_pool_and_dask_give_identical_tables(campaigns):
    pool, dask = campaigns
    assert pool.tables == dask.tables
    assert format_report(pool.tables) == format_report(dask.tables)
    assert _strip_timing(pool.results) == _strip_timing(dask.results)
    assert [r.index for r in pool.results] == [0, 1, 2]
    text = (pool.out_dir / "campaign.json").read_text()
    doc = json.loads(text)
    assert set(doc["tables"]["table3"]) == {"paper", "kalman"}
    # The typed records read back what they wrote, key for key (a failure, the on/off
    # comparison and a replayed estimator included) ...
    back = CampaignRecord.read(pool.out_dir)
    assert json.dumps(json_safe(back.to_json()), indent=1) + "\n" == text
    assert back.results == tuple(pool.results)
    assert back.trials == tuple(replace(s, scenario=replace(s.scenario, source=b.scenario.source))
                                for s, b in zip(pool.specs, back.trials, strict=True))
    # ... and each trial.json is its record.
    for r in pool.results[:2]:
        trial = json.loads((pool.out_dir / r.name / "trial.json").read_text())
        assert TrialResult.from_json(trial) == replace(r, timing=replace(r.timing,
                                                                         task_wall_s=None))
    assert (pool.out_dir / "tables.txt").read_text().startswith("2 of 3 trials")
    assert (pool.out_dir / "campaign.png").stat().st_size > 0


def test_failing_trial_is_reported_and_the_rest_complete(campaigns):
    pool, _ = campaigns
    bad = pool.results[2]
    assert isinstance(bad, TrialFailure) and bad.status == "failed"
    assert bad.seed == pool.specs[2].seed
    assert "no_such_seam" in bad.error
    assert pool.tables.failed == (FailedTrial(2, bad.seed, bad.error),)
    assert f"seed {bad.seed}" in format_report(pool.tables)
    for r, spec in zip(pool.results[:2], pool.specs[:2], strict=True):
        assert r.status == "ok"
        folder = pool.out_dir / spec.name
        assert (folder / "monitor_on" / "log.csv").is_file()
        assert json.loads((folder / "trial.json").read_text())["index"] == r.index
        assert (folder / "scenario.toml").is_file()
        # The in-loop monitor and its replay on the logged inputs agree.
        assert r.estimators["paper"].replay_agreement > 0.99


def test_build_tables_selects_table4_and_table5_rows():
    def rec(i, fc, completed, mu):
        steady = SteadyState(100, mu, 4.0, 3 * mu + 4.0)
        score = Score.from_dict({"kinds": {k: {"labeled": 1, "detected": 1,
                                               "false_positives": 0, "false_negatives": 0,
                                               "delays": [0.1]}
                                           for k in ("bunching", "tearing", "sliding")}})
        r = trial_result(i, steady=steady, score=score, category="fc" if fc else "no-fc",
                         force_control=fc, completed=completed)
        return replace(r, estimators={"paper": replace(r.estimators["robust"],
                                                       hard_obstructions=1,
                                                       hard_obstructions_caught=1)})

    results = [rec(0, True, False, 0.3), rec(1, False, True, 0.5), rec(2, False, False, 0.7),
               TrialFailure(index=3, seed=9, error="boom", traceback="", timing=TrialTiming())]
    t = build_tables(results)
    assert [r.trial for r in t.steady["paper"].table4] == [0]
    assert [r.trial for r in t.steady["paper"].table5] == [1]
    assert t.table3["paper"].score.labeled == 9
    assert t.counts.failed == 1


def test_an_unfinished_cut_is_a_failure_with_its_reason():
    from mlicut.campaign import _unfinished_reason

    summary = {"aborts": [{"t": 12.0, "condition": 3}, {"t": 20.5, "condition": 3}]}

    def rec(i, finished, travel):
        cut, end = (0.16, 0.16) if finished else (0.1, 0.14)
        return trial_result(
            i, finished=finished, completed=finished, cut_progress_m=cut, planned_end_m=end,
            travel_after_onset_mm=tuple(TravelAfterOnset(k, 5.0, k, mm) for k, mm in travel),
            unfinished_reason=None if finished else _unfinished_reason(summary, cut, end, 40.0))

    t = build_tables([rec(0, True, [("bunching", 0.4)]),
                      rec(1, False, [("bunching", 2.6), ("sliding", 0.2)])])
    assert t.counts.finished == 1
    assert t.unfinished == (UnfinishedTrial(1, "cut 100.0 of 140.0 mm when the trial ended at "
                                            "40 s after 2 aborts; last abort at 20.5 s "
                                            "(SLIDING)"),)
    text = format_report(t)
    assert "cuts finished: 1 of 2; NOT finished (a failure):" in text
    assert "  trial 1: cut 100.0 of 140.0 mm" in text
    assert "travel after onset, bunching: max 2.6 mm, mean 1.5 mm over 2 anomalies" in text


# --- campaign.json: the typed records keep its format -----------------------------------------

def test_a_campaign_json_written_before_typing_reads_and_rewrites_identically():
    text = OLD_CAMPAIGN.read_text()
    rec = CampaignRecord.read(OLD_CAMPAIGN)
    assert json.dumps(json_safe(rec.to_json()), indent=1) + "\n" == text
    assert all(isinstance(r, TrialResult) for r in rec.results)
    assert rec.results[1].estimators["robust"].events[0].start == 5.49
    assert rec.trials[0].category == "fc-excited" and rec.trials[0].force_control
    # The tables text is the one printed from the records.
    assert build_tables(rec.results) == rec.tables


def _broken(tmp_path, edit):
    doc = json.loads(OLD_CAMPAIGN.read_text())
    edit(doc)
    path = tmp_path / "campaign.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("edit, field, why", [
    (lambda d: d["results"][1].update(aborts="one"), "results[2].aborts", "must be an integer"),
    (lambda d: d["results"][0].pop("labels"), "results[1].labels", "missing"),
    (lambda d: d["results"][0].update(status="maybe"), "results[1].status", "must be"),
    (lambda d: d["results"][0]["estimators"]["robust"]["steady"].update(mu="x"),
     "results[1].estimators.robust.steady.mu", "must be a number"),
    (lambda d: d["results"][0]["estimators"]["robust"]["score"]["kinds"].pop("tearing"),
     "results[1].estimators.robust.score.kinds.tearing", "missing"),
    (lambda d: d["results"][0]["estimators"]["robust"].update(
        events=[{"kind": "x", "start": 1.0, "end": 1.0}]),
     "results[1].estimators.robust.events[1].kind", "must be one of"),
    (lambda d: d["design"].update(colour="red"), "design.colour", "unknown key"),
    (lambda d: d["trials"][1]["scenario"]["cut"].update(speed=-1.0), "cut.speed", ">="),
    (lambda d: d.pop("timing"), "timing", "missing"),
])
def test_a_bad_campaign_json_is_one_line_naming_file_and_field(tmp_path, edit, field, why):
    path = _broken(tmp_path, edit)
    with pytest.raises(InputError) as e:
        CampaignRecord.read(path)
    msg = str(e.value)
    assert str(path) in msg and f"'{field}'" in msg and why in msg, msg
    assert "\n" not in msg


def test_tune_on_a_bad_campaign_json_is_exit_2_and_one_line(tmp_path, capsys):
    from mlicut.cli import main

    path = _broken(tmp_path, lambda d: d["results"][1].update(log=3))
    assert main(["tune", "--campaign", str(path.parent), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'results[2].log'" in err, err
    path.write_text("{")
    assert main(["tune", "--campaign", str(path.parent), "--no-progress"]) == 2
    assert "not a campaign.json" in capsys.readouterr().err


def test_evaluate_cli_rejects_bad_options(capsys):
    from mlicut.cli import main

    assert main(["evaluate", "--trials", "0"]) == 2
    assert "--trials" in capsys.readouterr().err
    assert main(["evaluate", "--workers", "-1"]) == 2
    assert main(["tune", "--campaign", str(Path("/nonexistent/campaign"))]) == 2


def _score(labeled: int, fp: int, fn: int) -> Score:
    """A bunching-only score: `labeled` labels, `fp` false positives, `fn` misses."""
    return Score.from_dict({"kinds": {k: {"labeled": labeled if k == "bunching" else 0,
                                          "detected": labeled - fn if k == "bunching" else 0,
                                          "false_positives": fp if k == "bunching" else 0,
                                          "false_negatives": fn if k == "bunching" else 0,
                                          "delays": []}
                                      for k in ("bunching", "tearing", "sliding")}})


def _tables(score: Score, hard: int, caught: int, **fields) -> CampaignTables:
    """Tables of no trial but a robust estimator's Table III, with `fields` replaced."""
    return replace(build_tables([]), table3={"robust": EstimatorTotals(
        score, hard, caught, IN_THE_LOOP)}, **fields)


def test_evaluate_targets_say_n_a_when_no_hard_obstruction_was_labeled():
    from mlicut.commands.evaluate import targets_text

    none = targets_text(_tables(_score(10, 0, 0), 0, 0))
    assert none[0].endswith("hard obstructions 0/0 n/a (none labeled)")
    missed = targets_text(_tables(_score(10, 0, 0), 2, 1))
    assert missed[0].endswith("hard obstructions 1/2 NOT met")
    unlabeled = targets_text(_tables(_score(0, 0, 0), 0, 0))
    assert unlabeled[0].startswith("targets (robust): FP rate - <= 5% n/a; FN rate - <= 2% n/a")


def test_travel_is_reported_under_gradual_for_a_gradual_pile_up():
    """A bunching label whose onset finds the cut front at a gradual pile-up's position is
    a "gradual" travel figure (target 5 mm); one at a sudden bunching's stays "bunching"."""

    from mlicut.campaign import _travel_group
    from mlicut.systems.mli_contact_config import AnomalySpec

    from tests.test_teleop_cut import short_scenario

    sc = replace(short_scenario(), anomalies=(
        AnomalySpec("bunching", at=0.02, duration=2.0, magnitude=3.0),
        AnomalySpec("bunching", at=0.04, duration=9.0, magnitude=3.0, onset="gradual",
                    ramp=8.0)))
    t = np.arange(0.0, 20.0, 0.01)
    log = {"t": t, "cut_progress": np.minimum(0.01 + 0.005 * np.maximum(t - 4.0, 0.0), 0.06)}
    onset_sudden, onset_gradual = 6.0, 10.0  # front at 0.02 and 0.04 m
    assert _travel_group("bunching", onset_sudden, log, sc) == "bunching"
    assert _travel_group("bunching", onset_gradual, log, sc) == "gradual"
    assert _travel_group("slipping", onset_gradual, log, sc) == "slipping"

def test_evaluate_targets_include_finished_cuts_and_travel():
    from mlicut.commands.evaluate import targets_text

    empty = build_tables([])
    lines = targets_text(_tables(
        _score(100, 3, 0), 1, 1, counts=replace(empty.counts, ok=22, finished=21),
        travel_after_onset_mm={"bunching": (0.5, 1.9), "gradual": (4.0, 6.5)}))
    assert "FP rate 3% <= 5% met" in lines[0] and "FN rate 0% <= 2% met" in lines[0]
    assert lines[1] == "targets (in the loop): cuts finished 21 of 22 NOT met"
    assert lines[2].endswith("bunching: max 1.9 mm <= 2 mm met")
    assert lines[3].endswith("gradual: max 6.5 mm <= 5 mm NOT met")


def test_each_trial_leaves_time_for_a_perfect_monitor_to_finish_the_cut():
    """Every trial lasts at least its lead time, the cut at its speed, and per anomaly the
    ground's round trip, the back-off and the re-travel of the backed-off slot (seed 1's
    campaign lost 8 of 22 cuts to trials that detected every anomaly and ran out of time
    a few millimetres short: the re-travel was not in the design's timeline)."""
    from mlicut.campaign import LEAD_TIME

    for seed in (0, 1, 2, 3):
        for spec in design_trials(22, seed):
            sc = spec.scenario
            per_anomaly = (2 * sc.link.latency + sc.operator.reaction_time
                           + sc.operator.backoff / 0.005 + sc.operator.backoff / sc.cut.speed)
            need = LEAD_TIME + sc.cut.length / sc.cut.speed + len(sc.anomalies) * per_anomaly
            assert sc.duration >= min(MAX_DURATION, 1.1 * need), (seed, spec.index)


# --- the Dask scheduler: bad addresses, dead ports, lost workers (issue 10, item 4) ---------

def _evaluate_in_thread(argv, limit=60.0):
    """cli.main(argv) in a thread: (exit code, stderr), or None if it did not end in time
    (the old code waited for ever on a silent port)."""
    import contextlib
    import io
    import threading

    import mlicut.cli as cli

    box = {}
    err = io.StringIO()

    def target():
        with contextlib.redirect_stderr(err):
            box["rc"] = cli.main(argv)

    th = threading.Thread(target=target, daemon=True)
    th.start()
    th.join(limit)
    return None if th.is_alive() else (box.get("rc"), err.getvalue())


@pytest.mark.parametrize("address", ["bogus", "tcp://127.0.0.1:99999", "http://host:8786",
                                     "tcp://:8786"])
def test_malformed_scheduler_address_is_one_line_at_once(tmp_path, address):
    import time

    t0 = time.perf_counter()
    done = _evaluate_in_thread(["evaluate", "--scheduler", address, "--out",
                                str(tmp_path / "c"), "--no-progress"])
    assert done is not None
    rc, err = done
    assert rc == 2 and "'--scheduler'" in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1  # not even the "campaign: ..." line
    assert time.perf_counter() - t0 < 5.0  # no connection attempted
    assert not (tmp_path / "c").exists()


@pytest.fixture
def short_timeout(monkeypatch):
    import mlicut.campaign

    monkeypatch.setattr(mlicut.campaign, "SCHEDULER_TIMEOUT", 1.0)


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_refused_port_is_one_line_after_the_timeout(tmp_path, short_timeout):
    done = _evaluate_in_thread(["evaluate", "--scheduler", f"tcp://127.0.0.1:{_free_port()}",
                                "--out", str(tmp_path / "c"), "--no-progress"])
    assert done is not None
    rc, err = done
    assert rc == 2 and "no Dask scheduler answered within 1 s" in err, err
    assert "Traceback" not in err and not (tmp_path / "c").exists()


def test_port_that_accepts_but_never_answers_times_out(tmp_path, short_timeout):
    import socket
    import threading

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    held = []
    threading.Thread(target=lambda: held.append(srv.accept()), daemon=True).start()
    try:
        done = _evaluate_in_thread(["evaluate", "--scheduler",
                                    f"tcp://127.0.0.1:{srv.getsockname()[1]}", "--out",
                                    str(tmp_path / "c"), "--no-progress"], limit=30.0)
    finally:
        srv.close()
    assert done is not None, "evaluate hung on a silent port"
    rc, err = done
    assert rc == 2 and "no Dask scheduler answered within 1 s" in err, err
    assert held  # the connection was accepted, then nothing answered


def test_worker_killed_mid_campaign_costs_only_its_trial(campaigns, tmp_path):
    """SIGKILL a Dask worker while it runs a trial: the scheduler re-runs that trial on a
    worker (the nanny restarts the dead one), and every result and table is the one of the
    process pool."""
    import os
    import signal
    import threading
    import time

    from dask.distributed import Client, LocalCluster

    pool, _ = campaigns
    box = {}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, \
            Client(cluster.scheduler_address, set_as_default=False) as client:
        def campaign():
            box["res"] = run_campaign(tmp_path / "killed", specs=pool.specs,
                                      scheduler=cluster.scheduler_address, estimator="both",
                                      show_progress=False, plots=False)

        th = threading.Thread(target=campaign, daemon=True)
        th.start()
        victim = None
        deadline = time.monotonic() + 120.0
        while victim is None and time.monotonic() < deadline and th.is_alive():
            busy = [a for a, keys in client.processing().items() if keys]
            if busy:
                time.sleep(1.5)  # well into the trial (a short one takes several seconds)
                busy = [a for a, keys in client.processing().items() if keys]
                if busy:
                    victim = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                    os.kill(victim, signal.SIGKILL)
            time.sleep(0.1)
        th.join(600.0)
        assert victim is not None, "no worker was busy to kill"
        assert victim not in client.run(os.getpid).values()
    res = box["res"]
    assert res.tables == pool.tables
    assert _strip_timing(res.results) == _strip_timing(pool.results)


# --- fault trials (issue 10): the gate holds a sensor fault within 20 ms ------------------------

def _rows(hold_after_s, *, fault_from=5.0, dt=0.01, end=6.0):
    """Log rows every `dt`: the sensor's fault truth from `fault_from` (the row that first
    shows it), the gate latched from `fault_from + hold_after_s - dt` (None: never)."""
    t = np.round(np.arange(4.0, end, dt), 6)
    truth = (t >= fault_from - 1e-9).astype(float) * 3  # nan's code
    latched = np.zeros_like(t)
    if hold_after_s is not None:
        latched[t >= fault_from + hold_after_s - dt - 1e-9] = 1.0
    return t, truth, latched


def test_fault_hold_at_10_ms_passes_and_at_30_ms_fails():
    from mlicut.campaign import fault_hold

    held = fault_hold(*_rows(0.010), "nan")
    assert held.onset_s == pytest.approx(4.99)  # the last row before the fault showed
    assert held.hold_s == pytest.approx(0.010) and held.held
    late = fault_hold(*_rows(0.030), "nan")
    assert late.hold_s == pytest.approx(0.030) and not late.held
    assert fault_hold(*_rows(0.020), "nan").held  # the limit itself holds
    never = fault_hold(*_rows(None), "nan")
    assert never.onset_s == pytest.approx(4.99) and never.hold_s is None and not never.held
    t, truth, latched = _rows(0.010)
    unseen = fault_hold(t, np.zeros_like(truth), latched, "nan")
    assert unseen.onset_s is None and not unseen.held


def test_a_missed_fault_is_a_failure_in_the_tables_and_the_paper_tables_stay():
    from mlicut.campaign import fault_hold
    from mlicut.commands.evaluate import targets_text

    paper = [trial_result(0), trial_result(1)]
    faults = [trial_result(2, fault=fault_hold(*_rows(0.010), "dropout")),
              trial_result(3, fault=fault_hold(*_rows(0.030), "bias_step"))]
    t = build_tables(paper + faults)
    assert build_tables(paper) == replace(t, faults=None)
    text = format_report(t)
    assert "the gate held 1 of 2 faults within 20 ms of the onset; NOT held (a failure):" in text
    assert "      2    dropout   4.99        10  held" in text
    assert "      3  bias_step   4.99        30  FAILED: held after 20 ms" in text
    assert "faults" not in build_tables(paper).to_json()
    assert "Sensor-fault" not in format_report(build_tables(paper))
    assert targets_text(t)[-1] == "targets (sensor faults): held within 20 ms 1 of 2 NOT met"
    # The fault outcome is in the record's JSON, and only in a fault trial's.
    assert "fault" not in paper[0].to_json()
    assert TrialResult.from_json(faults[1].to_json()) == faults[1]


def test_fault_trials_are_appended_deterministic_and_leave_the_paper_trials_alone():
    from mlicut.campaign import FAULT_TRIAL_KINDS, design_fault_trials
    from mlicut.systems.sensor_faults import SensorFaultSchedule

    paper = design_trials(22, seed=0)
    faults = design_fault_trials(22, seed=0)
    assert faults == design_fault_trials(22, seed=0)
    assert faults != design_fault_trials(22, seed=1)
    assert [s.fault for s in faults] == list(FAULT_TRIAL_KINDS)
    assert [s.index for s in faults] == list(range(22, 27))
    assert design_trials(22, seed=0) == paper  # designing them changes nothing else
    for s in faults:
        sc = s.scenario
        assert not sc.anomalies and s.force_control
        (fault,) = SensorFaultSchedule.from_spec(sc.sensor).faults
        assert fault.kind == s.fault and fault.end < sc.duration
        assert sc.duration <= MAX_DURATION
        back = TrialSpec.from_json(json.loads(json.dumps(s.to_json())))
        assert back == replace(s, scenario=replace(s.scenario, source=back.scenario.source))
    assert "fault" not in paper[0].to_json()


@pytest.mark.slow
def test_a_nan_burst_trial_end_to_end(tmp_path):
    """A NaN burst in the cut: the log carries the sensor's fault truth, the monitor FAULTs
    and the gate holds within 20 ms of the onset."""
    from mlicut.campaign import design_fault_trials, run_trial
    from mlicut.run_log import read_log
    from mlicut.systems.sensor_faults import FAULT_KINDS

    spec = next(s for s in design_fault_trials(22, seed=0) if s.fault == "nan")
    rec = run_trial({"index": spec.index, "seed": spec.seed, "spec": spec,
                     "out_dir": str(tmp_path / spec.name), "compare": True})
    log = read_log(tmp_path / rec.log)
    burst = spec.scenario.sensor.nan[0]
    shown = log["t_log"][log["sensor_fault"] != 0]
    assert set(log["sensor_fault"][log["sensor_fault"] != 0]) == {FAULT_KINDS.index("nan") + 1}
    # Rows show the state before their instant: the burst's first sample (its start, on
    # the 100 Hz grid) appears one row later.
    assert shown[0] == pytest.approx(burst.start + 0.010)
    assert rec.fault.kind == "nan" and rec.fault.held, rec.fault
    assert rec.fault.onset_s == pytest.approx(burst.start)
    assert rec.fault.hold_s <= 0.020 + 1e-9
    assert rec.on_off is None and not rec.labels  # no anomaly: no monitor-off run
    assert json.loads((tmp_path / spec.name / "trial.json").read_text())["fault"]["held"]
