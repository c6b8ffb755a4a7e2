"""The operator's plan against hand-computed timelines and its own kinematics (written against
the survivors of `.ci/mutation systems/operator_plan.py`).

Oracles: the smooth move against a numerical integral of the smoothstep speed of its
docstring; every commanded velocity against the central difference of the commanded position
(the command is a closed form of the state, so the difference is exact to O(δ²)); the phase
times from the plan's numbers by hand. Plans and seams are built inside the tests (mutmut
credits a test only with the code it runs).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from mlicut.systems.operator_plan import (
    CutPlan,
    OperatorPhase,
    OperatorScript,
    OperatorState,
    Pause,
    _move,
    _plan_move,
)
from mlicut.systems.seam import Seam
from mlicut.systems.signals import (
    CMD_F_N,
    CMD_NORMAL_MODE,
    CMD_P,
    CMD_RESUME,
    CMD_V,
    NORMAL_MODE_FORCE,
    NORMAL_MODE_POSITION,
    TLM_ABORT,
    TLM_P,
    TLM_SIZE,
    TLM_TRUTH,
)

P = OperatorPhase
T = 0.01  # command tick (s); phase times here fall on ticks


def _seam(tilted: bool = False) -> Seam:
    if tilted:
        return Seam("tilted", (0.1, -0.05, 0.2), (0.25, 0.08, 0.17), (0.1, -0.2, 1.0))
    return Seam("x", (0.0, 0.0, 0.0), (0.2, 0.0, 0.0), (0.0, 0.0, 1.0))  # seam = world x


# ---------------------------------------------------------------- the smooth move
def _speed_oracle(tau, ramp, speed, dec):
    """The docstring's speed: smoothstep up over ramp, hold, smoothstep down from dec."""
    def ss(x):
        return 3 * x * x - 2 * x ** 3
    if tau <= 0:
        return 0.0
    if ramp <= 0:
        return speed if tau < dec else 0.0
    if tau < ramp:
        return speed * ss(tau / ramp)
    if tau < dec:
        return speed
    x = (tau - dec) / ramp
    return 0.0 if x >= 1 else speed * (1 - ss(x))


@pytest.mark.parametrize(("ramp", "speed", "dec"), [(0.5, 0.005, 2.0), (0.3, -0.004, 0.3),
                                                    (0.2, 0.01, 0.7), (0.0, 0.003, 1.5)])
def test_move_is_the_integral_of_its_smoothstep_speed(ramp, speed, dec):
    taus = np.linspace(0.0, dec + ramp + 0.5, 40001)
    v = np.array([_speed_oracle(t, ramp, speed, dec) for t in taus])
    d = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(taus))])
    if ramp <= 0:  # a stepped speed: the integral is exact
        d = speed * np.minimum(taus, dec)
    for i in range(0, len(taus), 997):
        dist, vel = _move(taus[i], ramp, speed, dec)
        assert vel == pytest.approx(v[i], abs=1e-15)
        assert dist == pytest.approx(d[i], abs=1e-8 * abs(speed))
    assert _move(-1.0, ramp, speed, dec) == (0.0, 0.0)
    # Total distance: speed·dec (the ramps cost none).
    assert _move(dec + ramp + 1.0, ramp, speed, dec) == (pytest.approx(speed * dec, rel=1e-12),
                                                         0.0)


def test_move_at_its_joints():
    r, v, dec = 0.5, 0.004, 2.0
    assert _move(r, r, v, dec) == (pytest.approx(0.5 * v * r, rel=1e-15), v)
    assert _move(dec, r, v, dec) == (pytest.approx(0.5 * v * r + v * (dec - r), rel=1e-15), v)
    assert _move(dec + r, r, v, dec) == (pytest.approx(v * dec, rel=1e-15), 0.0)
    d, s = _move(dec + 0.5 * r, r, v, dec)
    assert s == pytest.approx(0.5 * v, rel=1e-15)  # smoothstep(½) = ½ on the way down too
    # ∫ v·(1 − smoothstep) over half the ramp: v·r·(½ − ½³·(1 − ¼)).
    assert d == pytest.approx(v * dec - 0.5 * v * r + v * r * (0.5 - 0.5 ** 3 * 0.75),
                              rel=1e-12)
    assert _move(dec, 0.0, v, dec) == (v * dec, 0.0)  # no ramp: stops at dec exactly
    assert _move(dec - 1e-9, 0.0, v, dec) == (pytest.approx(v * (dec - 1e-9)), v)


