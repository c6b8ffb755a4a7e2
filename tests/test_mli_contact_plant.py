"""MliContactPlant: unit checks with fixed inputs, and short simulations on a test rig.

The rig is our own small MultibodyPlant (the WAM model is built elsewhere): the cutter is a
box on three prismatic joints along world x, y, z, with zero gravity, driven by a simple
Python law (PD in x and y, constant force or PD in z). The seam runs along world +x from the
origin with normal +z, so seam coordinates equal world coordinates of the blade tip.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from mlicut.monitor import Condition
from mlicut.systems.mli_contact_plant import (
    MECHANISM_CODES,
    AnomalySpec,
    MaterialParams,
    MliContactPlant,
)
from mlicut.systems.seam import Seam
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import PrismaticJoint, SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

H = 1e-3
P_BT = (0.0, 0.0, -0.02)  # blade tip 2 cm below the cutter body origin
SEAM = Seam("test", (0.0, 0.0, 0.0), (0.3, 0.0, 0.0), (0.0, 0.0, 1.0))
S0 = 0.01  # where the rig touches down along the seam (m)
V_CUT = 0.005  # cutting speed (m/s)
T_GO = 0.5  # the rig starts moving along the seam at this time (s)


# ----------------------------------------------------------------------------- the rig
class _Driver(LeafSystem):
    """Actuation [f_x, f_y, f_z] (N) of the three prismatic joints from a law of (t, q, v)."""

    def __init__(self, law: Callable) -> None:
        super().__init__()
        self._law = law
        self._x = self.DeclareVectorInputPort("x", 6)
        self.DeclareVectorOutputPort("u", 3, self._calc)

    def _calc(self, context, out) -> None:
        x = self._x.Eval(context)
        out.SetFromVector(self._law(context.get_time(), x[:3], x[3:]))


def cutting_law(*, fn: float = 3.0, tension: bool = False, z_hold: float | None = None,
                v: float = V_CUT, fmax: float = 30.0) -> Callable:
    """Velocity tracking along x from S0 at T_GO, PD in y, and in z a constant push (pull if
    `tension`) of `fn` N, or a PD hold of the body at `z_hold` (operator-set depth)."""

    def law(t, q, qd):
        moving = t > T_GO
        s_des = S0 + v * (t - T_GO) if moving else S0
        fx = 2000.0 * (s_des - q[0]) + 100.0 * ((v if moving else 0.0) - qd[0])
        fx = max(-fmax, min(fmax, fx))
        fy = -400.0 * q[1] - 40.0 * qd[1]
        if z_hold is None:
            fz = (fn if tension else -fn) - 10.0 * qd[2]
        else:
            fz = 2000.0 * (z_hold - q[2]) - 60.0 * qd[2]
        return [fx, fy, fz]

    return law


def push_law(*, fx: float, fn: float = 3.0, t_push: float = 0.3, ramp: float = 0.5,
             damping: float = 150.0) -> Callable:
    """Press with fn, then from t_push a force along the seam ramping up to fx over `ramp`
    (quasi-static: a step would overshoot the bristle spring). Along the seam the push is
    damped like the arm's (the hybrid controller's kd_plane, N·s/m): the bristle's own
    damping is kept low enough for a light arm (see MaterialParams.stick_damping), so an
    undamped 1.6 kg rig would ring on the stiff bristle."""

    def law(t, q, qd):
        f = (fx * min(1.0, (t - t_push) / ramp) - damping * qd[0] if t >= t_push
             else -200.0 * qd[0])
        return [f, -400.0 * q[1] - 40.0 * qd[1], -fn - 10.0 * qd[2]]

    return law


@dataclass
class Run:
    t: np.ndarray
    f: np.ndarray  # cutter_force_T, 3×N
    tip: np.ndarray  # tip_state_S, 6×N
    prog: np.ndarray  # cut_progress, 1×N
    truth: np.ndarray  # anomaly_truth, 2×N
    mli: MliContactPlant

    @property
    def Ft(self) -> np.ndarray:
        return -self.f[0]

    @property
    def Fn(self) -> np.ndarray:
        return self.f[2]

    def window(self, t0: float, t1: float) -> np.ndarray:
        return (self.t >= t0) & (self.t < t1)

    def predicted(self) -> np.ndarray:
        """Paper eq. (1) with the profile values at the logged tip position."""
        m = self.mli
        return np.array([m.mu_k(s) * abs(fn) + m.F_c(s) for s, fn in zip(self.tip[0],
                                                                          self.Fn,
                                                                          strict=True)])


def make_rig(law: Callable, *, masses: tuple[float, float, float] = (0.3, 0.3, 1.0), **kw):
    """`masses`: of the x and y carriages and the cutter (kg); the blade's mass along the
    seam is their sum (1.6 kg by default; the WAM's is ≈ 0.3–0.5 kg)."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(H))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    box = UnitInertia.SolidBox(0.05, 0.05, 0.05)
    bx = plant.AddRigidBody("bx", SpatialInertia(masses[0], np.zeros(3), box))
    by = plant.AddRigidBody("by", SpatialInertia(masses[1], np.zeros(3), box))
    cutter = plant.AddRigidBody("cutter", SpatialInertia(masses[2], np.zeros(3), box))
    for name, parent, child, axis in (("jx", plant.world_body(), bx, [1, 0, 0]),
                                      ("jy", bx, by, [0, 1, 0]),
                                      ("jz", by, cutter, [0, 0, 1])):
        j = plant.AddJoint(PrismaticJoint(name, parent.body_frame(), child.body_frame(), axis))
        plant.AddJointActuator(name, j)
    plant.Finalize()
    kw.setdefault("seam", SEAM)
    mli = builder.AddSystem(MliContactPlant(plant=plant, cutter_body_index=cutter.index(),
                                            p_BT=P_BT, **kw))
    builder.Connect(plant.get_state_output_port(), mli.get_plant_state_input_port())
    builder.Connect(mli.get_externally_applied_forces_output_port(),
                    plant.get_applied_spatial_force_input_port())
    driver = builder.AddSystem(_Driver(law))
    builder.Connect(plant.get_state_output_port(), driver.get_input_port())
    builder.Connect(driver.get_output_port(), plant.get_actuation_input_port())
    loggers = [LogVectorOutput(p, builder, publish_period=H) for p in (
        mli.get_cutter_force_T_output_port(), mli.get_tip_state_S_output_port(),
        mli.get_cut_progress_output_port(), mli.get_anomaly_truth_output_port())]
    diagram = builder.Build()
    return diagram, plant, mli, loggers


def simulate(law: Callable, T: float, *, z0: float = 0.02,
             masses: tuple[float, float, float] = (0.3, 0.3, 1.0), **kw) -> Run:
    """Run the rig for T s from the blade tip at (S0, 0, z0 − 0.02) (body at z0)."""
    diagram, plant, mli, loggers = make_rig(law, masses=masses, **kw)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), [S0, 0.0, z0])
    sim.AdvanceTo(T)
    logs = [lg.FindLog(sim.get_context()) for lg in loggers]
    return Run(logs[0].sample_times(), logs[0].data(), logs[1].data(), logs[2].data(),
               logs[3].data(), mli)


