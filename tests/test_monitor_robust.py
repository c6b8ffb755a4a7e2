"""The robust detector (monitor/robust.py), one behaviour per test, on hand-made traces.

Each trace is built here from its physics (F_t = mu |F_n| + F_c plus the effect under test)
with numpy, so a test states the situation and its expected reading; where the paper's
monitor gets the same situation wrong, the test shows that too (the case is real).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from mlicut.monitor import Condition, MonitorParams, Reason
from mlicut.monitor import robust as robust_module
from mlicut.monitor.estimators import kalman_update, kalman_update_holding_mu
from mlicut.monitor.robust import RobustTaskMonitor, make_monitor
from mlicut.monitor.task_monitor import TaskMonitor

DT = 0.01
MU, FC = 0.5, 4.0


def trace(duration: float, *, speed: float = 0.005, fn: float = 3.0, noise: float = 0.1,
          seed: int = 0) -> dict[str, np.ndarray]:
    """A normal cut: constant speed, F_n = fn + a slow 0.05 N wobble, Gaussian noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, DT) + DT
    f_n = fn + 0.05 * np.sin(2 * np.pi * t / 5.0)
    v = np.full_like(t, speed)
    s = np.cumsum(v) * DT
    f_t = MU * np.abs(f_n) + FC
    return {"t": t, "f_t": f_t, "f_n": f_n, "speed": v, "s": s,
            "nt": rng.normal(0, noise, t.size), "nn": rng.normal(0, noise, t.size)}


def run(mon: TaskMonitor, tr: dict[str, np.ndarray], *, position: bool = True) -> list:
    """Step `mon` over the (noisy) trace; the robust monitor also gets the position."""
    out = []
    for i in range(tr["t"].size):
        args = (float(tr["t"][i]), float(tr["f_t"][i] + tr["nt"][i]),
                float(tr["f_n"][i] + tr["nn"][i]), float(tr["speed"][i]), True)
        if isinstance(mon, RobustTaskMonitor) and position:
            out.append(mon.step(*args, float(tr["s"][i])))
        else:
            out.append(mon.step(*args))
    return out


def conditions(outs: list) -> np.ndarray:
    return np.array([int(o.condition) for o in outs])


def robust(**kw: float) -> RobustTaskMonitor:
    return RobustTaskMonitor(MonitorParams(estimator="robust", **kw))


def paper() -> TaskMonitor:
    return TaskMonitor(MonitorParams(estimator="paper"))


def test_make_monitor_picks_the_class_the_estimator_names() -> None:
    assert type(make_monitor(MonitorParams(estimator="robust"))) is RobustTaskMonitor
    assert type(make_monitor(MonitorParams(estimator="paper"))) is TaskMonitor
    assert type(make_monitor(MonitorParams(estimator="kalman"))) is TaskMonitor


def test_a_normal_cut_with_a_far_prior_raises_nothing_and_learns_the_prediction() -> None:
    # Prior mu0 0.56, F_c0 4 N; material 0.25 / 2 N: the prior predicts 5.7 N, truth 2.8 N.
    tr = trace(30.0)
    tr["f_t"] = 0.25 * np.abs(tr["f_n"]) + 2.0
    mon = robust()
    outs = run(mon, tr)
    assert not conditions(outs).any()
    # The observable combination (the prediction at 3 N) is learned: compare with the
    # batch least-squares fit of the same noisy samples (numpy.linalg.lstsq) at 3 N.
    h = np.c_[np.abs(tr["f_n"] + tr["nn"]), np.ones(tr["t"].size)]
    coef = np.linalg.lstsq(h, tr["f_t"] + tr["nt"], rcond=None)[0]
    m, c = mon.estimate
    assert abs((m * 3.0 + c) - (coef[0] * 3.0 + coef[1])) < 0.1
    assert 0.0 <= m <= 1.5 and 0.0 <= c <= 8.0  # physical, not traded off to extremes


def test_an_anomaly_soon_after_first_contact_is_still_caught() -> None:
    # Far prior, and a sudden +3 N pile-up 1.5 s after the blade starts cutting.
    tr = trace(8.0)
    tr["f_t"] = 0.25 * np.abs(tr["f_n"]) + 2.0 + 3.0 * ((tr["t"] >= 1.5) & (tr["t"] < 3.5))
    cond = conditions(run(robust(), tr))
    flagged = tr["t"][cond == Condition.BUNCHING]
    assert flagged.size and 1.5 <= flagged[0] <= 1.8
    assert not (cond[tr["t"] < 1.5]).any()


def test_the_breakaway_at_a_restart_from_rest_is_expected_not_bunching() -> None:
    tr = trace(20.0)
    rest = (tr["t"] >= 8.0) & (tr["t"] < 10.0)
    tr["speed"][rest] = 0.0
    tr["s"] = np.cumsum(tr["speed"]) * DT
    tr["f_t"][rest] = 1.0  # at rest the blade holds only part of the load
    after = tr["t"] - 10.0
    spike = np.where(after >= 0, 2.5 * np.exp(-np.clip(after, 0, None) / 0.06), 0.0)
    tr["f_t"] = tr["f_t"] + spike
    mon = robust()
    outs = run(mon, tr)
    assert not conditions(outs).any()
    i = int(np.searchsorted(tr["t"], 10.02))
    assert outs[i].reason == Reason.SETTLING and not outs[i].updated
    # The paper's monitor reads the same spike as BUNCHING (its false positive (b)).
    assert (conditions(run(paper(), tr)) == Condition.BUNCHING).any()


def test_the_same_spike_while_moving_is_flagged() -> None:
    # No rest before it: not a breakaway, so the allowance must not apply.
    tr = trace(20.0)
    after = tr["t"] - 10.0
    tr["f_t"] = tr["f_t"] + np.where((after >= 0) & (after < 0.3), 2.5, 0.0)
    cond = conditions(run(robust(), tr))
    assert (cond == Condition.BUNCHING).any()


def test_re_travelling_the_slot_after_a_back_off_is_neither_judged_nor_learned() -> None:
    tr = trace(30.0)
    t = tr["t"]
    v = tr["speed"]
    v[(t >= 10.0) & (t < 11.0)] = 0.0
    v[(t >= 11.0) & (t < 13.0)] = -0.002  # back off 4 mm
    v[(t >= 13.0) & (t < 14.0)] = 0.0
    tr["s"] = np.cumsum(v) * DT
    front = np.maximum.accumulate(tr["s"])
    slot = (t >= 14.0) & (tr["s"] < front - 1e-6)
    tr["f_t"][slot] = 0.3 * MU * 3.0  # friction only: no tape left to cut
    tr["f_t"][(t >= 11.0) & (t < 13.0)] = -0.5
    for position in (True, False):  # the position given, or integrated from the speed
        mon = robust()
        outs = run(mon, tr, position=position)
        assert not conditions(outs).any(), position
        inside = [o for o, x in zip(outs, slot, strict=True) if x]
        assert inside and all(o.reason == Reason.BEHIND_FRONT for o in inside)
        assert not any(o.updated for o in inside)
    # The paper's monitor aborts the resume as SLIDING: the livelock of the issue.
    assert (conditions(run(paper(), tr))[slot] == Condition.SLIDING).any()


def test_a_bunching_that_springs_the_blade_back_behind_its_front_is_still_caught() -> None:
    """In the loop a bunching pushes the compliant arm back by up to a millimetre: the blade
    is then behind its cut front, which must not blind the monitor to the bunching (it
    did: the in-loop campaign missed such bunchings). Re-travel's low F_t stays unjudged."""
    tr = trace(20.0)
    t = tr["t"]
    v = tr["speed"]
    push = (t >= 10.0) & (t < 11.0)
    v[push] = -0.0008  # pushed back 0.8 mm by the material
    v[(t >= 11.0) & (t < 12.0)] = 0.0
    tr["s"] = np.cumsum(v) * DT
    tr["f_t"][(t >= 10.5) & (t < 12.0)] += 6.0  # the extra resistance, once 0.4 mm behind
    outs = run(robust(), tr)
    cond = conditions(outs)
    behind = np.array([o.reason == Reason.BEHIND_FRONT for o in outs])
    assert behind[push].any()
    first = int(np.argmax(cond == Condition.BUNCHING))
    assert cond[first] == Condition.BUNCHING and 10.5 <= t[first] < 10.7
    assert tr["s"][first] < np.max(tr["s"][:first]) - 3e-4  # caught behind the front
    # The same push-back without the extra resistance: nothing flagged.
    tr["f_t"][(t >= 10.5) & (t < 12.0)] -= 6.0
    assert not conditions(run(robust(), tr)).any()