def test_plan_move_branches():
    assert _plan_move(0.0, 0.005, 0.5) == (0.0, 0.0, 0.0)
    assert _plan_move(-1.0, 0.005, 0.5) == (0.0, 0.0, 0.0)
    assert _plan_move(0.01, 0.005, 0.0) == (0.0, 0.005, pytest.approx(2.0))
    assert _plan_move(0.01, 0.005, 0.5) == (0.5, 0.005, pytest.approx(2.0))
    # Exactly one ramp's worth: still the full-speed branch.
    d = 0.005 * 0.5
    assert _plan_move(d, 0.005, 0.5) == (0.5, 0.005, d / 0.005)
    # Short: r = √(d·ramp/v), peak d/r (the same peak acceleration 1.5·v/ramp).
    r, peak, dec = _plan_move(1e-3, 0.005, 0.5)
    assert r == pytest.approx(math.sqrt(1e-3 * 0.5 / 0.005), rel=1e-15) and dec == r
    assert peak == pytest.approx(1e-3 / r, rel=1e-15)
    assert 1.5 * peak / r == pytest.approx(1.5 * 0.005 / 0.5, rel=1e-12)


# ---------------------------------------------------------------- whole runs
def _tlm(abort=0.0, truth=0.0, p=(0.0, 0.0, 0.0)):
    y = [0.0] * TLM_SIZE
    y[TLM_ABORT] = abort
    y[TLM_TRUTH] = truth
    y[TLM_P] = p
    return y


def _run(script, t_end, tlm=lambda t: _tlm()):
    """Step every tick to t_end; [(t, state after the tick, command)]."""
    st = script.initial_state()
    rows = []
    for k in range(int(round(t_end / T)) + 1):
        t = k * T
        st = script.step(st, t, tlm(t))
        rows.append((t, st, script.command(st, t)))
    return rows


def _changes(rows):
    """[(time of the first tick in a phase, phase)]."""
    out = []
    for t, st, _ in rows:
        if not out or st.phase != out[-1][1]:
            out.append((t, st.phase))
    return out


def _check_kinematics(script, rows, v_max):
    """Velocity = d(position)/dt inside every tick without an event; no position jump."""
    checked = 0
    for (t, st, cmd), (t2, st2, cmd2) in zip(rows, rows[1:], strict=False):
        step = np.subtract(cmd2[CMD_P], cmd[CMD_P])
        assert np.linalg.norm(step) <= v_max * T * 1.001 + 1e-12, (t, st.phase)
        if st2 != st or script._end_time(st) <= t2 + 1e-9 or st.react_due <= t2 + 1e-9:
            continue
        tm, dt = t + 0.5 * T, 1e-6
        fd = (np.subtract(script.command(st, tm + dt)[CMD_P],
                          script.command(st, tm - dt)[CMD_P])) / (2 * dt)
        np.testing.assert_allclose(script.command(st, tm)[CMD_V], fd, rtol=0, atol=1e-8,
                                   err_msg=f"{st.phase.label} at {tm}")
        checked += 1
    return checked


def _force_plan(**kw):
    base = dict(seam=_seam(), s_start=0.01, stop_at=0.03, pauses=[(0.02, 0.5)],
                p_W_start=(0.01, 0.0, 0.035), start_time=0.3, approach_height=0.005,
                approach_speed=0.02, touchdown_speed=0.01, force_ramp_time=0.2)
    return CutPlan(**(base | kw))


