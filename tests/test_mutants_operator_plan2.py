"""The operator's plan at the edges its rules name (written against the 190 survivors of the
full `.ci/mutation cores` run on `systems/operator_plan.py`, after test_mutants_operator_plan.py).

Each test pins one rule of the plan with timelines and positions computed by hand from the
plan's numbers: the exact tie rules (an event within the 1e-9 tolerance of a tick, a time
pause due at the instant a move ends or starts, a reaction due when the blade reaches a
pause), the approach in three dimensions, the pull cut's thresholds, the heights held in
position mode, the resume counter after a second failure, and the guard on phase changes in
one tick. Times are built from exact binary fractions where a tie is tested (0.5, 2.0, 3.0 s;
0.01 m = 2 × 0.005 m), so the tie holds in floating point too. Plans are built inside the tests
(mutmut credits a test only with the code it runs).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from mlicut.systems.operator_plan import (
    CutPlan,
    OperatorPhase,
    OperatorScript,
    Pause,
    _move,
    _plan_move,
)
from mlicut.systems.signals import (
    CMD_F_N,
    CMD_NORMAL_MODE,
    CMD_P,
    CMD_RESUME,
    CMD_V,
    NORMAL_MODE_FORCE,
    NORMAL_MODE_POSITION,
)

from tests.test_mutants_operator_plan import (
    _changes,
    _check_kinematics,
    _react_plan,
    _run,
    _seam,
    _tlm,
)

P = OperatorPhase


def _steps(script, times, tlm=lambda t: _tlm()):
    """Step at the given tick times (s); [(t, state after the tick, command)]."""
    st = script.initial_state()
    rows = []
    for t in times:
        st = script.step(st, t, tlm(t))
        rows.append((t, st, script.command(st, t)))
    return rows


def _by_t(rows):
    return {round(t, 6): (st, c) for t, st, c in rows}


def _abort(*windows):
    """Telemetry with the abort latched inside the given [start, end) windows (s)."""
    return lambda t: _tlm(abort=1.0 if any(a <= t < b for a, b in windows) else 0.0)


def _drift_depth(seed, T, depth, variation, tau):
    """The position-mode depth after tau s of cutting, from the drift's description: three
    sinusoids with periods T·U(0.5, 1.5), phases U(0, 2π), amplitudes U(0.5, 1) normalised to
    sum 1 (drawn in that order), ramped in by a smoothstep over T/2."""
    rng = np.random.default_rng(seed)
    periods = T * rng.uniform(0.5, 1.5, size=3)
    ph = rng.uniform(0.0, 2 * math.pi, size=3)
    a = rng.uniform(0.5, 1.0, size=3)
    a = a / a.sum()
    g = sum(a[i] * math.sin(2 * math.pi / periods[i] * tau + ph[i]) for i in range(3))
    x = min(tau / (0.5 * T), 1.0)
    return depth + variation * x * x * (3 - 2 * x) * g


# ---------------------------------------------------------------- the plan's checks
def test_the_plan_checks_say_which_field_is_wrong_in_its_own_spelling():
    """The messages name the field as `CutPlan.<field>` (case as in the code)."""
    with pytest.raises(ValueError,
                       match=r"^CutPlan\.approach_height is below the touch-down height$"):
        CutPlan(seam=_seam(), touchdown_z=0.03)
    with pytest.raises(ValueError, match=r"^CutPlan\.stop_at is before s_start$"):
        CutPlan(seam=_seam(), s_start=0.05, stop_at=0.04)


def test_a_move_of_exactly_one_ramp_of_cruise_peaks_at_the_cruise_speed_never_above():
    """A move of distance speed·ramp exactly takes the full-speed branch: ramp and peak are
    the plan's own (0.007 m/s, 0.1 s), not √(d·ramp/v) and d/r, which round to 1 ulp above
    the cruise speed for these numbers."""
    speed, ramp = 0.007, 0.1
    r, peak, dec = _plan_move(speed * ramp, speed, ramp)
    assert (r, peak) == (ramp, speed)
    assert dec == pytest.approx(ramp, rel=1e-15)


# ---------------------------------------------------------------- the approach
def test_an_approach_in_three_dimensions_is_a_straight_line_at_the_approach_speed():
    """From (40, 20, 17) mm to the point 5 mm above s = 10 mm, i.e. (10, 0, 5) mm: a
    displacement (−30, −20, −12) mm of length 38 mm, at 19 mm/s after 0.3 s: 2 s, velocity
    (−15, −10, −6) mm/s; held (velocity 0) up to and at t = 0.3 s exactly."""
    plan = CutPlan(seam=_seam(), s_start=0.01, approach_height=0.005,
                   p_W_start=(0.04, 0.02, 0.017), start_time=0.3, approach_speed=0.019,
                   touchdown_speed=0.01, force_ramp_time=0.0)
    script = OperatorScript(plan)
    rows = _run(script, 3.0)
    assert _changes(rows) == [(0.0, P.APPROACH), (pytest.approx(2.3), P.TOUCHDOWN),
                              (pytest.approx(2.8), P.CUTTING)]
    assert _check_kinematics(script, rows, 0.02) > 250
    cmd = _by_t(rows)
    start = np.array([0.04, 0.02, 0.017])
    d = np.array([-0.03, -0.02, -0.012])
    for t in (0.0, 0.3):
        assert cmd[t][1][CMD_P] == pytest.approx(start, abs=1e-15)
        assert tuple(cmd[t][1][CMD_V]) == (0.0, 0.0, 0.0)
        assert cmd[t][1][CMD_NORMAL_MODE] == NORMAL_MODE_POSITION
    for t in (0.31, 1.0, 2.29):
        assert cmd[t][1][CMD_P] == pytest.approx(start + 0.019 * (t - 0.3) / 0.038 * d,
                                                 abs=1e-12)
        assert cmd[t][1][CMD_V] == pytest.approx((-0.015, -0.01, -0.006), abs=1e-15)
    assert cmd[2.3][1][CMD_P] == pytest.approx((0.01, 0.0, 0.005), abs=1e-12)


@pytest.mark.parametrize("offset", [1e-12, 5e-13])
def test_a_start_within_1e_12_m_of_the_approach_point_has_no_direction(offset):
    """A start at most 1e-12 m from the approach point (1e-12 m exactly included) defines no
    direction: the approach holds the start, velocity zero, for its d/v (here 1 and 0.5 s at
    1e-12 m/s)."""
    p_start = (-offset, 0.0, 0.005)  # the approach point is (0, 0, 5 mm): offset along −x
    plan = CutPlan(seam=_seam(), s_start=0.0, approach_height=0.005, p_W_start=p_start,
                   approach_speed=1e-12, touchdown_speed=0.01, force_ramp_time=0.0)
    script = OperatorScript(plan)
    rows = _steps(script, (0.0, 0.1, 0.25, 0.45))
    for _, st, c in rows:
        assert st.phase == P.APPROACH
        assert tuple(c[CMD_V]) == (0.0, 0.0, 0.0)
        assert tuple(c[CMD_P]) == p_start
    assert _steps(script, (0.0, offset / 1e-12 + 1e-3))[-1][1].phase == P.TOUCHDOWN


# ---------------------------------------------------------------- the touch-down
@pytest.mark.parametrize(("kw", "z_cut", "t_cut"), [
    (dict(force_set_point=0.0), 0.0, 0.3),  # force mode at 0 N: no pull
    (dict(force_set_point=0.5), 0.0, 0.3),  # a light push
    (dict(force_control=False, depth=0.0), 0.0, 0.2),  # position mode on the surface
    (dict(force_control=False, depth=0.0002), -0.0002, 0.22),  # shallower than hook_depth
])
def test_only_a_negative_set_point_or_depth_is_a_pull_cut(kw, z_cut, t_cut):
    """A pull cut (hooking under the tape to −hook_depth first) is force_set_point < 0 in
    force mode, depth < 0 in position mode. Otherwise the descent goes straight from 2 mm to
    the contact height at 10 mm/s (plus the 0.1 s force ramp in force mode) and never below."""
    plan = CutPlan(seam=_seam(), s_start=0.01, approach_height=0.002, touchdown_speed=0.01,
                   force_ramp_time=0.1, hook_depth=0.0005, depth_variation=0.0, **kw)
    script = OperatorScript(plan)
    rows = _run(script, 0.5)
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(t_cut), P.CUTTING)]
    assert min(c[CMD_P][2] for _, _, c in rows) == pytest.approx(z_cut, abs=1e-15)
    assert rows[-1][2][CMD_P][2] == pytest.approx(z_cut, abs=1e-15)


def test_the_force_mode_descent_ends_in_force_mode_at_rest():
    """Force mode: descent 5 mm at 10 mm/s (0.5 s) in position mode, then the 0.2 s force
    ramp at rest on the surface: at t = 0.5 s exactly the command is force mode, 0 N, v = 0."""
    plan = CutPlan(seam=_seam(), s_start=0.01, approach_height=0.005, touchdown_speed=0.01,
                   force_ramp_time=0.2)
    script = OperatorScript(plan)
    rows = _by_t(_steps(script, (0.0, 0.25, 0.5, 0.6)))
    st, c = rows[0.25]
    assert c[CMD_NORMAL_MODE] == NORMAL_MODE_POSITION and c[CMD_F_N] == 0.0
    assert c[CMD_V] == pytest.approx((0.0, 0.0, -0.01), abs=1e-15)
    st, c = rows[0.5]
    assert st.phase == P.TOUCHDOWN
    assert c[CMD_NORMAL_MODE] == NORMAL_MODE_FORCE and c[CMD_F_N] == 0.0
    assert tuple(c[CMD_V]) == (0.0, 0.0, 0.0)
    assert c[CMD_P] == pytest.approx((0.01, 0.0, 0.0), abs=1e-15)
    assert rows[0.6][1][CMD_F_N] == pytest.approx(1.5, rel=1e-12)


def test_a_pull_cut_on_a_tilted_seam_descends_and_rises_along_n_without_a_force():
    """Position mode, depth −1 mm: down 2.5 mm along −n (0.25 s), up 1.5 mm along +n (0.15 s),
    in position mode with a zero force set point throughout the touch-down."""
    seam = _seam(tilted=True)
    plan = CutPlan(seam=seam, force_control=False, s_start=0.01, depth=-0.001,
                   depth_variation=0.0, hook_depth=0.0005, approach_height=0.002,
                   touchdown_speed=0.01)
    script = OperatorScript(plan)
    rows = _run(script, 0.6)
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.4), P.CUTTING)]
    assert _check_kinematics(script, rows, 0.01) > 50
    for t, st, c in rows:
        if st.phase == P.TOUCHDOWN:
            assert c[CMD_F_N] == 0.0 and c[CMD_NORMAL_MODE] == NORMAL_MODE_POSITION, t
    cmd = _by_t(rows)
    n = np.array(seam.n_W)
    assert cmd[0.1][1][CMD_V] == pytest.approx(-0.01 * n, abs=1e-15)
    assert cmd[0.3][1][CMD_V] == pytest.approx(0.01 * n, abs=1e-15)
    assert cmd[0.3][1][CMD_P] == pytest.approx(seam.point(0.01, 0.0, -0.0005 + 0.0005),
                                               abs=1e-12)


# ---------------------------------------------------------------- the depth drift
def test_the_depth_drift_period_is_the_plan_s_below_one_second_too():
    """depth_variation_time 0.5 s: periods 0.5·U(0.5, 1.5) s, ramped in over 0.25 s (only a
    time of 0 falls back to 1 s)."""
    plan = CutPlan(seam=_seam(), force_control=False, depth=0.001, depth_variation=0.0003,
                   depth_variation_time=0.5, seed=5)
    script = OperatorScript(plan)
    for tau in (0.1, 0.25, 0.6, 2.0, 7.3):
        assert script.depth_at(tau) == pytest.approx(
            _drift_depth(5, 0.5, 0.001, 0.0003, tau), abs=1e-15)


def _position_plan(**kw):
    """Position mode with the drift (ramped in over 0.5 s); descent 2.6 mm at 10 mm/s: the
    cut starts at 0.26 s; 10 mm moves at 5 mm/s with 0.5 s ramps take 2.5 s."""
    base = dict(force_control=False, stop_at=0.03, approach_height=0.002, depth=0.0006,
                depth_variation=0.0004, depth_variation_time=1.0, seed=3)
    return _react_plan(**(base | kw))


def test_position_mode_holds_the_depth_reached_through_pauses_done_and_a_late_reaction():
    """The drift is driven by the cutting time only: s-pause at 20 mm reached at 2.76 s
    (2.5 s of cutting), held 0.5 s at that depth; the cut goes on from there, done at 5.76 s
    (5 s of cutting) at that depth. An abort seen while done (6.0 s) is reacted to at 6.3 s:
    stop, back off 4 mm, wait, resume at 9.1 s, return 4 mm at 0.8 mm/s from 9.6 s (5.5 s),
    done again at 15.1 s at the stop point, still at the depth of 5 s of cutting, at rest."""
    script = OperatorScript(_position_plan(pauses=[(0.02, 0.5)]))
    rows = _run(script, 16.0, _abort((6.0, 6.2)))
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.26), P.CUTTING),
                              (pytest.approx(2.76), P.PAUSED), (pytest.approx(3.26), P.CUTTING),
                              (pytest.approx(5.76), P.DONE), (pytest.approx(6.3), P.STOPPED),
                              (pytest.approx(6.8), P.BACKING_OFF),
                              (pytest.approx(8.1), P.RESUMING),
                              (pytest.approx(9.6), P.RETURNING), (pytest.approx(15.1), P.DONE)]
    assert _check_kinematics(script, rows, 0.01) > 1000
    cmd = _by_t(rows)

    def z(t):
        return cmd[t][1][CMD_P][2]

    assert z(3.0) == pytest.approx(-script.depth_at(2.5), abs=1e-12)
    for t in (3.5, 4.0, 5.0):
        assert z(t) == pytest.approx(-script.depth_at(2.5 + t - 3.26), abs=1e-12)
    for t in (5.9, 6.5, 7.0, 9.0, 12.0, 15.5, 16.0):
        assert z(t) == pytest.approx(-script.depth_at(5.0), abs=1e-12), t
    assert cmd[15.5][1][CMD_P][0] == pytest.approx(0.03, abs=1e-12)
    assert cmd[16.0][1][CMD_P][0] == pytest.approx(0.03, abs=1e-12)
    assert tuple(cmd[16.0][1][CMD_V]) == (0.0, 0.0, 0.0)


def test_position_mode_holds_the_depth_reached_through_a_time_pause():
    """A time pause at 1.5 s (1.24 s of cutting, cruising): the blade decelerates over 0.5 s
    at that depth; the cut goes on at 2.0 s from 1.24 s of cutting."""
    script = OperatorScript(_position_plan(pauses=[Pause(1.5, 0.5, "time")]))
    rows = _run(script, 3.0)
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.26), P.CUTTING),
                              (pytest.approx(1.5), P.PAUSED), (pytest.approx(2.0), P.CUTTING)]
    assert _check_kinematics(script, rows, 0.01) > 250
    cmd = _by_t(rows)
    for t in (1.6, 1.9):
        assert cmd[t][1][CMD_P][2] == pytest.approx(-script.depth_at(1.24), abs=1e-12)
    for t in (2.2, 3.0):
        assert cmd[t][1][CMD_P][2] == pytest.approx(-script.depth_at(1.24 + t - 2.0),
                                                    abs=1e-12)


# ---------------------------------------------------------------- events at their exact times
def test_an_event_within_the_tolerance_after_a_tick_is_taken_at_that_tick():
    """The cut starts at 0.5 s (5 mm at 10 mm/s, no force ramp): a tick 1e-9 s before it (the
    tolerance exactly) already cuts; a tick 1.5e-9 s before it still touches down."""
    script = OperatorScript(_react_plan())
    assert (0.5 - 1e-9) + 1e-9 == 0.5  # the tie is exact in floating point
    assert _steps(script, (0.0, 0.5 - 1.5e-9))[-1][1].phase == P.TOUCHDOWN
    assert _steps(script, (0.0, 0.5 - 1e-9))[-1][1].phase == P.CUTTING


@pytest.mark.parametrize("at", [0.5, 0.5 - 1e-9])
def test_a_time_pause_due_when_the_cut_starts_is_taken(at):
    """A time pause at the cut's start (0.5 s) or within the tolerance before it is not
    skipped as past: the operator holds 0.3 s, then cuts 10 mm (2.5 s)."""
    script = OperatorScript(_react_plan(stop_at=0.02, pauses=[Pause(at, 0.3, "time")]))
    rows = _run(script, 4.0)
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.PAUSED),
                              (pytest.approx(0.8), P.CUTTING), (pytest.approx(3.3), P.DONE)]


def test_a_time_pause_due_when_the_cut_comes_to_rest_is_taken_before_done():
    """The 10 mm cut from 0.5 s is at rest at its stop point at 3.0 s exactly; a time pause
    at 3.0 s is taken (0.4 s) before the operator is done."""
    script = OperatorScript(_react_plan(stop_at=0.02, pauses=[Pause(3.0, 0.4, "time")]))
    rows = _run(script, 4.0)
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.CUTTING),
                              (pytest.approx(3.0), P.PAUSED), (pytest.approx(3.4), P.DONE)]
    assert rows[-1][2][CMD_P][0] == pytest.approx(0.02, abs=1e-12)


def test_a_pause_just_past_the_end_by_the_tolerance_is_not_taken():
    """An s-pause at stop_at + 1e-9 m is past the end: the cut goes straight to done."""
    script = OperatorScript(_react_plan(stop_at=0.03, pauses=[(0.03 + 1e-9, 0.5)]))
    rows = _run(script, 6.0)
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.CUTTING),
                              (pytest.approx(5.0), P.DONE)]  # 20 mm: 4.5 s


def test_a_plan_within_the_tolerance_of_its_end_is_done_after_the_touch_down():
    """s_start = stop_at − 1e-9 m (the tolerance exactly): done at 0.5 s, no cut; and a plan
    that starts at its end is done then even with a time pause due at that instant."""
    script = OperatorScript(_react_plan(s_start=0.03 - 1e-9, stop_at=0.03))
    assert _changes(_run(script, 1.0)) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.DONE)]
    script = OperatorScript(_react_plan(s_start=0.02, stop_at=0.02,
                                        pauses=[Pause(0.5, 0.3, "time")]))
    assert _changes(_run(script, 1.0)) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.DONE)]


def test_pauses_behind_the_cut_are_all_skipped():
    """Two s-pauses behind the start (2 and 5 mm; the cut starts at 10 mm) and two time
    pauses during the touch-down (0.1 and 0.2 s) are past: only the pause at 15 mm is taken
    (5 mm at 5 mm/s: 1.5 s), then 5 mm more to done."""
    script = OperatorScript(_react_plan(stop_at=0.02, pauses=[
        (0.002, 0.2), (0.005, 0.2), (0.015, 0.3), Pause(0.1, 0.2, "time"),
        Pause(0.2, 0.2, "time")]))
    rows = _run(script, 4.0)
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.CUTTING),
                              (pytest.approx(2.0), P.PAUSED), (pytest.approx(2.3), P.CUTTING),
                              (pytest.approx(3.8), P.DONE)]


def test_a_reaction_due_when_the_blade_reaches_a_pause_comes_first_and_the_pause_later():
    """The cut from 0.5 s is at rest at the pause point (20 mm) at 3.0 s; an abort at 2.0 s
    with a 1 s reaction time is due then too. The reaction is taken first (stop, back off,
    wait, resume, return to 20 mm at 11.8 s) and the pause, not taken yet, after it."""
    script = OperatorScript(_react_plan(stop_at=0.03, pauses=[(0.02, 0.5)], reaction_time=1.0))
    rows = _run(script, 13.0, _abort((2.0, 2.5)))
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.CUTTING),
                              (pytest.approx(3.0), P.STOPPED), (pytest.approx(3.5), P.BACKING_OFF),
                              (pytest.approx(4.8), P.RESUMING), (pytest.approx(6.3), P.RETURNING),
                              (pytest.approx(11.8), P.CUTTING), (pytest.approx(11.81), P.PAUSED),
                              (pytest.approx(12.31), P.CUTTING)]
    # (Back at 20 mm the cut phase lasts 37 ns: the front is 3.5e-18 m short of 0.02 in
    # floating point; the pause then holds its 0.5 s.)
    st, c = _by_t(rows)[12.0]
    assert st.phase == P.PAUSED and st.pause_end == pytest.approx(12.3, abs=1e-6)
    assert c[CMD_P][0] == pytest.approx(0.02, abs=1e-12)
    st = rows[-1][1]
    assert st.reactions == 1 and st.t_reacted == 3.0
    assert st.s_front == pytest.approx(0.02, abs=1e-12)


def test_a_reaction_while_decelerating_to_a_pause_still_rests_at_the_pause_point():
    """The cut from 0.5 s decelerates from 2.5 s to rest at the pause point (20 mm) at 3.0 s;
    a reaction due at 2.7 s goes on with that deceleration: at rest at 20 mm at 3.0 s."""
    script = OperatorScript(_react_plan(stop_at=0.03, pauses=[(0.02, 0.5)]))
    rows = _run(script, 3.5, _abort((2.4, 2.5)))
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.CUTTING),
                              (pytest.approx(2.7), P.STOPPED), (pytest.approx(3.2), P.BACKING_OFF)]
    assert _check_kinematics(script, rows, 0.01) > 250
    cmd = _by_t(rows)
    assert cmd[3.0][1][CMD_P][0] == pytest.approx(0.02, abs=1e-12)
    assert tuple(cmd[3.1][1][CMD_V]) == (0.0, 0.0, 0.0)
    assert cmd[3.2][0].s_front == pytest.approx(0.02, abs=1e-12)


# ---------------------------------------------------------------- reactions and resumes
def test_the_abort_flag_counts_only_above_one_half():
    """TLM_ABORT is on above 0.5: a value of 0.5 is no abort, neither while cutting (no
    reaction) nor at the resume (the operator returns from its own position, not TLM_P's)."""
    script = OperatorScript(_react_plan())
    rows = _run(script, 4.0, lambda t: _tlm(abort=0.5 if t >= 2.0 else 0.0))
    assert [p for _, p in _changes(rows)] == [P.TOUCHDOWN, P.CUTTING]
    assert rows[-1][1].reactions == 0
    rows = _run(script, 6.0, lambda t: _tlm(abort=1.0 if 2.0 <= t < 2.5 else
                                            0.5 if t >= 4.5 else 0.0, p=(0.05, 0.0, 0.0)))
    assert _changes(rows)[-1] == (pytest.approx(5.6), P.RETURNING)
    s_front = 0.01 + 0.5 * 0.005 * 0.5 + 0.005 * (2.3 - 1.0) + 0.5 * 0.005 * 0.5
    st, c = _by_t(rows)[5.3]
    assert st.s_front == pytest.approx(s_front, abs=1e-12)
    assert c[CMD_P][0] == pytest.approx(s_front - 0.004, abs=1e-12)


def test_a_video_cue_of_kind_1_is_reacted_to():
    """Any non-zero kind in TLM_TRUTH is a cue, kind 1 included: seen at 2.0 s, stop at 2.3 s."""
    script = OperatorScript(_react_plan())
    rows = _run(script, 2.5, lambda t: _tlm(truth=1.0 if 2.0 <= t < 2.5 else 0.0))
    assert _changes(rows)[-1] == (pytest.approx(2.3), P.STOPPED)
    assert rows[-1][1].t_seen == 2.0 and rows[-1][1].reactions == 1


def test_a_cue_seen_while_waiting_to_resume_is_not_reacted_to_even_after_the_resume():
    """The abort at 2.0 s is reacted to; a video cue at 4.9 s, during the wait before the
    resume (4.1 to 5.1 s), is seen but not a new failure to react to, even though the 0.3 s
    reaction time would end after the resume: the timeline is the one-reaction timeline."""
    script = OperatorScript(_react_plan())

    def tlm(t):
        return _tlm(abort=1.0 if 2.0 <= t < 2.5 else 0.0, truth=2.0 if 4.9 <= t < 5.0 else 0.0)

    rows = _run(script, 12.0, tlm)
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.CUTTING),
                              (pytest.approx(2.3), P.STOPPED),
                              (pytest.approx(2.8), P.BACKING_OFF),
                              (pytest.approx(4.1), P.RESUMING),
                              (pytest.approx(5.6), P.RETURNING),
                              (pytest.approx(11.1), P.CUTTING)]
    st = rows[-1][1]
    assert st.reactions == 1 and st.t_seen == pytest.approx(4.9) and st.resume == 1