def test_a_shallow_retreat_costs_only_its_own_depth_of_judging() -> None:
    """Chatter of 0.2 mm is no back-off; after a 0.5 mm retreat the blade is judged again
    once past the old front by 0.5 mm, not by the full front_tolerance (1 mm)."""
    for depth, blind_after in ((0.0002, 0.0), (0.0005, 0.0005)):
        tr = trace(14.0)
        t = tr["t"]
        v = tr["speed"]
        back = (t >= 10.0) & (t < 10.0 + depth / 0.001)
        v[back] = -0.001
        tr["s"] = np.cumsum(v) * DT
        mon = robust()
        outs = run(mon, tr)
        front = np.max(tr["s"][t < 10.0])
        behind = np.array([o.reason == Reason.BEHIND_FRONT for o in outs])
        after = t >= 10.0 + depth / 0.001  # the retreat done
        if blind_after == 0.0:
            assert not behind.any()
        else:
            assert behind[after & (tr["s"] < front + blind_after - 1e-5)].all()
            assert not behind[after & (tr["s"] > front + blind_after + 1e-5)].any()
        assert not conditions(outs).any()


@pytest.mark.parametrize("sigma", [0.05, 0.2])
def test_noise_is_estimated_online_and_one_tuning_serves_both(sigma: float) -> None:
    tr = trace(40.0, noise=sigma, seed=3)
    slip = (tr["t"] >= 25.0) & (tr["t"] < 27.0)
    tr["f_t"][slip] -= 0.7 * FC  # a slip that leaves 30 % of F_c, the domain's most
    mon = robust()
    cond = conditions(run(mon, tr))
    # oracle: the residual's noise is sqrt(sigma_t^2 + mu^2 sigma_n^2)
    expected = math.hypot(sigma, MU * sigma)
    assert mon.noise_sigma == pytest.approx(expected, rel=0.25)
    assert (cond[slip] == Condition.SLIDING).any()
    assert not cond[~slip & (tr["t"] < 25.0)].any()
    assert not (cond == Condition.BUNCHING).any()


@pytest.mark.parametrize("sigma", [0.05, 0.2])
def test_a_loss_is_a_loss_of_a_good_part_of_the_cutting_force(sigma: float) -> None:
    """F_t falling by less than loss_fraction of F_c is a material that cuts a little easier,
    not a tear or a slip, even where the normalized bound alone would flag it; a fall by
    more is flagged. Oracle: the bound alone (loss_fraction = 0) flags the small fall, so
    the test is not vacuous."""
    p = MonitorParams()
    tr = trace(40.0, noise=sigma, seed=3)
    easier = (tr["t"] >= 25.0) & (tr["t"] < 30.0)
    small = 0.95 * p.loss_fraction * FC  # 1.52 N at F_c = 4 N
    tr["f_t"][easier] -= small
    assert (conditions(run(robust(loss_fraction=0.0), tr))[easier] == Condition.SLIDING).any()
    # (Its end, a step back up by 1.5 N, is another matter: only the fall is tested.)
    assert not conditions(run(robust(), tr))[tr["t"] < 30.0].any()
    tr["f_t"][easier] -= 0.3 * p.loss_fraction * FC  # now 1.25 loss_fraction of F_c
    cond = conditions(run(robust(), tr))
    assert (cond[easier] == Condition.SLIDING).any()
    assert not cond[tr["t"] < 25.0].any()


@pytest.mark.parametrize("sigma", [0.05, 0.2])
def test_a_force_below_any_tape_is_a_loss_even_for_an_estimate_still_at_its_prior(
        sigma: float) -> None:
    """A slip right after the run-in, before anything is learned: the prior is wide, so the
    normalized bound cannot flag it, and without the floor the estimate learns the slip as
    the material. F_t = 0.4 N at |F_n| = 3 N is below fc_min + mu_min |F_n| = 1.55 N:
    SLIDING, and nothing learned. Oracle: with the floor test alone removed the same slip
    is not flagged."""
    tr = trace(12.0, noise=sigma, seed=5)
    t = tr["t"]
    slip = (t >= 0.21) & (t < 3.0)  # the run-in (1 mm at 5 mm/s) ends at 0.2 s
    tr["f_t"][slip] = 0.4 + sigma * np.random.default_rng(1).standard_normal(slip.sum())
    prior = MonitorParams()
    f_hat_prior = prior.mu0 * 3.0 + prior.fc0
    end = int(np.nonzero(slip)[0][-1])
    outs = run(robust(), tr)
    cond = conditions(outs)
    assert (cond[slip] == Condition.SLIDING).any()
    assert not (cond == Condition.BUNCHING).any()
    assert outs[end].f_t_hat == pytest.approx(f_hat_prior, abs=0.1)  # nothing learned
    class NoFloor(RobustTaskMonitor):  # the floor test alone removed
        def _below_any_tape(self, f_t: float, fa: float) -> bool:
            return False

    off = run(NoFloor(MonitorParams(estimator="robust")), tr)
    assert not (conditions(off)[slip] == Condition.SLIDING).any()


def test_a_gradual_pile_up_is_caught_and_natural_drift_is_not() -> None:
    # Force control at a nearly constant 3 N; +4 N over 9 s from t = 20 s.
    base = trace(60.0, seed=5)
    drift = 0.7 * np.sin(2 * np.pi * base["s"] / 0.06)  # F_c's natural drift (N)
    base["f_t"] = base["f_t"] + drift
    quiet = conditions(run(robust(), base))
    assert not quiet.any()
    pile = dict(base)
    ramp = np.clip((base["t"] - 20.0) / 9.0, 0.0, 1.0) * (base["t"] < 31.0)
    pile["f_t"] = base["f_t"] + 4.0 * ramp
    cond = conditions(run(robust(), pile))
    flagged = pile["t"][cond == Condition.BUNCHING]
    assert flagged.size and 20.0 < flagged[0] < 29.0


def test_a_slow_cut_below_the_paper_motion_threshold_is_judged() -> None:
    tr = trace(30.0, speed=0.0008)  # 0.8 mm/s: the paper's monitor computes nothing
    tr["f_t"] = tr["f_t"] + 3.0 * ((tr["t"] >= 20.0) & (tr["t"] < 22.0))
    cond = conditions(run(robust(), tr))
    assert (cond == Condition.BUNCHING).any()
    assert not (conditions(run(paper(), tr)) != 0).any()


def test_a_deliberate_stop_is_not_flagged_but_a_stall_against_an_obstruction_is() -> None:
    tr = trace(20.0)
    stop = (tr["t"] >= 10.0) & (tr["t"] < 13.0)
    tr["speed"][stop] = 0.0
    tr["s"] = np.cumsum(tr["speed"]) * DT
    tr["f_t"][stop] = 0.3 * (MU * 3 + FC)  # the operator stops: the load relaxes
    assert not conditions(run(robust(), tr)).any()
    tr["f_t"][stop] = MU * 3 + FC + 8.0  # stalled, the controller pushing into a wire
    cond = conditions(run(robust(), tr))
    assert (cond[stop] == Condition.BUNCHING).any()


def test_persistence_ignores_a_single_outlier() -> None:
    tr = trace(20.0)
    tr["f_t"][1000] += 6.0
    assert not conditions(run(robust(), tr)).any()
    tr["f_t"][1000:1000 + 8] += 6.0
    assert (conditions(run(robust(persistence=8), tr)) == Condition.BUNCHING).any()
    assert not conditions(run(robust(persistence=9), tr)).any()


def test_after_an_absorbed_onset_the_tracker_is_re_anchored_not_left_high() -> None:
    # A bunching that rises over 0.8 s (partly absorbed before the flag), then normal cut:
    # no SLIDING after it (the paper monitor's false positives (c)).
    tr = trace(40.0, seed=7)
    x = np.clip((tr["t"] - 15.0) / 0.8, 0.0, 1.0) * (tr["t"] < 17.0)
    tr["f_t"] = tr["f_t"] + 4.0 * x
    cond = conditions(run(robust(), tr))
    assert (cond == Condition.BUNCHING).any()
    assert not (cond == Condition.SLIDING).any()


def test_reset_clears_only_the_latch() -> None:
    mon = robust()
    tr = trace(10.0)
    tr["f_t"] = tr["f_t"] + 4.0 * (tr["t"] >= 8.0)
    run(mon, tr)
    assert mon.abort
    before = (mon.estimate, mon.reference, mon.front, mon.noise_sigma)
    mon.reset()
    assert not mon.abort
    assert (mon.estimate, mon.reference, mon.front, mon.noise_sigma) == before


def test_bad_samples_fault_and_hold_the_abort() -> None:
    mon = robust()
    run(mon, trace(2.0))
    out = mon.step(2.5, math.nan, 3.0, 0.005, True, 0.01)
    assert out.condition == Condition.FAULT and out.abort
    assert mon.step(1.5, 5.5, 3.0, 0.005, True, 0.01).condition == Condition.FAULT  # time back
    out = mon.step(2.6, 5.5, 3.0, 0.005, True, math.inf)
    assert out.condition == Condition.FAULT


