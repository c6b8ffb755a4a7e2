"""Hybrid force/position controller of the WAM's blade tip (the remote robot's control law).

Task space is the seam frame S (+x along the seam, +z the outward MLI normal). In the seam
plane (x, y of S) the blade tip tracks the commanded position and velocity (PID; the
integral carries the cutting resistance μ_k|F_n| + F_c, which a PD alone would leave as a
lag of a few mm). Along the normal z the operator chooses, through the command:
  - force mode: PI regulation of the measured normal force to the set point (3 N by default
    in the paper's trials), with anti-windup, plus damping of the normal velocity;
  - position mode: PID on the commanded depth (the paper's trials without force control).
The orientation of the blade-tip frame T is held to a target (T aligned with S by default).
The task wrench maps to joint torques through J^T, plus gravity compensation, a null-space
posture term for the arm's seventh degree of freedom, and per-joint torque limits.

Per-tick cost matters (the whole diagram must run several times faster than real time):
one periodic discrete update per control period, plain floats for the 3-vector maths, a
handful of pydrake calls, torques in discrete state read out by a state output port (so the
plant reads them without calling Python). Kinematics use a scratch plant Context
(mlicut.systems.plant_scratch), written before every use, so nothing carries over between calls.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from mlicut.systems.plant_scratch import PlantScratch
from mlicut.systems.seam import Seam
from mlicut.systems.signals import (
    CMD_F_N,
    CMD_NORMAL_MODE,
    CMD_P,
    CMD_RESUME,
    CMD_SIZE,
    CMD_V,
    NORMAL_MODE_FORCE,
    NORMAL_MODE_POSITION,
)
from pydrake.math import RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable, ModelInstanceIndex
from pydrake.systems.framework import (
    Context,
    DiscreteValues,
    LeafSystem,
)

DEFAULT_F_N = 3.0  # N, the paper's force-controlled trials


@dataclass(frozen=True)
class HybridForceGains:
    """Gains of the task-space law (SI). Defaults tuned for models/wam7.urdf + cutter at a
    1 ms period against an MLI stiffness of a few kN/m (tests/test_hybrid_force_controller.py
    uses 5 kN/m): the lightest task direction (wrist, ≈0.5 kg apparent at the tip) keeps
    kd·dt/m ≈ 0.3 and the contact mode ζ ≈ 0.75 with kd_normal."""

    # Seam plane (x, y of S): PID on the blade-tip position.
    kp_plane: float = 3000.0  # N/m
    kd_plane: float = 150.0  # N·s/m
    ki_plane: float = 15000.0  # N/(m·s); time constant kp/ki = 0.2 s
    i_plane_max: float = 15.0  # N, anti-windup clamp of each integral force
    # While the command holds still in the plane (zero in-plane velocity: a pause, a stop,
    # the motion gate's hold), the integral forces do not integrate; they never push harder
    # than the environment measurably resists along their axis, and they fade out with this
    # time constant (s). Holding still against friction needs no push, and a push wound up
    # against the cutting resistance (or an anomaly's extra resistance) would drive the blade
    # on when that resistance drops (a slip, the end of a bunching) or when it is released.
    # The fade is slow so the pre-sliding spring of a stuck blade relaxes slowly (≪ 1 mm/s).
    i_plane_hold_time: float = 0.5
    # Normal (z of S), position mode: PID on the depth.
    kp_normal: float = 3000.0  # N/m
    ki_normal: float = 15000.0  # N/(m·s)
    i_normal_max: float = 15.0  # N
    # Normal damping, both modes (in force mode it damps the contact and limits approach speed).
    kd_normal: float = 150.0  # N·s/m
    # Normal force, force mode: F_push = F_d + kf_p (F_d - F_m) + ∫ kf_i (F_d - F_m) dt.
    kf_p: float = 0.5  # N/N
    kf_i: float = 10.0  # 1/s
    f_i_max: float = 5.0  # N, anti-windup clamp of the force integral
    f_contact: float = 0.3  # N: integrate the force error only while |F_m| exceeds this
    # Orientation of T.
    kp_rot: float = 20.0  # N·m/rad
    kd_rot: float = 1.0  # N·m·s/rad
    # Joint space: damping (all joints) and posture spring (projected on the null space).
    kd_joint: float = 0.05  # N·m·s/rad
    kp_posture: float = 5.0  # N·m/rad
    kd_posture: float = 0.5  # N·m·s/rad


@dataclass(frozen=True)
class ExcitationParams:
    """Slow variation added to the normal-force set point while the monitor reports low
    observability (the paper's future work). Its slope amplitude 2π·f·A ≈ 0.8 N/s exceeds the
    monitor's 0.3 N/s observability threshold, so the estimator is re-enabled."""

    amplitude: float = 0.5  # N
    frequency: float = 0.25  # Hz
    ramp_time: float = 1.0  # s: the variation fades in and out over this time


def make_command(
    p_WT: Sequence[float],
    v_WT: Sequence[float] = (0.0, 0.0, 0.0),
    *,
    force_mode: bool = True,
    f_n: float = DEFAULT_F_N,
    resume: float = 0.0,
) -> np.ndarray:
    """A command vector (mlicut.systems.signals layout): blade-tip position (m) and velocity (m/s)
    set points in W, the normal mode and the normal-force set point (N, + compression)."""
    cmd = np.zeros(CMD_SIZE)
    cmd[CMD_P] = p_WT
    cmd[CMD_V] = v_WT
    cmd[CMD_NORMAL_MODE] = NORMAL_MODE_FORCE if force_mode else NORMAL_MODE_POSITION
    cmd[CMD_F_N] = f_n
    cmd[CMD_RESUME] = resume
    return cmd


# Layout of the controller-state group: integral forces in S (x, y, z; N), force-loop
# integral (N), excitation gain (0..1), normal-force set point in use (N), then the
# configuration-dependent terms refreshed every SLOW_REFRESH ticks: the unit null-space
# direction of J (7) and the gravity torques (7, N·m).
_IX, _IY, _IZ, _IF, _GEXC, _FD = range(6)
_NULL = slice(6, 13)
_GRAV = slice(13, 20)
_CTRL_SIZE = 20
# These two depend on q only, which moves ~1e-5 rad per tick at cutting speed: refreshing
# them every 10 ms (a gravity-torque error of order 1e-3 N·m) saves a 6×6 solve (≈12 µs)
# and a gravity evaluation (≈5 µs) on the other nine ticks.
SLOW_REFRESH = 10


class HybridForceController(LeafSystem):
    """Hybrid force/position control of the WAM blade tip in the seam frame S.

    .. pydrake_system::
        name: HybridForceController
        input_ports:
        - estimated_state
        - command
        - cutter_force_measured
        - low_observability (only with excitation=True)
        - R_WT_desired (only with orientation_input=True)
        output_ports:
        - actuation
        - force_setpoint

    - estimated_state: WAM joint positions and velocities [q; v] (7 + 7; rad, rad/s), in the
      order of the WAM's joints wam_j1..wam_j7.
    - command: CMD_SIZE vector, mlicut.systems.signals layout: p_WT_des (m) and v_WT_des (m/s) of
      the blade tip in W, normal mode (NORMAL_MODE_POSITION / NORMAL_MODE_FORCE), normal-force
      set point F_d (N, + compression, - tension strategy). In position mode the depth is
      the S-z component of p_WT_des.
    - cutter_force_measured: force ON the blade FROM the environment, expressed in the
      blade-tip frame T (N); F_m = +f_z is the normal force (+ compression).
    - low_observability: 1-vector, > 0.5 while the Task Monitor reports low observability;
      fades the force-set-point excitation in (otherwise out).
    - R_WT_desired: 9-vector, the target orientation of T in W, row-major; without this
      port the target is the constructor's (default: T aligned with the seam frame S).
    - actuation: joint torques (7, N·m), limited per joint; discrete state, updated every
      control period (no direct feedthrough).
    - force_setpoint: the normal-force set point used at the last update, excitation
      included (N); 0 in position mode. Computed from state (for logging; not per tick).
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        *,
        tip_frame: Frame,
        seam: Seam,
        model_instance: ModelInstanceIndex | None = None,
        R_WT_des: RotationMatrix | None = None,
        control_period: float = 1e-3,
        gains: HybridForceGains | None = None,
        torque_limits: Sequence[float] | None = None,
        q_posture: Sequence[float] | None = None,
        excitation: bool = False,
        excitation_params: ExcitationParams | None = None,
        orientation_input: bool = False,
    ) -> None:
        """
        Args:
            plant: a finalized MultibodyPlant holding the WAM and the cutter (it may be the
                simulation's own plant: the controller only evaluates kinematics and gravity
                in a scratch Context of its own). Its gravity is the one compensated.
            tip_frame: the blade-tip frame T in `plant`.
            seam: gives the task frame S (normal and in-plane axes) and the default target
                orientation of T (aligned with S).
            model_instance: the WAM's model instance, required if `plant` has degrees of
                freedom other than the WAM's seven.
            R_WT_des: target orientation of T (default: the seam frame).
            control_period: period of the discrete update (s).
            gains: HybridForceGains.
            torque_limits: per-joint |τ| limits (N·m); default the plant's actuator effort
                limits.
            q_posture: null-space posture target (7, rad), e.g. the scene's q0; default none
                (null-space damping only).
            excitation: declare `low_observability` and add the excitation when it is set.
            excitation_params: ExcitationParams.
            orientation_input: declare the `R_WT_desired` input port.
        """
        super().__init__()
        if not plant.is_finalized():
            raise ValueError("plant must be finalized")
        self._plant = plant
        self._instance = model_instance
        nq = plant.num_positions() if model_instance is None else plant.num_positions(
            model_instance
        )
        if nq != 7 or (model_instance is None and plant.num_velocities() != 7):
            raise ValueError(f"expected a 7-DOF arm, got {nq} positions (pass model_instance)")
        self._tip = tip_frame
        # The arm is the whole plant's state (the tool and panel welded): the whole-plant
        # setter is the cheaper call.
        self._whole_plant = model_instance is None or (
            plant.num_positions() == 7 and plant.num_velocities() == 7)
        self._world = plant.world_frame()
        self._dt = float(control_period)
        self._g = gains if gains is not None else HybridForceGains()
        self._exc = excitation_params if excitation_params is not None else ExcitationParams()
        self._excitation = bool(excitation)
        self._orientation_input = bool(orientation_input)

        # Task frame S as plain floats: rows of R_SW are the S axes in W.
        self._u = tuple(float(c) for c in seam.u_W)
        self._w = tuple(float(c) for c in seam.w_W)
        self._n = tuple(float(c) for c in seam.n_W)
        R = R_WT_des.matrix() if R_WT_des is not None else np.array(seam.R_WS())
        self._R_des = tuple(tuple(float(c) for c in row) for row in R)

        if torque_limits is None:
            torque_limits = [
                plant.get_joint_actuator(i).effort_limit()
                for i in plant.GetJointActuatorIndices(
                    model_instance if model_instance is not None else _only_instance(plant)
                )
            ]
        self._tau_max = [float(t) for t in torque_limits]
        if len(self._tau_max) != 7 or not all(t > 0 for t in self._tau_max):
            raise ValueError(f"torque_limits must be 7 positive values, got {torque_limits}")
        # Without a posture target only the null-space damping acts (a spring towards the
        # plant's default, all-zero, pose would pull the elbow towards the singular
        # straight-up arm).
        self._kp_posture = self._g.kp_posture if q_posture is not None else 0.0
        self._q_posture = np.array(q_posture if q_posture is not None else np.zeros(7), float)

        # --- Ports -------------------------------------------------------------------------
        self._state_port = self.DeclareVectorInputPort("estimated_state", 14)
        self._command_port = self.DeclareVectorInputPort("command", CMD_SIZE)
        self._force_port = self.DeclareVectorInputPort("cutter_force_measured", 3)
        self._low_obs_port = (
            self.DeclareVectorInputPort("low_observability", 1) if self._excitation else None
        )
        self._R_port = (
            self.DeclareVectorInputPort("R_WT_desired", 9) if self._orientation_input else None
        )

        # --- State -------------------------------------------------------------------------
        self._tau_index = self.DeclareDiscreteState(7)
        self._ctrl_index = self.DeclareDiscreteState(_CTRL_SIZE)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)
        self._actuation_port = self.DeclareStateOutputPort("actuation", self._tau_index)
        # A computed port (not read by the plant, so not on the per-tick path unless logged).
        self._force_setpoint_port = self.DeclareVectorOutputPort(
            "force_setpoint",
            1,
            lambda context, out: out.SetAtIndex(
                0, context.get_discrete_state(self._ctrl_index).GetAtIndex(_FD)
            ),
            prerequisites_of_calc={self.xd_ticket()},
        )
        # Gains unpacked once into a tuple of floats: attribute look-ups on a dataclass cost
        # more than the arithmetic in the per-tick code.
        g = self._g
        if not g.i_plane_hold_time > 0.0:
            raise ValueError("gains.i_plane_hold_time must be > 0 s")
        self._gt = (
            g.kp_plane, g.kd_plane, g.ki_plane * self._dt, g.i_plane_max,
            g.kp_normal, g.ki_normal * self._dt, g.i_normal_max, g.kd_normal,
            g.kf_p, g.kf_i * self._dt, g.f_i_max, g.f_contact,
            0.5 * g.kp_rot, g.kd_rot, g.kd_joint, self._kp_posture, g.kd_posture,
        )
        self._hold_keep = math.exp(-self._dt / g.i_plane_hold_time)  # fade per tick
        self._q_posture_list = self._q_posture.tolist()

        # Scratch plant Context for the kinematics, written before every use.
        self._scratch = PlantScratch(plant)

    # --- Accessors ---------------------------------------------------------------------
    def get_estimated_state_input_port(self):
        return self._state_port

    def get_command_input_port(self):
        return self._command_port

    def get_cutter_force_measured_input_port(self):
        return self._force_port

    def get_low_observability_input_port(self):
        if self._low_obs_port is None:
            raise RuntimeError("constructed with excitation=False: no low_observability port")
        return self._low_obs_port

    def get_R_WT_desired_input_port(self):
        if self._R_port is None:
            raise RuntimeError("constructed with orientation_input=False: no R_WT_desired port")
        return self._R_port

    def get_actuation_output_port(self):
        return self._actuation_port

    def get_force_setpoint_output_port(self):
        return self._force_setpoint_port

    @property
    def gains(self) -> HybridForceGains:
        return self._g

    @property
    def torque_limits(self) -> tuple[float, ...]:
        return tuple(self._tau_max)

    def SetInitialTorques(self, context: Context, tau: Sequence[float]) -> None:
        """Seed the actuation state (e.g. with the gravity torques of the initial pose), so the
        plant's first step before the first update does not start from zero torque."""
        context.SetDiscreteState(self._tau_index, np.asarray(tau, dtype=float))

    # --- The control law ---------------------------------------------------------------
    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        (kp_p, kd_p, ki_p_dt, i_p_max, kp_n, ki_n_dt, i_n_max, kd_n, kf_p, kf_i_dt, f_i_max,
         f_contact, kp_r_half, kd_r, kd_j, kp_post, kd_post) = self._gt
        plant = self._plant
        x = self._state_port.Eval(context)
        cmd = self._command_port.Eval(context).tolist()
        f_T = self._force_port.Eval(context).tolist()
        f_m = f_T[2]
        ctrl = context.get_discrete_state(self._ctrl_index).get_value().tolist()

        pctx = self._scratch.context()
        if self._whole_plant:
            plant.SetPositionsAndVelocities(pctx, x)
        else:
            plant.SetPositionsAndVelocities(pctx, self._instance, x)
        X_WT = self._tip.CalcPoseInWorld(pctx)
        J = plant.CalcJacobianSpatialVelocity(
            pctx, JacobianWrtVariable.kV, self._tip, _ZERO3, self._world, self._world
        )
        # Slow terms: null direction of J and gravity torques (see SLOW_REFRESH).
        nv = ctrl[_NULL]
        tau_g = ctrl[_GRAV]
        tick = int(context.get_time() / self._dt + 0.5)
        if tick % SLOW_REFRESH == 0 or not any(nv):
            nv = _null_direction(J)
            tau_g = plant.CalcGravityGeneralizedForces(pctx).tolist()
        xl = x.tolist()
        V = (J @ x[7:]).tolist()  # [ω_WT; v_WT] in W
        R0, R1, R2 = X_WT.GetAsMatrix34().tolist()  # rows [R_WT | p_WT]

        u0, u1, u2 = self._u
        w0, w1, w2 = self._w
        n0, n1, n2 = self._n
        # Position and velocity errors, expressed in S.
        ex, ey, ez = cmd[0] - R0[3], cmd[1] - R1[3], cmd[2] - R2[3]
        evx, evy, evz = cmd[3] - V[3], cmd[4] - V[4], cmd[5] - V[5]
        es_x = ex * u0 + ey * u1 + ez * u2
        es_y = ex * w0 + ey * w1 + ez * w2
        es_z = ex * n0 + ey * n1 + ez * n2

        # Seam plane: PID, integral clamped (anti-windup). Holding still (no in-plane
        # velocity command): no integration; each integral force is limited to the
        # environment's measured resistance along its axis and fades (see i_plane_hold_time).
        vcx = cmd[3] * u0 + cmd[4] * u1 + cmd[5] * u2
        vcy = cmd[3] * w0 + cmd[4] * w1 + cmd[5] * w2
        if vcx == 0.0 and vcy == 0.0:
            # Force on the blade in W (f_T rotated by R_WT), then along the seam axes.
            f0, f1, f2 = f_T
            fw0 = R0[0] * f0 + R0[1] * f1 + R0[2] * f2
            fw1 = R1[0] * f0 + R1[1] * f1 + R1[2] * f2
            fw2 = R2[0] * f0 + R2[1] * f1 + R2[2] * f2
            keep = self._hold_keep
            ix = _hold_integral(ctrl[_IX] * keep, -(fw0 * u0 + fw1 * u1 + fw2 * u2),
                                V[3] * u0 + V[4] * u1 + V[5] * u2)
            iy = _hold_integral(ctrl[_IY] * keep, -(fw0 * w0 + fw1 * w1 + fw2 * w2),
                                V[3] * w0 + V[4] * w1 + V[5] * w2)
        else:
            ix = _clamp(ctrl[_IX] + ki_p_dt * es_x, i_p_max)
            iy = _clamp(ctrl[_IY] + ki_p_dt * es_y, i_p_max)
        fx = kp_p * es_x + kd_p * (evx * u0 + evy * u1 + evz * u2) + ix
        fy = kp_p * es_y + kd_p * (evx * w0 + evy * w1 + evz * w2) + iy

        gexc = ctrl[_GEXC]
        if cmd[CMD_NORMAL_MODE] > 0.5:  # force mode
            f_d = cmd[CMD_F_N]
            if self._excitation:
                on = self._low_obs_port.Eval(context)[0] > 0.5
                step = self._dt / self._exc.ramp_time
                gexc = min(1.0, max(0.0, gexc + (step if on else -step)))
                if gexc > 0.0:
                    f_d += gexc * self._exc.amplitude * math.sin(
                        2.0 * math.pi * self._exc.frequency * context.get_time()
                    )
            e_f = f_d - f_m
            i_f = ctrl[_IF]
            # Integrate only in contact: in free space the error is the whole set point and
            # the integral would wind up into an impact.
            if f_m > f_contact or f_m < -f_contact:
                i_f = _clamp(i_f + kf_i_dt * e_f, f_i_max)
            f_push = f_d + kf_p * e_f + i_f  # force of the blade ON the MLI, along -n
            fz = -f_push - kd_n * (V[3] * n0 + V[4] * n1 + V[5] * n2)
            iz = 0.0
        else:  # position mode: the operator sets the depth
            f_d = 0.0
            i_f = 0.0
            iz = _clamp(ctrl[_IZ] + ki_n_dt * es_z, i_n_max)
            fz = kp_n * es_z + kd_n * (evx * n0 + evy * n1 + evz * n2) + iz

        # Orientation: e = ½ Σ_i r_i × d_i (r_i, d_i columns of R_WT, R_WT_des) is
        # sin(θ)·axis for a rotation θ about `axis`: exact direction, bounded magnitude.
        if self._R_port is None:
            Rd = self._R_des
        else:
            r9 = self._R_port.Eval(context).tolist()
            Rd = (r9[0:3], r9[3:6], r9[6:9])
        D0, D1, D2 = Rd
        mx = my = mz = 0.0
        for i in (0, 1, 2):
            a0, a1, a2 = R0[i], R1[i], R2[i]
            b0, b1, b2 = D0[i], D1[i], D2[i]
            mx += a1 * b2 - a2 * b1
            my += a2 * b0 - a0 * b2
            mz += a0 * b1 - a1 * b0

        wrench = np.array((
            kp_r_half * mx - kd_r * V[0],
            kp_r_half * my - kd_r * V[1],
            kp_r_half * mz - kd_r * V[2],
            fx * u0 + fy * w0 + fz * n0,
            fx * u1 + fy * w1 + fz * n1,
            fx * u2 + fy * w2 + fz * n2,
        ))
        tau_task = (J.T @ wrench).tolist()

        # Posture on the one-dimensional null space of J: direction nv (unit) solves
        # J nv = 0; the static projector is nv nvᵀ (its sign does not matter).
        vl = xl[7:]
        dot = 0.0
        for ni, qp, qi, vi in zip(nv, self._q_posture_list, xl, vl, strict=False):
            dot += ni * (kp_post * (qp - qi) - kd_post * vi)
        out = []
        for tt, tg, vi, ni, li in zip(tau_task, tau_g, vl, nv, self._tau_max, strict=False):
            t = tt - tg - kd_j * vi + ni * dot
            out.append(li if t > li else (-li if t < -li else t))
        discrete_state.set_value(self._tau_index, out)
        discrete_state.set_value(self._ctrl_index, [ix, iy, iz, i_f, gexc, f_d, *nv, *tau_g])


def _null_direction(J: np.ndarray) -> list[float]:
    """Unit vector spanning the null space of the 6×7 Jacobian J."""
    try:
        nv = np.append(np.linalg.solve(J[:, :6], -J[:, 6]), 1.0)
    except np.linalg.LinAlgError:
        # J[:, :6] singular: the null direction has no joint-7 component; use the SVD.
        nv = np.linalg.svd(J)[2][-1]
    return (nv / np.linalg.norm(nv)).tolist()


_ZERO3 = np.zeros(3)


def _clamp(x: float, limit: float) -> float:
    return limit if x > limit else (-limit if x < -limit else x)


_SLIDING_SPEED = 1e-3  # m/s: a blade moving faster than this along a push is not held


def _hold_integral(i: float, resist: float, v: float) -> float:
    """The integral push `i` (already faded) while holding still: if the blade is sliding
    the way `i` pushes it (faster than _SLIDING_SPEED), limited to the resistance `resist`
    it works against (same sign, no larger; 0 if nothing resists), so the PD alone brakes
    the blade. A blade at rest is left alone: static friction holds whatever the push is,
    and limiting the push to the (fluctuating) friction reaction of a stuck blade would
    ratchet it down at once and spring the blade's pre-sliding deflection back."""
    if i > 0.0 and v > _SLIDING_SPEED and i > resist:
        return resist if resist > 0.0 else 0.0
    if i < 0.0 and v < -_SLIDING_SPEED and i < resist:
        return resist if resist < 0.0 else 0.0
    return i


def _only_instance(plant: MultibodyPlant) -> ModelInstanceIndex:
    """The single model instance with actuators (used when none is given)."""
    found = [
        plant.get_joint_actuator(i).model_instance() for i in plant.GetJointActuatorIndices()
    ]
    if not found or any(m != found[0] for m in found):
        raise ValueError("pass model_instance: the plant's actuators span several models")
    return found[0]


__all__ = [
    "DEFAULT_F_N",
    "ExcitationParams",
    "HybridForceController",
    "HybridForceGains",
    "make_command",
]
