"""Every numeric setting has a physical range, checked where it is declared (issue 10, item 3).

Each case here passed validation before and then crashed (ZeroDivisionError, MemoryError,
OverflowError), hung (``--duration inf``) or silently scored everything wrong
(``--merge-gap -1``); now it is a one-line error with exit code 2 before any work, and
samples near 1e308 are FAULTs that leave the monitor exactly as if they were not there.
"""

from __future__ import annotations

import json
import math

import mlicut.cli as cli
import numpy as np
import pytest
from mlicut.diagrams.scenario import load_scenario
from mlicut.monitor import MonitorParams, run_monitor
from mlicut.monitor.conditions import Condition
from mlicut.monitor.scoring import Label, events_from_conditions, score


def _trace_file(path, n=300):
    t = 0.01 * np.arange(n)
    f_n = 3.0 + np.sin(2 * np.pi * 0.5 * t)
    lines = ["t,f_t,f_n,speed"] + [f"{a!r},{0.5 * b + 4.0!r},{b!r},0.005"
                                   for a, b in zip(t.tolist(), f_n.tolist(), strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _no_run(monkeypatch, command):
    """Make reaching the command's work a test failure (the old code hung there)."""
    import importlib

    module = importlib.import_module(f"mlicut.commands.{command}")

    def reached(args):
        raise AssertionError(f"{command} ran with out-of-range options: {args}")

    monkeypatch.setattr(module, "run", reached)


OPTIONS = [
    ("simulate", ["--duration", "inf"], "must be finite"),
    ("simulate", ["--duration", "1e308"], "must be <= 3600"),
    ("simulate", ["--duration", "0"], "must be >= 0.1"),
    ("simulate", ["--seed", "-1"], "must be >= 0"),
    ("simulate", ["--seed", str(2**40)], "must be <="),
    ("evaluate", ["--max-duration", "inf"], "must be finite"),
    ("evaluate", ["--max-duration", "5"], "must be > 5.0"),
    ("evaluate", ["--trials", "0"], "must be >= 1"),
    ("evaluate", ["--workers", "-1"], "must be >= 0"),
    ("evaluate", ["--seed", "-3"], "must be >= 0"),
    ("tune", ["--fn-weight", "nan"], "must be finite"),
    ("tune", ["--seed", "-1"], "must be >= 0"),
    ("tune", ["--traces", "0"], "must be >= 1"),
]


@pytest.mark.parametrize(("command", "argv", "words"), OPTIONS)
def test_out_of_range_option_is_one_line_exit_2(monkeypatch, capsys, command, argv, words):
    _no_run(monkeypatch, command)
    assert cli.main([command, *argv]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert f"'{argv[0]}'" in err and words in err, err


@pytest.mark.parametrize(("argv", "words"), [
    (["--prior", "nan"], "'--prior': must be finite"),
    (["--prior", "-1"], "'--prior': must be >= 0"),
    (["--merge-gap", "-1"], "'--merge-gap': must be >= 0"),
    (["--merge-gap", "inf"], "'--merge-gap': must be finite"),
    (["--rate", "1e9"], "'--rate': must be <= 10000"),
])
def test_replay_scoring_options_bounded(tmp_path, capsys, argv, words):
    out = tmp_path / "out"
    rc = cli.main(["replay", str(_trace_file(tmp_path / "t.csv")), "--out", str(out),
                   "--no-plot", *argv])
    err = capsys.readouterr().err
    assert rc == 2 and words in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()  # refused before any work


def test_bench_options_bounded(capsys):
    assert cli.main(["bench", "monitor", "--samples", "10"]) == 2
    assert "'--samples': must be >= 100000" in capsys.readouterr().err


def test_scoring_functions_refuse_negative_or_nonfinite_spans():
    t = [0.0, 0.01, 0.02]
    with pytest.raises(ValueError, match="merge_gap"):
        events_from_conditions(t, [1, 0, 1], merge_gap=-1.0)
    with pytest.raises(ValueError, match="prior"):
        score([], [Label("bunching", 1.0, 2.0)], prior=math.nan)
    with pytest.raises(ValueError, match="prior"):
        score([], [], prior=math.inf)


def test_scenario_duration_checked_on_replace_too():
    sc = load_scenario("default")
    with pytest.raises(ValueError, match="duration must be finite"):
        sc.with_duration(math.inf)
    with pytest.raises(ValueError, match="duration must be <= 3600"):
        sc.with_duration(1e308)


# --- samples near the float range ----------------------------------------------------------

def _clean(n=1500):
    t = 0.01 * np.arange(n)
    f_n = 3.0 + np.sin(2 * np.pi * 0.3 * t)
    cols = {"t": t, "f_t": 0.5 * f_n + 4.0, "f_n": f_n, "speed": np.full(n, 0.005),
            "s": 0.01 + 0.005 * t}
    return cols


def _run(est, cols, with_s):
    return run_monitor(MonitorParams(estimator=est), cols["t"], cols["f_t"], cols["f_n"],
                       cols["speed"], None, cols["s"] if with_s else None)


@pytest.mark.parametrize("est", ["robust", "paper", "kalman"])
@pytest.mark.parametrize("column", ["t", "f_t", "f_n", "speed", "s"])
@pytest.mark.parametrize("value", [1e308, -1e308, 1e200, 201.0])
def test_huge_sample_is_a_fault_and_changes_nothing_else(est, column, value):
    """A huge value is FAULT; every other output is exactly that of the trace without the
    sample (oracle: the same run with the row deleted), abort latch apart. Before, it
    raised OverflowError (robust) or froze the estimator for ~11 s (the window's sums)."""
    if column == "s" and est != "robust":
        pytest.skip("only the robust detector reads the position")
    if column in ("t", "speed", "s") and value == 201.0:
        pytest.skip("201 is beyond the full scale of a force only")
    k = 500
    cols = _clean()
    bad = {c: a.copy() for c, a in cols.items()}
    bad[column][k] = value
    with_s = est == "robust"
    out = _run(est, bad, with_s)
    ref = _run(est, {c: np.delete(a, k) for c, a in cols.items()}, with_s)
    assert out.condition[k] == int(Condition.FAULT)
    for name in ("condition", "f_t_hat", "mu_hat", "fc_hat", "slope", "updated", "reason"):
        a = np.delete(getattr(out, name), k)
        np.testing.assert_array_equal(a, getattr(ref, name), err_msg=name)
    assert np.isfinite(out.slope[k + 200:]).all()  # the window recovered at once


def test_replay_of_a_trace_with_huge_values_writes_valid_files(tmp_path, capsys):
    path = _trace_file(tmp_path / "t.csv")
    lines = path.read_text().splitlines()
    lines[100] = "0.99,1e308,3.0,0.005"
    lines[150] = "1.49,4.0,-1e308,0.005"
    lines[200] = "1e308,4.0,3.0,0.005"
    path.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    assert cli.main(["replay", str(path), "--out", str(out)]) == 0, capsys.readouterr().err
    data = json.loads((out / "events.json").read_text())
    assert data["fault_samples"] == 3
    assert (out / "report.png").stat().st_size > 0
    assert not list(out.glob("*.part"))


def test_seed_range_keeps_drake_seeds_distinct():
    from mlicut.diagrams.scenario import SEED_MAX
    from mlicut.diagrams.teleop_cut import ft_sensor_seed
    from pydrake.common import RandomGenerator

    # Why the bound: Drake takes seeds modulo 2^32, so seeds 2^32 apart give the same noise.
    assert RandomGenerator(5)() == RandomGenerator(5 + 2**32)()
    assert ft_sensor_seed(SEED_MAX) < 2**32


@pytest.mark.parametrize("table, field, words", [
    ("[material]\nmu = 1e6", "material.mu", "must be <= 3.0"),
    ("[material]\nfc = 1e9", "material.fc", "must be <= 100.0"),
    ("[material]\nfc_variation = 1e300", "material.fc_variation", "must be <= 100.0"),
    # 1e-12 m tabulated the material profile in 3e12 entries: a MemoryError.
    ("[material]\ncorrelation_length = 1e-12", "material.correlation_length",
     "must be >= 0.001"),
    ("[material]\ncorrelation_length = 1e9", "material.correlation_length", "must be <= 10.0"),
    ("[[anomaly]]\nkind = \"bunching\"\nstart = 1e12", "anomaly[1].start", "must be <= 3600.0"),
    ("[[anomaly]]\nkind = \"bunching\"\nat = 1e9", "anomaly[1].at", "must be <= 10.0"),
    ("[[anomaly]]\nkind = \"bunching\"\nstart = 1.0\nduration = 1e15", "anomaly[1].duration",
     "must be <= 3600.0"),
    ("[[anomaly]]\nkind = \"bunching\"\nstart = 1.0\nonset = \"gradual\"\nramp = 1e15",
     "anomaly[1].ramp", "must be <= 3600.0"),
    ("[[anomaly]]\nkind = \"bunching\"\nstart = 1.0\nmagnitude = 1e30", "anomaly[1].magnitude",
     "must be <= 100000.0"),
    ("[[anomaly]]\nkind = \"sinking\"\nstart = 1.0\nmagnitude = 5e4", "anomaly[1]",
     "magnitude of sinking (N) must be <= 100"),
])
def test_absurd_material_or_anomaly_value_is_one_line_exit_2(tmp_path, capsys, table, field,
                                                            words):
    """MaterialParams and AnomalySpec had no upper bounds (issue 10, item 3)."""
    from mlicut.cli import main

    path = tmp_path / "absurd.toml"
    path.write_text(f"[scenario]\nduration = 1.0\n\n{table}\n")
    assert main(["simulate", "--scenario", str(path), "--no-record",
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert str(path) in err and f"'{field}'" in err and words in err, err
    assert not (tmp_path / "out").exists()
