"""`mlicut simulate` as a user runs it: subprocesses, real files, the README's promises.

All runs start together (module fixture) so the two cores share them; each test waits only
for the runs it reads. About 125 simulated seconds in all (one full default scenario).
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from mlicut.diagrams.scenario import load_scenario
from mlicut.monitor import MonitorParams
from mlicut.monitor.robust import make_monitor
from mlicut.run_log import labels_from_truth, read_log
from mlicut.simulate import JSON_DIGITS
from mlicut.systems.signals import COLUMNS, MONITOR_COLUMNS

PRIOR_S = 3.0  # s: scoring's window before a label in which a detection counts (score())
# The console script a user runs (installed next to this interpreter), else the module.
_SCRIPT = Path(sys.executable).with_name("mlicut")
MLICUT = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "mlicut.cli"]
TIMEOUT_S = 1800  # s: a hung run fails the test instead of hanging CI
SHORT = "12"  # s simulated of the short runs
# The monitor's outputs in log.csv (MONITOR_COLUMNS less the inputs it was given).
OUTPUT_COLUMNS = ("condition", "abort", "f_t_hat", "residual", "mu_hat", "fc_hat", "slope",
                  "updated", "reason")

# The default cut, shortened (as tests/test_teleop_cut.short_scenario): 1 s latency, a 5 cm
# cut with a sudden bunching about 7 s in, so a 12 s --compare sees its onset and the
# ground's stop 2 x 1 s + 1 s later.
SHORT_SCENARIO = """
[scenario]
name = "short"
seed = 5
duration = 12.0

[cut]
seam = "left"
strategy = "compression"
force_control = true
speed = 0.005
start = 0.01
length = 0.055

[material]
mu = 0.5
fc = 4.0
mu_variation = 0.08
fc_variation = 0.5
correlation_length = 0.04

[[anomaly]]
kind = "bunching"
at = 0.025
duration = 2.0
magnitude = 4.0

[link]
latency = 1.0