def test_a_clean_force_cut_follows_the_hand_computed_timeline():
    """Approach 30 mm at 20 mm/s after 0.3 s: 1.8 s; descent 5 mm at 10 mm/s + force ramp
    0.2 s: 2.5 s; two 10 mm moves at 5 mm/s with 0.5 s ramps: 2.5 s each, 0.5 s pause."""
    script = OperatorScript(_force_plan())
    rows = _run(script, 9.0)
    assert _changes(rows) == [(0.0, P.APPROACH), (pytest.approx(1.8), P.TOUCHDOWN),
                              (pytest.approx(2.5), P.CUTTING), (pytest.approx(5.0), P.PAUSED),
                              (pytest.approx(5.5), P.CUTTING), (pytest.approx(8.0), P.DONE)]
    assert _check_kinematics(script, rows, 0.02) > 800
    cmd = dict((round(t, 6), c) for t, _, c in rows)
    assert cmd[0.0][CMD_P] == pytest.approx((0.01, 0.0, 0.035), abs=1e-15)
    assert cmd[0.3][CMD_P] == pytest.approx((0.01, 0.0, 0.035), abs=1e-15)
    assert tuple(cmd[0.2][CMD_V]) == (0.0, 0.0, 0.0)
    assert cmd[1.0][CMD_P] == pytest.approx((0.01, 0.0, 0.035 - 0.02 * 0.7), abs=1e-12)
    assert cmd[1.0][CMD_V] == pytest.approx((0.0, 0.0, -0.02), abs=1e-15)
    assert cmd[1.0][CMD_NORMAL_MODE] == NORMAL_MODE_POSITION and cmd[1.0][CMD_F_N] == 0.0
    # Touch-down: descending in position mode, then the force ramps 0 → 3 N over 0.2 s.
    assert cmd[2.0][CMD_P] == pytest.approx((0.01, 0.0, 0.005 - 0.01 * 0.2), abs=1e-12)
    assert cmd[2.0][CMD_V] == pytest.approx((0.0, 0.0, -0.01), abs=1e-15)
    assert cmd[2.0][CMD_NORMAL_MODE] == NORMAL_MODE_POSITION
    assert cmd[2.35][CMD_F_N] == pytest.approx(3.0 * 0.05 / 0.2, rel=1e-9)
    assert cmd[2.35][CMD_NORMAL_MODE] == NORMAL_MODE_FORCE
    assert cmd[2.35][CMD_P] == pytest.approx((0.01, 0.0, 0.0), abs=1e-15)
    # Cutting: force mode at 3 N on the surface, the smooth move along x.
    for t in (3.0, 4.0, 4.7):
        d, v = _move(t - 2.5, 0.5, 0.005, 2.0)
        assert cmd[t][CMD_P] == pytest.approx((0.01 + d, 0.0, 0.0), abs=1e-12)
        assert cmd[t][CMD_V] == pytest.approx((v, 0.0, 0.0), abs=1e-12)
        assert cmd[t][CMD_F_N] == 3.0 and cmd[t][CMD_NORMAL_MODE] == NORMAL_MODE_FORCE
    assert cmd[5.2][CMD_P] == pytest.approx((0.02, 0.0, 0.0), abs=1e-12)  # paused at 20 mm
    assert tuple(cmd[5.2][CMD_V]) == (0.0, 0.0, 0.0)
    assert cmd[9.0][CMD_P] == pytest.approx((0.03, 0.0, 0.0), abs=1e-12)
    assert all(c[CMD_RESUME] == 0.0 for _, _, c in rows)


def test_a_plan_without_an_approach_starts_above_the_seam_start():
    seam = _seam(tilted=True)
    plan = CutPlan(seam=seam, s_start=0.02, stop_at=0.025, approach_height=0.004,
                   touchdown_speed=0.01, force_ramp_time=0.0, speed_ramp_time=0.0)
    script = OperatorScript(plan)
    rows = _run(script, 2.0)
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.4), P.CUTTING),
                              (pytest.approx(1.4), P.DONE)]
    assert rows[0][2][CMD_P] == pytest.approx(seam.point(0.02, 0.0, 0.004), abs=1e-15)
    assert _check_kinematics(script, rows, 0.01) > 150
    t, st, cmd = rows[int(round(0.5 / T))]  # cutting at a stepped 5 mm/s: along u
    assert cmd[CMD_V] == pytest.approx(tuple(0.005 * c for c in seam.u_W), abs=1e-15)
    assert cmd[CMD_F_N] == 3.0  # no force ramp: the set point at once
    assert rows[-1][2][CMD_P] == pytest.approx(seam.point(0.025), abs=1e-12)


def _react_plan(**kw):
    base = dict(seam=_seam(), s_start=0.01, approach_height=0.005, touchdown_speed=0.01,
                force_ramp_time=0.0, reaction_time=0.3, stop_time=0.5, backoff=0.004,
                backoff_speed=0.005, return_speed=0.0008, wait=1.0, resume_hold=0.5)
    return CutPlan(**(base | kw))