def test_a_second_failure_seen_while_holding_after_the_resume_gets_its_own_resume():
    """With a 4 mm back-off: abort at 2.0 s, stop 2.3 s, back off 2.8 s, resume 5.1 s
    (counter 1); a second abort at 5.2 s, during the 0.5 s hold after the resume, is reacted
    to at 5.5 s: stop, back off again from 6.0 s (1.3 s), wait from 7.3 s, resume at 8.3 s
    (counter 2), return 8 mm from 8.8 s."""
    script = OperatorScript(_react_plan())
    rows = _run(script, 9.0, _abort((2.0, 2.5), (5.2, 5.5)))
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.CUTTING),
                              (pytest.approx(2.3), P.STOPPED), (pytest.approx(2.8), P.BACKING_OFF),
                              (pytest.approx(4.1), P.RESUMING), (pytest.approx(5.5), P.STOPPED),
                              (pytest.approx(6.0), P.BACKING_OFF),
                              (pytest.approx(7.3), P.RESUMING), (pytest.approx(8.8), P.RETURNING)]
    cmd = _by_t(rows)
    assert [cmd[t][1][CMD_RESUME] for t in (5.0, 5.1, 8.2, 8.3)] == [0.0, 1.0, 1.0, 2.0]
    assert rows[-1][1].reactions == 2


