"""The campaign's labelling and counting against hand-made runs (no simulation).

`run_trial` is driven with `mlicut.simulate.run_cut` replaced by a stub that returns a
hand-made log, so the labelling is checked on a case whose answer is known by construction.
These tests depend on `mlicut.campaign.run_trial`, `design_trials`, `label_hits` and
`mlicut.simulate.run_cut` / `RunResult` as they are on main (app/campaign.py is being
restructured; if the labelling moves to a helper, point `_trial_with_log` at it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mlicut import campaign
from mlicut.run_log import COLUMNS
from mlicut.simulate import RunResult
from mlicut.systems.mli_contact_plant import MECHANISM_CODES

DT = 0.01  # s, the monitor's sample period


def hand_made_log(segments: list[tuple[float, float, int, str]], duration: float,
                  detect: list[tuple[float, float, int]] = ()) -> dict[str, np.ndarray]:
    """A log.csv-shaped dict: a blade cutting at 5 mm/s with anomalies `segments`
    (start s, end s, truth_kind code, mechanism name) and the monitor's conditions
    `detect` (start s, end s, condition code)."""
    t = np.round(np.arange(0.001, duration, DT), 6)
    log = {name: np.zeros_like(t) for name in COLUMNS}
    log["t"] = t
    log["t_log"] = t + 0.009
    log["speed"] = np.full_like(t, 0.005)
    log["s_dot"] = log["speed"].copy()
    log["s"] = 0.005 * t
    log["cut_progress"] = 0.005 * t
    log["f_n"] = np.full_like(t, 3.0)
    log["f_t"] = np.full_like(t, 5.5)
    log["mu_hat"] = np.full_like(t, 0.5)
    log["fc_hat"] = np.full_like(t, 4.0)
    for start, end, kind, mech in segments:
        inside = (t >= start) & (t < end)
        log["truth_kind"][inside] = kind
        log["truth_mechanism"][inside] = MECHANISM_CODES[mech]
    for start, end, cond in detect:
        inside = (t >= start) & (t < end)
        log["condition"][inside] = cond
    return log


def _trial_with_log(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                    log: dict[str, np.ndarray]) -> campaign.TrialResult:
    """run_trial on a designed spec, with the simulation replaced by `log`."""

    def fake_run_cut(scenario, out_dir, **_kwargs) -> RunResult:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        summary = {"cut_progress_m": float(log["cut_progress"][-1]), "aborts": [],
                   "wall_time_s": 0.0, "anomalies": []}
        return RunResult(out_dir=Path(out_dir), summary=summary, log=log)

    monkeypatch.setattr("mlicut.simulate.run_cut", fake_run_cut)
    spec = campaign.design_trials(1, seed=0)[0]
    return campaign.run_trial({"index": 0, "seed": spec.seed, "spec": spec,
                               "out_dir": tmp_path / spec.name, "compare": False,
                               "replay_kalman": False})


def test_a_pile_up_running_into_a_wire_is_counted_as_a_hard_obstruction(monkeypatch,
                                                                           tmp_path):
    """Regression of a8bb493: a bunching pile-up that runs straight into a wire makes ONE
    bunching-kind label whose start is the pile-up; the wire in it must still count."""
    log = hand_made_log([(4.0, 5.0, 1, "bunching"), (5.0, 6.5, 1, "hard_obstruction")],
                        duration=9.0, detect=[(4.3, 4.5, 1)])
    rec = _trial_with_log(monkeypatch, tmp_path, log)
    assert [lab.kind for lab in rec.labels] == ["bunching"]  # one label ...
    assert rec.labels[0].mechanism == "hard_obstruction"  # ... holding the wire
    scored = rec.estimators[next(iter(rec.estimators))]
    assert scored.hard_obstructions == 1 and scored.hard_obstructions_caught == 1
    assert scored.label_detected == (True,)
    assert rec.completed is False  # a trial with a wire in it never completes


def test_a_label_without_a_wire_keeps_the_mechanism_at_its_start(monkeypatch, tmp_path):
    log = hand_made_log([(4.0, 5.0, 1, "sinking"), (7.0, 8.0, 3, "slipping")], duration=9.0)
    rec = _trial_with_log(monkeypatch, tmp_path, log)
    assert [(lab.kind, lab.mechanism) for lab in rec.labels] == [
        ("bunching", "sinking"), ("sliding", "slipping")]
    scored = rec.estimators[next(iter(rec.estimators))]
    assert scored.hard_obstructions == 0 and scored.hard_obstructions_caught == 0
    assert scored.label_detected == (False, False)  # nothing detected: two misses
    assert scored.score.kinds["bunching"].false_negatives == 1


def test_a_wire_missed_by_the_monitor_is_counted_and_not_caught(monkeypatch, tmp_path):
    log = hand_made_log([(4.0, 5.5, 1, "hard_obstruction")], duration=9.0,
                        detect=[(8.0, 8.2, 2)])  # a late tearing call: wrong kind, too late
    rec = _trial_with_log(monkeypatch, tmp_path, log)
    scored = rec.estimators[next(iter(rec.estimators))]
    assert scored.hard_obstructions == 1 and scored.hard_obstructions_caught == 0
    assert scored.score.kinds["tearing"].false_positives == 1


def test_label_hits_uses_the_prior_window_and_the_kind():
    from mlicut.monitor.scoring import Event, Label

    labels = [Label("bunching", 10.0, 12.0), Label("sliding", 20.0, 21.0)]
    # Kind must match; an event may start up to `prior` s before the label.
    assert campaign.label_hits([Event("bunching", 7.5, 7.6)], labels, prior=3.0) == [
        True, False]
    assert campaign.label_hits([Event("bunching", 6.9, 6.95)], labels, prior=3.0) == [
        False, False]
    assert campaign.label_hits([Event("tearing", 10.5, 10.6)], labels) == [False, False]
    # An event overlapping the end counts; one starting just after it does not.
    assert campaign.label_hits([Event("sliding", 21.0, 21.5)], labels) == [False, True]
    assert campaign.label_hits([Event("sliding", 21.01, 21.5)], labels) == [False, False]