[operator]
reaction_time = 1.0
"""


class Run:
    """One `mlicut simulate` subprocess; `wait()` returns it finished (and checks exit 0)."""

    def __init__(self, args: list[str], cwd: Path, out: Path | None) -> None:
        self.args, self.cwd, self.out = args, cwd, out
        cwd.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ, MPLBACKEND="Agg")
        self.proc = subprocess.Popen([*MLICUT, "simulate", *args],
                                     cwd=cwd, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.stdout = self.stderr = ""
        self._done = False

    def wait(self, expect_ok: bool = True) -> Run:
        if not self._done:
            self.stdout, self.stderr = self.proc.communicate(timeout=TIMEOUT_S)
            self._done = True
        if expect_ok:
            assert self.proc.returncode == 0, (self.args, self.stderr[-2000:])
        return self

    def log(self, sub: str = "") -> dict[str, np.ndarray]:
        return read_log(self.wait().out / sub / "log.csv")

    def summary(self, sub: str = "") -> dict:
        return json.loads((self.wait().out / sub / "summary.json").read_text())


def kill_after_rows(run: Run, rows: int) -> None:
    """SIGKILL `run` once its log.csv holds `rows` data rows, just after a flush."""
    path = run.out / "log.csv"
    deadline = time.monotonic() + TIMEOUT_S
    while time.monotonic() < deadline and run.proc.poll() is None:
        if path.exists():
            with path.open() as f:
                n = sum(1 for _ in f) - 1
            if n >= rows:
                time.sleep(0.2)  # let the block just flushed finish (the next is 1 s away)
                run.proc.send_signal(signal.SIGKILL)
                return
        time.sleep(0.05)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    short = root / "short.toml"
    short.write_text(SHORT_SCENARIO)
    rs = {
        # No --out: the default scenario into runs/default-<time>/ of the working directory.
        "default": Run(["--no-record"], root / "cwd", None),
        "a": Run(["--duration", SHORT, "--seed", "3", "--no-record", "--out", str(root / "a")],
                 root, root / "a"),
        "b": Run(["--duration", SHORT, "--seed", "3", "--no-record", "--out", str(root / "b")],
                 root, root / "b"),
        "paper": Run(["--duration", SHORT, "--seed", "3", "--estimator", "paper",
                      "--no-record", "--out", str(root / "paper")], root, root / "paper"),
        "compare": Run(["--scenario", str(short), "--compare", "--no-record",
                        "--out", str(root / "compare")], root, root / "compare"),
        # Killed mid-way; seed 4 and the same duration as "a", so only the seed differs.
        "killed": Run(["--duration", SHORT, "--seed", "4", "--no-record",
                       "--out", str(root / "killed")], root, root / "killed"),
    }
    killer = threading.Thread(target=kill_after_rows, args=(rs["killed"], 300), daemon=True)
    killer.start()
    yield rs
    for r in rs.values():
        if r.proc.poll() is None:
            r.proc.kill()
            r.proc.communicate()


@pytest.fixture(scope="module")
def default_run(runs) -> Run:
    """The default run, with `out` set to the folder it created."""
    r = runs["default"].wait()
    folders = sorted((r.cwd / "runs").iterdir())
    assert len(folders) == 1, folders
    r.out = folders[0]
    return r


# --- the default run -----------------------------------------------------------------------

def test_no_out_writes_a_fresh_runs_default_time_folder(default_run):
    assert re.fullmatch(r"default-\d{8}-\d{6}", default_run.out.name), default_run.out
    for name in ("log.csv", "summary.json", "report.png"):
        assert (default_run.out / name).stat().st_size > 0, name
    assert not (default_run.out / "replay.html").exists()  # --no-record
    assert str(default_run.out.relative_to(default_run.cwd)) in default_run.stdout


def test_summary_json_fields_and_units(default_run):
    """README "a run folder": summary.json against the log it summarizes."""
    s, log = default_run.summary(), default_run.log()
    sc = load_scenario("default")
    assert (s["scenario"], s["seed"], s["monitor_enabled"]) == ("default", sc.seed, True)
    assert s["simulated_time_s"] == sc.duration == pytest.approx(log["t_log"][-1], abs=1e-9)
    assert s["samples"] == len(log["t"])
    assert s["link_latency_s"] == sc.link.latency and s["reaction_time_s"] == 1.0
    assert s["wall_time_s"] > 0
    assert s["real_time_factor"] == pytest.approx(s["simulated_time_s"] / s["wall_time_s"],
                                                  rel=0.01)
    # Metres, not millimetres: the cut front of the default 0.01 + 0.15 m seam.
    # summary.json rounds its floats (README: to 6 decimals)
    assert s["cut_progress_m"] == pytest.approx(log["cut_progress"][-1], abs=1e-5)
    assert 0.10 < s["cut_progress_m"] <= 0.16 + 1e-3
    labels = labels_from_truth(log["t_log"], log["truth_kind"])
    assert [(a["kind"], a["start"], a["end"]) for a in s["labeled_anomalies"]] == [
        (lab.kind, pytest.approx(lab.start, abs=1e-6), pytest.approx(lab.end, abs=1e-6))
        for lab in labels]
    assert [a["kind"] for a in s["labeled_anomalies"]] == ["bunching", "sliding"]
    rises = np.flatnonzero(np.diff(np.concatenate(([0.0], log["abort"]))) > 0.5)
    assert [a["t"] for a in s["aborts"]] == pytest.approx([float(log["t"][i]) for i in rises],
                                                          abs=1e-6)
    assert s["first_abort_time"] == s["aborts"][0]["t"]
    for a in s["aborts"]:
        assert a["stop_delay_s"] == pytest.approx(a["stopped_at"] - a["t"], abs=1e-4)
    for a, lab in zip(s["anomalies"], labels, strict=True):
        assert a["kind"] == lab.kind and a["onset"] == pytest.approx(lab.start, abs=1e-4)
        # Travel in m along the seam (the monitor stops the blade within millimetres) and
        # the peak of the true cutting force -f_x in N after the onset.
        assert 0.0 <= a["travel_after_onset_m"] < 0.01
        i0 = int(np.searchsorted(log["t_log"], lab.start))
        # summary.json keeps JSON_DIGITS decimals: either bound may be off by half the last.
        half = 0.5 * 10.0 ** -JSON_DIGITS
        assert a["peak_force_after_onset_N"] >= -log["f_x_true"][i0] - half
        assert a["peak_force_after_onset_N"] <= -log["f_x_true"].min() + half


def test_the_default_scenario_has_no_false_positive(default_run):
    """Every detection matches a labeled anomaly of its kind (within scoring's prior window)
    and every labeled anomaly is detected."""
    s = default_run.summary()
    labels = s["labeled_anomalies"]
    assert s["detections"], "no detection at all"
    for d in s["detections"]:
        assert any(d["kind"] == lab["kind"] and d["start"] <= lab["end"]
                   and d["end"] >= lab["start"] - PRIOR_S for lab in labels), d
    for kind, k in s["score"]["kinds"].items():
        assert k["false_positives"] == 0 and k["false_negatives"] == 0, (kind, k)


def stop_delays(log: dict[str, np.ndarray]) -> list[float]:
    """Per abort: s from the abort's sample to the first logged blade speed below 1 mm/s."""
    t, t_log, s_dot = log["t"], log["t_log"], log["s_dot"]
    rises = np.flatnonzero(np.diff(np.concatenate(([0.0], log["abort"]))) > 0.5)
    out = []
    for i in rises:
        j = i + int(np.argmax(np.abs(s_dot[i:]) < 1e-3))
        assert abs(s_dot[j]) < 1e-3, "the blade never stopped"
        out.append(float(t_log[j] - t[i]))
    return out


def test_the_gate_latches_at_the_abort_sample(default_run):
    """The gate ticks 1 ms after the monitor (systems/motion_gate.py): it has latched by the
    row logging the abort, for every abort (a 50 ms gate would lag up to 40 ms)."""
    log = default_run.log()
    rises = np.flatnonzero(np.diff(np.concatenate(([0.0], log["abort"]))) > 0.5)
    assert len(rises) == 2
    for i in rises:
        assert log["gate_latched"][i] == 1.0 and log["gate_latched"][i - 1] == 0.0, log["t"][i]


def test_the_abort_stops_the_cutter_within_the_readme_s_60_ms(default_run):
    # README "Measured figures": the abort stops the cutter within 60 ms of the detection
    # (the gate within 10 ms, then the arm decelerating); 1e-9 s of float noise allowed.
    # Measured at the default bunching abort: 39 ms at b0f9456, 50 ms with the force loop
    # on the sensor and the gate's speed limit, 60 ms since the monitor's speed is the
    # displacement over its period (it detects at another phase of the stall). A slowed
    # gate is caught by test_the_gate_latches_at_the_abort_sample (issue 14's 50 ms gate
    # measured 59 ms here).
    delays = stop_delays(default_run.log())
    assert delays and max(delays) <= 0.060 + 1e-9, delays


def test_replaying_log_csv_reproduces_every_monitor_output_column(default_run):
    """README: replaying log.csv reproduces the on-board monitor bit for bit. Every output
    column, the abort too: the ground's resumes (which clear only the latch) are re-applied
    where the logged abort falls."""
    log = default_run.log()
    params = MonitorParams.from_dict(dict(load_scenario("default").monitor))
    mon = make_monitor(params)
    got = {name: np.empty(len(log["t"])) for name in OUTPUT_COLUMNS}
    abort = log["abort"]
    for k in range(len(log["t"])):
        if k > 0 and abort[k - 1] == 1.0 and abort[k] == 0.0:
            mon.reset()
        o = mon.step(log["t"][k], log["f_t"][k], log["f_n"][k], log["speed"][k])
        for name in OUTPUT_COLUMNS:
            got[name][k] = float(getattr(o, name))
    assert set(OUTPUT_COLUMNS) | {"f_t", "f_n", "speed"} == set(MONITOR_COLUMNS)
    assert (log["updated"] == 1.0).any() and (log["abort"] == 1.0).any()
    for name in OUTPUT_COLUMNS:
        np.testing.assert_array_equal(got[name], log[name], err_msg=name)


# --- flags ------------------------------------------------------------------------------------

def test_same_seed_same_log_and_the_seed_matters(runs):
    a, b = runs["a"].wait(), runs["b"].wait()
    assert (a.out / "log.csv").read_bytes() == (b.out / "log.csv").read_bytes()
    assert a.summary()["seed"] == 3
    killed = read_log(runs["killed"].wait(expect_ok=False).out / "log.csv")
    n = len(killed["t"])
    assert n > 0 and not np.array_equal(a.log()["f_t"][:n], killed["f_t"])  # seed 4


def test_estimator_paper_and_robust_differ(runs):
    robust, paper = runs["a"].log(), runs["paper"].log()
    # Same plant, same seed: the monitor's inputs agree until the monitors act differently;
    # the estimates differ (the robust detector learns a different model).
    assert np.array_equal(robust["t"], paper["t"])
    assert not np.array_equal(robust["mu_hat"], paper["mu_hat"])
    assert not np.array_equal(robust["reason"], paper["reason"])
    # Each log replays with its own estimator (so the flag reached the on-board monitor).
    for log, name in ((robust, "robust"), (paper, "paper")):
        mon = make_monitor(MonitorParams(estimator=name))
        mu = [mon.step(*(log[c][k] for c in ("t", "f_t", "f_n", "speed"))).mu_hat
              for k in range(len(log["t"]))]
        np.testing.assert_array_equal(mu, log["mu_hat"], err_msg=name)


def test_compare_writes_both_runs_and_the_table(runs):
    r = runs["compare"].wait()
    on, off = r.summary("monitor"), r.summary("no_monitor")
    assert on["monitor_enabled"] is True and off["monitor_enabled"] is False
    for sub in ("monitor", "no_monitor"):
        assert tuple(read_log(r.out / sub / "log.csv")) == COLUMNS
    assert "monitor" in r.stdout and "no_monitor" in r.stdout
    # Without the monitor the blade pushes on through the bunching until the ground stops it
    # (measured: 1.9 mm with the monitor, 16.0 mm without).
    (a_on,) = [a for a in on["anomalies"] if a["kind"] == "bunching"]
    (a_off,) = [a for a in off["anomalies"] if a["kind"] == "bunching"]
    assert a_on["travel_after_onset_m"] < 0.25 * a_off["travel_after_onset_m"]
    assert a_on["stopped_at"] is not None and a_off["stopped_at"] is None
    # compare.json: the same figures side by side, travel in mm.
    (row,) = json.loads((r.out / "compare.json").read_text())
    assert row["kind"] == "bunching" and row["onset"] == a_on["onset"]
    assert row["travel_mm_monitor"] == pytest.approx(1000 * a_on["travel_after_onset_m"],
                                                     abs=0.01)
    assert row["travel_mm_no_monitor"] == pytest.approx(
        1000 * a_off["travel_after_onset_m"], abs=0.01)
    assert off["aborts"] and off["score"]  # the monitor still runs and is scored when off


def test_a_killed_run_leaves_a_log_that_replays(runs, tmp_path):
    """README: 'A run that fails halfway keeps what it wrote: log.csv is flushed every
    simulated second.' SIGKILL (no cleanup runs) after 3 s of rows."""
    r = runs["killed"].wait(expect_ok=False)
    assert r.proc.returncode == -signal.SIGKILL, "the run finished before it was killed"
    text = (r.out / "log.csv").read_text()
    assert text.endswith("\n")
    log = read_log(r.out / "log.csv")
    assert tuple(log) == COLUMNS
    n = len(log["t"])
    assert n >= 300 and n % 100 == 0, n  # whole simulated seconds of 100 Hz rows
    assert not (r.out / "summary.json").exists()
    out = tmp_path / "replayed"
    p = subprocess.run([*MLICUT, "replay", str(r.out / "log.csv"),
                        "--out", str(out)], capture_output=True, text=True, timeout=TIMEOUT_S)
    assert p.returncode == 0, p.stderr
    rows = (out / "monitor.csv").read_text().splitlines()
    header = rows[0].split(",")
    mu = np.array([float(row.split(",")[header.index("mu_hat")]) for row in rows[1:]])
    np.testing.assert_array_equal(mu, log["mu_hat"])