def test_copies_are_independent() -> None:
    a = robust()
    run(a, trace(3.0))
    b = a.copy()
    tr = trace(6.0)
    tr["t"] = tr["t"] + 3.0
    out_a = run(a, tr)
    out_b = run(b, tr)
    assert out_a == out_b
    assert a.estimate == b.estimate
    b.step(100.0, 5.0, 3.0, 0.005, True, 1.0)
    assert a.last_time != b.last_time


def test_mu_stays_physical_when_f_n_hardly_varies() -> None:
    # Force control at a constant 3 N with 0.2 N of noise on both axes for 2 minutes: noise
    # on the regressor drags a least-squares mu towards 0 (the default run's mu_hat went to
    # 0.02 before this was fixed); the robust detector keeps mu near its prior and still
    # predicts F_t at 3 N as well as the batch least-squares oracle.
    tr = trace(120.0, noise=0.2, seed=11)
    mon = robust()
    outs = run(mon, tr)
    assert not conditions(outs).any()
    m, c = mon.estimate
    assert 0.3 < m < 0.8
    h = np.c_[np.abs(tr["f_n"] + tr["nn"]), np.ones(tr["t"].size)]
    coef = np.linalg.lstsq(h, tr["f_t"] + tr["nt"], rcond=None)[0]
    assert abs((m * 3.0 + c) - (coef[0] * 3.0 + coef[1])) < 0.1


def test_bound_is_the_one_each_residual_is_judged_against() -> None:
    """`bound` = sigma_k * prediction_sigma(F_n) + the breakaway allowance, computed before
    the sample is learned from: a residual 1 % above it starts a pending BUNCHING, 1 %
    below it is NORMAL and learned from; nothing judged (no contact) gives NaN. (The
    pile-up test against the reference is set aside with a wide drift_margin.)"""
    p = MonitorParams(estimator="robust", drift_margin=5.0)
    tr = trace(6.0, noise=0.1)
    mon = RobustTaskMonitor(p)
    run(mon, tr)
    t, s = float(tr["t"][-1]), float(tr["s"][-1])
    for k, (factor, reason) in enumerate(((0.99, Reason.UPDATED), (1.01, Reason.ANOMALY))):
        probe = mon.copy()
        f_n = 3.0
        since = t + DT * (k + 1) - probe._t_restart
        expected = p.sigma_k * probe.prediction_sigma(f_n) + p.breakaway_allowance * math.exp(
            -since / p.breakaway_tau)
        mu, fc = probe.estimate
        f_hat = mu * f_n + fc
        out = probe.step(t + DT * (k + 1), f_hat + factor * expected, f_n, 0.005, True,
                         s + 0.00005)
        assert probe.bound == pytest.approx(expected, rel=1e-12)
        assert out.reason == reason and out.condition == Condition.NORMAL
    probe = mon.copy()
    probe.step(t + DT, 0.0, 0.0, 0.005, False, s + 0.00005)
    assert math.isnan(probe.bound)


def _engaging_cut(seed: int = 0) -> dict[str, np.ndarray]:
    """A position-mode cut that starts as the loop's stick-slipping cuts do: for 0.6 s
    after the first contact the blade chatters in place (s within +-0.1 mm, speed
    swinging +-2 mm/s, F_t swinging from -2 N to +7 N), then it breaks through and cuts
    steadily at 7 mm/s. Material 0.3 / 6 N at F_n 2 N: F_t 6.6 N, the prior says 5.1 N."""
    rng = np.random.default_rng(seed)
    tr = trace(6.0, speed=0.007, fn=2.0, seed=seed)
    engaging = tr["t"] < 0.6
    n = int(engaging.sum())
    tr["speed"][engaging] = rng.uniform(-0.002, 0.002, n)
    tr["s"] = np.where(engaging, 0.0001 * np.sin(2 * np.pi * tr["t"] / 0.07),
                       0.007 * (tr["t"] - 0.6))
    tr["f_t"] = 0.3 * np.abs(tr["f_n"]) + 6.0
    tr["f_t"][engaging] = 2.5 + 4.5 * np.sin(2 * np.pi * tr["t"][engaging] / 0.07)
    return tr


def test_the_chatter_of_first_engagement_is_neither_learned_nor_judged() -> None:
    """Development campaign seed 1, trial 6 in the loop: a sample learned at the bottom of
    the engagement's chatter set the prior-uncertain estimate to 1.5 N, the steady cut
    (6.4 N) then read as BUNCHING after each of 7 resumes and the cut never finished."""
    tr = _engaging_cut()
    mon = robust()
    outs = run(mon, tr)
    assert not conditions(outs).any()
    engaged = [o for o, s in zip(outs, tr["s"], strict=True) if s < 0.001]
    assert all(o.reason == Reason.RUN_IN and not o.updated for o in engaged)
    mu, fc = mon.estimate
    assert abs(mu * 2.0 + fc - 6.6) < 0.1
    # Without the run-in and without a breakaway allowance (which, decaying with travel,
    # also stays whole while the blade chatters in place after its first start), the
    # chatter is learned from: the livelock's cause.
    outs = run(robust(run_in=0.0, breakaway_allowance=0.0), tr)
    assert any(o.updated for o, s in zip(outs, tr["s"], strict=True) if s < 0.001)


def test_a_blade_blocked_from_its_first_contact_is_caught_during_the_run_in() -> None:
    # The blade meets an obstruction at once: it never advances, and the controller's push
    # raises F_t by 20 N/s. Only the full allowance applies during the run-in, not silence.
    tr = trace(3.0, speed=0.0)
    tr["f_t"] = tr["f_t"] + 20.0 * tr["t"]
    outs = run(robust(), tr)
    flagged = tr["t"][conditions(outs) == Condition.BUNCHING]
    assert flagged.size and flagged[0] < 1.0


def test_a_stick_slipping_bunching_is_flagged_though_its_slips_read_normal() -> None:
    """Development campaign seed 0, trial 3: in a bunching the blade stick-slips, F_t
    sticking 5 N above the prediction for 3 samples, then slipping 3 N below it for one.
    A strict run of `persistence` anomalous samples never forms; the tally does."""
    tr = trace(12.0)
    k = np.arange(tr["t"].size)
    bunching = tr["t"] >= 6.0
    tr["f_t"] = tr["f_t"] + np.where(bunching, np.where(k % 4 == 3, -3.0, 5.0), 0.0)
    cond = conditions(run(robust(), tr))
    assert not cond[~bunching].any()
    flagged = tr["t"][cond == Condition.BUNCHING]
    # 3 up and 1 down: 8 net counts after 14 samples (0.14 s).
    assert flagged.size and 6.0 <= flagged[0] <= 6.2


def stick_slip(tr: dict[str, np.ndarray], t0: float, stick: float, slip: float) -> None:
    """From t0 on, in cycles of 4 samples: the blade moves for 2 with F_t `slip` N off the
    prediction, then stalls for 2 (speed 0) with F_t `stick` N off it (in place)."""
    k = np.arange(tr["t"].size)
    on = tr["t"] >= t0
    stalled = on & (k % 4 >= 2)
    tr["speed"][stalled] = 0.0
    tr["s"] = np.cumsum(tr["speed"]) * DT
    tr["f_t"] = tr["f_t"] + np.where(on, np.where(stalled, stick, slip), 0.0)


def test_stalls_excused_by_static_friction_do_not_cancel_a_stick_slipping_bunching() -> None:
    """Development campaign seed 0, trial 3 (force control at 1.4 mm/s): through a bunching
    the blade stalls and surges, moving samples 5 N above the prediction, resting ones 2 N
    above it, above k sigma but under the rest bound (k sigma plus the static-friction
    allowance). Counted as normal, each stall cancelled a surge and the tally never
    reached its count; now the stalls hold it, and the surges alone flag it."""
    tr = trace(12.0)
    stick_slip(tr, 6.0, stick=2.0, slip=5.0)
    cond = conditions(run(robust(), tr))
    assert not cond[tr["t"] < 6.0].any()
    flagged = tr["t"][cond == Condition.BUNCHING]
    p = MonitorParams(estimator="robust").persistence
    # 2 counts per 4-sample cycle: the p-th surge sample is sample 2 p - 2 after 6.0 s.
    assert flagged.size and flagged[0] == pytest.approx(6.0 + (2 * p - 2) * DT, abs=0.6 * DT)


def test_a_normal_stick_slipping_cut_is_not_flagged() -> None:
    """The same stalls (2 N above the prediction, excused) between slips 2 N below it in a
    cut with no anomaly: the stalls hold only a pending BUNCHING, so against the slips'
    pending SLIDING they count as normal readings and nothing is flagged."""
    tr = trace(12.0)
    stick_slip(tr, 6.0, stick=2.0, slip=-2.0)
    assert not conditions(run(robust(), tr)).any()


def test_isolated_outliers_one_sample_in_three_are_not_a_condition() -> None:
    tr = trace(12.0)
    k = np.arange(tr["t"].size)
    tr["f_t"] = tr["f_t"] + np.where((tr["t"] >= 6.0) & (k % 3 == 0), 5.0, 0.0)
    assert not conditions(run(robust(), tr)).any()