# ------------------------------------------------------------------ unit (fixed inputs)
def _box_plant() -> tuple[MultibodyPlant, object]:
    """A free-floating cutter body (for fixed-pose unit checks, any orientation)."""
    plant = MultibodyPlant(H)
    body = plant.AddRigidBody(
        "cutter", SpatialInertia(1.0, np.zeros(3), UnitInertia.SolidBox(0.05, 0.05, 0.05)))
    plant.Finalize()
    return plant, body


def _fixed(mli: MliContactPlant, plant: MultibodyPlant, body, X_WB: RigidTransform,
           v_WB=(0.0, 0.0, 0.0), w_WB=(0.0, 0.0, 0.0)):
    """A Context of `mli` alone with its plant_state input fixed at the given body motion."""
    pc = plant.CreateDefaultContext()
    plant.SetFreeBodyPose(pc, body, X_WB)
    from pydrake.multibody.math import SpatialVelocity

    plant.SetFreeBodySpatialVelocity(pc, body,
                                     SpatialVelocity(np.array(w_WB), np.array(v_WB)))
    ctx = mli.CreateDefaultContext()
    mli.get_plant_state_input_port().FixValue(ctx, plant.GetPositionsAndVelocities(pc))
    return ctx


def _tip_at(s: float, y: float, z: float, R_WB: RotationMatrix | None = None,
            p_BT=P_BT) -> RigidTransform:
    R = RotationMatrix() if R_WB is None else R_WB
    return RigidTransform(R, np.array([s, y, z]) - R.multiply(np.array(p_BT)))


def test_ports_and_no_feedthrough():
    plant, body = _box_plant()
    mli = MliContactPlant(plant=plant, cutter_body_index=body.index(), p_BT=P_BT, seam=SEAM)
    assert mli.num_input_ports() == 1
    assert mli.get_plant_state_input_port().size() == plant.num_multibody_states()
    sizes = {mli.get_output_port(i).get_name(): mli.get_output_port(i)
             for i in range(mli.num_output_ports())}
    assert set(sizes) == {"externally_applied_forces", "cutter_force_T", "tip_state_S",
                          "cut_progress", "anomaly_truth"}
    assert mli.get_cutter_force_T_output_port().size() == 3
    assert mli.get_tip_state_S_output_port().size() == 6
    assert mli.get_cut_progress_output_port().size() == 1
    assert mli.get_anomaly_truth_output_port().size() == 2
    # State output ports: the plant reads the force with no algebraic loop.
    assert not mli.HasAnyDirectFeedthrough()


