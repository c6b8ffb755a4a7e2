"""The full teleoperated cut, end to end, on a shortened default scenario."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mlicut.diagrams.scenario import LinkSpec, SensorSpec, load_scenario, scenario_from_dict
from mlicut.diagrams.teleop_cut import CONTROL_PERIOD, PLANT_STEP, make_teleop_cut
from mlicut.monitor import Condition, MonitorParams, run_monitor
from mlicut.run_log import COLUMNS, first_stop_after, rows_from_logger
from mlicut.simulate import run_cut
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from tests.test_meshcat_systems import meshcat_messages


def short_scenario(**overrides):
    """The default cut, shortened: 1 s link latency, a 5 cm cut with a bunching and a slip.

    Timeline: the arm starts 2 cm above the seam; the operator's approach and touch-down
    reach the robot after the 1 s latency; cutting at 5 mm/s starts at about 4 s.
    """
    base = load_scenario("default")
    doc = {
        "scenario": {"name": "short", "seed": 5, "duration": 32.0},
        "cut": {"seam": "left", "strategy": "compression", "force_control": True,
                "speed": 0.005, "start": 0.01, "length": 0.055},
        "anomaly": [
            {"kind": "bunching", "at": 0.025, "duration": 2.0, "magnitude": 4.0},
            {"kind": "slipping", "at": 0.05, "duration": 2.0},
        ],
        "link": {"latency": 1.0},
        "operator": {"reaction_time": 1.0},
    }
    sc = scenario_from_dict(doc, source="tests/short")
    sc = replace(sc, material=base.material)
    return replace(sc, **overrides) if overrides else sc


@pytest.fixture(scope="module")
def monitored(tmp_path_factory):
    out = tmp_path_factory.mktemp("monitored")
    return run_cut(short_scenario(), out, record=False)


def test_log_layout_and_files(monitored):
    assert tuple(monitored.log) == COLUMNS
    for name in ("log.csv", "summary.json", "report.png", "diagram.dot"):
        assert (monitored.out_dir / name).stat().st_size > 0, name
    t, t_log = monitored.log["t"], monitored.log["t_log"]
    assert t_log[-1] == pytest.approx(32.0, abs=1e-9)
    assert np.allclose(np.diff(t), 0.01)
    # Each row holds the monitor's sample at t, the SENSOR's time of that sample (k.10 ms,
    # read 1 ms later by the monitor), logged before the next one.
    assert t[0] == pytest.approx(0.0) and np.all((t_log - t > 0) & (t_log - t < 0.01 + 1e-9))


def test_detects_each_anomaly_and_aborts(monitored):
    s = monitored.summary
    kinds = [a["kind"] for a in s["labeled_anomalies"]]
    assert kinds == ["bunching", "sliding"]
    per_kind = s["score"]["kinds"]
    assert per_kind["bunching"]["false_negatives"] == 0
    assert per_kind["sliding"]["false_negatives"] == 0
    assert s["aborts"], "no abort latched"


def test_abort_halts_the_commanded_motion(monitored):
    log = monitored.log
    t, s_dot, abort = log["t"], log["s_dot"], log["abort"]
    rises = np.flatnonzero(np.diff(np.concatenate(([0.0], abort))) > 0.5)
    assert len(rises) >= 1
    for i in rises:
        stop = first_stop_after(t, s_dot, t[i], threshold=1e-3, hold=0.05)
        assert stop is not None and stop - t[i] <= 0.1, (t[i], stop)


def test_ground_resume_rearms_and_the_cut_continues(monitored):
    log = monitored.log
    latched = log["gate_latched"]
    released = np.flatnonzero(np.diff(latched) < -0.5)
    assert latched.max() == 1.0 and len(released) >= 1  # a resume from the ground re-armed
    assert log["cut_progress"][-1] >= 0.06  # and the cut went on past both anomalies


def test_replaying_the_log_reproduces_the_onboard_monitor(monitored):
    """The log's t, f_t, f_n, speed are exactly the monitor's inputs: replaying them gives
    the on-board outputs bit for bit (resets from the ground clear only the abort latch)."""
    log = monitored.log
    run = run_monitor(MonitorParams(), log["t"], log["f_t"], log["f_n"], log["speed"])
    for name in ("condition", "reason", "mu_hat", "fc_hat", "f_t_hat", "residual", "slope"):
        np.testing.assert_array_equal(getattr(run, name), log[name], err_msg=name)


def test_same_seed_gives_identical_logs(tmp_path: Path):
    sc = short_scenario().with_duration(6.0)
    a = run_cut(sc, tmp_path / "a", record=False)
    b = run_cut(sc, tmp_path / "b", record=False)
    assert (tmp_path / "a" / "log.csv").read_bytes() == (tmp_path / "b" / "log.csv").read_bytes()
    c = run_cut(replace(sc, seed=sc.seed + 1), tmp_path / "c", record=False)
    assert not np.array_equal(a.log["f_t"], c.log["f_t"])  # the seed matters
    assert b.summary["samples"] == a.summary["samples"]


def test_without_monitor_the_cut_goes_on_until_the_ground_stops_it(tmp_path: Path):
    sc = short_scenario().with_duration(16.0)
    off = run_cut(sc, tmp_path / "off", monitor_enabled=False, record=False)
    log = off.log
    assert log["abort"].max() == 1.0  # the monitor still runs and is logged ...
    assert log["gate_latched"].max() == 0.0  # ... but never stops the robot
    onset = off.summary["labeled_anomalies"][0]["start"]
    ground_stop = 2 * sc.link.latency + sc.operator.reaction_time  # earliest possible
    t, s = log["t"], log["s"]
    i0, i1 = np.searchsorted(t, [onset, onset + ground_stop - 0.2])
    # The blade pushes on through the bunching until the ground's stop arrives (a sudden
    # bunching stalls it briefly first) ...
    assert s[i1] - s[i0] > 0.5 * sc.cut.speed * (ground_stop - 0.2)
    # ... and stops for good only after 2 × latency + reaction.
    stop = first_stop_after(t, log["s_dot"], onset + 0.5, threshold=1e-3, hold=0.5)
    assert stop is not None and stop - onset >= ground_stop - 0.1, (onset, stop)


def test_replay_html_holds_the_recording(tmp_path: Path):
    sc = short_scenario(link=LinkSpec(latency=0.3)).with_duration(5.0)
    run_cut(sc, tmp_path / "rec", record=True)
    html = (tmp_path / "rec" / "replay.html").read_text()
    messages = meshcat_messages(html)
    objects = {m["path"] for m in messages if m.get("type") == "set_object"}
    assert any(p.startswith("/drake/scene/wam7/") for p in objects)  # the arm
    assert "/mlicut/label/NORMAL" in objects and "/mlicut/lamp/ABORT" in objects
    (anim,) = [m for m in messages if m.get("type") == "set_animation"]
    tracks = {a["path"] for a in anim["animations"]}
    assert "/drake/scene/wam7/wam_link7" in tracks, "the arm is not animated"
    assert "/drake/scene/ghost/wam7/wam_link7" in tracks, "the ghost is not animated"
    assert "/mlicut/label/NORMAL" in tracks  # the condition label is shown over time


def test_condition_codes_match_scoring_names():
    assert [c.name for c in Condition][:4] == ["NORMAL", "BUNCHING", "TEARING", "SLIDING"]


def test_controller_and_monitor_read_the_same_noisy_biased_sensor():
    """The force loop closes on the F/T sensor, and the monitor's 100 Hz samples are samples
    of that same signal: same noise, same bias. Recorded at every 1 ms step, before that
    step's discrete updates (what the systems updated then read): the fast sensor's output,
    the controller's force input and the true force."""
    sigma, bias = 0.08, np.array([0.3, -0.2, 0.25])
    sc = short_scenario(sensor=SensorSpec(noise=sigma, bias=tuple(bias))).with_duration(6.0)
    cut = make_teleop_cut(scenario=sc)
    ft, ctrl = cut.systems["ft_sensor"], cut.systems["controller"]
    contact = cut.systems["contact"]
    simulator = Simulator(cut.diagram)
    root = simulator.get_mutable_context()
    cut.initialize(root)
    measured, true, ctrl_in = {}, {}, {}

    def record(ctx):
        k = round(ctx.get_time() / PLANT_STEP)
        measured[k] = ft.GetOutputPort("force_measured").Eval(
            ft.GetMyContextFromRoot(ctx)).copy()
        true[k] = contact.get_cutter_force_T_output_port().Eval(
            contact.GetMyContextFromRoot(ctx)).copy()
        ctrl_in[k] = ctrl.get_cutter_force_measured_input_port().Eval(
            ctrl.GetMyContextFromRoot(ctx)).copy()
        return EventStatus.Succeeded()

    simulator.set_monitor(record)
    simulator.AdvanceTo(sc.duration)
    steps = sorted(measured)
    # The controller reads the sensor, not the true force.
    for k in steps:
        np.testing.assert_array_equal(ctrl_in[k], measured[k])
    # The sensor's error: the configured bias and noise, drawn anew at each sample (2 ms).
    every = round(CONTROL_PERIOD / PLANT_STEP)
    samples = [k for k in steps if k % every == 0 and k >= every]
    err = np.array([measured[k + 1] - true[k] for k in samples if k + 1 in measured])
    n = len(err)
    np.testing.assert_allclose(err.mean(axis=0), bias, atol=4 * sigma / np.sqrt(n))
    np.testing.assert_allclose(err.std(axis=0), sigma, rtol=0.1)
    assert np.ptp([true[k] for k in steps], axis=0)[2] > 1.0  # the blade did touch down

    # The monitor's samples in the log (f_t = −x, f_n = z): exactly the fast sensor's output
    # that the controller read at the same 100 Hz instants t_k = k·10 ms (the monitor
    # processes the ForceSensor's sample one plant step later, and logs it with the
    # sensor's own sample time t_k).
    log = cut.log_sink.FindLog(root)
    rows = rows_from_logger(log.sample_times(), log.data())
    col = {name: rows[:, i] for i, name in enumerate(COLUMNS)}
    assert len(col["t"]) > 500
    for t_m, f_t, f_n in zip(col["t"], col["f_t"], col["f_n"], strict=True):
        held = measured[round(t_m / PLANT_STEP)]
        assert (f_t, f_n) == (-held[0], held[2]), t_m


