"""HybridForceController: unit checks with fixed inputs, and short closed-loop simulations of
the WAM cutting along a seam against a compliant-surface stand-in defined here."""

from __future__ import annotations

import numpy as np
import pytest
from mlicut.diagrams.ft_sensor import FtSensorParams, make_ft_sensor, seed_ft_sensor
from mlicut.diagrams.scene import add_scene
from mlicut.systems.hybrid_force_controller import (
    ExcitationParams,
    HybridForceController,
    HybridForceGains,
    make_command,
)
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

K_SURFACE = 5e3  # N/m
MU, F_C = 0.5, 4.0  # resistance μ|F_n| + F_c = 5.5 N at 3 N
SPEED = 0.005  # m/s
T_START = 0.5  # s, motion along the seam starts
T_END = 3.5  # s


class CompliantSurface(LeafSystem):
    """Test stand-in for the MLI: a penalty spring-damper along the seam normal and a
    Coulomb-like resistance μ|F_n| + F_c opposing the blade's motion along the seam.

    The resistance follows a Dahl (bristle) law, dF/dt = σ v (1 - sgn(v) F/F_max), as
    discrete state: a plain regularised Coulomb law stiff enough to look like Coulomb at
    5 mm/s is an explicit damping of several kN·s/m, which chatters at a 1 ms step.
    Outputs the spatial force on the cutter body (applied at the blade tip), the force on the
    blade expressed in T, and the blade-tip position in W.
    """

    def __init__(self, *, body_index, p_BT, R_BT, seam, k=K_SURFACE, c=50.0, mu=MU, f_c=F_C,
                 sigma=2e4, period=1e-3):
        super().__init__()
        self._b = int(body_index)
        self._body_index = body_index
        self._p_BT = np.asarray(p_BT, float)
        self._R_BT = R_BT.matrix()
        self._n = np.array(seam.n_W)
        self._u = np.array(seam.u_W)
        self._o = np.array(seam.p_WStart)
        self._k, self._c, self._mu, self._fc, self._sigma, self._dt = k, c, mu, f_c, sigma, period
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._vels = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()]))
        self._f = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces)
        self.DeclareVectorOutputPort("force_T", 3, self._calc_force_T)
        self.DeclareVectorOutputPort("tip_position", 3, self._calc_tip)

    def _kinematics(self, context):
        X = self._poses.Eval(context)[self._b]
        V = self._vels.Eval(context)[self._b]
        R = X.rotation().matrix()
        r = R @ self._p_BT
        return X.translation() + r, V.translational() + np.cross(V.rotational(), r), R

    def _normal(self, p, v):
        depth = -float(self._n @ (p - self._o))
        return max(0.0, self._k * depth - self._c * float(self._n @ v)) if depth > 0 else 0.0

    def _forces(self, context):
        p, v, R = self._kinematics(context)
        fn = self._normal(p, v)
        f_max = self._mu * fn + self._fc if fn > 0 else 0.0
        ft = float(np.clip(context.get_discrete_state(self._f).GetAtIndex(0), -f_max, f_max))
        F_W = self._n * fn - self._u * ft
        return p, F_W, (R @ self._R_BT).T @ F_W

    def _update(self, context, state):
        p, v, _ = self._kinematics(context)
        fn = self._normal(p, v)
        f_max = self._mu * fn + self._fc if fn > 0 else 0.0
        f = context.get_discrete_state(self._f).GetAtIndex(0)
        if f_max <= 0:
            f = 0.0
        else:
            vs = float(self._u @ v)
            sgn = 1.0 if vs > 0 else -1.0
            f += self._sigma * vs * self._dt * max(0.0, 1.0 - sgn * f / f_max)
            f = float(np.clip(f, -f_max, f_max))
        state.set_value(self._f, [f])

    def _calc_spatial_forces(self, context, output):
        _, F_W, _ = self._forces(context)
        f = ExternallyAppliedSpatialForce()
        f.body_index = self._body_index
        f.p_BoBq_B = self._p_BT
        f.F_Bq_W = SpatialForce(np.zeros(3), F_W)
        output.set_value([f])

    def _calc_force_T(self, context, output):
        output.SetFromVector(self._forces(context)[2])

    def _calc_tip(self, context, output):
        output.SetFromVector(self._forces(context)[0])


@pytest.fixture(scope="module")
def arm():
    plant = MultibodyPlant(1e-3)
    h = add_scene(plant)
    plant.Finalize()
    return plant, h


def make_controller(plant, h, seam_name="left", **kw) -> HybridForceController:
    return HybridForceController(
        plant, tip_frame=h.blade_tip_frame, seam=h.seam(seam_name), q_posture=h.q0, **kw)