@pytest.mark.parametrize("kwargs, field", [
    (dict(strategy="sideways"), "strategy"),
    (dict(period=0.0), "period"),
    (dict(seed=-1), "seed"),
    (dict(cutter_body_index=0), "cutter_body_index"),
    (dict(p_BT=(0.0, 0.0)), "p_BT"),
    (dict(seam="left"), "seam"),
])
def test_constructor_validation(kwargs, field):
    plant, body = _box_plant()
    args = dict(plant=plant, cutter_body_index=body.index(), p_BT=P_BT, seam=SEAM)
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        MliContactPlant(**args)


@pytest.mark.parametrize("kwargs, field", [
    (dict(kind="melting", start=1.0), "kind"),
    (dict(kind="bunching"), "exactly one"),
    (dict(kind="bunching", start=1.0, at=0.1), "start"),
    (dict(kind="bunching", start=1.0, duration=0.0), "duration"),
    (dict(kind="bunching", start=1.0, onset="gradual"), "ramp"),
    (dict(kind="bunching", start=1.0, onset="slow"), "onset"),
    (dict(kind="slipping", start=1.0, magnitude=2.0), "magnitude"),
    (dict(kind="hard_obstruction", start=1.0, magnitude=1e6), "magnitude"),
])
def test_anomaly_validation(kwargs, field):
    with pytest.raises(ValueError, match=field):
        AnomalySpec(**kwargs)


@pytest.mark.parametrize("kwargs, field", [
    (dict(mu_k_amplitude=0.6), "mu_k_amplitude"),
    (dict(F_c_amplitude=5.0), "F_c_amplitude"),
    (dict(static_ratio=0.9), "static_ratio"),
    (dict(normal_stiffness=1e6), "normal_stiffness"),
    (dict(correlation_length=0.0), "correlation_length"),
    (dict(normal_damping=float("nan")), "normal_damping"),
])
def test_material_validation(kwargs, field):
    with pytest.raises(ValueError, match=field):
        MaterialParams(**kwargs)


def test_profiles_in_range_smooth_and_seeded():
    plant, body = _box_plant()
    mat = MaterialParams(mu_k_mean=0.5, mu_k_amplitude=0.2, F_c_mean=4.0, F_c_amplitude=1.5)

    def make(seed):
        return MliContactPlant(plant=plant, cutter_body_index=body.index(), p_BT=P_BT,
                               seam=SEAM, material=mat, seed=seed)

    s = np.linspace(0.0, SEAM.length, 601)
    a, b, c = make(1), make(1), make(2)
    mu_a = np.array([a.mu_k(x) for x in s])
    fc_a = np.array([a.F_c(x) for x in s])
    # The paper's ranges: μ 0.25–0.8, F_c 2–6 N; here mean ± amplitude.
    assert mu_a.min() >= 0.3 - 1e-9 and mu_a.max() <= 0.7 + 1e-9
    assert fc_a.min() >= 2.5 - 1e-9 and fc_a.max() <= 5.5 + 1e-9
    # It varies along the seam, but slowly: over 1 mm, a small part of its range.
    assert mu_a.std() > 0.02 and fc_a.std() > 0.1
    ds = s[1] - s[0]
    assert np.max(np.abs(np.diff(mu_a))) / ds * 1e-3 < 0.05 * 0.4
    assert np.max(np.abs(np.diff(fc_a))) / ds * 1e-3 < 0.05 * 3.0
    # Seeded: same seed same profile, different seed different profile.
    assert np.array_equal(mu_a, [b.mu_k(x) for x in s])
    assert not np.allclose(mu_a, [c.mu_k(x) for x in s])
    assert not np.allclose(fc_a, [c.F_c(x) for x in s])


