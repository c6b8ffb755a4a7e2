"""OperatorScript without Drake: the smooth move, the phase sequence and the late reaction."""

from __future__ import annotations

import pytest
from mlicut.systems.operator_plan import (
    CutPlan,
    OperatorPhase,
    OperatorScript,
    _move,
    _plan_move,
)
from mlicut.systems.seam import Seam
from mlicut.systems.signals import CMD_P, CMD_RESUME, TLM_ABORT, TLM_SIZE

SEAM = Seam("test", (0.0, 0.0, 0.0), (0.2, 0.0, 0.0), (0.0, 0.0, 1.0))  # seam = world x


def test_smooth_move_covers_its_distance_and_ends_at_rest():
    """Smoothstep ramps cost no distance: a move planned for d m at v ends d m away, at rest,
    one ramp after a constant-speed move would (the integral of 3x²−2x³ over [0, 1] is 1/2)."""
    d, v, ramp = 0.02, 0.005, 0.5
    r, peak, dec = _plan_move(d, v, ramp)
    assert (r, peak, dec) == (ramp, v, pytest.approx(d / v))
    assert _move(dec + r, r, peak, dec) == (pytest.approx(d, abs=1e-15), 0.0)
    assert _move(0.5 * r, r, peak, dec)[1] == pytest.approx(0.5 * v)  # smoothstep(½) = ½
    # Too short to reach cruise speed: same shape, lower peak, same distance.
    r, peak, dec = _plan_move(1e-3, v, ramp)
    assert peak < v and _move(dec + r, r, peak, dec)[0] == pytest.approx(1e-3, abs=1e-15)


def _run(script: OperatorScript, t_end: float, tlm=lambda t: [0.0] * TLM_SIZE, T=0.01):
    st = script.initial_state()
    phases, cmds = [], []
    for k in range(int(round(t_end / T)) + 1):
        t = k * T
        st = script.step(st, t, tlm(t))
        phases.append(st.phase)
        cmds.append(script.command(st, t))
    return st, phases, cmds


def test_clean_cut_visits_the_phases_in_order_and_stops_at_the_end():
    plan = CutPlan(seam=SEAM, s_start=0.01, stop_at=0.03, pauses=[(0.02, 0.5)],
                   approach_height=0.01, touchdown_speed=0.01)
    st, phases, cmds = _run(OperatorScript(plan), 12.0)
    seen = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
    assert seen == [OperatorPhase.TOUCHDOWN, OperatorPhase.CUTTING, OperatorPhase.PAUSED,
                    OperatorPhase.CUTTING, OperatorPhase.DONE]
    assert cmds[-1][CMD_P][0] == pytest.approx(0.03, abs=1e-12)  # seam x = world x
    assert st.reactions == 0 and OperatorPhase.BACKING_OFF.label == "backing_off"


def test_an_abort_in_the_telemetry_stops_the_cut_a_reaction_time_later():
    plan = CutPlan(seam=SEAM, s_start=0.01, approach_height=0.01, touchdown_speed=0.01,
                   reaction_time=0.7)
    t_abort = 3.0

    def tlm(t):
        y = [0.0] * TLM_SIZE
        y[TLM_ABORT] = 1.0 if t >= t_abort - 1e-9 else 0.0
        return y

    st, phases, cmds = _run(OperatorScript(plan), 4.0, tlm)
    k_stop = phases.index(OperatorPhase.STOPPED)
    assert k_stop * 0.01 == pytest.approx(t_abort + 0.7, abs=1e-9)
    assert st.reactions == 1 and cmds[-1][CMD_RESUME] == 0.0


def test_an_abort_seen_after_the_plan_is_done_is_recovered_from_not_ignored():
    """Development campaign seed 1, trial 14: the monitor aborted 0.5 s before the command
    reached the stop point; the operator saw it only after that, was DONE, ignored it, and
    the gate held the blade 5 mm short of the end for the last 26 s of the run."""
    plan = CutPlan(seam=SEAM, s_start=0.01, stop_at=0.03, approach_height=0.01,
                   touchdown_speed=0.01, reaction_time=0.7)
    _, clean, _ = _run(OperatorScript(plan), 12.0)
    t_done = clean.index(OperatorPhase.DONE) * 0.01
    t_abort = t_done - 0.2  # the reaction falls due 0.5 s after DONE

    def tlm(t):
        y = [0.0] * TLM_SIZE
        y[TLM_ABORT] = 1.0 if t >= t_abort - 1e-9 else 0.0
        return y

    st, phases, _ = _run(OperatorScript(plan), t_done + 8.0, tlm)
    k_stop = phases.index(OperatorPhase.STOPPED)
    assert k_stop * 0.01 == pytest.approx(t_abort + 0.7, abs=1e-9)
    assert phases[k_stop - 1] == OperatorPhase.DONE
    after = phases[k_stop:]
    assert OperatorPhase.BACKING_OFF in after and OperatorPhase.RESUMING in after
    assert st.reactions == 1 and st.resume == 1