def simulate_cut(*, seam_name: str, force_mode: bool, depth: float = 0.0, f_n: float = 3.0,
                 control_period: float = 1e-3, sensor: FtSensorParams | None = None):
    """Blade starts on the seam start (at the force-equilibrium depth in force mode), holds
    for T_START, then the command moves along the seam at SPEED. Returns logs and seam.

    With `sensor` the controller reads the surface force through the fast F/T sensor model
    (noise, bias, sampled at its period) as in the full diagram; without, the true force."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", MultibodyPlant(1e-3))
    h = add_scene(plant)
    plant.Finalize()
    seam = h.seam(seam_name)
    ctrl = builder.AddNamedSystem("controller", make_controller(
        plant, h, seam_name, control_period=control_period))
    surf = builder.AddNamedSystem("surface", CompliantSurface(
        body_index=h.cutter_body.index(), p_BT=h.p_BT, R_BT=h.R_BT, seam=seam))
    builder.Connect(plant.get_body_poses_output_port(), surf.get_input_port(0))
    builder.Connect(plant.get_body_spatial_velocities_output_port(), surf.get_input_port(1))
    builder.Connect(surf.get_output_port(0), plant.get_applied_spatial_force_input_port())
    ft = None
    if sensor is None:
        builder.Connect(surf.get_output_port(1), ctrl.get_cutter_force_measured_input_port())
    else:
        ft = builder.AddSystem(make_ft_sensor(sensor))
        builder.Connect(surf.get_output_port(1), ft.GetInputPort("force_true"))
        builder.Connect(ft.GetOutputPort("force_measured"),
                        ctrl.get_cutter_force_measured_input_port())
    builder.Connect(plant.get_state_output_port(h.wam), ctrl.get_estimated_state_input_port())
    builder.Connect(ctrl.get_actuation_output_port(), plant.get_actuation_input_port(h.wam))
    ts = [0.0, T_START, T_START + 1e-3, T_END]
    u = np.array(seam.u_W)
    cmds = [make_command(seam.point(max(0.0, SPEED * (t - T_START)), 0.0, depth),
                         u * SPEED if t > T_START else np.zeros(3),
                         force_mode=force_mode, f_n=f_n) for t in ts]
    src = builder.AddNamedSystem(
        "command", TrajectorySource(PiecewisePolynomial.FirstOrderHold(ts, np.array(cmds).T)))
    builder.Connect(src.get_output_port(), ctrl.get_command_input_port())
    logs = {
        "force_T": LogVectorOutput(surf.get_output_port(1), builder),
        "tip": LogVectorOutput(surf.get_output_port(2), builder),
        "command": LogVectorOutput(src.get_output_port(), builder),
        "tau": LogVectorOutput(ctrl.get_actuation_output_port(), builder),
    }
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    if ft is not None:
        seed_ft_sensor(ft, ft.GetMyMutableContextFromRoot(ctx), 11)
    q = h.solve_seam_point(seam, 0.0, height=-f_n / K_SURFACE if force_mode else depth)
    plant.SetPositions(plant.GetMyContextFromRoot(ctx), h.wam, q)
    Simulator(diagram, ctx).AdvanceTo(T_END)
    out = {k: log.FindLog(ctx) for k, log in logs.items()}
    return out, seam, ctrl


def _seam_coords(seam, pts: np.ndarray) -> np.ndarray:
    return np.array([seam.coords(tuple(p)) for p in pts.T])


@pytest.mark.slow
@pytest.mark.parametrize(("seam_name", "control_period"),
                         [("left", 1e-3), ("top", 1e-3), ("left", 2e-3)])
def test_force_mode_holds_3N_and_tracks_seam(seam_name, control_period):
    # 2 ms is the full diagram's control period (the WAM's 500 Hz loop) on the 1 ms plant.
    logs, seam, ctrl = simulate_cut(seam_name=seam_name, force_mode=True,
                                    control_period=control_period)
    t = logs["force_T"].sample_times()
    f = logs["force_T"].data()
    tip = _seam_coords(seam, logs["tip"].data())
    cmd = _seam_coords(seam, logs["command"].data()[:3])
    steady = t >= 1.5
    # Steady cutting: normal force within ±0.2 N of the 3 N set point ...
    assert np.all(np.abs(f[2, steady] - 3.0) <= 0.2), np.abs(f[2, steady] - 3.0).max()
    # ... against the full resistance (so the test exercises the cutting load).
    assert np.mean(-f[0, steady]) == pytest.approx(MU * 3.0 + F_C, abs=0.2)
    # The path is tracked within 2 mm in the seam plane throughout, motion start included.
    err = np.hypot(cmd[:, 0] - tip[:, 0], cmd[:, 1] - tip[:, 1])
    assert err.max() <= 2e-3, err.max()
    assert tip[-1, 0] == pytest.approx(SPEED * (T_END - T_START), abs=1e-3)
    # Torques within the limits all along.
    tau = logs["tau"].data()
    assert np.all(np.abs(tau) <= np.array(ctrl.torque_limits)[:, None] + 1e-12)


# The full diagram's sensor: the default scenario's noise (models/scenarios/default.toml,
# 0.08 N per axis), a bias on every axis, at the 2 ms control period with no extra lag (the
# controller's update already reads the previous sample).
NOISY = FtSensorParams(period=2e-3, sigma=0.08, bias=(0.05, -0.05, 0.1), lag=False)


@pytest.mark.slow
@pytest.mark.parametrize("seam_name", ["left", "top"])
def test_force_mode_on_the_noisy_sensor_holds_3N_and_tracks_seam(seam_name):
    logs, seam, ctrl = simulate_cut(seam_name=seam_name, force_mode=True, control_period=2e-3,
                                    sensor=NOISY)
    t = logs["force_T"].sample_times()
    f = logs["force_T"].data()  # the true force on the blade
    tip = _seam_coords(seam, logs["tip"].data())
    cmd = _seam_coords(seam, logs["command"].data()[:3])
    # The loop holds the *measured* normal force at 3 N, so the true one sits a bias below:
    # mean over each second of steady cutting within ±0.2 N of 3 N − bias_z ...
    bias_n = NOISY.bias[2]
    for t0 in (1.5, 2.5):
        window = (t >= t0) & (t < t0 + 1.0)
        assert np.mean(f[2, window]) == pytest.approx(3.0 - bias_n, abs=0.2), t0
    steady = t >= 1.5
    # ... and the noise reaching the blade stays small (the arm filters it).
    assert np.std(f[2, steady]) < 0.2, np.std(f[2, steady])
    assert np.mean(-f[0, steady]) == pytest.approx(MU * (3.0 - bias_n) + F_C, abs=0.2)
    err = np.hypot(cmd[:, 0] - tip[:, 0], cmd[:, 1] - tip[:, 1])
    assert err.max() <= 2e-3, err.max()
    assert tip[-1, 0] == pytest.approx(SPEED * (T_END - T_START), abs=1e-3)
    tau = logs["tau"].data()
    assert np.all(np.abs(tau) <= np.array(ctrl.torque_limits)[:, None] + 1e-12)


@pytest.mark.slow
def test_position_mode_holds_commanded_depth():
    depth = -0.001  # 1 mm into the MLI
    logs, seam, _ = simulate_cut(seam_name="right", force_mode=False, depth=depth)
    t = logs["tip"].sample_times()
    tip = _seam_coords(seam, logs["tip"].data())
    cmd = _seam_coords(seam, logs["command"].data()[:3])
    late = t >= 2.5
    assert np.all(np.abs(tip[late, 2] - depth) <= 1e-4), np.abs(tip[late, 2] - depth).max()
    # The normal force is then whatever the MLI gives at that depth, not a set point.
    f = logs["force_T"].data()
    assert np.mean(f[2, late]) == pytest.approx(K_SURFACE * -depth, rel=0.05)
    err = np.hypot(cmd[:, 0] - tip[:, 0], cmd[:, 1] - tip[:, 1])
    assert err.max() <= 2e-3


def _fixed_context(ctrl, plant, h, q, *, cmd, f_T=(0.0, 0.0, 0.0), v=None):
    ctx = ctrl.CreateDefaultContext()
    ctrl.get_estimated_state_input_port().FixValue(
        ctx, np.concatenate([q, np.zeros(7) if v is None else v]))
    ctrl.get_command_input_port().FixValue(ctx, cmd)
    ctrl.get_cutter_force_measured_input_port().FixValue(ctx, np.asarray(f_T, float))
    return ctx


def _tip_position(plant, h, q):
    c = plant.CreateDefaultContext()
    plant.SetPositions(c, h.wam, q)
    return h.blade_tip_frame.CalcPoseInWorld(c).translation()


def _step(ctrl, ctx):
    """One discrete update, written back into ctx; returns the new torques."""
    xd = ctrl.EvalUniquePeriodicDiscreteUpdate(ctx)
    ctx.SetDiscreteState(xd)
    ctx.SetTime(ctx.get_time() + 1e-3)
    return ctrl.get_actuation_output_port().Eval(ctx).copy()


def test_actuation_has_no_direct_feedthrough(arm):
    plant, h = arm
    ctrl = make_controller(plant, h, excitation=True, orientation_input=True)
    for i in range(ctrl.num_input_ports()):
        for o in range(ctrl.num_output_ports()):
            assert not ctrl.HasDirectFeedthrough(i, o)
    assert ctrl.get_actuation_output_port().size() == 7


def test_gravity_compensation_at_rest_on_target(arm):
    plant, h = arm
    q = h.q0
    c = plant.CreateDefaultContext()
    plant.SetPositions(c, h.wam, q)
    # Target = where the tip is, so that every task error is exactly zero.
    ctrl = make_controller(plant, h, R_WT_des=h.blade_tip_frame.CalcPoseInWorld(c).rotation())
    ctx = _fixed_context(ctrl, plant, h, q, cmd=make_command(_tip_position(plant, h, q),
                                                             force_mode=False))
    tau = _step(ctrl, ctx)
    np.testing.assert_allclose(tau, -plant.CalcGravityGeneralizedForces(c), atol=1e-9)


def test_torque_limits_respected(arm):
    plant, h = arm
    far = make_command(_tip_position(plant, h, h.q0) + [0.5, -0.5, 0.5], force_mode=False)
    for limits in (None, [1.0] * 7):
        ctrl = make_controller(plant, h, torque_limits=limits)
        tau = _step(ctrl, _fixed_context(ctrl, plant, h, h.q0, cmd=far, v=np.ones(7)))
        lim = np.array(ctrl.torque_limits)
        assert np.all(np.abs(tau) <= lim + 1e-12)
        assert np.any(np.isclose(np.abs(tau), lim)), "some joint should saturate"
    assert make_controller(plant, h).torque_limits == tuple(
        plant.get_joint_actuator(i).effort_limit() for i in plant.GetJointActuatorIndices(h.wam))


def test_force_integral_anti_windup_and_contact_gate(arm):
    plant, h = arm
    g = HybridForceGains()
    ctrl = make_controller(plant, h, gains=g)
    p = _tip_position(plant, h, h.q0)
    cmd = make_command(p, force_mode=True, f_n=3.0)
    # Free space (no measured force): the force integral must not wind up.
    ctx = _fixed_context(ctrl, plant, h, h.q0, cmd=cmd, f_T=(0, 0, 0))
    for _ in range(50):
        _step(ctrl, ctx)
    assert ctx.get_discrete_state(1).GetAtIndex(3) == 0.0
    # In contact with too little force: the integral grows, then stops at its clamp.
    ctx = _fixed_context(ctrl, plant, h, h.q0, cmd=cmd, f_T=(0, 0, 1.0))
    _step(ctrl, ctx)
    assert ctx.get_discrete_state(1).GetAtIndex(3) == pytest.approx(g.kf_i * 2.0 * 1e-3)
    for _ in range(400):
        _step(ctrl, ctx)
    assert ctx.get_discrete_state(1).GetAtIndex(3) == pytest.approx(g.f_i_max)
    assert ctrl.get_force_setpoint_output_port().Eval(ctx)[0] == 3.0


def test_two_contexts_do_not_interfere(arm):
    plant, h = arm
    ctrl = make_controller(plant, h)
    p0 = _tip_position(plant, h, h.q0)
    q1 = h.solve_seam_point("top", 0.05)
    a = _fixed_context(ctrl, plant, h, h.q0, cmd=make_command(p0 + [0, 0, 0.01]),
                       f_T=(0, 0, 2.0))
    b = _fixed_context(ctrl, plant, h, q1, cmd=make_command(_tip_position(plant, h, q1),
                                                            force_mode=False), v=0.1 * np.ones(7))
    # Reference: context a advanced alone, in a fresh copy.
    ref = a.Clone()
    ref_taus = [_step(ctrl, ref) for _ in range(5)]
    # Interleaved with b: a must see exactly the same.
    for k in range(5):
        tau_b = _step(ctrl, b)
        np.testing.assert_array_equal(_step(ctrl, a), ref_taus[k])
        assert not np.allclose(tau_b, ref_taus[k])


def test_excitation_varies_set_point_only_when_low_observability(arm):
    plant, h = arm
    params = ExcitationParams(amplitude=0.5, frequency=0.25, ramp_time=0.5)
    ctrl = make_controller(plant, h, excitation=True, excitation_params=params)
    p = _tip_position(plant, h, h.q0)
    ctx = _fixed_context(ctrl, plant, h, h.q0, cmd=make_command(p, f_n=3.0), f_T=(0, 0, 3.0))
    low = ctrl.get_low_observability_input_port()
    low.FixValue(ctx, [0.0])
    for _ in range(200):
        _step(ctrl, ctx)
        assert ctrl.get_force_setpoint_output_port().Eval(ctx)[0] == 3.0
    low.FixValue(ctx, [1.0])
    fd = []
    for _ in range(2500):
        _step(ctrl, ctx)
        fd.append(ctrl.get_force_setpoint_output_port().Eval(ctx)[0])
    fd = np.array(fd)
    assert np.all(np.abs(fd - 3.0) <= params.amplitude + 1e-9)
    assert fd.max() - fd.min() > params.amplitude  # it does vary, by about ±A
    # Slope of the variation above the monitor's 0.3 N/s observability threshold.
    assert np.abs(np.diff(fd[1000:]) / 1e-3).max() > 0.3
    # Off by default: no such port.
    with pytest.raises(RuntimeError):
        make_controller(plant, h).get_low_observability_input_port()


def _resistance_along_seam(plant, h, q, f_T, seam) -> float:
    """−(force on the blade along +u): what the environment resists a push along the seam."""
    c = plant.CreateDefaultContext()
    plant.SetPositions(c, h.wam, q)
    R_WT = h.blade_tip_frame.CalcPoseInWorld(c).rotation().matrix()
    return -float(np.array(seam.u_W) @ R_WT @ np.asarray(f_T, float))


def test_holding_still_the_plane_integral_never_outpushes_the_resistance_and_fades(arm):
    """A hold (zero in-plane velocity command) after cutting: the integral force wound up
    against the cutting resistance must not drive the blade on when that resistance drops
    (a slip, the end of a bunching) — before the fix it kept pushing 6 N against 1.4 N and
    the blade ran on for ~1 mm / 90 ms after the gate's stop; nor may it stay wound up."""
    plant, h = arm
    g = HybridForceGains()
    ctrl = make_controller(plant, h, gains=g)
    seam = h.seam("left")
    p = _tip_position(plant, h, h.q0)
    f_slip = (-1.4, 0.0, 3.0)  # on the blade, frame T: friction only, 1.4 N against +x
    resist = _resistance_along_seam(plant, h, h.q0, f_slip, seam)
    assert 1.0 < resist < 1.5

    # Joint velocities that move the blade tip along the seam at 5 mm/s (sliding on).
    c = plant.CreateDefaultContext()
    plant.SetPositions(c, h.wam, h.q0)
    J = plant.CalcJacobianTranslationalVelocity(
        c, JacobianWrtVariable.kV, h.blade_tip_frame, np.zeros(3), plant.world_frame(),
        plant.world_frame())
    v_slide = np.linalg.pinv(J) @ (np.array(seam.u_W) * 0.005)

    def wound_up(cmd, f_T, v=None):
        ctx = _fixed_context(ctrl, plant, h, h.q0, cmd=cmd, f_T=f_T, v=v)
        ctx.get_mutable_discrete_state(1).SetAtIndex(0, 6.0)  # ix: 6 N along +u
        return ctx

    # Moving command: a plain PID, the integral keeps integrating (here: zero error).
    moving = wound_up(make_command(p, np.array(seam.u_W) * 0.005), f_slip)
    _step(ctrl, moving)
    assert moving.get_discrete_state(1).GetAtIndex(0) == pytest.approx(6.0, abs=1e-3)
    # Hold while the blade slides on: at once no more than the measured resistance.
    hold = wound_up(make_command(p), f_slip, v_slide)
    _step(ctrl, hold)
    keep = np.exp(-1e-3 / g.i_plane_hold_time)
    assert hold.get_discrete_state(1).GetAtIndex(0) == pytest.approx(resist, rel=1e-9)
    # Nothing resisting (blade lifted off): no push at all.
    free = wound_up(make_command(p), (0.0, 0.0, 0.0), v_slide)
    _step(ctrl, free)
    assert free.get_discrete_state(1).GetAtIndex(0) == 0.0
    # A stuck blade (at rest), whatever its friction reaction: the push only fades, slowly
    # enough that the blade's pre-sliding spring relaxes at a fraction of a mm/s (limiting
    # it to the fluctuating reaction would ratchet it down and spring the blade back).
    for f_T in ((-8.0, 0.0, 3.0), f_slip):
        stuck = wound_up(make_command(p), f_T)
        for _ in range(100):
            _step(ctrl, stuck)
        assert stuck.get_discrete_state(1).GetAtIndex(0) == pytest.approx(6.0 * keep ** 100)
    with pytest.raises(ValueError):
        make_controller(plant, h, gains=HybridForceGains(i_plane_hold_time=0.0))