def test_fixed_input_normal_force_and_sliding_resistance():
    """Blade 1 mm into the MLI, sliding at 5 mm/s: F_n = k_n·1 mm, F_t = μ_k|F_n| + F_c."""
    plant, body = _box_plant()
    mat = MaterialParams()
    mli = MliContactPlant(plant=plant, cutter_body_index=body.index(), p_BT=P_BT, seam=SEAM,
                          material=mat, seed=4)
    s = 0.1
    ctx = _fixed(mli, plant, body, _tip_at(s, 0.0, -1e-3), v_WB=(V_CUT, 0.0, 0.0))
    sim = Simulator(mli, ctx)
    # The bristle deflects at 5 mm/s until it carries the kinetic force: ≈ 0.27 mm, 54 ms.
    sim.AdvanceTo(0.2)
    f = mli.get_cutter_force_T_output_port().Eval(ctx)
    assert f[2] == pytest.approx(mat.normal_stiffness * 1e-3, rel=1e-9)  # 3 N, compression
    assert -f[0] == pytest.approx(mli.mu_k(s) * f[2] + mli.F_c(s), rel=1e-6)
    assert f[1] == pytest.approx(0.0, abs=1e-12)  # centred in the slot
    tip = mli.get_tip_state_S_output_port().Eval(ctx)
    np.testing.assert_allclose(tip, [s, 0.0, -1e-3, V_CUT, 0.0, 0.0], atol=1e-12)
    assert mli.get_cut_progress_output_port().Eval(ctx)[0] == pytest.approx(s)


def test_no_contact_above_surface():
    plant, body = _box_plant()
    mli = MliContactPlant(plant=plant, cutter_body_index=body.index(), p_BT=P_BT, seam=SEAM)
    ctx = _fixed(mli, plant, body, _tip_at(0.1, 0.0, 2e-3), v_WB=(V_CUT, 0.0, 0.0))
    Simulator(mli, ctx).AdvanceTo(0.02)
    np.testing.assert_array_equal(mli.get_cutter_force_T_output_port().Eval(ctx), 0.0)
    assert mli.get_cut_progress_output_port().Eval(ctx)[0] == 0.0


def test_applied_force_at_blade_tip_and_frame_T():
    """The spatial force acts at p_BT on the cutter, F_W = R_WT·f_T, for a tilted tool."""
    plant, body = _box_plant()
    R_BT = RotationMatrix(RollPitchYaw(0.0, 0.0, 0.3))
    R_WB = RotationMatrix(RollPitchYaw(0.1, -0.2, 0.4))
    p_BT = (0.01, -0.02, -0.05)
    mli = MliContactPlant(plant=plant, cutter_body_index=body.index(), p_BT=p_BT, R_BT=R_BT,
                          seam=SEAM)
    ctx = _fixed(mli, plant, body, _tip_at(0.1, 0.003, -1e-3, R_WB, p_BT),
                 v_WB=(V_CUT, 0.0, 0.0), w_WB=(0.0, 0.0, 0.0))
    Simulator(mli, ctx).AdvanceTo(0.2)
    (eaf,) = mli.get_externally_applied_forces_output_port().Eval(ctx)
    assert eaf.body_index == body.index()
    np.testing.assert_allclose(eaf.p_BoBq_B, p_BT)
    np.testing.assert_array_equal(eaf.F_Bq_W.rotational(), 0.0)
    f_W = eaf.F_Bq_W.translational()
    f_T = mli.get_cutter_force_T_output_port().Eval(ctx)
    np.testing.assert_allclose(R_WB.multiply(R_BT).multiply(f_T), f_W, atol=1e-12)
    # Seam frame = world here: normal push up, slot pulls back towards y = 0, resistance −x.
    assert f_W[2] > 2.9 and f_W[1] < 0.0 and f_W[0] < 0.0


def test_tip_velocity_includes_rotation():
    """v_WT = v_WB + ω × p_BoT: a spinning cutter moves its tip."""
    plant, body = _box_plant()
    mli = MliContactPlant(plant=plant, cutter_body_index=body.index(), p_BT=P_BT, seam=SEAM)
    ctx = _fixed(mli, plant, body, _tip_at(0.1, 0.0, 5e-3), w_WB=(0.0, 0.5, 0.0))
    Simulator(mli, ctx).AdvanceTo(0.002)
    tip = mli.get_tip_state_S_output_port().Eval(ctx)
    # ω = 0.5 ŷ, r = (0, 0, −0.02): ω × r = (0.5·(−0.02), 0, 0) = (−0.01, 0, 0).
    np.testing.assert_allclose(tip[3:], [-0.01, 0.0, 0.0], atol=1e-12)


# ------------------------------------------------------------------ simulated cutting
def test_normal_cutting_compression_matches_eq1():
    run = simulate(cutting_law(), 4.0, seed=7)
    w = run.window(1.5, 4.0)
    assert np.all(np.abs(run.Fn[w] - 3.0) < 0.05)  # compression, F_n > 0
    np.testing.assert_allclose(run.Ft[w], run.predicted()[w], atol=0.02)
    # The profile does vary along the cut, and F_t follows it.
    assert np.ptp(run.Ft[w]) > 0.02
    # Cutting at the commanded speed; progress follows the blade.
    assert np.mean(run.tip[3][w]) == pytest.approx(V_CUT, rel=0.05)
    np.testing.assert_allclose(run.prog[0][w], run.tip[0][w], atol=1e-4)
    assert np.all(run.truth[:, w] == 0)