def test_without_back_off_each_reaction_waits_and_sends_its_own_resume():
    """backoff 0: abort at 2.0 s, stop 2.3 s until 2.8 s (the cut front: where it stopped),
    wait 1 s, resume at 3.8 s (counter 1), hold 0.5 s; a second abort at 3.9 s (during that
    hold) is reacted to at 4.2 s: hold 0.5 s, wait 1 s, resume at 5.7 s (counter 2), cut on
    at 6.2 s."""
    script = OperatorScript(_react_plan(backoff=0.0))
    rows = _run(script, 6.5, _abort((2.0, 2.5), (3.9, 4.2)))
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.CUTTING),
                              (pytest.approx(2.3), P.STOPPED), (pytest.approx(2.8), P.RESUMING),
                              (pytest.approx(4.2), P.STOPPED), (pytest.approx(4.7), P.RESUMING),
                              (pytest.approx(6.2), P.CUTTING)]
    cmd = _by_t(rows)
    assert [cmd[t][1][CMD_RESUME] for t in (3.7, 3.8, 5.6, 5.7)] == [0.0, 1.0, 1.0, 2.0]
    # Where the cut stopped: 10 mm + 1.25 mm (ramp) + 6.5 mm (cruise) + 1.25 mm (ramp).
    assert cmd[3.0][0].s_front == pytest.approx(0.019, abs=1e-12)
    assert cmd[3.0][1][CMD_P][0] == pytest.approx(0.019, abs=1e-12)