def test_an_abort_is_followed_by_stop_back_off_wait_resume_return_and_the_cut():
    """Cut from t = 0.5 s; abort at 2.0 s (cruising); reaction at 2.3 s: the blade decelerates
    over 0.5 s (1.25 mm), holds until 2.8 s; back-off 4 mm at 5 mm/s: 1.3 s; wait 1 s; resume;
    hold 0.5 s; return 4 mm at 0.8 mm/s: 5.5 s; cut on from where the cut stopped."""
    script = OperatorScript(_react_plan())
    rows = _run(script, 12.0, lambda t: _tlm(abort=1.0 if 2.0 <= t < 2.5 else 0.0))
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.CUTTING),
                              (pytest.approx(2.3), P.STOPPED),
                              (pytest.approx(2.8), P.BACKING_OFF),
                              (pytest.approx(4.1), P.RESUMING),
                              (pytest.approx(5.6), P.RETURNING),
                              (pytest.approx(11.1), P.CUTTING)]
    assert _check_kinematics(script, rows, 0.01) > 100
    by_t = {round(t, 6): (st, c) for t, st, c in rows}
    s_stop = 0.01 + 0.5 * 0.005 * 0.5 + 0.005 * (2.3 - 1.0)
    s_front = s_stop + 0.5 * 0.005 * 0.5
    st, c = by_t[2.3]
    assert st.reactions == 1 and st.t_reacted == pytest.approx(2.3) and st.t_seen == 2.0
    assert c[CMD_P][0] == pytest.approx(s_stop, abs=1e-12)
    st, c = by_t[2.8]
    assert st.s_front == pytest.approx(s_front, abs=1e-12)
    assert c[CMD_P][0] == pytest.approx(s_front, abs=1e-12)
    assert by_t[4.5][1][CMD_P][0] == pytest.approx(s_front - 0.004, abs=1e-12)
    assert by_t[5.0][1][CMD_RESUME] == 0.0 and by_t[5.1][1][CMD_RESUME] == 1.0
    assert by_t[5.1][0].resumed
    assert by_t[11.1][1][CMD_P][0] == pytest.approx(s_front, abs=1e-12)
    st, c = by_t[12.0]
    assert st.phase == P.CUTTING and st.resume == 1 and c[CMD_RESUME] == 1.0
    d, _ = _move(12.0 - 11.1, 0.5, 0.005, (0.2 - s_front) / 0.005)
    assert c[CMD_P][0] == pytest.approx(s_front + d, abs=1e-9)


def test_without_back_off_the_operator_resumes_where_it_stopped():
    script = OperatorScript(_react_plan(backoff=0.0))
    rows = _run(script, 6.0, lambda t: _tlm(abort=1.0 if 2.0 <= t < 2.5 else 0.0))
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.CUTTING),
                              (pytest.approx(2.3), P.STOPPED),
                              (pytest.approx(2.8), P.RESUMING),
                              (pytest.approx(4.3), P.CUTTING)]
    assert _check_kinematics(script, rows, 0.01) > 500


def test_resume_while_the_gate_still_holds_continues_from_the_robots_position():
    """The abort still shows at the resume: the operator takes the robot's measured position
    (TLM_P) as both where it is and where the cut stopped: no return."""
    script = OperatorScript(_react_plan())
    p_robot = (0.0123, 0.0, 0.0)
    rows = _run(script, 7.0, lambda t: _tlm(abort=1.0 if t >= 2.0 else 0.0, p=p_robot))
    ch = _changes(rows)
    assert ch[:5] == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.CUTTING),
                      (pytest.approx(2.3), P.STOPPED), (pytest.approx(2.8), P.BACKING_OFF),
                      (pytest.approx(4.1), P.RESUMING)]
    assert ch[5] == (pytest.approx(5.6), P.CUTTING)
    st = next(st for t, st, _ in rows if t >= 5.1)
    assert st.s0 == pytest.approx(0.0123, abs=1e-15) and st.s_front == st.s0
    assert st.resume == 1