@pytest.mark.parametrize("k", [1, 2, 3])
def test_the_tally_switches_kind_only_after_the_pending_count_has_run_out(k: int) -> None:
    """k BUNCHING samples, then a sustained slide: the first k - 1 sliding samples take the
    bunching's count down to 1, the k-th makes SLIDING pending, and it is flagged at the
    (k + persistence - 1)-th sliding sample, not earlier or later. (With release_time 0;
    by default the slide's first release_time after the last bunching reading holds the
    count, as a stall's release would, and the same tally follows.)"""
    tr = trace(12.0)
    i0 = int(np.searchsorted(tr["t"], 6.0))
    tr["f_t"][i0:i0 + k] += 5.0
    tr["f_t"][i0 + k:] -= 5.0
    p = MonitorParams(estimator="robust").persistence
    cond = conditions(run(robust(release_time=0.0), tr))
    flagged = np.flatnonzero(cond)
    assert flagged.size and cond[flagged[0]] == Condition.SLIDING
    assert flagged[0] - (i0 + k) + 1 == k + p - 1
    held = conditions(run(robust(), tr))
    flagged = np.flatnonzero(held)
    assert flagged.size and held[flagged[0]] == Condition.SLIDING
    assert abs(flagged[0] - (i0 + k) + 1 - (k + p - 1) - round(0.5 / DT)) <= 1


def test_every_output_reports_what_it_judged() -> None:
    """On every sample kind (no contact, run-in, rest, settling, pending, flagged, behind the
    front, learned): the residual is F_t minus the reported prediction, `updated` is set
    exactly on UPDATED samples, and the slope is a float (NaN while the window fills)."""
    tr = trace(30.0)
    tr["f_n"][:20] = 0.0  # no contact at first
    rest = (tr["t"] >= 8.0) & (tr["t"] < 9.0)
    tr["speed"][rest] = 0.0
    back = (tr["t"] >= 20.0) & (tr["t"] < 21.0)
    tr["speed"][back] = -0.003
    tr["s"] = np.cumsum(tr["speed"]) * DT
    tr["f_t"] = tr["f_t"] + 4.0 * ((tr["t"] >= 14.0) & (tr["t"] < 15.0))
    mon = robust()
    f_t = tr["f_t"] + tr["nt"]
    # Contact from |F_n| (no flag given), so the first samples are out of contact.
    outs = [mon.step(float(t), float(ft), float(fn), float(v), None, float(s))
            for t, ft, fn, v, s in zip(tr["t"], f_t, tr["f_n"] + tr["nn"], tr["speed"],
                                       tr["s"], strict=True)]
    seen = {o.reason for o in outs}
    assert {Reason.NO_CONTACT, Reason.RUN_IN, Reason.NOT_MOVING, Reason.SETTLING,
            Reason.ANOMALY, Reason.BEHIND_FRONT, Reason.UPDATED} <= seen
    assert (conditions(outs) == Condition.BUNCHING).any()
    for o, ft in zip(outs, f_t, strict=True):
        assert type(o.f_t_hat) is float and type(o.slope) is float
        assert o.residual == pytest.approx(ft - o.f_t_hat, abs=1e-12)
        assert o.updated == (o.reason == Reason.UPDATED)


def test_a_tension_cut_raises_nothing_until_it_tears_and_then_says_tearing() -> None:
    """The tension strategy (F_n < 0, the blade pulling the tape up): a normal cut is
    NORMAL throughout, and a loss of the cutting force reads TEARING, never SLIDING."""
    tr = trace(20.0, fn=-3.0)
    tr["f_t"] = MU * np.abs(tr["f_n"]) + FC
    cond = conditions(run(robust(), tr))
    assert not cond.any()
    torn = tr["t"] >= 12.0
    tr["f_t"] = np.where(torn, MU * np.abs(tr["f_n"]) + 0.2 * FC, tr["f_t"])
    cond = conditions(run(robust(), tr))
    assert not cond[~torn].any()
    assert set(cond[torn]) == {Condition.NORMAL, Condition.TEARING}
    # In compression the same loss is SLIDING.
    tr = trace(20.0)
    tr["f_t"] = np.where(torn, MU * np.abs(tr["f_n"]) + 0.2 * FC, tr["f_t"])
    assert set(conditions(run(robust(), tr))[torn]) == {Condition.NORMAL, Condition.SLIDING}


def test_an_update_that_would_make_f_c_negative_is_rejected_whole() -> None:
    """A material with no cutting resistance (F_c = 0) and mu = 0.3 under a nearly constant
    F_n: with mu held near its prior 0.56 the data ask for F̂_c < 0. Each such update is
    rejected whole (reason negative_estimate, both estimates kept), so neither estimate is
    ever negative."""
    tr = trace(20.0, noise=0.2)
    tr["f_t"] = 0.3 * np.abs(tr["f_n"])
    outs = run(robust(), tr)
    assert any(o.reason == Reason.NEGATIVE_ESTIMATE for o in outs)
    assert all(o.mu_hat >= 0.0 and o.fc_hat >= 0.0 for o in outs)
    for prev, o in zip(outs[:-1], outs[1:], strict=True):
        if o.reason == Reason.NEGATIVE_ESTIMATE:
            assert (o.mu_hat, o.fc_hat) == (prev.mu_hat, prev.fc_hat)