def test_normal_cutting_tension_matches_eq1():
    run = simulate(cutting_law(tension=True), 4.0, seed=7, strategy="tension")
    w = run.window(1.5, 4.0)
    assert np.all(np.abs(run.Fn[w] + 3.0) < 0.05)  # tension, F_n < 0
    assert np.all(run.tip[2][w] > 0.0)  # the blade is lifted under the tape
    np.testing.assert_allclose(run.Ft[w], run.predicted()[w], atol=0.02)
    assert run.prog[0][-1] > S0 + 0.01


def test_static_friction_holds_below_breakaway_and_releases_above():
    mat = MaterialParams()
    probe = simulate(push_law(fx=0.0), 0.3, seed=3)
    fn = probe.Fn[-1]
    kinetic = probe.mli.mu_k(S0) * fn + probe.mli.F_c(S0)
    breakaway = mat.static_ratio * kinetic
    assert breakaway > kinetic + 1.0  # a real static excess to test against

    # Pushing harder than kinetic but below breakaway: the blade stays (stuck).
    hold = simulate(push_law(fx=0.9 * breakaway), 1.5, seed=3)
    w = hold.window(1.0, 1.5)
    assert 0.9 * breakaway > kinetic
    assert np.all(np.abs(hold.tip[0][w] - S0) < 5e-4)  # pre-sliding only, < 0.5 mm
    assert np.all(np.abs(hold.tip[3][w]) < 1e-4)
    np.testing.assert_allclose(hold.Ft[w], 0.9 * breakaway, rtol=0.01)  # holds the push

    # Above breakaway: it breaks free and slides, resisted by the kinetic force.
    go = simulate(push_law(fx=1.1 * breakaway, damping=0.0), 1.0, seed=3)  # slides freely
    assert go.tip[0][-1] - S0 > 0.005
    assert go.tip[3][-1] > 0.01
    assert go.Ft[-1] == pytest.approx(go.predicted()[-1], abs=0.02)


def test_stuck_blade_barely_creeps_while_the_push_rises_to_breakaway():
    """Pre-sliding is micro-motion: a push rising at a cutting start's rate (≈ 13 N/s, the
    controller building up force against a stuck blade) must not move the blade at a speed
    a motion threshold of 1 mm/s could take for cutting, nor creep a visible distance. With
    the former 2e4 N/m bristle it crept 0.3 mm at ≈ 0.65 mm/s before breakaway (≈ 1.5 mm/s
    at the controller's faster rates), so the Task Monitor saw a 'moving' blade whose F_t was
    still far below μ_k|F_n| + F_c and flagged SLIDING."""
    mat = MaterialParams()
    probe = simulate(push_law(fx=0.0), 0.3, seed=3)
    kinetic = probe.mli.mu_k(S0) * probe.Fn[-1] + probe.mli.F_c(S0)
    breakaway = mat.static_ratio * kinetic
    run = simulate(push_law(fx=0.95 * breakaway, ramp=0.5), 0.9, seed=3)
    w = run.window(0.3, 0.9)
    assert np.all(np.abs(run.tip[3][w]) < 3e-4)  # < 0.3 mm/s throughout the rise
    assert np.all(np.abs(run.tip[0][w] - S0) < 1e-4)  # pre-sliding < 0.1 mm
    np.testing.assert_allclose(run.Ft[run.window(0.85, 0.9)], 0.95 * breakaway, rtol=0.01)


def test_bunching_raises_resistance():
    a = AnomalySpec("bunching", start=2.0, duration=1.5, magnitude=4.0)
    run = simulate(cutting_law(), 4.0, anomalies=[a])
    before, during = run.window(1.5, 2.0), run.window(2.0, 3.5)
    excess = run.Ft - run.predicted()
    assert np.all(np.abs(excess[before]) < 0.02)
    # The sudden pile-up first stalls the blade (it sticks until the driver pushes harder),
    # then it slides on against the extra resistance.
    sliding = run.window(2.6, 3.5) & (run.tip[3] > 0.8 * V_CUT)
    assert sliding.sum() > 500
    np.testing.assert_allclose(excess[sliding], 4.0, atol=0.05)
    assert np.mean(run.Ft[during]) - np.mean(run.Ft[before]) > 3.0