def test_a_reaction_while_accelerating_decelerates_from_the_speed_reached():
    """Abort seen at 0.5 s into a cut that started at rest at 0.5 s; reaction 0.2 s later,
    0.2 s into the 0.5 s ramp (speed 5·(3·0.16 − 2·0.064) = 1.76 mm/s): it decelerates to
    rest at the plan's rate, over 0.5 × 1.76/5 s."""
    script = OperatorScript(_react_plan(reaction_time=0.2))
    rows = _run(script, 2.0, lambda t: _tlm(abort=1.0 if t >= 0.5 else 0.0))
    assert _check_kinematics(script, rows, 0.01) > 100
    st = next(st for t, st, _ in rows if t >= 0.7)
    v = 0.005 * (3 * 0.4 ** 2 - 2 * 0.4 ** 3)
    assert st.phase == P.STOPPED and st.mv_speed == pytest.approx(v, rel=1e-12)
    assert st.mv_ramp == pytest.approx(0.5 * v / 0.005, rel=1e-12) == st.mv_dec == st.mv_tau
    t_rest = 0.7 + 0.5 * v / 0.005
    assert script._end_time(st) == pytest.approx(max(0.7 + 0.5, t_rest))
    s_at_rest = rows[int(round(1.0 / T))][2][CMD_P][0]  # at rest, before the back-off at 1.2 s
    d_up = 0.005 * 0.5 * 0.4 ** 3 * (1 - 0.5 * 0.4)
    assert s_at_rest == pytest.approx(0.01 + d_up + 0.5 * v * 0.5 * v / 0.005, abs=1e-12)


def test_a_video_cue_is_reacted_to_once_per_new_kind():
    plan = _react_plan(react_to_abort=False)
    script = OperatorScript(plan)

    def tlm(t):
        return _tlm(abort=1.0 if t >= 1.0 else 0.0, truth=2.0 if t >= 1.5 else 0.0)

    rows = _run(script, 1.9, tlm)
    ch = _changes(rows)
    assert ch[-1] == (pytest.approx(1.8), P.STOPPED)  # the abort is ignored, the video is not
    st = rows[-1][1]
    assert st.t_seen == 1.5 and st.prev_truth == 2 and st.prev_abort
    # Video off: neither is reacted to.
    rows = _run(OperatorScript(_react_plan(react_to_abort=False, react_to_video=False)), 2.5,
                tlm)
    assert P.STOPPED not in [p for _, p in _changes(rows)]
    assert rows[-1][1].t_seen == math.inf and rows[-1][1].react_due == math.inf


def test_a_failure_seen_while_stopped_is_not_reacted_to_again():
    script = OperatorScript(_react_plan())

    def tlm(t):  # abort at 2.0; a video cue while stopped; a second abort while backing off
        return _tlm(abort=1.0 if 2.0 <= t < 2.4 or t >= 3.0 else 0.0,
                    truth=1.0 if t >= 2.5 else 0.0)

    rows = _run(script, 4.5, tlm)
    st = rows[-1][1]
    assert st.reactions == 1 and st.react_due == math.inf and st.t_seen == 3.0


def test_time_pauses_hold_while_cutting_and_are_skipped_when_not():
    plan = _react_plan(stop_at=0.03, pauses=[Pause(0.2, 1.0, "time"), (2.0, 0.4, "time")],
                       force_ramp_time=0.0)
    script = OperatorScript(plan)
    rows = _run(script, 4.5)
    ch = _changes(rows)
    # The 0.2 s pause falls in the touch-down: skipped; the 2.0 s one holds from 2.0 s,
    # decelerating from cruise over 0.5 s: it ends at max(2.0 + 0.4, 2.5).
    assert ch[:4] == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.CUTTING),
                      (pytest.approx(2.0), P.PAUSED), (pytest.approx(2.5), P.CUTTING)]
    assert _check_kinematics(script, rows, 0.01) > 400
    st = next(st for t, st, _ in rows if t >= 2.0)
    assert st.pause_end == pytest.approx(2.4) and st.next_pause_t == 2


def test_s_pauses_out_of_order_and_behind_the_start_and_past_the_end():
    plan = CutPlan(seam=_seam(), s_start=0.01, stop_at=0.016, approach_height=0.001,
                   touchdown_speed=0.01, force_ramp_time=0.0, speed_ramp_time=0.0,
                   pauses=[(0.014, 0.2), (0.005, 5.0), (0.012, 0.1), (0.05, 9.0)])
    script = OperatorScript(plan)
    rows = _run(script, 2.0)
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.1), P.CUTTING),
                              (pytest.approx(0.5), P.PAUSED), (pytest.approx(0.6), P.CUTTING),
                              (pytest.approx(1.0), P.PAUSED), (pytest.approx(1.2), P.CUTTING),
                              (pytest.approx(1.6), P.DONE)]