def test_a_back_off_within_the_tolerance_leaves_nothing_to_return_over():
    """backoff 1e-9 m (the event tolerance): after the resume the cut goes on at once from
    where it is (1e-9 m behind the front counts as at it), with no return phase."""
    script = OperatorScript(_react_plan(backoff=1e-9))
    rows = _run(script, 5.0, _abort((2.0, 2.5)))
    assert [p for _, p in _changes(rows)] == [P.TOUCHDOWN, P.CUTTING, P.STOPPED, P.BACKING_OFF,
                                              P.RESUMING, P.CUTTING]
    # The 1e-9 m back-off is a short move of two ramps √(1e-9·0.5/0.005) s (0.63 ms in all):
    # the cut goes on at 2.8 s + 0.63 ms + 1.0 + 0.5 s from 19 mm − 1e-9 m. (A 1e-9 m return
    # at 0.8 mm/s would take 1.6 ms: a tick 0.8 ms after 4.3 s sees the cut, not a return.)
    assert _changes(rows)[-1] == (pytest.approx(4.31), P.CUTTING)
    by_t = _by_t(rows)
    st = by_t[4.3][0]
    assert st.phase == P.RESUMING and st.s_front == pytest.approx(0.019, abs=1e-12)
    assert script.step(st, 4.3008, _tlm()).phase == P.CUTTING
    s0, t_cut = st.s_front - 1e-9, 2.8 + 2 * math.sqrt(1e-9 * 0.5 / 0.005) + 1.5
    d, v = _move(4.5 - t_cut, 0.5, 0.005, (0.2 - s0) / 0.005)
    assert by_t[4.5][1][CMD_P][0] == pytest.approx(s0 + d, abs=1e-12)
    assert by_t[4.5][1][CMD_V][0] == pytest.approx(v, abs=1e-12)