def test_an_update_that_would_make_mu_negative_holds_mu_and_lets_f_c_follow(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The seam's drift at its largest (F_c +1.4 N over 30 mm) while the force loop lets
    F_n sag by 1 N: F_t rises as F_n falls, and the data ask for mu < 0. The tracker holds
    mu (a consider update: same mu, F_c learns) and its prediction follows F_t to the end;
    the reference's negative updates are still rejected whole. Rejecting the tracker's too
    (the update holding mu replaced by the full one, as before) froze the prediction 1 N
    below F_t (independent set 4, development trace 164: 4 false BUNCHING)."""
    tr = trace(14.0, speed=0.003, fn=3.0, noise=0.1, seed=0)
    ramp = np.clip((tr["s"] - 0.005) / 0.03, 0.0, 1.0)
    tr["f_n"] = tr["f_n"] - 1.0 * ramp
    tr["f_t"] = MU * np.abs(tr["f_n"]) + FC + 1.4 * ramp

    def lag(outs: list) -> float:
        return float(tr["f_t"][-1] - outs[-1].f_t_hat)

    held = []

    def holding(*args: float) -> tuple[float, ...]:
        held.append(args[0])
        return kalman_update_holding_mu(*args)

    monkeypatch.setattr(robust_module, "kalman_update_holding_mu", holding)
    mon = robust()
    outs = run(mon, tr)
    assert len(held) > 10
    assert all(o.mu_hat >= 0.0 for o in outs) and mon.reference[0] >= 0.0
    assert abs(lag(outs)) < 0.1
    assert not conditions(outs).any()
    monkeypatch.setattr(robust_module, "kalman_update_holding_mu", kalman_update)
    frozen = run(robust(), tr)
    assert lag(frozen) > 0.8
    assert sum(o.reason is Reason.NEGATIVE_ESTIMATE for o in frozen) > 500


@pytest.mark.parametrize(("fn", "kind"), [(0.7, Condition.SLIDING),
                                          (-0.7, Condition.TEARING),
                                          (0.0, Condition.SLIDING)])
def test_table_one_sign_rule_holds_at_light_contact_and_at_exactly_zero(
        fn: float, kind: Condition) -> None:
    """A loss of the cutting force under a light touch (|F_n| 0.7 N, contact flag given):
    SLIDING for F_n > 0, TEARING for F_n < 0 (Table I's sign rule, with no margin on F_n),
    and at F_n exactly 0 (a clamped sensor) SLIDING: until session 12 it was neither, and
    the loss was learned as the material."""
    tr = trace(20.0, fn=fn, noise=0.0)
    tr["f_n"] = np.full_like(tr["t"], fn)
    lost = tr["t"] >= 12.0
    tr["f_t"] = np.where(lost, 0.2 * FC, MU * abs(fn) + FC)
    cond = conditions(run(robust(), tr))
    assert not cond[~lost].any()
    assert set(cond[lost]) == {Condition.NORMAL, kind}


def test_with_a_varying_normal_force_mu_and_fc_are_both_learned() -> None:
    """Force control with set-point excitation (F_n 3 +- 1.5 N at 0.3 Hz, the paper's
    proposed variation): the observability test passes, mu gets its process noise and no
    reversion to the prior, and the tracker finds mu 0.3 and F_c 5 N apart from the prior
    (0.56, 4 N), as batch least squares does on the same noisy samples (numpy.lstsq)."""
    tr = trace(40.0)
    tr["f_n"] = 3.0 + 1.5 * np.sin(2 * np.pi * 0.3 * tr["t"])
    tr["f_t"] = 0.3 * np.abs(tr["f_n"]) + 5.0
    mon = robust()
    assert not conditions(run(mon, tr)).any()
    h = np.c_[np.abs(tr["f_n"] + tr["nn"]), np.ones(tr["t"].size)]
    mu_ls, fc_ls = np.linalg.lstsq(h, tr["f_t"] + tr["nt"], rcond=None)[0]
    mu, fc = mon.estimate
    assert abs(mu - mu_ls) < 0.05 and abs(fc - fc_ls) < 0.15


def _stick_slip(cycles: int, *, slip_drop: float = 4.0) -> dict[str, np.ndarray]:
    """8 s of a normal cut at 1 mm/s, then a stick-slipping bunching under slow force
    control: per cycle the blade sticks 0.25 s at rest while F_t climbs from 1.5 to 5 N
    above the prediction (over the 4.3 N rest bound for its last 5 samples only), then slips
    0.15 s forward at 6 mm/s with F_t `slip_drop` N below it."""
    tr = trace(8.0, speed=0.001)
    t0, s0 = float(tr["t"][-1]), float(tr["s"][-1])
    stick, slip = np.linspace(1.5, 5.0, 25), np.ones(15)
    v = np.concatenate([np.concatenate([np.zeros(25), np.full(15, 0.006)])] * cycles)
    extra = np.concatenate([np.concatenate([stick, -slip_drop * slip])] * cycles)
    t = t0 + DT * np.arange(1, v.size + 1)
    s = s0 + np.cumsum(v) * DT
    f_n = 3.0 + 0.05 * np.sin(2 * np.pi * t / 5.0)
    rng = np.random.default_rng(11)
    for key, new in (("t", t), ("f_n", f_n), ("speed", v), ("s", s),
                     ("f_t", MU * f_n + FC + extra),
                     ("nt", rng.normal(0, 0.1, t.size)), ("nn", rng.normal(0, 0.1, t.size))):
        tr[key] = np.concatenate([tr[key], new])
    return tr


def test_the_slips_of_a_stick_slipping_bunching_are_its_release_not_sliding() -> None:
    """Evaluation seed 11, trial 3 (in the loop; slow force control): in a bunching the
    blade stuck while F_t climbed 5-8 N above the prediction, then jumped forward with F_t
    4-6 N below it; the slips read as SLIDING took the bunching's count down, the pending
    kind swung between the two, and neither was ever flagged."""
    tr = _stick_slip(8)
    cond = conditions(run(robust(), tr))
    assert not cond[tr["t"] <= 8.0].any()
    assert Condition.BUNCHING in cond[tr["t"] > 8.0]
    assert Condition.SLIDING not in cond
    # Without the hold (a slip is sliding however soon after the stall) the bunching is
    # never flagged as one.
    assert Condition.BUNCHING not in conditions(run(robust(release_time=0.0), tr))


def test_a_slip_longer_after_the_last_bunching_reading_than_release_time_is_sliding() -> None:
    """The hold lasts release_time after the last BUNCHING reading: a real slip that
    follows a pending bunching (here: two stall cycles, then 2 s of a 4 N drop at speed)
    is flagged SLIDING once it has outlasted it."""
    tr = _stick_slip(2)
    t_stall = float(tr["t"][tr["speed"] == 0.0][-1])  # the last BUNCHING reading's time
    t_end, s_end = float(tr["t"][-1]), float(tr["s"][-1])
    t = t_end + DT * np.arange(1, 201)
    s = s_end + 0.006 * (t - t_end)
    f_n = 3.0 + 0.05 * np.sin(2 * np.pi * t / 5.0)
    for key, new in (("t", t), ("f_n", f_n), ("speed", np.full(t.size, 0.006)), ("s", s),
                     ("f_t", MU * f_n + FC - 4.0), ("nt", np.zeros(t.size)),
                     ("nn", np.zeros(t.size))):
        tr[key] = np.concatenate([tr[key], new])
    cond = conditions(run(robust(), tr))
    sliding = tr["t"][cond == Condition.SLIDING]
    # Held for release_time (0.5 s), then the count unwinds and SLIDING builds (8 + 8
    # samples).
    assert sliding.size and t_stall + 0.5 < sliding[0] < t_stall + 0.5 + 0.2


def _step_without_flag(mon: RobustTaskMonitor, tr: dict[str, np.ndarray]) -> list:
    """Step over the noisy trace with no contact flag: the monitor decides contact."""
    return [mon.step(float(tr["t"][i]), float(tr["f_t"][i] + tr["nt"][i]),
                     float(tr["f_n"][i] + tr["nn"][i]), float(tr["speed"][i]), None,
                     float(tr["s"][i])) for i in range(tr["t"].size)]


def test_a_cut_at_near_zero_normal_force_is_still_in_contact_and_judged() -> None:
    # A shallow position-mode cut: after 3 s at F_n 3 N the tape is met at F_n 0.3 N, below
    # contact_threshold, while F_t stays at F_c (evaluation seed 17, trial 4, cut at
    # F_t ~ 4.5 N with |F_n| ~ 0.3 N). A +3 N pile-up at 10 s there must be flagged.
    tr = trace(14.0, noise=0.05)
    shallow = tr["t"] >= 3.0
    tr["f_n"][shallow] = 0.3
    tr["f_t"] = MU * np.abs(tr["f_n"]) + FC + 3.0 * ((tr["t"] >= 10.0) & (tr["t"] < 12.0))
    outs = _step_without_flag(robust(), tr)
    cond = conditions(outs)
    assert not cond[tr["t"] < 10.0].any()
    flagged = tr["t"][cond == Condition.BUNCHING]
    assert flagged.size and 10.0 <= flagged[0] <= 10.2
    i = int(np.searchsorted(tr["t"], 8.0))
    assert outs[i].reason == Reason.UPDATED  # cutting at 0.3 N is learned from
    # The |F_n| rule alone (resistance_contact above any F_t) reads it as no contact.
    blind = _step_without_flag(robust(resistance_contact=1000.0), tr)
    assert blind[i].reason == Reason.NO_CONTACT
    assert not conditions(blind).any()


def test_cutting_resistance_means_contact_only_once_the_cut_has_begun() -> None:
    # Free motion before the first contact: F_t 2 N (a tool drag, say) with F_n ~ 0 is not
    # contact, so the run-in does not start in free space; F_n >= 0.5 N still is.
    p = MonitorParams(estimator="robust")
    mon = RobustTaskMonitor(p)
    out = mon.step(0.01, 2.0, 0.0, 0.004, None, 0.0)
    assert out.reason == Reason.NO_CONTACT and math.isnan(mon._run_in_end)
    out = mon.step(0.02, 2.0, p.contact_threshold, 0.004, None, 1e-4)
    assert out.reason != Reason.NO_CONTACT
    # Once begun: exactly resistance_contact is contact, just below it is not.
    assert mon.step(0.03, p.resistance_contact, 0.0, 0.004, None, 2e-4).reason \
        != Reason.NO_CONTACT
    below = math.nextafter(p.resistance_contact, 0.0)
    assert mon.step(0.04, below, 0.0, 0.004, None, 3e-4).reason == Reason.NO_CONTACT
    # A caller's contact flag still decides alone.
    assert mon.step(0.05, 5.0, 0.0, 0.004, False, 4e-4).reason == Reason.NO_CONTACT


def _lift_off(fn0: float, *, lift_time: float, noise: float = 0.1) -> dict[str, np.ndarray]:
    """A 20 s cut at |F_n| = |fn0|, then, still moving, the blade lifted out of the tape:
    |F_n| falls linearly to 0 over lift_time from t = 20 s and F_c shrinks with it
    (the blade's engagement goes), contact flagged until |F_n| reaches 0."""
    tr = trace(20.0 + lift_time, fn=fn0, noise=noise)
    frac = np.clip(1.0 - (tr["t"] - 20.0) / lift_time, 0.0, 1.0)
    tr["f_n"] = tr["f_n"] * frac
    tr["f_t"] = MU * np.abs(tr["f_n"]) + FC * frac
    return tr


@pytest.mark.parametrize(("fn0", "lift_time"), [(3.0, 0.2), (3.0, 0.35), (-3.0, 0.3)])
def test_a_lift_off_while_moving_is_not_a_slip_or_a_tear(fn0: float, lift_time: float) -> None:
    # Independent generator set 3 ends 20 % of its cuts this way; 30 of the detector's 32
    # false alarms there were SLIDING/TEARING in the last 0.2 s of contact. (Slower
    # lift-offs under more noise are still missed: README, Known limitations.)
    tr = _lift_off(fn0, lift_time=lift_time)
    outs = run(robust(), tr)
    assert not conditions(outs).any()
    lifting = [o.reason for o, t in zip(outs, tr["t"], strict=True) if t >= 20.0]
    assert Reason.LIFTING in lifting
    # Without the rule (the paper's monitor here) the same lift-off is flagged.
    paper_cond = conditions(run(paper(), tr))
    assert (paper_cond[tr["t"] >= 20.0] != Condition.NORMAL).any()


@pytest.mark.parametrize("fn0", [3.0, -3.0])
def test_a_slip_or_tear_that_steps_the_normal_force_down_is_still_flagged_at_once(
        fn0: float) -> None:
    # A tear releases part of the tension at once (the contact plant: -3 N to -1.2 N in one
    # sample); a slip can drop |F_n| too. A step is not a lift-off: flagged as quickly as
    # with |F_n| unchanged.
    def flag_time(step: bool) -> float:
        tr = trace(16.0, fn=fn0)
        lost = tr["t"] >= 12.0
        if step:
            tr["f_n"] = np.where(lost, 0.4 * tr["f_n"], tr["f_n"])
        tr["f_t"] = MU * np.abs(tr["f_n"]) + np.where(lost, 0.1 * FC, FC)
        cond = conditions(run(robust(), tr))
        kind = Condition.SLIDING if fn0 > 0 else Condition.TEARING
        assert not cond[~lost].any()
        return float(tr["t"][np.argmax(cond == kind)])

    assert 12.0 < flag_time(step=True) == flag_time(step=False) <= 12.15


def test_a_noise_sample_in_free_space_does_not_use_up_the_run_in() -> None:
    # No contact flag: one free-space sample over contact_threshold, an alignment move of
    # 4 mm in the air, then a touchdown while moving (F_n and F_t ramping up over 0.3 s)
    # and a steady cut. The run-in must begin at the touchdown, not at the noise sample
    # (independent set 3 without its contact flag: learned at the touchdown, F̂_c went to
    # 0 and the rest of the cut read BUNCHING).
    t = np.arange(1, 1501) * DT
    speed = np.where(t < 0.8, 0.0, 0.004)
    s = np.cumsum(speed) * DT
    ramp = np.clip((t - 2.0) / 0.3, 0.0, 1.0)
    f_n = 3.0 * ramp
    f_n[49] = 0.6  # the noise sample, at rest in free space
    f_t = (MU * 3.0 + FC) * ramp
    mon = robust()
    outs = [mon.step(float(a), float(b), float(c), float(d), None, float(e))
            for a, b, c, d, e in zip(t, f_t, f_n, speed, s, strict=True)]
    assert not conditions(outs).any()
    touchdown = int(np.searchsorted(t, 2.0)) + 10  # F_n above contact_threshold by then
    assert outs[touchdown].reason == Reason.RUN_IN
    assert outs[-1].reason == Reason.UPDATED
    assert abs(outs[-1].f_t_hat - (MU * 3.0 + FC)) < 0.3


def test_a_tear_under_a_rippling_force_loop_is_not_read_as_a_lift_off() -> None:
    # The normal force under force control ripples more than the sensor's noise on F_t
    # (here 0.25 N against 0.05 N). A tear that steps |F_n| down must be flagged as fast
    # as one that does not: with F_t's noise standing in for F_n's, a ripple after the
    # step made a third "drop", and the tear of evaluation seed 14's trial 17 was read as
    # a lift-off (flagged two samples late; replayed, missed).
    for seed in range(10):
        times = []
        for step in (True, False):
            tr = trace(16.0, fn=-3.0, noise=0.05, seed=seed)
            tr["nn"] = np.random.default_rng(100 + seed).normal(0.0, 0.25, tr["t"].size)
            lost = tr["t"] >= 12.0
            if step:
                tr["f_n"] = np.where(lost, 0.6 * tr["f_n"], tr["f_n"])
            tr["f_t"] = MU * np.abs(tr["f_n"]) + np.where(lost, 0.1 * FC, FC)
            cond = conditions(run(robust(), tr))
            assert not cond[~lost].any()
            times.append(float(tr["t"][np.argmax(cond == Condition.TEARING)]))
        assert 12.0 < times[0] == times[1] <= 12.15, (seed, times)


@pytest.mark.parametrize("k", [7, 8])
def test_a_first_contact_shorter_than_persistence_restarts_the_run_in(k: int) -> None:
    # k contact samples at rest (persistence 8), contact lost, 2 mm of travel in the air,
    # then contact again: the run-in starts again only after a first contact shorter than
    # persistence samples.
    p = MonitorParams(estimator="robust")
    assert p.persistence == 8
    mon = RobustTaskMonitor(p)
    t = 0.0
    for _ in range(k):
        t += DT
        mon.step(t, 0.0, 3.0, 0.0, None, 0.0)
    for i in range(1, 11):
        t += DT
        assert mon.step(t, 0.0, 0.0, 0.002, None, 2e-4 * i).reason == Reason.NO_CONTACT
    t += DT
    out = mon.step(t, 5.5, 3.0, 0.002, None, 2.2e-3)
    assert (out.reason == Reason.RUN_IN) == (k < p.persistence)


def _slow_restart(seed: int = 0, spikes: bool = False) -> dict[str, np.ndarray]:
    """A slow cut (1 mm/s) that stops for 1.5 s and starts again: its static-friction peak
    (+2.5 N, then decaying over 0.2 mm) comes once the blade has taken up 0.3 mm of the
    tape's give, 0.3 s after the restart, when a breakaway decaying in time (tau 0.1 s)
    would be down to 5 % (independent set 4's slow restarts). With `spikes`, the speed at
    rest has single-sample spikes of 0.6 mm/s while the position stands still (an encoder's
    differentiated speed)."""
    tr = trace(8.0, speed=0.001, fn=3.0, noise=0.05, seed=seed)
    t = tr["t"]
    rest = (t >= 3.0) & (t < 4.5)
    tr["speed"][rest] = 0.0
    if spikes:
        tr["speed"][rest & (np.arange(t.size) % 17 == 0)] = 0.0006
    tr["s"] = np.cumsum(np.where(rest, 0.0, 0.001)) * DT
    s_restart = float(tr["s"][np.argmax(t >= 4.5)])
    travel = np.clip(tr["s"] - s_restart - 0.0003, 0.0, None)
    peak = np.where((t >= 4.5) & (tr["s"] - s_restart >= 0.0003), 2.5 * np.exp(-travel / 0.0002),
                    0.0)
    tr["f_t"] = tr["f_t"] + peak
    return tr


@pytest.mark.parametrize("spikes", [False, True])
def test_a_slow_restart_breakaway_decays_with_travel_not_only_time(spikes: bool) -> None:
    """The allowance decays with time or travel since the restart, whichever is slower:
    the slow restart's late peak is excused; with the time decay alone (breakaway_length
    ~0) it reads as BUNCHING. Speed spikes at rest, which each read as a restart, do not
    use the allowance up: the blade has not travelled."""
    tr = _slow_restart(spikes=spikes)
    assert not conditions(run(robust(), tr)).any()
    assert (conditions(run(robust(breakaway_length=1e-9), tr)) == Condition.BUNCHING).any()


def _short_stop(jitter: bool, hold: int = 1) -> dict[str, np.ndarray]:
    """A cut at 5 mm/s that stops for 0.25 s (just over rest_time) and starts again with a
    breakaway of +2.5 N decaying over 0.15 s. With `jitter`, the encoder's position jumps
    20 um ahead for one sample in the middle of the stop (position noise of a few um per
    sample, independent set 4), which alone reads as the blade advancing; with `hold` > 1 it
    stays ahead for that many samples, each of which then reads as advancing."""
    tr = trace(6.0, speed=0.005, noise=0.05, seed=2)
    t = tr["t"]
    stop = (t >= 3.0) & (t < 3.25)
    tr["speed"][stop] = 0.0
    tr["s"] = np.cumsum(np.where(stop, 0.0, 0.005)) * DT
    if jitter:
        j = int(np.argmax(t >= 3.12))
        tr["s"][j:j + hold] += 2e-5
    tr["f_t"] = tr["f_t"] + np.where(t >= 3.25, 2.5 * np.exp(-(t - 3.25) / 0.15), 0.0)
    return tr


@pytest.mark.parametrize("jitter", [False, True])
def test_one_sample_of_position_jitter_does_not_end_a_rest(jitter: bool) -> None:
    """A rest ends only when the blade has advanced over _MOTION_SPAN successive samples: a
    single jittered position sample in the middle of a 0.25 s stop used to end the rest,
    so the real restart 0.13 s later followed no rest of rest_time, earned no breakaway
    allowance, and its static-friction peak read as BUNCHING (independent set 4: 12 false
    alarms within 0.5 s of a restart on the development seeds). Oracle: the restart is
    where the stop ends, with or without the jitter; and without the allowance the peak
    does read as BUNCHING, so the trace tests something."""
    tr = _short_stop(jitter)
    mon = robust()
    outs = run(mon, tr)
    assert not conditions(outs).any()
    assert 3.25 <= mon._t_restart <= 3.25 + 4 * DT  # the restart, not the jitter
    assert (conditions(run(robust(breakaway_allowance=0.0), tr)) == Condition.BUNCHING).any()


@pytest.mark.parametrize("hold", [2, 3, 4])
def test_a_rest_ends_after_four_samples_advancing_and_not_before(hold: int) -> None:
    """The boundary of the rest's end: two or three samples of jitter inside the stop leave
    the rest running (the real restart gets its allowance, nothing flagged); four end it, so
    the restart 0.09 s later follows a stop shorter than rest_time, earns no allowance, and
    its peak reads as BUNCHING (the defined meaning of 40 ms of advance: motion)."""
    flagged = (conditions(run(robust(), _short_stop(True, hold))) == Condition.BUNCHING).any()
    assert flagged == (hold >= 4)


@pytest.mark.parametrize(("speed", "noise"), [(0.00035, 4e-6), (0.0005, 1e-5)])
def test_a_slow_cut_with_position_noise_is_no_train_of_restarts(speed: float,
                                                                 noise: float) -> None:
    """A steady cut just above slow_motion_threshold whose encoder position scatters by a
    few um: the 40 ms advance test fails now and then, in runs of one to three samples.
    Such blips must not add up to rests of rest_time, or every later advance would be a
    restart with its full allowance and SETTLING, and a bunching there went unflagged (an
    independent review of session 12's first version: 30-52 restarts in 30 s and a 2 N
    bunching missed at 0.35 mm/s). Oracle: no restart after the cut's first second, and the
    bunching is flagged within its 2 s."""
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 30.0, DT) + DT
    f_n = 3.0 + 0.05 * np.sin(2 * np.pi * t / 5.0)
    s = speed * t + rng.normal(0.0, noise, t.size)
    v = np.r_[speed, np.diff(s) / DT]
    bunch = (t > 20.0) & (t < 22.0)
    f_t = MU * f_n + FC + rng.normal(0.0, 0.05, t.size) + np.where(bunch, 2.0, 0.0)
    mon = robust()
    restarts, cond = [], []
    for i in range(t.size):
        out = mon.step(float(t[i]), float(f_t[i]), float(f_n[i]), float(v[i]), True,
                       float(s[i]))
        restarts.append(mon._t_restart)
        cond.append(int(out.condition))
    assert len(set(restarts[100:])) == 1 and restarts[100] < 1.0
    assert (np.array(cond)[bunch] == Condition.BUNCHING).any()


def test_the_first_motion_of_a_cut_is_a_restart_from_rest() -> None:
    """The blade starts at rest: its first advance is a restart, so while the breakaway
    settles nothing is learned (reason SETTLING) and a static-friction peak at the very
    start (run_in = 0) is not learned into the prior-wide estimate. Oracle: the estimate
    at the end of the peak is still the prior exactly; learning any of the peak's samples
    would have raised F̂_c by a good part of its 2.5 N."""
    p = MonitorParams()
    tr = trace(4.0, noise=0.05, seed=4)
    t = tr["t"]
    tr["f_t"] = tr["f_t"] + 2.5 * np.exp(-(t - t[0]) / 0.05)
    mon = robust(run_in=0.0)
    outs = run(mon, tr)
    assert all(o.reason == Reason.SETTLING and not o.updated for o in outs[:5])
    assert (outs[4].mu_hat, outs[4].fc_hat) == (p.mu0, p.fc0)


def test_the_breakaway_allowance_is_the_slower_of_its_time_and_travel_decays() -> None:
    """`bound` against the analytic allowance A exp(-min(dt / tau, ds / L)) after a
    restart, at a slow and at a fast speed (the travel and the time decay bind). The
    restart is the first sample whose position has advanced by slow_motion_threshold
    times the motion test's span (4 sample intervals) since the rest."""
    p = MonitorParams(estimator="robust", drift_margin=5.0)
    for speed in (0.0005, 0.008):
        mon = RobustTaskMonitor(p)
        run(mon, trace(4.0, speed=0.004, noise=0.05))
        s0 = mon.front
        mu, fc = mon.estimate
        for k in range(50):  # 0.5 s at rest, longer than rest_time
            mon.step(4.01 + k * DT, mu * 3.0 + fc, 3.0, 0.0, True, s0)
        t0 = 4.01 + 49 * DT
        k_restart = math.ceil(4 * p.slow_motion_threshold / speed - 1e-9)
        checked = 0
        for k in range(1, 30):
            t, s = t0 + k * DT, s0 + speed * k * DT
            mon.step(t, mu * 3.0 + fc, 3.0, speed, True, s)
            if k < k_restart:
                continue
            elapsed = min((k - k_restart) * DT / p.breakaway_tau,
                          speed * (k - k_restart) * DT / p.breakaway_length)
            want = p.sigma_k * mon.prediction_sigma(3.0) + p.breakaway_allowance * math.exp(
                -elapsed)
            assert mon.bound == pytest.approx(want, rel=1e-9), (speed, k)
            checked += 1
        assert checked > 20


def _stall(climb: float, duration: float, seed: int = 0) -> dict[str, np.ndarray]:
    """A cut at 4 mm/s that stops at 3 s; from then F_t rises by `climb` N over `duration`
    s and stays there while the blade stands still (an obstruction if it climbs for long,
    static friction holding a force if it does not climb)."""
    tr = trace(7.0, speed=0.004, fn=3.0, noise=0.05, seed=seed)
    t = tr["t"]
    stopped = t >= 3.0
    tr["speed"][stopped] = 0.0
    tr["s"] = np.cumsum(tr["speed"]) * DT
    rise = climb * np.clip((t - 3.0) / duration, 0.0, 1.0)
    tr["f_t"] = tr["f_t"] + np.where(stopped, rise, 0.0)
    return tr


def _blocked_from_the_start(climb: float, duration: float) -> dict[str, np.ndarray]:
    """A blade in contact from the first sample that never moves (still in the run-in):
    F_t at the material's 5.5 N for 0.5 s, then up by `climb` N over `duration` s, held."""
    tr = trace(4.0, speed=0.0, fn=3.0, noise=0.05)
    rise = climb * np.clip((tr["t"] - 0.5) / duration, 0.0, 1.0)
    tr["f_t"] = tr["f_t"] + rise
    return tr


def test_a_blade_blocked_in_the_run_in_whose_force_keeps_climbing_is_bunching() -> None:
    """Independent set 5 (development seeds): 9 of 14 missed obstructions blocked the blade
    within its first millimetre, where only a residual above the prior-wide bound counted
    (sigma_k sigma + the allowance, 16.5 N here), and F_t climbed to 9-19 N. The climbing
    stall test of the rest branch now applies in the run-in too: a climb to 15.5 N over 2 s
    is BUNCHING while F_t is still under that bound; the same excess reached in 0.15 s and
    held (static friction holding a force) is not, nor is a held force under it."""
    mon = robust()
    climbing = run(mon, _blocked_from_the_start(10.0, 2.0))
    assert all(o.reason in (Reason.RUN_IN, Reason.ANOMALY) for o in climbing)
    cond = conditions(climbing)
    assert (cond == Condition.BUNCHING).any()
    k = int(np.argmax(cond == Condition.BUNCHING))
    # Flagged under the run-in's bound: only the climb test can have done it.
    assert climbing[k].residual < mon.bound
    assert not conditions(run(robust(), _blocked_from_the_start(10.0, 0.15))).any()
    assert not conditions(run(robust(), _blocked_from_the_start(4.0, 2.0))).any()
    # A blade that moves (0.4 mm/s, still inside its 1 mm run-in after 2.5 s) is no stall:
    # a slow cut builds force as it takes up the tape's give, and is judged by the bound.
    slow = _blocked_from_the_start(10.0, 2.0)
    slow["speed"][:] = 0.0004
    slow["s"] = np.cumsum(slow["speed"]) * DT
    slow["t"], slow["f_t"] = slow["t"][:250], slow["f_t"][:250]
    for key in ("f_n", "speed", "s", "nt", "nn"):
        slow[key] = slow[key][:250]
    assert all(o.reason is not Reason.ANOMALY for o in run(robust(), slow))


def test_a_stall_whose_force_keeps_climbing_is_bunching_within_the_rest_allowance() -> None:
    """At rest, an excess above sigma_k sigma that climbs steadily (here to 2.7 N over 2 s,
    under the rest bound of sigma_k sigma plus the 3 N allowance, about 4.2 N) is an
    obstruction: BUNCHING once it passes sigma_k sigma (about 1.2 N, 0.9 s into the climb).
    The same excess reached within 0.15 s and then held (static friction) is not; neither
    is a stop where F_t relaxes; nor, without the climb test, the climbing stall."""
    climbing = conditions(run(robust(), _stall(2.7, 2.0)))
    assert (climbing == Condition.BUNCHING).any()
    first = np.argmax(climbing == Condition.BUNCHING) * DT + DT
    assert 3.8 <= first <= 4.6, first
    assert not conditions(run(robust(), _stall(2.7, 0.15))).any()
    assert not conditions(run(robust(), _stall(-0.5, 0.3))).any()
    # A noiseless sensor whose reading creeps up at rest by 0.4 N/s (drift, the arm settling),
    # already 1.5 N above the prediction: steady, but 0.04 N per block, under the 0.1 N floor.
    creep = trace(7.0, speed=0.004, fn=3.0, noise=0.0)
    creep["nt"][:] = 0.0
    creep["nn"][:] = 0.0
    t = creep["t"]
    creep["speed"][t >= 3.0] = 0.0
    creep["s"] = np.cumsum(creep["speed"]) * DT
    creep["f_t"] = creep["f_t"] + np.where(t >= 3.0, 1.5 + 0.4 * (t - 3.0), 0.0)
    assert not conditions(run(robust(), creep)).any()


def _learned_on_a_loss(loss_s: float, duration: float) -> dict[str, np.ndarray]:
    """A cut at 5 mm/s into a tape that takes 8 N at F_n = 3 N, whose first `loss_s` s
    are a loss (F_t 3 N: above the floor, 1.55 N, and learnable above fc_min, so the young
    estimate learns it as the material)."""
    tr = trace(duration, speed=0.005, fn=3.0, noise=0.05)
    tr["f_t"] = np.where(tr["t"] < loss_s, 3.0, tr["f_t"] + 2.5)
    return tr


def _relearns_by_the_rule(outs: list, s: np.ndarray) -> list[int]:
    """The samples on which the documented rule relearns, recounted from the outputs: the
    front's advance (fresh tape; every sample here is in contact and the blade moves
    forward whenever it advances) summed over learned samples (`updated`) and over refused
    ones (an anomaly reading, or the relearning sample itself) since the first contact or
    the last relearn; relearn where refused > relearn_length and > relearn_ratio x
    learned."""
    p = MonitorParams()
    ds = np.diff(np.maximum.accumulate(s), prepend=s[0])
    learned = refused = 0.0
    due = []
    for k, o in enumerate(outs):
        if o.updated:
            learned += ds[k]
        elif o.reason in (Reason.ANOMALY, Reason.RELEARNED):
            refused += ds[k]
            if refused > p.relearn_length and refused > p.relearn_ratio * learned:
                due.append(k)
                learned = refused = 0.0
    return due


def test_an_estimate_learned_on_a_loss_relearns_once_it_has_refused_ten_times_as_much():
    """Set 4's trace 153 by hand: the estimate learns the first 1.5 s of a loss (F_t 3 N
    against the tape's 8 N) as the material, so the tape after reads BUNCHING. Once the
    tape refused passes relearn_length and relearn_ratio (10) times the tape learned from,
    both filters restart from the prior and learn the tape: NORMAL to the end, on exactly
    the sample the rule gives. Without the rule (relearn_length 100 m) it reads BUNCHING to
    the end."""
    tr = _learned_on_a_loss(1.5, 14.0)
    outs = run(robust(), tr)
    cond = conditions(outs)
    relearned = [k for k, o in enumerate(outs) if o.reason is Reason.RELEARNED]
    assert len(relearned) == 1
    assert relearned == _relearns_by_the_rule(outs, tr["s"])
    # The relearning sample reports the old estimate's prediction and residual, learns
    # nothing, and the next (normal) sample is learned from the prior, nothing pending.
    k = relearned[0]
    before, at, after = outs[k - 1], outs[k], outs[k + 1]
    f_n = float(tr["f_n"][k] + tr["nn"][k])
    assert at.f_t_hat == pytest.approx(before.mu_hat * abs(f_n) + before.fc_hat, rel=1e-12)
    assert at.residual == pytest.approx(float(tr["f_t"][k] + tr["nt"][k]) - at.f_t_hat)
    assert math.isfinite(at.slope) and at.updated is False and at.condition is Condition.NORMAL
    assert after.updated is True and after.reason is Reason.UPDATED
    assert (cond[: relearned[0]] == Condition.BUNCHING).any()
    assert not cond[relearned[0] + 200:].any()
    assert outs[-1].f_t_hat == pytest.approx(MU * 3.0 + FC + 2.5, abs=0.2)
    never = conditions(run(robust(relearn_length=100.0), tr))
    assert (never[-100:] == Condition.BUNCHING).all()


def test_a_real_anomaly_on_an_estimate_learned_on_more_is_not_relearned():
    """A 4 N bunching over 40 mm after 60 mm of normal cut: refused 40 mm < 10 x 60 mm, so
    it stays flagged to its end and is not learned. The same bunching 5 mm into a cut,
    after 3 mm learned, is relearned 28.5 mm into it (the rule's cost): its last 11.5 mm
    are learned, its end then reads SLIDING for 23 s, until the refused tape passes ten
    times that, and the tape is relearned; both on exactly the samples the rule gives."""
    tr = trace(24.0, speed=0.005, fn=3.0, noise=0.05)
    tr["f_t"] = tr["f_t"] + np.where((tr["t"] >= 12.0) & (tr["t"] < 20.0), 4.0, 0.0)
    outs = run(robust(), tr)
    during = (tr["t"] >= 12.2) & (tr["t"] < 20.0)
    assert (conditions(outs)[during] == Condition.BUNCHING).all()
    assert not any(o.reason is Reason.RELEARNED for o in outs)
    early = trace(40.0, speed=0.005, fn=3.0, noise=0.05)
    early["f_t"] = early["f_t"] + np.where((early["t"] >= 1.0) & (early["t"] < 9.0), 4.0, 0.0)
    outs = run(robust(), early)
    relearned = [k for k, o in enumerate(outs) if o.reason is Reason.RELEARNED]
    assert len(relearned) == 2
    assert relearned == _relearns_by_the_rule(outs, early["s"])
    cond = conditions(outs)
    assert (cond[(early["t"] > 9.5) & (early["t"] < early["t"][relearned[1]])]
            == Condition.SLIDING).all()
    assert not cond[relearned[1] + 200:].any()


def test_fresh_tape_is_the_front_s_advance_not_each_forward_stroke_of_a_chatter() -> None:
    """A 4 N bunching from 2 s (1 mm learned) during which the blade stick-slips at its
    front (net 1 mm/s, +-0.12 mm at 5 Hz: each retreat shallower than a back-off). The
    refused tape is the front's advance, so the relearning comes on exactly the sample the
    rule gives with the front's advance, ~10 mm into the bunching. Counting each forward
    stroke (the review's finding, older code) relearned after about half that."""
    rng = np.random.default_rng(0)
    t = np.arange(1, 2501) * DT
    s = 0.001 * t + np.where(t >= 2.0, 0.00012 * np.sin(2 * np.pi * 5 * (t - 2.0)), 0.0)
    v = np.gradient(s, DT)
    fn = 3.0 + 0.05 * np.sin(2 * np.pi * t / 5) + rng.normal(0, 0.05, t.size)
    ft = MU * fn + FC + np.where(t >= 2.0, 4.0, 0.0) + rng.normal(0, 0.05, t.size)
    mon = robust()
    outs = [mon.step(float(t[i]), float(ft[i]), float(fn[i]), float(v[i]), True, float(s[i]))
            for i in range(t.size)]
    relearned = [k for k, o in enumerate(outs) if o.reason is Reason.RELEARNED]
    assert relearned and relearned[:1] == _relearns_by_the_rule(outs, s)[:1]
    front = np.maximum.accumulate(s)
    into = front[relearned[0]] - front[int(round(2.0 / DT)) - 1]
    assert 0.009 < into < 0.012


def test_the_tail_of_a_loss_from_the_first_contact_is_not_learned() -> None:
    """A slip from the first contact (F_t at 15 % of the tape's) whose end climbs back to
    the tape over 0.5 s, under force control with usable F_n variation. The estimate is
    still the prior's, so the climb re-enters the wide bound early and the flag ends there;
    settle_length (1 mm) keeps the rest of the climb out of the filters, and the cut after
    reads NORMAL. Learning it (settle_length 0) took F̂_c down, and the cut after read
    BUNCHING until a relearning (independent set 4, seeds 11000-11299, trace 11270)."""
    tr = trace(12.0, speed=0.003, fn=3.0, noise=0.1, seed=0)
    tr["f_n"] = tr["f_n"] + 0.6 * np.sin(2 * np.pi * tr["t"] / 3.0)
    t = tr["t"]
    end = 2.2  # s; the slip runs from 0.2 s, inside the run-in
    level = np.where((t >= 0.2) & (t < end), 0.15, 1.0)
    climb = (t >= end) & (t < end + 0.5)
    level = np.where(climb, 0.15 + 0.85 * (t - end) / 0.5, level)
    tr["f_t"] = (MU * np.abs(tr["f_n"]) + FC) * level
    after = t >= end + 0.5
    outs = run(robust(), tr)
    cond = conditions(outs)
    assert (cond[(t > 0.5) & (t < end)] == Condition.SLIDING).mean() > 0.8  # flagged
    assert not cond[after].any()
    assert not any(o.reason is Reason.RELEARNED for o in outs)
    learned = conditions(run(robust(settle_length=0.0), tr))
    assert (learned[after] == Condition.BUNCHING).sum() > 50
