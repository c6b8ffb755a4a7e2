"""Gaps in monitor/ found by mutation testing (.ci/mutation), each closed on a hand-made case.

Every test here was written against a mutant that survived the monitor's own tests; the
expected values are worked out by hand (or by an independent formula) in the test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from mlicut.monitor import Condition, MonitorParams, TaskMonitor, run_monitor
from mlicut.monitor.batch import run_monitor_batch
from mlicut.monitor.robust import make_monitor
from mlicut.monitor.scoring import (
    ANOMALY_KINDS,
    Event,
    KindScore,
    Label,
    Score,
    format_table,
    score,
)

# --- scoring: the JSON forms and the text table -----------------------------------------------


def two_trials() -> Score:
    """Two hand-made trials: 3 bunching labels (2 found, delays 0.5 s and 1.5 s; 1 missed),
    1 tearing false positive, 1 sliding label found 0.25 s early."""
    a = score([Event("bunching", 10.5, 10.6), Event("tearing", 30.0, 30.1)],
              [Label("bunching", 10.0, 11.0), Label("bunching", 50.0, 51.0)])
    b = score([Event("bunching", 21.5, 21.6), Event("sliding", 39.75, 39.8)],
              [Label("bunching", 20.0, 22.0), Label("sliding", 40.0, 41.0)])
    return a + b


def test_kind_score_sums_every_count_and_the_delays():
    a = KindScore(3, 2, 1, 1, [0.5, 1.0])
    b = KindScore(5, 4, 2, 3, [2.0])
    assert a + b == KindScore(8, 6, 3, 4, [0.5, 1.0, 2.0])


def test_kind_score_to_dict_is_exact():
    k = KindScore(3, 2, 1, 1, [0.5, 1.5])
    assert k.to_dict() == {"labeled": 3, "detected": 2, "false_positives": 1,
                           "false_negatives": 1, "delays": [0.5, 1.5], "mean_delay": 1.0,
                           "max_delay": 1.5}
    empty = KindScore().to_dict()
    assert empty["mean_delay"] is None and empty["max_delay"] is None


def test_score_to_dict_is_exact_and_from_dict_inverts_it():
    s = two_trials()
    d = s.to_dict()
    assert d["trials"] == 2
    assert (d["labeled"], d["false_positives"], d["false_negatives"]) == (4, 1, 1)
    assert d["fp_rate"] == 0.25 and d["fn_rate"] == 0.25
    assert set(d) == {"trials", "kinds", "labeled", "false_positives", "false_negatives",
                      "fp_rate", "fn_rate"}
    assert d["kinds"]["bunching"]["delays"] == [0.5, 1.5]
    assert d["kinds"]["sliding"]["delays"] == [-0.25]
    back = Score.from_dict(d)
    assert back == s and back.trials == 2
    # A score.json written before `trials` existed is one trial.
    del d["trials"]
    assert Score.from_dict(d).trials == 1
    assert Score().to_dict()["fp_rate"] is None and Score().to_dict()["fn_rate"] is None


def test_format_table_is_the_papers_table_iii_layout():
    s = two_trials()
    expected = "\n".join([
        "            Labeled  False pos.  False neg.  Mean delay (s)",
        "Bunching          3           0           1            1.00",
        "Tearing           0           1           0               -",
        "Sliding           1           0           0           -0.25",
        "False positive rate 25% (sum FP / sum labeled), false negative rate 25% "
        "(sum FN / sum labeled), 2 trials",
    ])
    assert format_table(s) == expected
    one = score([], [Label("sliding", 1.0, 2.0)])
    assert format_table(one).splitlines()[-1] == (
        "False positive rate 0% (sum FP / sum labeled), false negative rate 100% "
        "(sum FN / sum labeled)")
    assert "n/a" in format_table(Score()).splitlines()[-1]


def test_combine_of_nothing_is_zero_trials_and_sums_otherwise():
    assert Score.combine([]).trials == 0 and Score.combine([]).labeled == 0
    s = Score.combine([two_trials(), two_trials()])
    assert s.trials == 4 and s.labeled == 8 and s.kinds["bunching"].delays == [0.5, 1.5] * 2
    assert list(s.kinds) == list(ANOMALY_KINDS)
    assert math.isclose(s.fp_rate, 2 / 8)


def test_events_and_labels_json_forms():
    assert Event("bunching", 1.0, 2.0).to_dict() == {"kind": "bunching", "start": 1.0,
                                                     "end": 2.0}
    assert Label("sliding", 3.0, 4.5).to_dict() == {"kind": "sliding", "start": 3.0,
                                                    "end": 4.5}


@pytest.mark.parametrize("kind", ["wobble", "BUNCHING"])
def test_unknown_kinds_are_refused(kind):
    with pytest.raises(ValueError, match="unknown"):
        score([Event(kind, 0.0, 1.0)], [])
    with pytest.raises(ValueError, match="unknown"):
        score([], [Label(kind, 0.0, 1.0)])


# --- task_monitor: run_monitor, reset, set_params, faults -------------------------------------



def trace(n: int = 400, excite: bool = True):
    """(t, F_t, F_n, speed): a 100 Hz cut at 5 mm/s with F_t = 0.5 F_n + 4 N; F_n varies
    sinusoidally when `excite`, else stays at 3 N (no observability: the Kalman covariance
    grows to its cap)."""
    t = np.round(np.arange(n) * 0.01, 6)
    f_n = 3.0 + (0.8 * np.sin(2 * np.pi * 0.4 * t) if excite else 0.0 * t)
    f_t = 0.5 * f_n + 4.0 + 0.02 * np.sin(37.0 * t)
    return t, f_t, f_n, np.full(n, 0.005)


def stepped(mon, t, f_t, f_n, speed, contact=None, s=None):
    outs = []
    for k in range(len(t)):
        args = [t[k], f_t[k], f_n[k], speed[k]]
        if contact is not None or s is not None:
            args.append(None if contact is None else bool(contact[k]))
        if s is not None:
            args.append(s[k])
        outs.append(mon.step(*args))
    return outs


@pytest.mark.parametrize("estimator", ["paper", "kalman", "robust"])
def test_run_monitor_advances_a_given_monitor_and_equals_stepping(estimator):
    t, f_t, f_n, v = trace()
    params = MonitorParams(estimator=estimator)
    mon = make_monitor(params)
    run = run_monitor(mon, t[:200], f_t[:200], f_n[:200], v[:200])
    # The given monitor was advanced: its next sample continues the run.
    rest = run_monitor(mon, t[200:], f_t[200:], f_n[200:], v[200:])
    ref = stepped(make_monitor(params), t, f_t, f_n, v)
    np.testing.assert_array_equal(np.concatenate([run.mu_hat, rest.mu_hat]),
                                  [o.mu_hat for o in ref])
    assert run.abort.dtype == bool and run.updated.dtype == bool


def test_run_monitor_uses_the_contact_flags_and_positions_it_is_given():
    t, f_t, f_n, v = trace()
    contact = np.arange(len(t)) % 50 < 40  # out of contact 10 samples in every 50
    for estimator in ("paper", "robust"):
        params = MonitorParams(estimator=estimator)
        run = run_monitor(params, t, f_t, f_n, v, in_contact=contact)
        ref = stepped(make_monitor(params), t, f_t, f_n, v, contact=contact)
        np.testing.assert_array_equal(run.reason, [int(o.reason) for o in ref])
        assert not np.array_equal(run.reason, run_monitor(params, t, f_t, f_n, v).reason)
    # The robust detector reads positions; the paper's monitor has no such input.
    s = 0.02 + 0.005 * t
    robust = MonitorParams(estimator="robust")
    run = run_monitor(robust, t, f_t, f_n, v, s=s)
    ref = stepped(make_monitor(robust), t, f_t, f_n, v, s=s)
    np.testing.assert_array_equal(run.mu_hat, [o.mu_hat for o in ref])
    paper = MonitorParams(estimator="paper")
    np.testing.assert_array_equal(run_monitor(paper, t, f_t, f_n, v, s=s).mu_hat,
                                  run_monitor(paper, t, f_t, f_n, v).mu_hat)


def test_run_monitor_refuses_unequal_lengths_with_its_message():
    t, f_t, f_n, v = trace(10)
    with pytest.raises(ValueError, match=r"^t, f_t, f_n and speed must have equal lengths$"):
        run_monitor(MonitorParams(), t, f_t[:-1], f_n, v)
    with pytest.raises(ValueError, match=r"^in_contact must have the length of t$"):
        run_monitor(MonitorParams(), t, f_t, f_n, v, in_contact=[True] * 9)
    with pytest.raises(ValueError, match=r"^s must have the length of t$"):
        run_monitor(MonitorParams(), t, f_t, f_n, v, s=[0.0] * 9)


@pytest.mark.parametrize("estimator", ["paper", "robust"])
def test_reset_clears_the_latch_to_false(estimator):
    mon = make_monitor(MonitorParams(estimator=estimator))
    out = mon.step(0.0, 5.0, float("nan"), 0.005)  # a bad sample: FAULT, abort latched
    assert out.condition == Condition.FAULT and out.abort is True
    mon.reset()
    assert mon.abort is False


def test_set_params_with_the_same_window_changes_nothing_but_the_threshold():
    t, f_t, f_n, v = trace()
    params = MonitorParams(estimator="paper")
    a, b = TaskMonitor(params), TaskMonitor(params)
    for k in range(150):
        a.step(t[k], f_t[k], f_n[k], v[k])
        b.step(t[k], f_t[k], f_n[k], v[k])
    b.set_params(params.replace(obstruction_threshold=2.5))
    for k in range(150, len(t)):
        oa, ob = a.step(t[k], f_t[k], f_n[k], v[k]), b.step(t[k], f_t[k], f_n[k], v[k])
        assert oa.slope == ob.slope or (math.isnan(oa.slope) and math.isnan(ob.slope)), k
        assert oa.mu_hat == ob.mu_hat


def test_batch_kalman_equals_scalar_with_the_covariance_at_its_cap():
    """A covariance ceiling far below the prior (kalman_p_max = 1e-6, 1e-3): every update
    hits the cap, and the batch replay must clamp exactly as the scalar monitor does."""
    t, f_t, f_n, v = trace(600)
    params = [MonitorParams(estimator="kalman"),
              MonitorParams(estimator="kalman", kalman_p_max=1e-3),
              MonitorParams(estimator="kalman", kalman_p_max=1e-6)]
    batch = run_monitor_batch(params, t, f_t, f_n, v, fields=("mu_hat", "fc_hat", "condition"))
    for j, p in enumerate(params):
        ref = run_monitor(p, t, f_t, f_n, v)
        np.testing.assert_array_equal(batch.mu_hat[:, j], ref.mu_hat)
        np.testing.assert_array_equal(batch.fc_hat[:, j], ref.fc_hat)
    assert not np.array_equal(batch.mu_hat[:, 0], batch.mu_hat[:, 2])  # the cap acted


def test_the_readme_lists_every_reason_code_of_the_log() -> None:
    """README "a run folder" documents log.csv's `reason` column code by code; a Reason
    added without its line there (7-12 were missing once) fails here."""
    import re
    from pathlib import Path

    from mlicut.monitor import Reason

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    listed = re.search(r"`reason` \(0 updated,(.*?)\);", text, re.S)
    assert listed is not None
    pairs = re.findall(r"(\d+) ([a-z_]+)", "0 updated," + listed.group(1))
    assert [(int(n), name) for n, name in pairs] == [(int(r), r.label) for r in Reason]