def test_a_resume_under_a_held_abort_on_a_tilted_seam_takes_the_robot_s_seam_coordinate():
    """The abort still shows at the resume (5.1 s): the operator continues from the seam
    coordinate of the measured TLM_P (here s = 12 mm, 3 mm aside, 1 mm up), which is then also
    the cut front; the back-off before it is along −u of the tilted seam."""
    seam = _seam(tilted=True)
    p_robot = seam.point(0.012, 0.003, 0.001)
    script = OperatorScript(_react_plan(seam=seam))

    def tlm(t):
        return _tlm(abort=1.0 if 2.0 <= t < 2.5 or 4.9 <= t < 5.2 else 0.0, p=p_robot)

    rows = _run(script, 6.0, tlm)
    assert [p for _, p in _changes(rows)] == [P.TOUCHDOWN, P.CUTTING, P.STOPPED, P.BACKING_OFF,
                                              P.RESUMING, P.CUTTING]
    # (Up to the resume: there the command jumps to where the gate holds the robot.)
    assert _check_kinematics(script, rows[:500], 0.01) > 300
    st, c = _by_t(rows)[5.3]
    assert st.s0 == pytest.approx(0.012, abs=1e-12) and st.s_front == pytest.approx(0.012,
                                                                                   abs=1e-12)
    assert c[CMD_P] == pytest.approx(seam.point(0.012, 0.0, 0.0), abs=1e-12)