def test_a_pause_at_the_end_point_is_taken_before_done():
    plan = CutPlan(seam=_seam(), s_start=0.01, stop_at=0.012, approach_height=0.001,
                   touchdown_speed=0.01, force_ramp_time=0.0, speed_ramp_time=0.0,
                   pauses=[(0.012, 0.3)])
    rows = _run(OperatorScript(plan), 1.5)
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.1), P.CUTTING),
                              (pytest.approx(0.5), P.PAUSED), (pytest.approx(0.8), P.DONE)]


def test_a_plan_that_starts_at_its_end_is_done_after_the_touchdown():
    plan = CutPlan(seam=_seam(), s_start=0.02, stop_at=0.02, approach_height=0.001,
                   touchdown_speed=0.01, force_ramp_time=0.0)
    rows = _run(OperatorScript(plan), 0.3)
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.1), P.DONE)]


# ---------------------------------------------------------------- position mode and pull cuts
def test_position_mode_depth_drift_against_its_derivative_and_bounds():
    plan = CutPlan(seam=_seam(), force_control=False, s_start=0.01, depth=0.0006,
                   depth_variation=0.0004, depth_variation_time=2.0, seed=4,
                   approach_height=0.002, touchdown_speed=0.01)
    script = OperatorScript(plan)
    taus = np.linspace(0.0, 20.0, 2001)
    depth = np.array([script.depth_at(t) for t in taus])
    assert depth[0] == pytest.approx(0.0006, abs=1e-18)  # the drift ramps in from 0
    assert np.all(np.abs(depth - 0.0006) <= 0.0004 + 1e-15)
    assert np.max(np.abs(depth - 0.0006)) > 0.5 * 0.0004
    for tau in (0.3, 0.99, 1.0, 1.01, 3.7, 12.0):  # drift ramp 0.5·T = 1 s
        fd = (script._z_cut(tau + 1e-6) - script._z_cut(tau - 1e-6)) / 2e-6
        assert script._dz_cut(tau) == pytest.approx(fd, rel=1e-6, abs=1e-12)
    rows = _run(script, 6.0)
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.26), P.CUTTING)]
    assert _check_kinematics(script, rows, 0.01) > 500
    _, st, cmd = rows[int(round(3.0 / T))]
    assert cmd[CMD_NORMAL_MODE] == NORMAL_MODE_POSITION and cmd[CMD_F_N] == 0.0
    assert cmd[CMD_P][2] == pytest.approx(-script.depth_at(3.0 - 0.26), abs=1e-15)
    assert rows[int(round(0.2 / T))][2][CMD_P][2] == pytest.approx(0.002 - 0.01 * 0.2, abs=1e-15)
    # Another seed, another drift; the same seed, the same.
    other = OperatorScript(CutPlan(**(vars(plan) | dict(seed=5))))
    assert other.depth_at(5.0) != script.depth_at(5.0)
    assert OperatorScript(plan).depth_at(5.0) == script.depth_at(5.0)


def test_the_depth_drift_is_three_seeded_sinusoids_ramped_in_by_a_smoothstep():
    """An independent construction of the drift from its description: periods T·U(0.5, 1.5),
    phases U(0, 2π), amplitudes U(0.5, 1) normalised to sum 1, drawn in that order."""
    plan = CutPlan(seam=_seam(), force_control=False, depth=0.001, depth_variation=0.0003,
                   depth_variation_time=3.0, seed=11)
    script = OperatorScript(plan)
    rng = np.random.default_rng(11)
    periods = 3.0 * rng.uniform(0.5, 1.5, size=3)
    ph = rng.uniform(0.0, 2 * math.pi, size=3)
    a = rng.uniform(0.5, 1.0, size=3)
    a = a / a.sum()
    for tau in (0.0, 0.4, 1.2, 1.5, 2.0, 7.3):
        g = sum(a[i] * math.sin(2 * math.pi / periods[i] * tau + ph[i]) for i in range(3))
        x = min(tau / 1.5, 1.0)
        assert script.depth_at(tau) == pytest.approx(0.001 + 0.0003 * x * x * (3 - 2 * x) * g,
                                                     abs=1e-15)
    # depth_variation_time 0 is allowed: then T = 1 s.
    flat = OperatorScript(CutPlan(seam=_seam(), force_control=False, depth_variation_time=0.0,
                                  seed=2))
    rng = np.random.default_rng(2)
    periods = rng.uniform(0.5, 1.5, size=3)
    ph = rng.uniform(0.0, 2 * math.pi, size=3)
    a = rng.uniform(0.5, 1.0, size=3)
    a = a / a.sum()
    g = sum(a[i] * math.sin(2 * math.pi / periods[i] * 4.0 + ph[i]) for i in range(3))
    assert flat.depth_at(4.0) == pytest.approx(0.0006 + 0.0004 * g, abs=1e-15)