def test_gradual_bunching_grows_over_the_ramp():
    a = AnomalySpec("bunching", start=2.0, duration=4.0, magnitude=4.0, onset="gradual",
                    ramp=3.0)
    run = simulate(cutting_law(), 5.5, anomalies=[a])
    excess = run.Ft - run.predicted()
    for t, expect in ((2.75, 1.0), (3.5, 2.0), (4.25, 3.0), (5.25, 4.0)):
        k = int(round(t / H))
        assert excess[k] == pytest.approx(expect, abs=0.1)


def test_sinking_goes_deeper_with_more_resistance():
    a = AnomalySpec("sinking", start=2.0, duration=1.5, magnitude=2.0)
    run = simulate(cutting_law(), 4.0, anomalies=[a])
    before, during = run.window(1.5, 2.0), run.window(2.3, 3.5)
    assert np.mean(run.tip[2][during]) < np.mean(run.tip[2][before]) - 5e-4  # deeper
    excess = run.Ft - run.predicted()
    assert np.all(excess[during] > 2.0)  # ≥ magnitude·(depth/reference), depth > 1 mm
    assert run.truth[0][during][0] == Condition.BUNCHING
    assert run.truth[1][during][0] == MECHANISM_CODES["sinking"]


def test_hard_obstruction_stops_motion():
    a = AnomalySpec("hard_obstruction", start=2.0, duration=1.5)
    run = simulate(cutting_law(), 4.0, anomalies=[a])
    before, during = run.window(1.5, 2.0), run.window(2.2, 3.5)
    assert np.all(run.tip[3][before] > 0.8 * V_CUT)
    s_stop = run.tip[0][run.window(2.0, 2.001)][0]
    # It stops within a millimetre while the driver keeps pushing (up to its 30 N limit).
    assert np.all(run.tip[0][during] < s_stop + 1e-3)
    assert np.mean(np.abs(run.tip[3][during])) < 0.05 * V_CUT
    assert np.max(run.Ft[during]) > run.predicted()[during].max() + 10.0
    # After it is removed, cutting resumes.
    assert run.tip[0][-1] > s_stop + 1e-3


def test_hard_obstruction_holds_a_light_blade_without_chatter():
    """Pressed against the wire, a blade as light as the WAM's along a seam (0.3 kg) must
    come to rest and stay there. With the barrier as a spring in parallel with the stuck
    bristle (1.5e5 N/m together) it chattered at ±5 mm/s, which the monitor read as motion
    with a collapsed F_t (false SLIDING) while the gate held the blade."""
    a = AnomalySpec("hard_obstruction", start=2.0, duration=1.5)
    run = simulate(cutting_law(), 3.4, anomalies=[a], masses=(0.05, 0.05, 0.2))
    held = run.window(2.3, 3.4)
    assert np.max(np.abs(run.tip[3][held])) < 2e-4  # at rest: < 0.2 mm/s
    assert np.ptp(run.tip[0][held]) < 5e-4  # only the wire giving under the rising push
    assert np.max(run.Ft[held]) > run.predicted()[held].max() + 10.0  # the wire holds


def test_hard_obstruction_at_seam_position():
    a = AnomalySpec("hard_obstruction", at=0.02, duration=1.0)
    run = simulate(cutting_law(), 3.5, anomalies=[a])
    active = run.truth[1] == MECHANISM_CODES["hard_obstruction"]
    assert active.any()
    assert np.all(run.tip[0][active] < 0.02 + 1e-3)  # held at the wire at s = 0.02 m
    assert np.all(run.tip[0][: np.argmax(active)] < 0.02 + 1e-4)


def test_slipping_leaves_only_friction():
    a = AnomalySpec("slipping", start=2.0, duration=1.5)
    run = simulate(cutting_law(), 4.0, anomalies=[a])
    before, during = run.window(1.5, 2.0), run.window(2.1, 3.5)
    m = run.mli
    friction = np.array([m.mu_k(s) * abs(fn) for s, fn in zip(run.tip[0], run.Fn,
                                                                strict=True)])
    np.testing.assert_allclose(run.Ft[during], friction[during], atol=0.02)
    drop = np.mean(run.Ft[before]) - np.mean(run.Ft[during])
    fc = np.mean([m.F_c(s) for s in run.tip[0][during]])
    assert drop == pytest.approx(fc, abs=0.3)  # F_t down by about F_c
    assert np.all(run.Fn[during] > 0.0)  # still pressing: the paper's sliding cue
    # No cutting while slipping.
    assert np.ptp(run.prog[0][during]) == 0.0
    assert np.all(run.truth[0][during] == Condition.SLIDING)