def test_moves_at_one_metre_per_second_are_moves_like_any_other():
    """Cruise speeds of exactly 1 m/s (cutting, return) with 20 ms ramps: the cut from 0.5 s
    is at 10 mm + 80 mm = 90 mm at 0.6 s; a reaction at 0.65 s while cruising decelerates over
    20 ms to 150 mm; back-off 50 mm, return 50 mm at 1 m/s (velocity = d(position)/dt), done at
    the seam's end (200 mm)."""
    plan = CutPlan(seam=_seam(), s_start=0.0, approach_height=0.005, touchdown_speed=0.01,
                   force_ramp_time=0.0, cutting_speed=1.0, speed_ramp_time=0.02,
                   reaction_time=0.05, stop_time=0.1, backoff=0.05, backoff_speed=1.0,
                   return_speed=1.0, wait=0.1, resume_hold=0.1)
    script = OperatorScript(plan)
    rows = _run(script, 1.3, _abort((0.6, 0.7)))
    assert _changes(rows) == [(0.0, P.TOUCHDOWN), (pytest.approx(0.5), P.CUTTING),
                              (pytest.approx(0.65), P.STOPPED),
                              (pytest.approx(0.75), P.BACKING_OFF),
                              (pytest.approx(0.82), P.RESUMING),
                              (pytest.approx(1.02), P.RETURNING),
                              (pytest.approx(1.09), P.CUTTING), (pytest.approx(1.16), P.DONE)]
    assert _check_kinematics(script, rows, 1.0) > 40
    cmd = _by_t(rows)
    assert cmd[0.6][1][CMD_P][0] == pytest.approx(0.09, abs=1e-12)
    assert cmd[0.6][1][CMD_V] == pytest.approx((1.0, 0.0, 0.0), abs=1e-15)
    assert cmd[0.8][0].s_front == pytest.approx(0.15, abs=1e-12)
    assert cmd[1.05][1][CMD_V] == pytest.approx((1.0, 0.0, 0.0), abs=1e-15)
    assert cmd[1.3][1][CMD_P][0] == pytest.approx(0.2, abs=1e-12)


# ---------------------------------------------------------------- the guard
def _many_pauses_plan(n):
    return CutPlan(seam=_seam(), s_start=0.0, approach_height=0.005, touchdown_speed=0.01,
                   force_ramp_time=0.0, pauses=[(0.005 * (k + 1), 0.1) for k in range(n)])


def test_one_tick_may_cross_63_phase_changes_but_not_64():
    """The bound on phase changes in one tick is 64: after the tick at 0 s (approach over,
    touching down), one tick at 1000 s crosses the cut's start, 2 changes per pause and the
    end: 62 with 30 pauses (done at the end), 64 with 31 (refused, with its message)."""
    script = OperatorScript(_many_pauses_plan(30))
    st = script.step(script.initial_state(), 0.0, _tlm())
    assert st.phase == P.TOUCHDOWN
    st = script.step(st, 1000.0, _tlm())
    assert st.phase == P.DONE and script.command(st, 1000.0)[CMD_P][0] == pytest.approx(0.2)
    script = OperatorScript(_many_pauses_plan(31))
    st = script.step(script.initial_state(), 0.0, _tlm())
    with pytest.raises(RuntimeError,
                       match=r"^ScriptedOperator: too many phase changes in one tick$"):
        script.step(st, 1000.0, _tlm())