def test_force_mode_cuts_at_the_touchdown_height_without_drift():
    plan = CutPlan(seam=_seam(), s_start=0.01, touchdown_z=-0.0002, approach_height=0.001,
                   touchdown_speed=0.01, force_ramp_time=0.1)
    script = OperatorScript(plan)
    assert script.depth_at(3.0) == 0.0002 and script._dz_cut(3.0) == 0.0
    rows = _run(script, 1.0)
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.22), P.CUTTING)]
    assert rows[-1][2][CMD_P][2] == pytest.approx(-0.0002, abs=1e-15)
    assert rows[-1][2][CMD_V][2] == 0.0


def test_a_pull_cut_in_position_mode_hooks_under_the_tape_then_rises_to_its_height():
    """depth = −1 mm (pulled outward): down to −hook_depth = −0.5 mm, back up to +1 mm."""
    plan = CutPlan(seam=_seam(), force_control=False, s_start=0.01, depth=-0.001,
                   depth_variation=0.0, hook_depth=0.0005, approach_height=0.002,
                   touchdown_speed=0.01)
    script = OperatorScript(plan)
    rows = _run(script, 1.0)
    # Descent 2.5 mm (0.25 s), rise 1.5 mm (0.15 s).
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.4), P.CUTTING)]
    assert _check_kinematics(script, rows, 0.01) > 90
    z = {round(t, 6): c[CMD_P][2] for t, _, c in rows}
    assert z[0.25] == pytest.approx(-0.0005, abs=1e-12)
    assert z[0.3] == pytest.approx(-0.0005 + 0.01 * 0.05, abs=1e-12)
    assert rows[int(round(0.3 / T))][2][CMD_V] == pytest.approx((0.0, 0.0, 0.01), abs=1e-15)
    assert rows[int(round(0.3 / T))][2][CMD_NORMAL_MODE] == NORMAL_MODE_POSITION
    assert z[0.6] == pytest.approx(0.001, abs=1e-15)


def test_a_pull_cut_in_force_mode_hooks_to_the_lower_of_hook_depth_and_touchdown_z():
    plan = CutPlan(seam=_seam(), s_start=0.01, force_set_point=-2.0, hook_depth=0.0005,
                   touchdown_z=0.0, approach_height=0.002, touchdown_speed=0.01,
                   force_ramp_time=0.1)
    script = OperatorScript(plan)
    rows = _run(script, 0.6)
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.35), P.CUTTING)]
    _, _, c = rows[int(round(0.3 / T))]  # ramping: −2 N × 0.05/0.1
    assert c[CMD_F_N] == pytest.approx(-1.0, rel=1e-9)
    assert c[CMD_P][2] == pytest.approx(-0.0005, abs=1e-15)
    assert rows[-1][2][CMD_F_N] == -2.0
    deeper = OperatorScript(CutPlan(**(vars(plan) | dict(touchdown_z=-0.001))))
    assert deeper.depth_at(1.0) == 0.001


# ---------------------------------------------------------------- the plan's checks
@pytest.mark.parametrize("name", ["cutting_speed", "approach_speed", "touchdown_speed",
                                  "backoff_speed", "return_speed"])
def test_speeds_must_be_positive(name):
    with pytest.raises(ValueError, match=f"CutPlan.{name} must be > 0"):
        CutPlan(seam=_seam(), **{name: 0.0})


@pytest.mark.parametrize("name", ["force_ramp_time", "depth_variation", "depth_variation_time",
                                  "reaction_time", "stop_time", "backoff", "wait",
                                  "resume_hold", "start_time", "speed_ramp_time", "hook_depth"])
def test_times_and_lengths_must_not_be_negative(name):
    with pytest.raises(ValueError, match=f"CutPlan.{name} must be >= 0"):
        CutPlan(seam=_seam(), **{name: -1e-9})
    CutPlan(seam=_seam(), **{name: 0.0})