def test_right_seam_cut_does_not_chatter(tmp_path: Path):
    """Along the right seam the WAM's blade is light along the cut (about 0.2 kg apparent
    mass): with the bristle damped at 80 N·s/m, acting one tick late, the blade chattered at
    250 Hz (ṡ swinging ±40 mm/s every 2 ms, F_t by 7 N) in 19 of 22 right-seam campaign
    trials (evaluation seeds 9, 12, 13), and the monitor aborted every resume of two of them.
    Reproduced with trial 17 of seed 13's tape (a force-controlled tension cut; the default
    tape did not chatter here). Steady cutting: the 100 Hz speed changes by well
    under 1 mm/s from sample to sample."""
    sc = short_scenario(anomalies=())
    sc = replace(sc, cut=replace(sc.cut, seam="right", strategy="tension", force_control=True),
                 material=replace(sc.material, mu_k_mean=0.584, F_c_mean=5.512,
                                  mu_k_amplitude=0.056, F_c_amplitude=0.639))
    sc = sc.with_duration(9.0)
    log = run_cut(sc, tmp_path, record=False).log
    cutting = (log["t"] > 6.0) & (np.abs(log["f_n"]) > 1.0)
    assert cutting.sum() > 200, "the blade never cut"
    dv = np.abs(np.diff(log["s_dot"]))[cutting[1:]]
    assert np.median(dv) < 1e-3, f"chatter: median |Δṡ| {np.median(dv) * 1e3:.1f} mm/s"
