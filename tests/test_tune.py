"""mlicut tune on a constructed campaign whose right answer is known."""

from __future__ import annotations

import csv
import tomllib
from pathlib import Path

import numpy as np
import pytest
from mlicut.campaign import build_tables
from mlicut.campaign_records import (
    CampaignDesign,
    CampaignRecord,
    CampaignTiming,
    Definitions,
    TrialLabel,
)
from mlicut.commands.tune import (
    COMMON_THRESHOLDS,
    aggregate,
    parameter_sets,
    pareto_front,
    recommend,
    tune,
)
from mlicut.monitor import MonitorParams

from tests.test_campaign import trial_result

BUMP = 1.3  # N: every bunching raises F_t by this, below Table II's 1.8 N threshold


def _write_trial(folder: Path, seed: int) -> list[dict]:
    """A 40 s cut at 100 Hz with operator-varied F_n and four 1.5 s bunching bumps."""
    rng = np.random.default_rng(seed)
    t = np.arange(4000) * 0.01
    f_n = 3.0 + 0.8 * np.sin(2 * np.pi * 0.2 * t + seed) + 0.03 * rng.standard_normal(t.size)
    f_t = 0.5 * f_n + 4.0 + 0.03 * rng.standard_normal(t.size)
    labels = []
    for k, start in enumerate((8.0, 16.0, 24.0, 32.0)):
        on = (t >= start) & (t < start + 1.5)
        f_t[on] += BUMP
        labels.append({"kind": "bunching", "start": start, "end": start + 1.5,
                       "mechanism": "hard_obstruction" if k == 0 else "bunching"})
    speed = np.full(t.size, 0.005)
    folder.mkdir(parents=True)
    with (folder / "log.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "f_t", "f_n", "speed"])
        w.writerows(zip(t.tolist(), f_t.tolist(), f_n.tolist(), speed.tolist(), strict=True))
    return labels


def _write_campaign(folder: Path, results: list, estimator: str = "paper") -> None:
    """campaign.json of hand-made trial results."""
    design = CampaignDesign(trials=len(results), seed=0, estimator=estimator,
                            monitor_overrides={}, compare=False, scheduled={},
                            definitions=Definitions(50, 0.003, 3.0, 3.0))
    CampaignRecord(design=design, trials=(), results=tuple(results),
                   tables=build_tables(results),
                   timing=CampaignTiming(1.0, 1, None, 1.0, 80.0)).write(
        folder / "campaign.json")


@pytest.fixture
def synthetic_campaign(tmp_path):
    results = []
    for i in range(2):
        labels = _write_trial(tmp_path / f"trial-{i:02d}" / "monitor_on", seed=i)
        results.append(trial_result(i, labels=tuple(TrialLabel(**lab) for lab in labels)))
    _write_campaign(tmp_path, results)
    return tmp_path


def test_tuner_finds_the_lower_obstruction_threshold(synthetic_campaign, tmp_path):
    out = tmp_path / "tune"
    s = tune(synthetic_campaign, out, n_sets=80, seed=1, workers=0, show_progress=False)
    base = s["base"][0]
    assert base["fn_rate"] == 1.0  # 1.8 N misses every 1.3 N bump
    best = s["recommended"]
    assert best["fn_rate"] == 0.0 and best["fp_rate"] == 0.0
    assert best["obstruction_threshold"] < BUMP
    assert best["hard_caught"] == best["hard_total"] == 2
    # The recommendation is a valid --params file.
    p = MonitorParams.from_toml(out / "params.toml")
    assert p.obstruction_threshold == pytest.approx(best["obstruction_threshold"])
    assert tomllib.loads((out / "params.toml").read_text())["estimator"] == "paper"
    rows = list(csv.DictReader((out / "tune.csv").open()))
    assert len(rows) == 80
    assert (out / "tradeoff.png").stat().st_size > 0


def test_tune_in_process_equals_pool(synthetic_campaign, tmp_path):
    a = tune(synthetic_campaign, tmp_path / "a", n_sets=40, workers=0, plot=False,
             show_progress=False)
    b = tune(synthetic_campaign, tmp_path / "b", n_sets=40, workers=2, plot=False,
             show_progress=False)
    assert a["rows"] == b["rows"]


def test_parameter_sets_are_deterministic_and_start_with_the_base():
    a = parameter_sets({}, 60, seed=2, estimators=("paper", "kalman"))
    assert a == parameter_sets({}, 60, seed=2, estimators=("paper", "kalman"))
    assert len(a) == 120
    assert a[0]["family"] == "base" and a[60]["estimator"] == "kalman"
    assert [s["obstruction_threshold"] for s in a[1:1 + len(COMMON_THRESHOLDS)]] == list(
        COMMON_THRESHOLDS)
    for s in a:
        MonitorParams(**{k: v for k, v in s.items() if k != "family"})  # all valid


def test_pareto_front_and_recommendation_constraint():
    fp = np.array([0.0, 0.1, 0.05, 0.3, 0.05])
    fn = np.array([0.5, 0.0, 0.2, 0.0, 0.1])
    assert pareto_front(fp, fn) == [0, 4, 1]
    sets = [dict(MonitorParams().to_dict(), family="x") for _ in fp]
    counts = np.zeros((5, 3, 3), dtype=int)
    counts[:, 0, 0] = 20
    counts[:, 0, 1] = (fp * 20).round()
    counts[:, 0, 2] = (fn * 20).round()
    agg = {"counts": counts, "fp_rate": fp, "fn_rate": fn,
           "hard_caught": np.array([1, 0, 1, 1, 1]), "hard_total": 1}
    # Set 1 has the best FP + FN but misses the hard obstruction: set 4 is recommended.
    assert recommend(sets, agg) == (4, True)
    assert aggregate(sets, [])["trials"] == 0


def test_tune_on_an_all_estimators_campaign_starts_from_the_robust_detector(
        synthetic_campaign, tmp_path):
    """`evaluate --estimator all` flies the robust detector (paper and kalman replayed);
    tune took the design's "all" for an estimator name and could not start."""
    doc = CampaignRecord.read(synthetic_campaign)
    _write_campaign(synthetic_campaign, list(doc.results), estimator="all")
    s = tune(synthetic_campaign, tmp_path / "t", n_sets=5, workers=0, plot=False,
             show_progress=False)
    assert s["base"][0]["estimator"] == "robust"