def test_the_approach_height_and_the_stop_point_are_checked():
    with pytest.raises(ValueError, match="approach_height is below"):
        CutPlan(seam=_seam(), touchdown_z=0.03)
    CutPlan(seam=_seam(), touchdown_z=0.02)  # equal: allowed
    with pytest.raises(ValueError, match="approach_height is below"):
        CutPlan(seam=_seam(), force_control=False, depth=-0.021)
    CutPlan(seam=_seam(), force_control=False, depth=-0.02, touchdown_z=0.03)
    with pytest.raises(ValueError, match="stop_at is before s_start"):
        CutPlan(seam=_seam(), s_start=0.05, stop_at=0.04)
    plan = CutPlan(seam=_seam(), s_start=0.05, stop_at=0.05)
    assert plan.end_s == 0.05 and type(plan.end_s) is float
    assert CutPlan(seam=_seam()).end_s == 0.2


def test_pauses_and_the_start_point_are_normalised():
    plan = CutPlan(seam=_seam(), pauses=[(0.02, 0.5), (3.0, 1.0, "time"), Pause(0.01, 0.2)],
                   p_W_start=[0, 0, 1])
    assert plan.pauses == (Pause(0.02, 0.5, "s"), Pause(3.0, 1.0, "time"), Pause(0.01, 0.2))
    assert plan.p_W_start == (0.0, 0.0, 1.0) and type(plan.p_W_start[2]) is float
    with pytest.raises(ValueError):
        Pause(-1.0, 0.5)


def test_initial_state_and_the_immutable_state_is_shared_by_copies():
    import copy
    script = OperatorScript(CutPlan(seam=_seam(), s_start=0.03))
    st = script.initial_state()
    assert st == OperatorState(t0=0.0, s0=0.03) and st.phase == P.APPROACH
    assert copy.copy(st) is st and copy.deepcopy(st) is st
    assert script.plan.s_start == 0.03


def test_position_mode_reaction_holds_the_depth_reached_and_the_drift_derivative():
    """Position mode with the drift ramping in over 1.5 s: a reaction while cutting holds
    z = −depth_at(cutting time at the reaction), with no jump; dz/dt matches the drift."""
    plan = _react_plan(force_control=False, depth=0.0006, depth_variation=0.0004,
                       depth_variation_time=3.0, seed=9, approach_height=0.002)
    script = OperatorScript(plan)
    for tau in (0.2, 0.7, 1.2, 2.5):
        fd = (script._z_cut(tau + 1e-6) - script._z_cut(tau - 1e-6)) / 2e-6
        assert script._dz_cut(tau) == pytest.approx(fd, rel=1e-6, abs=1e-12)
    rows = _run(script, 4.0, lambda t: _tlm(abort=1.0 if t >= 1.5 else 0.0))
    ch = _changes(rows)
    assert ch[:3] == [(0.0, P.TOUCHDOWN), (pytest.approx(0.26), P.CUTTING),
                      (pytest.approx(1.8), P.STOPPED)]
    assert _check_kinematics(script, rows, 0.01) > 300
    st = next(st for t, st, _ in rows if t >= 1.8)
    assert st.tau0 == pytest.approx(1.8 - 0.26, abs=1e-9)
    assert st.z0 == pytest.approx(-script.depth_at(1.8 - 0.26), abs=1e-15)
    assert rows[-1][2][CMD_P][2] == pytest.approx(st.z0, abs=1e-15)


def test_a_plan_done_at_its_start_holds_the_cutting_height():
    plan = CutPlan(seam=_seam(), s_start=0.02, stop_at=0.02, approach_height=0.001,
                   touchdown_speed=0.01, force_ramp_time=0.0, touchdown_z=-0.0002)
    rows = _run(OperatorScript(plan), 0.3)
    assert rows[-1][1].phase == P.DONE
    assert rows[-1][2][CMD_P] == pytest.approx((0.02, 0.0, -0.0002), abs=1e-15)


def test_a_pause_just_within_the_tolerance_behind_the_start_is_taken():
    """A pause at s_start − 1e-9 m (the event tolerance exactly) is not behind the cutter."""
    s0 = 0.01
    plan = CutPlan(seam=_seam(), s_start=s0, stop_at=0.012, approach_height=0.001,
                   touchdown_speed=0.01, force_ramp_time=0.0, speed_ramp_time=0.0,
                   pauses=[(s0 - 1e-9, 0.3)])
    rows = _run(OperatorScript(plan), 1.0)
    assert [p for _, p in _changes(rows)] == [P.TOUCHDOWN, P.PAUSED, P.CUTTING, P.DONE]