def test_tearing_in_tension_drops_cutting_force_and_tension():
    a = AnomalySpec("tearing", start=2.0, duration=1.5, magnitude=0.7)
    # Operator-set depth (position hold in z) so that the tension drop shows in F_n.
    run = simulate(cutting_law(z_hold=0.022), 4.0, strategy="tension", anomalies=[a])
    before, during = run.window(1.5, 2.0), run.window(2.2, 3.5)
    assert np.all(run.Fn[before] < -1.0)  # tension
    assert np.mean(np.abs(run.Fn[during])) < 0.6 * np.mean(np.abs(run.Fn[before]))
    assert np.all(run.Fn[during] < 0.0)  # still negative: the paper's tearing cue
    m = run.mli
    fc = np.mean([m.F_c(s) for s in run.tip[0][during]])
    drop = np.mean(run.Ft[before]) - np.mean(run.Ft[during])
    assert drop > fc  # the cutting force vanishes (and friction drops with |F_n|)
    friction = np.array([m.mu_k(s) * abs(fn) for s, fn in zip(run.tip[0], run.Fn,
                                                                strict=True)])
    np.testing.assert_allclose(run.Ft[during], friction[during], atol=0.02)
    assert np.all(run.truth[0][during] == Condition.TEARING)


def test_truth_follows_time_schedule():
    specs = [AnomalySpec("bunching", start=1.0, duration=0.5),
             AnomalySpec("tearing", start=2.0, duration=0.25, onset="gradual", ramp=0.2),
             AnomalySpec("slipping", start=2.5, duration=0.5),
             AnomalySpec("hard_obstruction", start=3.2, duration=0.3)]
    run = simulate(cutting_law(), 3.8, anomalies=specs)
    expect_kind = np.zeros_like(run.t)
    expect_mech = np.zeros_like(run.t)
    for spec, kind in zip(specs, (Condition.BUNCHING, Condition.TEARING, Condition.SLIDING,
                                  Condition.BUNCHING), strict=True):
        # The logger samples the state after each tick's update, at t = k·h.
        on = (run.t >= spec.start - 1e-9) & (run.t < spec.start + spec.duration - 1e-9)
        expect_kind[on] = kind
        expect_mech[on] = MECHANISM_CODES[spec.kind]
    np.testing.assert_array_equal(run.truth[0], expect_kind)
    np.testing.assert_array_equal(run.truth[1], expect_mech)
    assert Condition.NORMAL == 0


def test_truth_follows_progress_trigger():
    a = AnomalySpec("bunching", at=0.02, duration=0.5)
    diagram, plant, mli, loggers = make_rig(cutting_law(), anomalies=[a])
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), [S0, 0.0, 0.02])
    sim.AdvanceTo(4.0)
    log_p = loggers[2].FindLog(sim.get_context())
    log_t = loggers[3].FindLog(sim.get_context())
    t, prog, truth = log_p.sample_times(), log_p.data()[0], log_t.data()[0]
    onset = mli.anomaly_onset(mli.GetMyContextFromRoot(sim.get_context()), 0)
    k_cross = int(np.argmax(prog >= 0.02))
    assert onset == pytest.approx(t[k_cross], abs=1.5 * H)
    on = (t >= onset - 1e-9) & (t < onset + 0.5 - 1e-9)
    np.testing.assert_array_equal(truth[on], Condition.BUNCHING)
    np.testing.assert_array_equal(truth[~on], Condition.NORMAL)


def test_deterministic_for_a_seed():
    spec = [AnomalySpec("bunching", start=1.5, duration=0.5, onset="gradual", ramp=0.3)]
    a = simulate(cutting_law(), 2.5, seed=11, anomalies=spec)
    b = simulate(cutting_law(), 2.5, seed=11, anomalies=spec)
    c = simulate(cutting_law(), 2.5, seed=12, anomalies=spec)
    for x, y in ((a.f, b.f), (a.tip, b.tip), (a.prog, b.prog), (a.truth, b.truth)):
        np.testing.assert_array_equal(x, y)
    w = a.window(1.0, 2.5)
    assert not np.allclose(a.Ft[w], c.Ft[w])


