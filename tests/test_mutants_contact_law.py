"""The contact law, mechanism by mechanism, against the equations of its module docstring
(written against the survivors of `.ci/mutation systems/mli_contact_law.py`).

Most cases use a uniform material (no μ_k, F_c variation: μ_k = 0.5, F_c = 4 N exactly), so
every force is a hand-computed number; the geometry cases use a tilted seam and a rotated,
spinning cutter against numpy. Every law is built inside a test (mutmut credits a test only
with the code it runs).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from mlicut.monitor import Condition
from mlicut.systems.mli_contact_config import MECHANISM_CODES, AnomalySpec, MaterialParams
from mlicut.systems.mli_contact_law import (
    I_DELTA,
    I_HOOKED,
    I_ONSET0,
    I_PROGRESS,
    I_SLIDING,
    I_TRUTH,
    ContactLaw,
)
from mlicut.systems.seam import Seam

H = 1e-3  # the law's default tick (s)


def _seam() -> Seam:
    return Seam("x", (0.0, 0.0, 0.0), (0.3, 0.0, 0.0), (0.0, 0.0, 1.0))  # seam = world x


def _uniform(**kw) -> MaterialParams:
    """A seam without drift; the bristle damped at 80 N·s/m (not the default), so that
    d_st·ṡ = 0.4 N at 5 mm/s and the hand-computed forces below stay round numbers."""
    kw.setdefault("stick_damping", 80.0)
    return MaterialParams(mu_k_amplitude=0.0, F_c_amplitude=0.0, **kw)


def _law(anomalies=(), strategy="compression", **mat) -> ContactLaw:
    return ContactLaw(seam=_seam(), material=_uniform(**mat), anomalies=anomalies,
                      strategy=strategy)


def _pose(s: float, y: float = 0.0, z: float = 0.0) -> list[list[float]]:
    return [[1.0, 0.0, 0.0, s], [0.0, 1.0, 0.0, y], [0.0, 0.0, 1.0, z]]


def _ticks(law, internal, n, s, z=-1e-3, sd=0.0, y=0.0, yd=0.0, zd=0.0, t0=0.0):
    """n ticks at a fixed pose and velocity; the seam-frame force (= W = T here) of each."""
    out = []
    for k in range(n):
        f_W, _, _ = law.step(t0 + (k + 1) * H, _pose(s, y, z), [0, 0, 0, sd, yd, zd], internal)
        out.append(f_W)
    return out


# ---------------------------------------------------------------- geometry (W, B, T, S frames)
def _rot(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def test_tip_state_and_forces_of_a_rotated_spinning_cutter_against_numpy():
    """p_WT = p_WB + R_WB·p_BT, v_WT = v_WB + ω×(R_WB·p_BT), in seam coordinates; the force
    f_S → f_W = R_WS·f_S → f_T = R_BTᵀ·R_WBᵀ·f_W (eqs. of `tip_state`, `_forces_W_T`)."""
    seam = Seam("tilted", (0.1, -0.2, 0.3), (0.35, 0.05, 0.25), (0.1, 0.2, 1.0))
    R_WB = _rot((0.3, -0.5, 0.8), 0.7)
    R_BT = _rot((1.0, 0.4, -0.2), -0.4)
    p_BT = np.array([0.01, -0.02, 0.15])
    R_WS = np.array(seam.R_WS())
    # Put the tip 1 mm under the surface, 2 mm off the seam line, 0.05 m along it.
    p_WT = np.array(seam.point(0.05, 2e-3, -1e-3))
    p_WB = p_WT - R_WB @ p_BT
    w = np.array([0.2, -0.1, 0.3])
    v_WB = np.array([0.004, 0.001, -0.002])
    X = [list(R_WB[i]) + [float(p_WB[i])] for i in range(3)]
    V = list(w) + list(v_WB)
    law = ContactLaw(seam=seam, p_BT=tuple(p_BT), R_BT=tuple(map(tuple, R_BT)),
                     material=_uniform())
    tip_np = np.concatenate([R_WS.T @ (p_WB + R_WB @ p_BT - np.array(seam.p_WStart)),
                             R_WS.T @ (v_WB + np.cross(w, R_WB @ p_BT))])
    np.testing.assert_allclose(law.tip_state(X, V), tip_np, rtol=0, atol=1e-15)
    internal = law.initial_state()
    f_W, f_T, tip = law.step(H, X, V, internal)
    np.testing.assert_allclose(tip, tip_np, rtol=0, atol=1e-15)
    f_S = R_WS.T @ np.array(f_W)
    s, y, z, sd, yd, zd = tip_np
    # Normal: the MLI spring-damper; lateral: the slot (|y| < w/2); along: the first tick of
    # the bristle from rest, below its limits: -(k_st·ṡ·h + d_st·ṡ).
    m = _uniform()
    assert f_S[2] == pytest.approx(-m.normal_stiffness * z - m.normal_damping * zd, abs=1e-12)
    assert f_S[1] == pytest.approx(-(m.lateral_stiffness * y + m.lateral_damping * yd),
                                   abs=1e-12)
    fn = -m.normal_stiffness * z - m.normal_damping * zd
    ft = m.stick_stiffness * sd * H + m.stick_damping * sd
    ft = min(max(ft, -m.static_ratio * m.mu_k_mean * fn),
             m.static_ratio * (m.mu_k_mean * fn + m.F_c_mean))
    assert sd != 0.0 and f_S[0] == pytest.approx(-ft, abs=1e-12)
    np.testing.assert_allclose(f_T, R_BT.T @ R_WB.T @ np.array(f_W), rtol=0, atol=1e-14)
    # Without R_BT the tip frame is the body frame.
    law_b = ContactLaw(seam=seam, p_BT=tuple(p_BT), material=_uniform())
    f_W2, f_B, _ = law_b.step(H, X, V, law_b.initial_state())
    np.testing.assert_allclose(f_W2, f_W, rtol=0, atol=1e-15)
    np.testing.assert_allclose(f_B, R_WB.T @ np.array(f_W), rtol=0, atol=1e-14)


# ---------------------------------------------------------------- normal force and the surface
def test_compression_spring_damper_pushes_and_never_pulls():
    law = _law()
    m = law.material
    (f,) = _ticks(law, law.initial_state(), 1, 0.1, z=-2e-3, zd=-0.01)
    assert f[2] == pytest.approx(m.normal_stiffness * 2e-3 + m.normal_damping * 0.01, rel=1e-12)
    # Rising fast out of the MLI: k·depth − d·ż < 0 is clipped to 0, still in contact: no
    # friction on F_n = 0, but the tape still resists (the bristle's first tick, 0.9 N).
    (f,) = _ticks(law, law.initial_state(), 1, 0.1, z=-1e-3, zd=0.2, sd=0.005)
    assert f[2] == 0.0 and f[0] == pytest.approx(-0.9, rel=1e-12)
    (f,) = _ticks(law, law.initial_state(), 1, 0.1, z=0.0, sd=0.005)  # on the surface: none
    assert f == [0.0, 0.0, 0.0]


@pytest.mark.parametrize(("s", "y", "inside"), [
    (-0.03, 0.0, True), (-0.0301, 0.0, False),  # the surface starts surface_margin before
    (0.33, 0.0, False),
    (0.1, 0.05, True), (0.1, -0.05, True), (0.1, 0.0501, False), (0.1, -0.0501, False),
])
def test_the_mli_surface_extends_by_its_margin_and_half_width(s, y, inside):
    law = _law()
    (f,) = _ticks(law, law.initial_state(), 1, s, y=y, z=-1e-3)
    assert (f[2] == pytest.approx(3.0, rel=1e-12)) if inside else f == [0.0, 0.0, 0.0]


def test_the_surface_ends_surface_margin_past_the_seam_end():
    law = _law()
    m = law.material
    s_hi = law.seam.length + m.surface_margin
    (f,) = _ticks(law, law.initial_state(), 1, s_hi, z=-1e-3)
    assert f[2] == pytest.approx(3.0, rel=1e-12)
    (f,) = _ticks(law, law.initial_state(), 1, s_hi + 1e-6, z=-1e-3)
    assert f == [0.0, 0.0, 0.0]


@pytest.mark.parametrize(("y", "held"), [(0.0124, True), (-0.0124, True), (0.0125, False),
                                          (-0.0125, False)])
def test_the_slot_holds_the_blade_only_inside_the_tape(y, held):
    law = _law()
    m = law.material
    (f,) = _ticks(law, law.initial_state(), 1, 0.1, y=y, z=-1e-3, yd=0.01)
    expect = -(m.lateral_stiffness * y + m.lateral_damping * 0.01) if held else 0.0
    assert f[1] == pytest.approx(expect, abs=1e-15)


def test_tension_hooks_in_the_slot_pulls_back_and_releases_above_the_release_height():
    law = _law(strategy="tension")
    m = law.material
    internal = law.initial_state()
    (f,) = _ticks(law, internal, 1, 0.1, z=2e-3)  # above the tape, not hooked yet: no force
    assert f == [0.0, 0.0, 0.0] and internal[I_HOOKED] == 0.0
    (f,) = _ticks(law, internal, 1, 0.1, z=0.0)  # at the surface in the slot: hooks
    assert internal[I_HOOKED] == 1.0 and f == [0.0, 0.0, 0.0]
    (f,) = _ticks(law, internal, 1, 0.1, z=2e-3, zd=0.01)  # lifted: the tape pulls it back
    assert f[2] == pytest.approx(-(m.tape_stiffness * 2e-3 + m.tape_damping * 0.01), rel=1e-12)
    assert internal[I_HOOKED] == 1.0
    # Fast downward: the tape does not push.
    (f,) = _ticks(law, internal, 1, 0.1, z=1e-3, zd=-1.0)
    assert f[2] == 0.0 and internal[I_HOOKED] == 1.0
    # At the release height exactly it is still hooked; above it the tape lets go.
    (f,) = _ticks(law, internal, 1, 0.1, z=m.tape_release_height)
    assert internal[I_HOOKED] == 1.0
    assert f[2] == pytest.approx(-m.tape_stiffness * m.tape_release_height, rel=1e-12)
    (f,) = _ticks(law, internal, 1, 0.1, z=m.tape_release_height + 1e-6)
    assert internal[I_HOOKED] == 0.0 and f == [0.0, 0.0, 0.0]
    # Out of the slot the blade unhooks too, and below the surface it is compression again.
    _ticks(law, internal, 1, 0.1, z=0.0)
    assert internal[I_HOOKED] == 1.0
    _ticks(law, internal, 1, 0.1, y=0.02, z=1e-3)
    assert internal[I_HOOKED] == 0.0
    (f,) = _ticks(law, internal, 1, 0.1, z=-1e-3)
    assert internal[I_HOOKED] == 1.0 and f[2] == pytest.approx(3.0, rel=1e-12)


def test_compression_never_hooks():
    law = _law()
    internal = law.initial_state()
    _ticks(law, internal, 1, 0.1, z=-1e-3)
    (f,) = _ticks(law, internal, 1, 0.1, z=2e-3)
    assert internal[I_HOOKED] == 0.0 and f == [0.0, 0.0, 0.0]


def test_tearing_loses_its_fraction_of_the_tape_tension():
    law = _law([AnomalySpec("tearing", start=0.0, duration=10.0, magnitude=0.25)],
               strategy="tension")
    m = law.material
    internal = law.initial_state()
    _ticks(law, internal, 1, 0.1, z=0.0)
    (f,) = _ticks(law, internal, 1, 0.1, z=2e-3)
    assert f[2] == pytest.approx(-0.75 * m.tape_stiffness * 2e-3, rel=1e-12)


# ---------------------------------------------------------------- along the seam: the bristle
def test_breakaway_from_rest_at_the_static_limit_then_kinetic():
    """1 mm deep (F_n = 3 N): kinetic limit μ_k·F_n + F_c = 5.5 N, static 1.3 × 5.5 = 7.15 N.
    From rest at 5 mm/s the bristle deflects 5 µm per tick: f = k_st·δ + d_st·ṡ =
    0.5·k + 0.4 N at tick k, clipped to 7.15 N at tick 14 (stuck: kst·δ = 7 N), breaking
    away at tick 15 (kst·δ = 7.5 N > 7.15 N) to the kinetic 5.5 N."""
    law = _law()
    internal = law.initial_state()
    fx, sliding, delta = [], [], []
    for k in range(16):
        (f,) = _ticks(law, internal, 1, 0.1, sd=0.005, t0=k * H)
        fx.append(-f[0])
        sliding.append(internal[I_SLIDING])
        delta.append(internal[I_DELTA])
    for k in range(1, 14):
        assert fx[k - 1] == pytest.approx(0.5 * k + 0.4, rel=1e-9)
        assert delta[k - 1] == pytest.approx(k * 5e-6, rel=1e-9)
    assert fx[13] == pytest.approx(7.15, rel=1e-12) and sliding[:14] == [0.0] * 14
    assert fx[14] == pytest.approx(5.5, rel=1e-12) and sliding[14] == 1.0
    assert delta[14] == pytest.approx(5.5e-5, rel=1e-12)  # δ clipped to the kinetic limit
    assert fx[15] == pytest.approx(5.5, rel=1e-12) and sliding[15] == 1.0
    assert internal[I_PROGRESS] == 0.1


def test_backward_breakaway_has_no_cutting_force():
    """Backward the limit is μ_k·F_n only: static 1.3 × 1.5 = 1.95 N, kinetic 1.5 N."""
    law = _law()
    internal = law.initial_state()
    fx = [_ticks(law, internal, 1, 0.1, sd=-0.005, t0=k * H)[0][0] for k in range(5)]
    assert fx[:3] == pytest.approx([0.9, 1.4, 1.9], rel=1e-9)
    assert fx[3] == pytest.approx(1.5, rel=1e-12) and fx[4] == pytest.approx(1.5, rel=1e-12)
    assert internal[I_SLIDING] == 1.0 and internal[I_DELTA] == pytest.approx(-1.5e-5)
    assert internal[I_PROGRESS] == 0.0  # moving back cuts nothing


def test_a_sliding_blade_sticks_again_only_when_slower_than_stick_velocity():
    law = _law()
    m = law.material
    internal = law.initial_state()
    _ticks(law, internal, 30, 0.1, sd=0.005)
    assert internal[I_SLIDING] == 1.0
    # Slowing to exactly stick_velocity: still sliding (the test is |ṡ| < stick_velocity).
    internal[I_DELTA] = 1e-5  # an unsaturated bristle
    _ticks(law, internal, 1, 0.1, sd=m.stick_velocity, t0=0.1)
    assert internal[I_SLIDING] == 1.0
    internal[I_DELTA] = 1e-5
    _ticks(law, internal, 1, 0.1, sd=-m.stick_velocity, t0=0.2)
    assert internal[I_SLIDING] == 1.0
    internal[I_DELTA] = 1e-5
    (f,) = _ticks(law, internal, 1, 0.1, sd=0.0, t0=0.3)
    assert internal[I_SLIDING] == 0.0 and f[0] == pytest.approx(-1.0, rel=1e-12)
    # Stuck again: the static limit is back (the bristle holds 7 N < 7.15 N at rest).
    internal[I_DELTA] = 7e-5
    (f,) = _ticks(law, internal, 1, 0.1, sd=0.0, t0=0.4)
    assert internal[I_SLIDING] == 0.0 and f[0] == pytest.approx(-7.0, rel=1e-12)
    internal[I_DELTA] = -1.9e-5
    (f,) = _ticks(law, internal, 1, 0.1, sd=0.0, t0=0.5)
    assert internal[I_SLIDING] == 0.0 and f[0] == pytest.approx(1.9, rel=1e-12)


def test_lifting_off_resets_the_sliding_flag_and_the_bristle():
    law = _law()
    internal = law.initial_state()
    _ticks(law, internal, 30, 0.1, sd=0.005)
    assert internal[I_SLIDING] == 1.0 and internal[I_DELTA] > 0.0
    _ticks(law, internal, 1, 0.1, z=1e-3, sd=0.005)
    assert internal[I_SLIDING] == 0.0 and internal[I_DELTA] == 0.0


def test_the_cutting_force_acts_only_at_the_fresh_cut_front_on_the_tape():
    law = _law()
    m = law.material
    internal = law.initial_state()
    _ticks(law, internal, 30, 0.1, sd=0.005)
    assert internal[I_PROGRESS] == 0.1
    tol = m.cut_front_tolerance
    # Exactly the tolerance behind the front: still fresh tape; a bit more: cut tape, μ_k·F_n.
    (f,) = _ticks(law, internal, 1, 0.1 - tol, sd=0.005, t0=1.0)
    assert f[0] == pytest.approx(-5.5, rel=1e-12)
    (f,) = _ticks(law, internal, 1, 0.1 - tol - 1e-6, sd=0.005, t0=1.1)
    assert f[0] == pytest.approx(-1.5, rel=1e-12)
    assert internal[I_PROGRESS] == 0.1  # going back over the cut does not move the front


@pytest.mark.parametrize(("s", "fresh"), [(0.0, True), (-1e-6, False), ("end", True),
                                          ("past", False)])
def test_the_cutting_force_acts_only_on_the_tape(s, fresh):
    law = _law()
    length = law.seam.length
    s = {"end": length, "past": length + 1e-6}.get(s, s)
    internal = law.initial_state()
    f = _ticks(law, internal, 30, s, sd=0.005)[-1]
    assert f[0] == pytest.approx(-5.5 if fresh else -1.5, rel=1e-12)
    assert internal[I_PROGRESS] == (max(s, 0.0) if fresh else 0.0)


def test_out_of_the_slot_no_cutting_and_no_progress():
    law = _law()
    internal = law.initial_state()
    f = _ticks(law, internal, 30, 0.1, y=0.02, sd=0.005)[-1]
    assert f[0] == pytest.approx(-1.5, rel=1e-12) and f[1] == 0.0
    assert internal[I_PROGRESS] == 0.0


def test_progress_is_the_furthest_point_cut_moving_forward():
    law = _law()
    internal = law.initial_state()
    _ticks(law, internal, 5, 0.1, sd=0.005)
    assert internal[I_PROGRESS] == 0.1
    _ticks(law, internal, 1, 0.1002, sd=0.0)  # at rest: no cut
    assert internal[I_PROGRESS] == 0.1
    _ticks(law, internal, 1, 0.1002, sd=-0.001)  # backward: no cut
    assert internal[I_PROGRESS] == 0.1
    _ticks(law, internal, 1, 0.1002, sd=0.001)
    assert internal[I_PROGRESS] == 0.1002


# ---------------------------------------------------------------- anomalies
def test_bunching_ramps_in_gradually_and_ends_after_its_duration():
    """Sliding at 5.5 N from tick 15; bunching from t = 30 ms ramps +2 N over 20 ms, slower
    than the bristle (0.5 N per tick), which stays on its limit: F = 5.5 + 2·e."""
    spec = AnomalySpec("bunching", start=0.03, duration=0.05, magnitude=2.0, onset="gradual",
                       ramp=0.02)
    law = _law([spec])
    internal = law.initial_state()
    assert internal[I_ONSET0] == 0.03 and math.isnan(internal[I_ONSET0 + 1])
    seen = []
    for k in range(79):
        t = (k + 1) * H
        f, _, _ = law.step(t, _pose(0.1, 0.0, -1e-3), [0, 0, 0, 0.005, 0, 0], internal)
        seen.append((t, f[0], internal[I_TRUTH]))
    for t, fx, truth in seen[20:]:
        e = min(1.0, (t - 0.03) / 0.02) if t >= 0.03 else None
        assert truth == (0.0 if e is None else 1.0)
        assert fx == pytest.approx(-(5.5 + (2.0 * e if e is not None else 0.0)), rel=1e-9)
    assert seen[34][1] == pytest.approx(-6.0, rel=1e-9)  # t = 35 ms: e = 1/4
    assert law.truth(internal[I_TRUTH]) == [float(Condition.BUNCHING),
                                            float(MECHANISM_CODES["bunching"])]
    # Active on [onset, onset + duration): over at onset + duration exactly.
    f, _, _ = law.step(0.03 + 0.05, _pose(0.1, 0.0, -1e-3), [0, 0, 0, 0.005, 0, 0], internal)
    assert f[0] == pytest.approx(-5.5, rel=1e-12) and internal[I_TRUTH] == 0.0
    # Active from its onset exactly.
    internal = law.initial_state()
    law.step(0.0299, _pose(0.1, 0.0, -1e-3), [0, 0, 0, 0.0, 0, 0], internal)
    assert internal[I_TRUTH] == 0.0
    law.step(0.03, _pose(0.1, 0.0, -1e-3), [0, 0, 0, 0.0, 0, 0], internal)
    assert internal[I_TRUTH] == 1.0


def test_two_bunchings_add_and_the_truth_is_the_first_active_in_schedule_order():
    specs = [AnomalySpec("tearing", start=5.0, duration=1.0),
             AnomalySpec("bunching", start=0.0, duration=1.0, magnitude=1.0),
             AnomalySpec("bunching", start=0.0, duration=1.0, magnitude=2.0)]
    law = _law(specs)
    internal = law.initial_state()
    assert internal[I_TRUTH] == 2.0  # the first anomaly scheduled at t = 0, + 1
    assert internal[I_ONSET0:I_ONSET0 + 3] == [5.0, 0.0, 0.0]
    assert all(math.isnan(b) for b in internal[I_ONSET0 + 3:])
    f = _ticks(law, internal, 30, 0.1, sd=0.005)[-1]
    assert f[0] == pytest.approx(-8.5, rel=1e-12) and internal[I_TRUTH] == 2.0
    assert law.truth(internal[I_TRUTH]) == [float(Condition.BUNCHING),
                                            float(MECHANISM_CODES["bunching"])]


def test_initial_truth_is_none_without_an_anomaly_at_t0():
    law = _law([AnomalySpec("slipping", start=1.0), AnomalySpec("tearing", at=0.1)])
    internal = law.initial_state()
    assert internal[:I_ONSET0] == [0.0, 0.0, 0.0, 0.0, 0.0]
    assert internal[I_ONSET0:I_ONSET0 + 2] == [1.0, math.inf]
    assert law.truth(0.0) == [0.0, 0.0]
    assert law.truth(1.0) == [float(Condition.SLIDING), float(MECHANISM_CODES["slipping"])]
    assert law.truth(2.0) == [float(Condition.TEARING), float(MECHANISM_CODES["tearing"])]


def test_a_progress_triggered_anomaly_fires_when_the_front_reaches_it():
    law = _law([AnomalySpec("bunching", at=0.1, duration=1.0, magnitude=1.0)])
    internal = law.initial_state()
    _ticks(law, internal, 30, 0.0999, sd=0.005)
    assert internal[I_ONSET0] == math.inf and internal[I_TRUTH] == 0.0
    _ticks(law, internal, 1, 0.1, sd=0.005, t0=0.5)  # the front reaches 0.1 in this tick
    assert internal[I_ONSET0] == math.inf
    f = _ticks(law, internal, 5, 0.1, sd=0.005, t0=0.6)[-1]  # fires on the progress seen
    assert internal[I_ONSET0] == pytest.approx(0.601) and internal[I_TRUTH] == 1.0
    assert f[0] == pytest.approx(-6.5, rel=1e-12)


def test_sinking_softens_the_mli_and_ploughs_in_proportion_to_depth():
    """Full sinking (e = 1): k_n × (1 − 0.5), and + magnitude × depth / 1 mm forward."""
    law = _law([AnomalySpec("sinking", start=0.0, duration=10.0, magnitude=2.0)])
    internal = law.initial_state()
    f = _ticks(law, internal, 300, 0.1, z=-2e-3, sd=0.005)[-1]
    fn = 0.5 * 3.0e3 * 2e-3  # 3 N
    assert f[2] == pytest.approx(fn, rel=1e-12)
    assert f[0] == pytest.approx(-(0.5 * fn + 2.0 * 2.0 + 4.0), rel=1e-12)


def test_sinking_half_ramped_softens_by_half_as_much():
    law = _law([AnomalySpec("sinking", start=0.0, duration=10.0, magnitude=2.0,
                            onset="gradual", ramp=0.2)])
    internal = law.initial_state()
    (f,) = _ticks(law, internal, 1, 0.1, z=-2e-3, t0=0.099)  # t = 0.1: e = 0.5
    assert f[2] == pytest.approx(3.0e3 * (1 - 0.5 * 0.5) * 2e-3, rel=1e-12)


def test_slipping_loses_its_fraction_of_f_c_and_the_slot_hold_and_cuts_nothing():
    law = _law([AnomalySpec("slipping", start=0.0, duration=10.0, magnitude=0.5)])
    m = law.material
    internal = law.initial_state()
    f = _ticks(law, internal, 30, 0.1, y=1e-3, sd=0.005)[-1]
    assert f[0] == pytest.approx(-(1.5 + 0.5 * 4.0), rel=1e-12)
    assert f[1] == 0.0  # e = 1: the slot hold is gone
    assert internal[I_PROGRESS] == 0.0
    law = _law([AnomalySpec("slipping", start=0.0, duration=10.0, magnitude=0.5,
                            onset="gradual", ramp=0.06)])
    internal = law.initial_state()
    f = _ticks(law, internal, 30, 0.1, y=1e-3, sd=0.005)[-1]  # e = 0.5 at t = 30 ms
    assert f[1] == pytest.approx(-0.5 * m.lateral_stiffness * 1e-3, rel=1e-12)
    assert f[0] == pytest.approx(-(1.5 + (1 - 0.25) * 4.0), rel=1e-12)


def test_tearing_half_ramped_halves_f_c():
    law = _law([AnomalySpec("tearing", start=0.0, duration=10.0, onset="gradual", ramp=0.06)])
    internal = law.initial_state()
    f = _ticks(law, internal, 30, 0.1, sd=0.005)[-1]
    assert f[0] == pytest.approx(-(1.5 + 0.5 * 4.0), rel=1e-12)
    assert internal[I_PROGRESS] == 0.0


def test_a_hard_obstruction_in_contact_adds_its_spring_to_the_forward_limit():
    """Time-triggered: the barrier appears obstruction_gap ahead of the blade; pressed 1 mm
    into it the blade slides at μ_k·F_n + F_c + k_b·1 mm."""
    law = _law([AnomalySpec("hard_obstruction", start=0.0, duration=10.0, magnitude=2.0e4)])
    m = law.material
    internal = law.initial_state()
    _ticks(law, internal, 1, 0.1, sd=0.0)
    s_b = internal[I_ONSET0 + 1]
    assert s_b == 0.1 + m.obstruction_gap
    f = _ticks(law, internal, 400, s_b + 1e-3, sd=0.005, t0=0.001)[-1]
    assert f[0] == pytest.approx(-(5.5 + 20.0), rel=1e-12)
    assert internal[I_ONSET0 + 1] == s_b  # placed once
    # At the barrier exactly there is no barrier force (and 1 mm behind the cut front only
    # friction resists).
    f = _ticks(law, internal, 30, s_b, sd=0.005, t0=1.0)[-1]
    assert f[0] == pytest.approx(-1.5, rel=1e-12)


def test_a_hard_obstruction_holds_a_resting_blade_without_static_excess():
    law = _law([AnomalySpec("hard_obstruction", at=0.05, duration=10.0, magnitude=1.0e4)])
    internal = law.initial_state()
    internal[I_PROGRESS] = 0.05  # the front is at the obstruction: it fires at once
    internal[I_DELTA] = 1e-4  # the bristle pushed 10 N: more than the barrier's 5.5 + 5 N?
    (f,) = _ticks(law, internal, 1, 0.0505, sd=0.0)
    assert internal[I_ONSET0 + 1] == 0.05
    # bar = 1e4 × 0.5 mm = 5 N > 0: no static excess, limit 5.5 + 5 = 10.5 N > 10 N: held.
    assert f[0] == pytest.approx(-10.0, rel=1e-12) and internal[I_SLIDING] == 0.0
    internal[I_DELTA] = 1.1e-4  # 11 N > 10.5 N: breaks away, and the limit is the same
    (f,) = _ticks(law, internal, 1, 0.0505, sd=0.0, t0=0.1)
    assert f[0] == pytest.approx(-10.5, rel=1e-12) and internal[I_SLIDING] == 1.0


def test_out_of_contact_the_obstruction_is_a_spring_damper_that_only_pushes():
    law = _law([AnomalySpec("hard_obstruction", at=0.05, duration=10.0, magnitude=1.0e4)])
    m = law.material
    internal = law.initial_state()
    internal[I_PROGRESS] = 0.05
    (f,) = _ticks(law, internal, 1, 0.052, z=1e-3, sd=0.01)
    assert f[0] == pytest.approx(-(1.0e4 * 0.002 + m.obstruction_damping * 0.01), rel=1e-12)
    (f,) = _ticks(law, internal, 1, 0.052, z=1e-3, sd=-0.5)  # pulling away fast: no pull
    assert f[0] == 0.0
    (f,) = _ticks(law, internal, 1, 0.052, z=m.obstruction_height, sd=0.01)  # above its top
    assert f[0] == 0.0
    (f,) = _ticks(law, internal, 1, 0.05, z=1e-3, sd=0.01)  # at the barrier: not past it
    assert f[0] == 0.0
    (f,) = _ticks(law, internal, 1, 0.052, y=0.06, z=1e-3, sd=0.01)  # off the MLI surface
    assert f[0] == 0.0


def test_the_stiffest_of_two_obstructions_is_the_barrier():
    law = _law([AnomalySpec("hard_obstruction", at=0.05, duration=10.0, magnitude=1.0e4),
                AnomalySpec("hard_obstruction", at=0.06, duration=10.0, magnitude=2.0e4)])
    internal = law.initial_state()
    internal[I_PROGRESS] = 0.06
    (f,) = _ticks(law, internal, 1, 0.061, z=1e-3, sd=0.0)
    assert f[0] == pytest.approx(-2.0e4 * 0.001, rel=1e-12)
    assert internal[I_ONSET0 + 2:] == [0.05, 0.06]


# ---------------------------------------------------------------- construction and profiles
@pytest.mark.parametrize(("kw", "message"), [
    (dict(seam="x"), "seam must be a mlicut.systems.seam.Seam"),
    (dict(p_BT=(0.0, 0.0)), "p_BT must be 3 finite numbers (m)"),
    (dict(p_BT=(0.0, 0.0, math.nan)), "p_BT must be 3 finite numbers (m)"),
    (dict(strategy="push"), "strategy must be 'compression' or 'tension'"),
    (dict(material="soft"), "material must be a MaterialParams"),
    (dict(anomalies=["bunching"]), "anomalies must be AnomalySpec instances"),
    (dict(seed=-1), "seed must be a non-negative integer"),
    (dict(seed=1.5), "seed must be a non-negative integer"),
    (dict(period=0.0), "period must be > 0 s"),
    (dict(period=math.inf), "period must be > 0 s"),
])
def test_bad_construction_is_refused(kw, message):
    args = dict(seam=_seam()) | kw
    with pytest.raises(ValueError) as e:
        ContactLaw(**args)
    assert str(e.value) == message


def test_defaults_and_accepted_values():
    law = ContactLaw(seam=_seam(), seed=np.int64(0), period=0.002)
    assert law.material == MaterialParams() and law.strategy == "compression"
    assert law.period == 0.002 and law.p_BT == (0.0, 0.0, 0.0) and law.anomalies == ()
    assert ContactLaw(seam=_seam(), seed=np.int64(0)).mu_k(0.1) == law.mu_k(0.1)
    assert ContactLaw(seam=_seam()).F_c(0.1) == ContactLaw(seam=_seam(), seed=0).F_c(0.1)
    assert ContactLaw(seam=_seam()).F_c(0.1) != ContactLaw(seam=_seam(), seed=1).F_c(0.1)


def test_the_period_is_the_bristle_tick():
    law = ContactLaw(seam=_seam(), material=_uniform(), period=0.002)
    internal = law.initial_state()
    law.step(0.002, _pose(0.1, 0.0, -1e-3), [0, 0, 0, 0.005, 0, 0], internal)
    assert internal[I_DELTA] == pytest.approx(0.005 * 0.002, rel=1e-12)


def test_profiles_span_exactly_mean_plus_minus_amplitude_and_interpolate_linearly():
    """μ_k(s) = mean + amplitude·g(s) with max |g| = 1 over the tabulated grid (spacing
    min(correlation_length/10, 5 mm), from surface_margin before the seam start)."""
    mat = MaterialParams(mu_k_mean=0.5, mu_k_amplitude=0.2, F_c_mean=4.0, F_c_amplitude=1.5,
                         correlation_length=0.04)
    law = ContactLaw(seam=_seam(), material=mat, seed=7)
    ds = 0.004
    grid = -mat.surface_margin + ds * np.arange(int(math.ceil(0.36 / ds)) + 2)
    mu = np.array([law.mu_k(s) for s in grid])
    fc = np.array([law.F_c(s) for s in grid])
    assert np.max(np.abs(mu - 0.5)) == pytest.approx(0.2, rel=1e-12)
    assert np.max(np.abs(fc - 4.0)) == pytest.approx(1.5, rel=1e-12)
    # The mean of g over the grid is 0 (the profile is centred before scaling).
    assert np.mean(mu) == pytest.approx(0.5, abs=1e-12)
    # Linear between grid points, constant beyond the table.
    for i in (0, 10, 50):
        mid = 0.5 * (grid[i] + grid[i + 1])
        assert law.mu_k(mid) == pytest.approx(0.5 * (mu[i] + mu[i + 1]), abs=1e-12)
        q = grid[i] + 0.25 * ds
        assert law.F_c(q) == pytest.approx(0.75 * fc[i] + 0.25 * fc[i + 1], abs=1e-12)
    assert law.mu_k(-1.0) == mu[0] and law.mu_k(grid[0]) == mu[0]
    assert law.mu_k(100.0) == mu[-1] and law.mu_k(grid[-1]) == mu[-1]
    # Smooth over the correlation length: neighbouring samples differ by far less than the
    # profile's span (white noise would differ by about the span).
    assert np.max(np.abs(np.diff(mu))) < 0.1 * 0.4
    # Another seed, another profile; the same seed, the same.
    other = ContactLaw(seam=_seam(), material=mat, seed=8)
    assert other.mu_k(0.1) != law.mu_k(0.1)
    assert ContactLaw(seam=_seam(), material=mat, seed=7).F_c(0.123) == law.F_c(0.123)


def test_the_profile_is_the_gaussian_filtered_noise_of_its_docstring():
    """An independent construction of `_smooth_profile`: the seed's noise, convolved by an
    explicit sum with a Gaussian kernel of σ = correlation_length/2, centred, scaled."""
    mat = MaterialParams(mu_k_mean=0.5, mu_k_amplitude=0.2, F_c_mean=4.0, F_c_amplitude=1.5,
                         correlation_length=0.1)  # grid spacing min(0.01, 0.005) = 5 mm
    law = ContactLaw(seam=_seam(), material=mat, seed=3)
    ds = 0.005
    n = int(math.ceil((0.3 + 2 * mat.surface_margin) / ds)) + 2
    rng = np.random.default_rng(3)
    sigma = 0.05 / ds
    half = int(math.ceil(4 * sigma))
    offsets = range(-half, half + 1)
    weights = [math.exp(-0.5 * (j / sigma) ** 2) for j in offsets]
    total = sum(weights)

    def profile():
        noise = rng.standard_normal(n + 2 * half)
        g = [sum(w * noise[i + half + j] for w, j in zip(weights, offsets, strict=True)) / total
             for i in range(n)]
        g = np.array(g) - np.mean(g)
        return g / np.max(np.abs(g))

    g_mu, g_fc = profile(), profile()
    for i in (0, 7, 40, n - 1):
        s = -mat.surface_margin + i * ds
        assert law.mu_k(s) == pytest.approx(0.5 + 0.2 * g_mu[i], abs=1e-12)
        assert law.F_c(s) == pytest.approx(4.0 + 1.5 * g_fc[i], abs=1e-12)


# ---------------------------------------------------------------- more exact cases
def test_a_shallow_press_pushes_less_than_a_newton():
    law = _law()
    (f,) = _ticks(law, law.initial_state(), 1, 0.1, z=-1e-4)
    assert f[2] == pytest.approx(0.3, rel=1e-12)


def test_hooked_above_the_surface_the_tape_tension_is_the_normal_force_of_friction():
    """Pulled 2 mm up under the tape: F_n = −3 N, and sliding f_x = −(μ_k·|F_n| + F_c)."""
    law = _law(strategy="tension")
    internal = law.initial_state()
    _ticks(law, internal, 1, 0.1, z=0.0)
    f = _ticks(law, internal, 40, 0.1, z=2e-3, sd=0.005, t0=0.001)[-1]
    assert f[2] == pytest.approx(-3.0, rel=1e-12)
    assert f[0] == pytest.approx(-(0.5 * 3.0 + 4.0), rel=1e-12)


def test_hooked_at_the_surface_exactly_no_tape_force():
    law = _law(strategy="tension")
    internal = law.initial_state()
    _ticks(law, internal, 1, 0.1, z=0.0)
    (f,) = _ticks(law, internal, 1, 0.1, z=0.0, zd=0.01)
    assert internal[I_HOOKED] == 1.0 and f[2] == 0.0


def test_the_tape_never_pushes_even_a_little():
    law = _law(strategy="tension")
    m = law.material
    internal = law.initial_state()
    _ticks(law, internal, 1, 0.1, z=0.0)
    (f,) = _ticks(law, internal, 1, 0.1, z=1e-3, zd=-0.1)  # -(1.5 - 2) = +0.5 N: clipped
    assert -(m.tape_stiffness * 1e-3 - m.tape_damping * 0.1) == pytest.approx(0.5)
    assert f[2] == 0.0


def test_sinking_ploughs_only_below_the_surface_and_a_small_magnitude_counts():
    law = _law([AnomalySpec("sinking", start=0.0, duration=10.0, magnitude=0.5)],
               strategy="tension")
    internal = law.initial_state()
    _ticks(law, internal, 1, 0.1, z=0.0)
    f = _ticks(law, internal, 40, 0.1, z=2e-3, sd=0.005, t0=0.001)[-1]  # hooked, above
    assert f[0] == pytest.approx(-(0.5 * 3.0 + 4.0), rel=1e-12)
    law = _law([AnomalySpec("sinking", start=0.0, duration=10.0, magnitude=0.5)])
    f = _ticks(law, law.initial_state(), 300, 0.1, z=-2e-3, sd=0.005)[-1]
    assert f[0] == pytest.approx(-(0.5 * 3.0 + 0.5 * 2.0 + 4.0), rel=1e-12)


def test_two_sinkings_add_their_resistance():
    law = _law([AnomalySpec("sinking", start=0.0, duration=10.0, magnitude=1.0),
                AnomalySpec("sinking", start=0.0, duration=10.0, magnitude=2.0)])
    f = _ticks(law, law.initial_state(), 300, 0.1, z=-2e-3, sd=0.005)[-1]
    assert f[0] == pytest.approx(-(0.5 * 3.0 + 3.0 * 2.0 + 4.0), rel=1e-12)


def test_the_truth_is_the_first_of_two_active_anomalies():
    law = _law([AnomalySpec("slipping", start=0.0, duration=1.0),
                AnomalySpec("bunching", start=0.0, duration=1.0)])
    internal = law.initial_state()
    _ticks(law, internal, 3, 0.1)
    assert internal[I_TRUTH] == 1.0


def test_a_pending_progress_anomaly_does_not_hide_a_later_one():
    """The first anomaly waits for the front at 0.2 m; the second (time-triggered, then a
    progress-triggered third at 0.05 m) act meanwhile; onsets are stored per anomaly."""
    law = _law([AnomalySpec("tearing", at=0.2, duration=1.0),
                AnomalySpec("bunching", start=0.0, duration=1.0, magnitude=1.0),
                AnomalySpec("bunching", at=0.05, duration=1.0, magnitude=2.0)])
    internal = law.initial_state()
    f = _ticks(law, internal, 40, 0.1, sd=0.005)[-1]
    assert internal[I_TRUTH] == 3.0  # the third began last
    assert internal[I_ONSET0:I_ONSET0 + 3] == [math.inf, 0.0, pytest.approx(0.002)]
    assert f[0] == pytest.approx(-(5.5 + 3.0), rel=1e-12)


def test_of_two_equally_stiff_obstructions_the_first_is_the_barrier():
    law = _law([AnomalySpec("hard_obstruction", at=0.05, duration=10.0, magnitude=1.0e4),
                AnomalySpec("hard_obstruction", at=0.06, duration=10.0, magnitude=1.0e4)])
    internal = law.initial_state()
    internal[I_PROGRESS] = 0.06
    (f,) = _ticks(law, internal, 1, 0.055, z=1e-3, sd=0.0)
    assert f[0] == pytest.approx(-1.0e4 * 0.005, rel=1e-12)


@pytest.mark.parametrize("contact", [True, False])
def test_a_soft_obstruction_and_a_small_penetration_count(contact):
    """k_b = 0.5 N/m, and 1e4 N/m pressed 50 µm in (0.5 N): both below 1 N, both count."""
    z = -1e-3 if contact else 1e-3
    law = _law([AnomalySpec("hard_obstruction", at=0.05, duration=10.0, magnitude=0.5)])
    internal = law.initial_state()
    internal[I_PROGRESS] = 0.05
    (f,) = _ticks(law, internal, 1, 0.07, z=z, sd=0.0)
    if not contact:  # the barrier spring alone: 0.5 N/m × 20 mm
        assert f[0] == pytest.approx(-0.5 * 0.02, rel=1e-12)
    law = _law([AnomalySpec("hard_obstruction", at=0.05, duration=10.0, magnitude=1.0e4)])
    internal = law.initial_state()
    internal[I_PROGRESS] = 0.05
    internal[I_DELTA] = 7.5e-5  # 7.5 N: above the kinetic 5.5 N + 0.5 N, below static 7.15 + 0.5
    (f,) = _ticks(law, internal, 1, 0.05005, z=z, sd=0.0)
    if contact:  # a barrier force: no static excess, the limit is 5.5 + 0.5 = 6 N
        assert f[0] == pytest.approx(-6.0, rel=1e-9) and internal[I_SLIDING] == 1.0
    else:
        assert f[0] == pytest.approx(-1.0e4 * 5e-5, rel=1e-9)


def test_an_obstruction_ahead_of_the_blade_does_not_pull_it():
    law = _law([AnomalySpec("hard_obstruction", at=0.05, duration=10.0, magnitude=5.0e4)])
    internal = law.initial_state()
    internal[I_PROGRESS] = 0.05
    f = _ticks(law, internal, 40, 0.049, sd=0.005)[-1]  # 1 mm before the barrier
    assert f[0] == pytest.approx(-1.5, rel=1e-12)  # (1 mm behind the front: friction only)


def test_an_obstruction_at_its_height_exactly_is_passed_over():
    law = _law([AnomalySpec("hard_obstruction", at=0.05, duration=10.0, magnitude=5.0e4)],
               strategy="tension")
    m = law.material
    internal = law.initial_state()
    internal[I_PROGRESS] = 0.05
    _ticks(law, internal, 1, 0.051, z=0.0)
    f = _ticks(law, internal, 40, 0.051, z=m.obstruction_height, sd=0.005, t0=0.001)[-1]
    fn = m.tape_stiffness * m.obstruction_height
    assert f[0] == pytest.approx(-(0.5 * fn + 4.0), rel=1e-12)  # no barrier force


def test_a_bristle_pulled_back_against_an_obstruction_keeps_the_forward_limit():
    """Past the barrier (50 N) with the bristle deflected back beyond its limit while the
    blade moves forward: it breaks away backward; f = −(k_st·δ + d_st·ṡ) = +1.5 − 0.4."""
    law = _law([AnomalySpec("hard_obstruction", at=0.05, duration=10.0, magnitude=5.0e4)])
    internal = law.initial_state()
    internal[I_PROGRESS] = 0.05
    internal[I_DELTA] = -1e-4
    (f,) = _ticks(law, internal, 1, 0.051, sd=0.005)
    assert internal[I_SLIDING] == 1.0 and internal[I_DELTA] == pytest.approx(-1.5e-5)
    assert f[0] == pytest.approx(1.5 - 0.4, rel=1e-12)


@pytest.mark.parametrize("sd", [0.005, -0.005])
def test_a_saturated_bristle_at_rest_sticks_again(sd):
    """After sliding, δ sits exactly on the limit (k_st·δ = limit, not above it): at rest
    the blade sticks again at once."""
    law = _law()
    internal = law.initial_state()
    _ticks(law, internal, 30, 0.1, sd=sd)
    lim = 5.5 if sd > 0 else 1.5
    assert law.material.stick_stiffness * internal[I_DELTA] == math.copysign(lim, sd)
    assert internal[I_SLIDING] == 1.0
    (f,) = _ticks(law, internal, 1, 0.1, sd=0.0, t0=0.1)
    assert internal[I_SLIDING] == 0.0 and f[0] == pytest.approx(-math.copysign(lim, sd))


def test_a_slip_during_a_pile_up_names_the_truth_while_it_lasts():
    """A slip that begins inside a long pile-up is the truth from its onset to its end, and
    the pile-up again after it (the truth of the first active anomaly in schedule order hid
    such slips: their SLIDING flags were scored as false alarms)."""
    law = _law([AnomalySpec("bunching", start=0.0, duration=1.0, magnitude=1.0),
                AnomalySpec("slipping", start=0.2, duration=0.3)])
    internal = law.initial_state()
    seen = []
    for k in range(900):
        _ticks(law, internal, 1, 0.1 + 5e-6 * k, sd=0.005, t0=k * H)
        seen.append(law.truth(internal[I_TRUTH])[0])
    kinds = np.array(seen)
    t = (np.arange(900) + 1) * H  # each tick's time
    assert np.all(kinds[t < 0.2 - 1e-9] == Condition.BUNCHING)
    assert np.all(kinds[(t >= 0.2 + 1e-9) & (t < 0.5 - 1e-9)] == Condition.SLIDING)
    assert np.all(kinds[t >= 0.5 + 1e-9] == Condition.BUNCHING)


@pytest.mark.parametrize("wire_first_in_schedule", [True, False])
@pytest.mark.parametrize("wire_begins_first", [True, False])
def test_a_wire_outranks_a_pile_up_whichever_began_first(wire_first_in_schedule,
                                                           wire_begins_first):
    wire = AnomalySpec("hard_obstruction", start=0.0 if wire_begins_first else 0.1,
                       duration=1.0, magnitude=1.0e4)
    pile = AnomalySpec("bunching", start=0.1 if wire_begins_first else 0.0, duration=1.0,
                       magnitude=1.0)
    law = _law([wire, pile] if wire_first_in_schedule else [pile, wire])
    internal = law.initial_state()
    _ticks(law, internal, 200, 0.1)
    assert law.truth(internal[I_TRUTH]) == [float(Condition.BUNCHING),
                                            float(MECHANISM_CODES["hard_obstruction"])]


def test_equal_onsets_keep_the_schedule_order():
    law = _law([AnomalySpec("tearing", start=0.1, duration=1.0),
                AnomalySpec("slipping", start=0.1, duration=1.0)])
    internal = law.initial_state()
    _ticks(law, internal, 200, 0.1)
    assert law.truth(internal[I_TRUTH]) == [float(Condition.TEARING),
                                            float(MECHANISM_CODES["tearing"])]