def test_two_contexts_do_not_interfere():
    """Interleaved simulations of two Contexts equal the same runs done one at a time."""
    spec = [AnomalySpec("slipping", at=0.015, duration=0.5)]
    diagram, plant, mli, loggers = make_rig(cutting_law(), anomalies=spec)

    def new_sim(z0):
        sim = Simulator(diagram)
        ctx = sim.get_mutable_context()
        plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), [S0, 0.0, z0])
        sim.Initialize()
        return sim

    def outputs(sim):
        c = mli.GetMyContextFromRoot(sim.get_context())
        return np.concatenate([mli.get_cutter_force_T_output_port().Eval(c),
                               mli.get_tip_state_S_output_port().Eval(c),
                               mli.get_cut_progress_output_port().Eval(c),
                               mli.get_anomaly_truth_output_port().Eval(c)])

    alone = {}
    for z0 in (0.02, 0.0195):
        sim = new_sim(z0)
        sim.AdvanceTo(2.5)
        alone[z0] = outputs(sim)
    s1, s2 = new_sim(0.02), new_sim(0.0195)
    for k in range(1, 26):
        s1.AdvanceTo(0.1 * k)
        s2.AdvanceTo(0.1 * k)
    np.testing.assert_array_equal(outputs(s1), alone[0.02])
    np.testing.assert_array_equal(outputs(s2), alone[0.0195])
    assert not np.array_equal(alone[0.02], alone[0.0195])
    # A cloned Context continues exactly as the original (the kinematics scratch carries
    # nothing between ticks).
    c1 = s1.get_context().Clone()
    s1.AdvanceTo(2.6)
    sim3 = Simulator(diagram, c1)
    sim3.AdvanceTo(2.6)
    np.testing.assert_array_equal(outputs(sim3), outputs(s1))


def test_progress_only_while_cutting():
    """Backing off along the seam does not cut and meets friction only; going forward over
    the cut part meets no cutting force until the cut front; past it, cutting resumes."""

    def law(t, q, qd):
        if t < T_GO:
            s_des, v = S0, 0.0
        elif t < 2.5:  # cut 10 mm
            s_des, v = S0 + V_CUT * (t - T_GO), V_CUT
        elif t < 4.5:  # back off 10 mm
            s_des, v = S0 + V_CUT * 2.0 - V_CUT * (t - 2.5), -V_CUT
        else:  # forward again
            s_des, v = S0 + V_CUT * (t - 4.5), V_CUT
        fx = max(-30.0, min(30.0, 2000.0 * (s_des - q[0]) + 100.0 * (v - qd[0])))
        return [fx, -400.0 * q[1] - 40.0 * qd[1], -3.0 - 10.0 * qd[2]]

    run = simulate(law, 8.0)
    m = run.mli
    front = np.max(run.tip[0][run.t < 4.5])  # furthest point reached before backing off
    friction = np.array([m.mu_k(s) * abs(fn) for s, fn in zip(run.tip[0], run.Fn,
                                                                strict=True)])
    sd, s = run.tip[3], run.tip[0]
    tol = MaterialParams().cut_front_tolerance

    back = (run.t > 2.5) & (run.t < 4.5) & (sd < -0.8 * V_CUT)
    assert back.sum() > 500
    assert np.all(run.prog[0][run.window(2.6, 4.5)] == pytest.approx(front, abs=1e-9))
    np.testing.assert_allclose(-run.Ft[back], friction[back], atol=0.02)  # resists −x

    regrind = (run.t > 4.5) & (sd > 0.8 * V_CUT) & (s < front - tol - 1e-4)
    assert regrind.sum() > 500
    np.testing.assert_allclose(run.Ft[regrind], friction[regrind], atol=0.02)
    assert np.all(run.prog[0][regrind] == pytest.approx(front, abs=1e-9))

    fresh = (run.t > 4.5) & (sd > 0.8 * V_CUT) & (s > front + 1e-3)
    assert fresh.sum() > 300
    np.testing.assert_allclose(run.Ft[fresh], run.predicted()[fresh], atol=0.02)
    assert run.prog[0][-1] == pytest.approx(s[-1], abs=1e-4)


def test_math_sanity_of_helpers():
    # The rig's seam: coordinates are world coordinates.
    assert SEAM.coords((0.1, 0.02, -0.001)) == pytest.approx((0.1, 0.02, -0.001))
    assert math.isclose(SEAM.length, 0.3)


def test_steady_cut_on_a_light_blade_does_not_chatter():
    """The contact force lags the motion by one tick, so the bristle damping acts on a past
    velocity, which is stable only while stick_damping·h/m stays well below 1 (m the
    blade's mass along the seam). At 150 N·s/m a 0.12 kg blade (the WAM along the right
    seam) chattered at ±50 mm/s with F_t swinging 9 N: the Task Monitor read false SLIDING
    or TEARING from the first millimetre of every right-seam trial of the campaign."""
    run = simulate(cutting_law(), 2.0, masses=(0.02, 0.02, 0.08))
    steady = run.window(1.3, 2.0)
    assert np.max(np.abs(run.tip[3][steady] - V_CUT)) < 0.1 * V_CUT
    np.testing.assert_allclose(run.Ft[steady], run.predicted()[steady], atol=0.1)
