"""The ground operator's plan and script, without Drake: phases, pauses, the cut plan, and
the closed-form command stream with a human's late reaction.

`OperatorScript` is the whole behaviour of the scripted operator as plain Python (one
`step` per command tick, from the telemetry it sees); `mlicut.systems.scripted_operator`
wraps it as a LeafSystem, as `TaskMonitorSystem` wraps `TaskMonitor`. The operator works on
the ground through the local task model, so its commands are a clean plan (approach,
touch-down, a constant-speed cut along the seam with pauses), in force mode or with an
operator-set depth that drifts slowly as a human's would (the paper's trials without force
control had operator-varied normal force). What it knows of the robot comes only through
the downlink telemetry, seconds old: it reacts to a failure once the telemetry shows it (the
on-board monitor's abort, or the anomaly visible in the video) plus a human reaction time,
and then stops, backs off, waits and resumes the cut.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from mlicut.monitor.config import check_fields, param
from mlicut.systems.seam import Seam, Vec3
from mlicut.systems.signals import (
    CMD_F_N,
    CMD_NORMAL_MODE,
    CMD_P,
    CMD_RESUME,
    CMD_SIZE,
    CMD_V,
    NORMAL_MODE_FORCE,
    NORMAL_MODE_POSITION,
    TLM_ABORT,
    TLM_P,
    TLM_TRUTH,
)


class OperatorPhase(IntEnum):
    """What the operator is doing (the `operator_phase` output and the log's column)."""

    APPROACH = 0  # holding at the start, then moving to the point above the seam start
    TOUCHDOWN = 1  # descending along −n to the surface (and ramping the force set point)
    CUTTING = 2  # moving along the seam at the cutting speed
    PAUSED = 3  # a planned pause: holding in place
    STOPPED = 4  # reacted to a failure: holding in place
    BACKING_OFF = 5  # moving back along the seam (−u) by the back-off distance
    RESUMING = 6  # waiting; then the resume counter goes up; holding a moment, then cutting
    DONE = 7  # reached the stop point: holding there
    RETURNING = 8  # after a back-off: moving slowly forward to where the cut had stopped

    @property
    def label(self) -> str:
        """Lower-case name ("backing_off")."""
        return self.name.lower()


_INF = math.inf
_EPS = 1e-9  # tolerance of event times against tick times (float round-off of k·period)


@dataclass(frozen=True)
class Pause:
    """A planned pause of the cut.

    Attributes:
        at: where (seam coordinate s, m) or when (simulated time, s) the pause starts.
        duration: how long the operator holds (s).
        by: "s" (``at`` is a seam coordinate) or "time" (``at`` is a time; a time pause that
            falls while the operator is not cutting is skipped).
    """

    at: float = param(lo=0.0)  # m, or s if by "time"
    duration: float = param(unit="s", lo=0.0)
    # Scenario files give pauses by seam position only (time pauses are for scripted tests).
    by: str = param("s", choices=("s", "time"), file=False)

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class CutPlan:
    """What the operator intends to do for one seam. Seam coordinates (s, y, z) are those of
    `Seam.coords`: s along the seam (m), z height above the MLI surface (m, + outward).

    Attributes:
        seam: the seam to cut.
        force_control: True: force mode in the normal during the cut (the controller holds
            ``force_set_point``); False: position mode, the operator sets the depth.
        force_set_point: normal-force set point (N); + compression strategy (default 3 N, as
            in the paper), − tension strategy (blade under the tape, pulled).
        cutting_speed: speed along the seam while cutting (m/s).
        s_start: seam coordinate of the touch-down and start of the cut (m).
        stop_at: seam coordinate where the cut ends (m); None = the seam's end.
        pauses: planned pauses: `Pause` (a scenario file's [cut] pauses), (at, duration)
            tuples (by "s") or (at, duration, by).
        p_W_start: blade-tip position at t = 0, W (m); the approach starts from here so the
            first command matches the robot. None = start at the approach point.
        start_time: the operator holds ``p_W_start`` until this time (s).
        approach_height: height above the seam start at which the approach ends (m).
        approach_speed: straight-line speed of the approach (m/s).
        touchdown_speed: descent speed along −n (m/s).
        touchdown_z: height where the descent ends in force mode (m; 0 = on the surface, a
            negative value for the tension strategy's blade under the tape).
        force_ramp_time: force mode: the set point ramps 0 → ``force_set_point`` over this
            time after the descent, before the cut starts (s).
        hook_depth: a pull cut (tension strategy: ``force_set_point`` < 0 in force mode,
            ``depth`` < 0 in position mode) needs the blade under the tape first: the
            descent goes down to z = −hook_depth (or touchdown_z if lower) — where the
            contact hooks the tape — and, in position mode, then rises back at
            ``touchdown_speed`` to the operator's height z = −depth (m, ≥ 0).
        depth: position mode: mean operator depth below the surface (m, + into the MLI;
            z = −depth). Negative for a tension cut (pulled outward).
        depth_variation: position mode: bound of the operator's slow depth variation (m);
            the depth stays within depth ± depth_variation.
        depth_variation_time: typical period of that variation (s).
        reaction_time: human reaction time after the telemetry shows a failure (s).
        react_to_abort: react to the monitor's abort in the telemetry (TLM_ABORT).
        react_to_video: react to the anomaly visible in the video (TLM_TRUTH != 0).
        stop_time: after reacting, hold for this long before backing off (s).
        backoff: distance to back off along the seam (m, ≥ 0).
        backoff_speed: back-off speed (m/s).
        return_speed: after a back-off the cut resumes from where it had stopped: the blade
            first goes back there over the already-cut stretch at this speed (m/s), then cuts
            on from rest. Slow: over cut tape only friction resists, which a force-model
            monitor reads as the cutter sliding without cutting whenever the blade moves
            faster than its motion threshold (1 mm/s, the paper's Table II).
        speed_ramp_time: every motion along the seam (cutting, back-off) starts from rest and
            comes to rest smoothly: the speed follows a smoothstep 3x²−2x³ from 0 to the
            cruise speed over this time, and back to 0 over this time at a stop (s; 0 = speed
            steps, as a script would command). A move too short to reach cruise speed peaks
            lower with the same shape. A human operator's hand does not step the speed, and
            the robot must not see a velocity step either: the hybrid controller's velocity
            feed-forward would turn it into a force step on a blade held by static friction.
        wait: after the back-off, wait this long before resuming (s).
        resume_hold: after sending the resume, hold this long before cutting again (s), so
            the robot re-arms while it is at rest.
        seed: seed of the depth variation.
    """

    seam: Seam
    force_control: bool = True
    force_set_point: float = 3.0
    cutting_speed: float = 0.005
    s_start: float = 0.0
    stop_at: float | None = None
    pauses: tuple[Pause, ...] = ()
    p_W_start: Vec3 | None = None
    start_time: float = 0.0
    approach_height: float = 0.02
    approach_speed: float = 0.02
    touchdown_speed: float = 0.005
    touchdown_z: float = 0.0
    force_ramp_time: float = 0.5
    hook_depth: float = 0.0005
    depth: float = 0.0006
    depth_variation: float = 0.0004
    depth_variation_time: float = 4.0
    reaction_time: float = 1.0
    react_to_abort: bool = True
    react_to_video: bool = True
    stop_time: float = 0.5
    backoff: float = 0.004
    backoff_speed: float = 0.005
    return_speed: float = 0.0008
    speed_ramp_time: float = 0.5
    wait: float = 1.0
    resume_hold: float = 0.5
    seed: int = 0

    def __post_init__(self) -> None:
        pauses = []
        for p in self.pauses:
            pauses.append(p if isinstance(p, Pause) else Pause(*p))
        object.__setattr__(self, "pauses", tuple(pauses))
        if self.p_W_start is not None:
            object.__setattr__(self, "p_W_start", tuple(float(v) for v in self.p_W_start))
        for name in ("cutting_speed", "approach_speed", "touchdown_speed", "backoff_speed",
                     "return_speed"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"CutPlan.{name} must be > 0")
        for name in (
            "force_ramp_time",
            "depth_variation",
            "depth_variation_time",
            "reaction_time",
            "stop_time",
            "backoff",
            "wait",
            "resume_hold",
            "start_time",
            "speed_ramp_time",
            "hook_depth",
        ):
            if getattr(self, name) < 0.0:
                raise ValueError(f"CutPlan.{name} must be >= 0")
        z_contact = self.touchdown_z if self.force_control else -self.depth
        if self.approach_height < z_contact:
            raise ValueError("CutPlan.approach_height is below the touch-down height")
        if not self.s_start <= self.end_s:
            raise ValueError("CutPlan.stop_at is before s_start")

    @property
    def end_s(self) -> float:
        """Seam coordinate where the cut ends (m)."""
        return self.seam.length if self.stop_at is None else float(self.stop_at)


@dataclass(frozen=True)
class OperatorState:
    """The operator's abstract state (immutable; replaced on each update).

    Motion is piecewise analytic: each phase has an anchor (t0, s0, z0, tau0) and the
    command at time t is a closed-form function of it, so phase boundaries fall at their
    exact times whatever the tick. Motion along the seam is a smooth move (see `_move`):
    cutting and backing-off phases start one at their anchor; a hold phase entered while
    moving (a reaction, a time pause) carries on the move's deceleration to rest.
    """

    phase: OperatorPhase = OperatorPhase.APPROACH
    t0: float = 0.0  # anchor time of the current phase (s)
    s0: float = 0.0  # seam coordinate at the anchor (m)
    # The smooth move along the seam under way at the anchor (mv_speed == 0: none): ramp
    # time (s), signed cruise speed (m/s), start of its deceleration (s from the move's
    # start, inf if none is planned), and how far into the move the anchor is (s).
    mv_ramp: float = 0.0
    mv_speed: float = 0.0
    mv_dec: float = _INF
    mv_tau: float = 0.0
    z0: float = 0.0  # height held in hold phases (m)
    tau0: float = 0.0  # cutting time accumulated at the anchor (s), drives the depth drift
    next_pause_s: int = 0  # index of the next pending s-pause (sorted by s)
    next_pause_t: int = 0  # index of the next pending time pause (sorted by time)
    pause_end: float = 0.0  # end time of the current pause (s)
    resume: int = 0  # resume counter sent in CMD_RESUME
    s_front: float = -_INF  # where the cut stopped at the last reaction (m)
    resumed: bool = False  # in OperatorPhase.RESUMING: the counter has gone up
    react_due: float = _INF  # time the operator will react to a failure it has seen (s)
    prev_abort: bool = False  # telemetry abort at the previous tick (edge detection)
    prev_truth: int = 0  # telemetry anomaly kind at the previous tick (edge detection)
    t_seen: float = _INF  # last time a failure appeared in the telemetry (s)
    t_reacted: float = _INF  # last time the operator reacted (stopped) (s)
    reactions: int = 0  # number of reactions so far

    # Drake clones abstract state (Value[object]) with copy.deepcopy, several times per
    # update. The object is immutable (frozen, plain values), so sharing it is safe and
    # saves the deep copies (see systems/teleop_channel.py, where they cost ms per tick).
    def __copy__(self):
        return self

    def __deepcopy__(self, memo: dict):
        return self


def _move(tau: float, ramp: float, speed: float, dec: float) -> tuple[float, float]:
    """Distance (m) and speed (m/s) ``tau`` s into a smooth move along the seam.

    The speed rises from 0 to ``speed`` (signed) as 3x²−2x³, x = tau/ramp, holds, and from
    ``dec`` (≥ ramp) falls back to 0 the same way over ``ramp``. ramp = 0: speed steps.
    """
    if tau <= 0.0:
        return 0.0, 0.0
    if ramp <= 0.0:
        return (speed * tau, speed) if tau < dec else (speed * dec, 0.0)
    if tau < ramp:
        x = tau / ramp
        return speed * ramp * x * x * x * (1.0 - 0.5 * x), speed * x * x * (3.0 - 2.0 * x)
    d = 0.5 * speed * ramp
    if tau < dec:
        return d + speed * (tau - ramp), speed
    d += speed * (dec - ramp)
    x = (tau - dec) / ramp
    if x >= 1.0:
        return d + 0.5 * speed * ramp, 0.0
    # x − ∫₀ˣ(3u²−2u³)du
    return (d + speed * ramp * (x - x * x * x * (1.0 - 0.5 * x)),
            speed * (1.0 - x * x * (3.0 - 2.0 * x)))


def _plan_move(distance: float, speed: float, ramp: float) -> tuple[float, float, float]:
    """(ramp, peak speed, deceleration start) of a smooth move of ``distance`` ≥ 0 m at
    cruise ``speed`` > 0 that ends at rest; its duration is dec + ramp. A move shorter than
    speed·ramp peaks at a lower speed with the same peak acceleration."""
    if distance <= 0.0:
        return 0.0, 0.0, 0.0
    if ramp <= 0.0:
        return 0.0, speed, distance / speed
    if distance >= speed * ramp:
        return ramp, speed, distance / speed
    r = math.sqrt(distance * ramp / speed)
    return r, distance / r, r


class OperatorScript:
    """The scripted operator of a `CutPlan` as closed-form functions of an `OperatorState`.

    Deterministic (the plan's seed fixes the depth drift); see
    `mlicut.systems.scripted_operator.ScriptedOperator` for the behaviour it produces.
    """

    def __init__(self, plan: CutPlan) -> None:
        self._plan = plan
        seam = plan.seam
        self._seam = seam

        # Geometry of the approach, as floats.
        self._p_app = seam.point(plan.s_start, 0.0, plan.approach_height)
        self._p_start = self._p_app if plan.p_W_start is None else plan.p_W_start
        d = [self._p_app[i] - self._p_start[i] for i in range(3)]
        self._d_app = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        self._dir_app = (
            (d[0] / self._d_app, d[1] / self._d_app, d[2] / self._d_app)
            if self._d_app > 1e-12
            else (0.0, 0.0, 0.0)
        )
        self._t_app_end = plan.start_time + self._d_app / plan.approach_speed
        self._z_contact = plan.touchdown_z if plan.force_control else -plan.depth
        # A pull cut first hooks the blade under the tape: down to z_low, then (position
        # mode) back up to the operator's height.
        pull = plan.force_set_point < 0.0 if plan.force_control else plan.depth < 0.0
        self._z_low = min(self._z_contact, -plan.hook_depth) if pull else self._z_contact
        self._t_descent = (plan.approach_height - self._z_low) / plan.touchdown_speed
        self._t_rise = (
            0.0 if plan.force_control else (self._z_contact - self._z_low) / plan.touchdown_speed
        )
        self._t_touchdown = self._t_descent + self._t_rise + (
            plan.force_ramp_time if plan.force_control else 0.0
        )
        self._mode = NORMAL_MODE_FORCE if plan.force_control else NORMAL_MODE_POSITION
        self._f_cut = float(plan.force_set_point) if plan.force_control else 0.0
        self._end_s = plan.end_s

        self._s_pauses = tuple(sorted((p for p in plan.pauses if p.by == "s"), key=lambda p: p.at))
        self._t_pauses = tuple(
            sorted((p for p in plan.pauses if p.by == "time"), key=lambda p: p.at)
        )

        # Depth drift: three seeded sinusoids (constants of the system, not state).
        rng = np.random.default_rng(plan.seed)
        T = plan.depth_variation_time if plan.depth_variation_time > 0.0 else 1.0
        omegas = 2.0 * math.pi / (T * rng.uniform(0.5, 1.5, size=3))
        phases = rng.uniform(0.0, 2.0 * math.pi, size=3)
        amps = rng.uniform(0.5, 1.0, size=3)
        amps = amps / amps.sum()
        self._drift = tuple(
            (float(a), float(w), float(ph)) for a, w, ph in zip(amps, omegas, phases, strict=True)
        )
        self._drift_ramp = 0.5 * T

    @property
    def plan(self) -> CutPlan:
        return self._plan

    def initial_state(self) -> OperatorState:
        """The state at t = 0."""
        return OperatorState(t0=0.0, s0=self._plan.s_start)

    def command(self, st: OperatorState, t: float) -> list[float]:
        """The command (CMD_SIZE, systems/signals.py layout) in state `st` at time t."""
        return self._command(st, t)

    def depth_at(self, tau: float) -> float:
        """Position mode: the operator's depth (m, + into the MLI) after ``tau`` s of cutting."""
        return -self._z_cut(tau)

    def step(self, st: OperatorState, t: float, tlm: Sequence[float]) -> OperatorState:
        """The state at command tick t, from the state before it and the telemetry seen now
        (TLM_SIZE): every phase change due by t, then what the telemetry shows."""
        st = self._advance(st, t, tlm)

        # What the telemetry shows now; a failure is noticed on its first appearance.
        abort = tlm[TLM_ABORT] > 0.5
        truth = int(round(tlm[TLM_TRUTH]))
        seen = (self._plan.react_to_abort and abort and not st.prev_abort) or (
            self._plan.react_to_video and truth != 0 and truth != st.prev_truth
        )
        changes: dict = {}
        if abort != st.prev_abort or truth != st.prev_truth:
            changes.update(prev_abort=abort, prev_truth=truth)
        if seen:
            changes["t_seen"] = t
            if self._can_react(st) and st.react_due == _INF:
                changes["react_due"] = t + self._plan.reaction_time
        if changes:
            st = dataclasses.replace(st, **changes)
        return st

    # --- The plan as closed-form functions of the anchor --------------------------------------
    def _z_cut(self, tau: float) -> float:
        if self._plan.force_control:
            return self._z_low  # the height set point is not used in force mode
        g = 0.0
        for a, w, ph in self._drift:
            g += a * math.sin(w * tau + ph)
        x = tau / self._drift_ramp if tau < self._drift_ramp else 1.0
        return -(self._plan.depth + self._plan.depth_variation * (3.0 - 2.0 * x) * x * x * g)

    def _dz_cut(self, tau: float) -> float:
        if self._plan.force_control:
            return 0.0
        g = dg = 0.0
        for a, w, ph in self._drift:
            g += a * math.sin(w * tau + ph)
            dg += a * w * math.cos(w * tau + ph)
        if tau < self._drift_ramp:
            x = tau / self._drift_ramp
            wgt, dwgt = (3.0 - 2.0 * x) * x * x, 6.0 * x * (1.0 - x) / self._drift_ramp
        else:
            wgt, dwgt = 1.0, 0.0
        return -self._plan.depth_variation * (dwgt * g + wgt * dg)

    def _sv_at(self, st: OperatorState, t: float) -> tuple[float, float]:
        """Seam coordinate (m) and speed along the seam (m/s) commanded at time t."""
        if st.mv_speed == 0.0:
            return st.s0, 0.0
        tau0 = st.mv_tau
        d, v = _move(tau0 + (t - st.t0), st.mv_ramp, st.mv_speed, st.mv_dec)
        if tau0 > 0.0:
            d -= _move(tau0, st.mv_ramp, st.mv_speed, st.mv_dec)[0]
        return st.s0 + d, v

    def _s_at(self, st: OperatorState, t: float) -> float:
        return self._sv_at(st, t)[0]

    def _z_at(self, st: OperatorState, t: float) -> float:
        if st.phase == OperatorPhase.CUTTING:
            return self._z_cut(st.tau0 + t - st.t0)
        return st.z0

    def _tau_at(self, st: OperatorState, t: float) -> float:
        return st.tau0 + (t - st.t0) if st.phase == OperatorPhase.CUTTING else st.tau0

    def _rest_time(self, st: OperatorState) -> float:
        """When the move under way at the anchor comes to rest (s); t0 if none."""
        if st.mv_speed == 0.0:
            return st.t0
        return st.t0 + st.mv_dec + st.mv_ramp - st.mv_tau

    def _rest_s(self, st: OperatorState) -> float:
        """Where the move under way at the anchor comes to rest (m)."""
        return self._s_at(st, self._rest_time(st))

    def _start_move(self, distance: float, speed: float) -> dict:
        """OperatorState fields of a smooth move from rest (speed signed, m/s)."""
        ramp, peak, dec = _plan_move(distance, abs(speed), self._plan.speed_ramp_time)
        return dict(mv_ramp=ramp, mv_speed=math.copysign(peak, speed) if peak else 0.0,
                    mv_dec=dec, mv_tau=0.0)

    def _hold_from(self, st: OperatorState, t: float) -> dict:
        """OperatorState fields (s0 and the move) of a hold phase entered at t: the move
        under way decelerates to rest as fast as the plan's ramps allow, without ever
        overshooting a planned stop."""
        s, v = self._sv_at(st, t)
        if v == 0.0:
            return dict(s0=s, mv_ramp=0.0, mv_speed=0.0, mv_dec=_INF, mv_tau=0.0)
        tau = st.mv_tau + (t - st.t0)
        ramp, speed, dec = st.mv_ramp, st.mv_speed, st.mv_dec
        if tau < ramp and tau < dec:
            # Still accelerating: decelerate from the speed reached, at the plan's rate.
            r = ramp * abs(v / speed)
            return dict(s0=s, mv_ramp=r, mv_speed=v, mv_dec=r, mv_tau=r)
        # Cruising or already decelerating to a planned stop: decelerate from now (or go on).
        return dict(s0=s, mv_ramp=ramp, mv_speed=speed, mv_dec=min(dec, tau), mv_tau=tau)

    def _cutting_target(self, st: OperatorState) -> tuple[float, str]:
        """Where the cutting phase in `st` plans to stop: (s, "s_pause" | "done")."""
        if st.next_pause_s < len(self._s_pauses):
            s_at = self._s_pauses[st.next_pause_s].at
            if s_at < self._end_s + _EPS:
                return s_at, "s_pause"
        return self._end_s, "done"

    def _cutting_events(self, st: OperatorState) -> tuple[float, str]:
        """Earliest end of a cutting phase: (time, "s_pause" | "t_pause" | "done")."""
        t_end = self._rest_time(st)
        what = self._cutting_target(st)[1]
        if st.next_pause_t < len(self._t_pauses):
            t_p = self._t_pauses[st.next_pause_t].at
            if t_p <= t_end:
                t_end, what = t_p, "t_pause"
        return t_end, what

    def _end_time(self, st: OperatorState) -> float:
        p, plan = st.phase, self._plan
        if p == OperatorPhase.APPROACH:
            return self._t_app_end
        if p == OperatorPhase.TOUCHDOWN:
            return st.t0 + self._t_touchdown
        if p == OperatorPhase.CUTTING:
            return self._cutting_events(st)[0]
        # A hold entered while moving lasts at least until the blade is at rest.
        t_rest = self._rest_time(st)
        if p == OperatorPhase.PAUSED:
            return max(st.pause_end, t_rest)
        if p == OperatorPhase.STOPPED:
            return max(st.t0 + plan.stop_time, t_rest)
        if p in (OperatorPhase.BACKING_OFF, OperatorPhase.RETURNING):
            return t_rest
        if p == OperatorPhase.RESUMING:
            return max(st.t0 + plan.wait + (plan.resume_hold if st.resumed else 0.0), t_rest)
        return _INF

    def _start_cutting(self, st: OperatorState, t: float, s: float) -> OperatorState:
        # Pauses behind the cutter are over; time pauses that fell while not cutting are
        # skipped (the operator was holding anyway).
        i = st.next_pause_s
        while i < len(self._s_pauses) and self._s_pauses[i].at < s - _EPS:
            i += 1
        j = st.next_pause_t
        while j < len(self._t_pauses) and self._t_pauses[j].at < t - _EPS:
            j += 1
        phase = OperatorPhase.DONE if s >= self._end_s - _EPS else OperatorPhase.CUTTING
        st = dataclasses.replace(
            st, phase=phase, t0=t, s0=s, z0=self._z_cut(st.tau0), next_pause_s=i, next_pause_t=j,
            mv_ramp=0.0, mv_speed=0.0, mv_dec=_INF, mv_tau=0.0,
        )
        if phase == OperatorPhase.CUTTING:
            target = self._cutting_target(st)[0]
            st = dataclasses.replace(st, **self._start_move(target - s, self._plan.cutting_speed))
        return st

    def _transition(self, st: OperatorState, t: float, tlm: list[float]) -> OperatorState:
        """The phase that follows ``st`` at its end time ``t``."""
        p, plan, rep = st.phase, self._plan, dataclasses.replace
        if p == OperatorPhase.APPROACH:
            return rep(st, phase=OperatorPhase.TOUCHDOWN, t0=t, s0=plan.s_start,
                       z0=plan.approach_height)
        if p == OperatorPhase.TOUCHDOWN:
            return self._start_cutting(rep(st, tau0=0.0), t, plan.s_start)
        if p == OperatorPhase.CUTTING:
            _, what = self._cutting_events(st)
            z, tau = self._z_at(st, t), self._tau_at(st, t)
            if what == "done":
                return rep(st, phase=OperatorPhase.DONE, t0=t, s0=self._end_s, z0=z, tau0=tau,
                           mv_ramp=0.0, mv_speed=0.0, mv_dec=_INF, mv_tau=0.0)
            if what == "s_pause":
                pause = self._s_pauses[st.next_pause_s]
                return rep(
                    st,
                    phase=OperatorPhase.PAUSED,
                    t0=t,
                    s0=pause.at,
                    z0=z,
                    tau0=tau,
                    pause_end=t + pause.duration,
                    next_pause_s=st.next_pause_s + 1,
                    mv_ramp=0.0, mv_speed=0.0, mv_dec=_INF, mv_tau=0.0,
                )
            pause = self._t_pauses[st.next_pause_t]
            return rep(
                st,
                phase=OperatorPhase.PAUSED,
                t0=t,
                z0=z,
                tau0=tau,
                pause_end=t + pause.duration,
                next_pause_t=st.next_pause_t + 1,
                **self._hold_from(st, t),
            )
        if p == OperatorPhase.PAUSED:
            return self._start_cutting(st, t, self._rest_s(st))
        if p == OperatorPhase.STOPPED:
            s = self._rest_s(st)
            # The cut front only grows (a reaction while returning stops behind it).
            front = max(s, st.s_front)
            if plan.backoff > 0.0:
                return rep(st, phase=OperatorPhase.BACKING_OFF, t0=t, s0=s, s_front=front,
                           **self._start_move(plan.backoff, -plan.backoff_speed))
            return rep(st, phase=OperatorPhase.RESUMING, t0=t, resumed=False, s_front=front,
                       **self._hold_from(st, t))
        if p == OperatorPhase.BACKING_OFF:
            return rep(st, phase=OperatorPhase.RESUMING, t0=t, s0=st.s0 - plan.backoff,
                       resumed=False,
                       mv_ramp=0.0, mv_speed=0.0, mv_dec=_INF, mv_tau=0.0)
        if p == OperatorPhase.RESUMING:
            if not st.resumed:
                s = self._rest_s(st)
                if tlm[TLM_ABORT] > 0.5:
                    # The robot's gate is holding it: continue from where it really is.
                    p_tlm = tlm[TLM_P]
                    s = self._seam.coords((p_tlm[0], p_tlm[1], p_tlm[2]))[0]
                    # That is where its cut stopped too: nothing to go back over.
                    return rep(st, s0=s, s_front=s, resume=st.resume + 1, resumed=True,
                               mv_ramp=0.0, mv_speed=0.0, mv_dec=_INF, mv_tau=0.0)
                return rep(st, s0=s, resume=st.resume + 1, resumed=True,
                           mv_ramp=0.0, mv_speed=0.0, mv_dec=_INF, mv_tau=0.0)
            if st.s0 < st.s_front - _EPS:
                # Back over the already-cut stretch, slowly, to where the cut had stopped.
                return rep(st, phase=OperatorPhase.RETURNING, t0=t, resumed=False,
                           **self._start_move(st.s_front - st.s0, plan.return_speed))
            return self._start_cutting(rep(st, resumed=False), t, st.s0)
        if p == OperatorPhase.RETURNING:
            return self._start_cutting(st, t, st.s_front)
        return st

    @staticmethod
    def _can_react(st: OperatorState) -> bool:
        """Whether a failure seen now is a new one the operator reacts to: while cutting or
        paused, and also once the resume has been sent (holding before cutting, returning to
        the cut front). An abort that rises after the resume is a new one: ignoring it as
        "the same failure" left the robot held by its gate while the operator cut on blind
        to the end of the plan (the gate re-arms only on a new resume). Also once the plan
        is DONE: an abort seen after the command reached the stop point (it rose within the
        link's delay and the reaction time before it) means the gate stopped the blade
        short of it; ignoring it left the robot held there for the rest of the run."""
        p = st.phase
        return (p in (OperatorPhase.CUTTING, OperatorPhase.PAUSED, OperatorPhase.RETURNING,
                      OperatorPhase.DONE)
                or (p == OperatorPhase.RESUMING and st.resumed))

    def _advance(self, st: OperatorState, t: float, tlm: list[float]) -> OperatorState:
        """Apply every phase change and reaction due at or before ``t``, in time order."""
        for _ in range(64):  # a bound, not a tuning: a tick crosses a handful of events
            t_end = self._end_time(st)
            t_react = st.react_due
            if t_react <= t + _EPS and not self._can_react(st):
                st = dataclasses.replace(st, react_due=_INF)  # nothing to stop any more
                t_react = _INF
            if min(t_end, t_react) > t + _EPS:
                return st
            if t_react <= t_end:
                st = dataclasses.replace(
                    st,
                    phase=OperatorPhase.STOPPED,
                    t0=t_react,
                    z0=self._z_at(st, t_react),
                    tau0=self._tau_at(st, t_react),
                    react_due=_INF,
                    t_reacted=t_react,
                    reactions=st.reactions + 1,
                    **self._hold_from(st, t_react),
                )
            else:
                st = self._transition(st, t_end, tlm)
        raise RuntimeError("ScriptedOperator: too many phase changes in one tick")

    def _command(self, st: OperatorState, t: float) -> list[float]:
        plan, seam = self._plan, self._seam
        p = st.phase
        v = (0.0, 0.0, 0.0)
        mode, f = self._mode, self._f_cut
        if p == OperatorPhase.APPROACH:
            mode, f = NORMAL_MODE_POSITION, 0.0
            a = plan.approach_speed * (t - plan.start_time)
            if a <= 0.0:
                pos = self._p_start
            else:
                d = self._dir_app
                pos = tuple(self._p_start[i] + a * d[i] for i in range(3))
                v = (
                    plan.approach_speed * d[0],
                    plan.approach_speed * d[1],
                    plan.approach_speed * d[2],
                )
        elif p == OperatorPhase.TOUCHDOWN:
            tt = t - st.t0
            if tt < self._t_descent:
                mode, f = NORMAL_MODE_POSITION, 0.0
                pos = seam.point(st.s0, 0.0, plan.approach_height - plan.touchdown_speed * tt)
                n = seam.n_W
                v = (
                    -plan.touchdown_speed * n[0],
                    -plan.touchdown_speed * n[1],
                    -plan.touchdown_speed * n[2],
                )
            elif tt < self._t_descent + self._t_rise:  # pull cut, position mode: rise
                mode, f = NORMAL_MODE_POSITION, 0.0
                z = self._z_low + plan.touchdown_speed * (tt - self._t_descent)
                pos = seam.point(st.s0, 0.0, z)
                n = seam.n_W
                v = (
                    plan.touchdown_speed * n[0],
                    plan.touchdown_speed * n[1],
                    plan.touchdown_speed * n[2],
                )
            else:
                pos = seam.point(st.s0, 0.0, self._z_low if plan.force_control else self._z_contact)
                if plan.force_control:
                    r = (
                        (tt - self._t_descent) / plan.force_ramp_time
                        if plan.force_ramp_time > 0
                        else 1.0
                    )
                    f = self._f_cut * (r if r < 1.0 else 1.0)
                else:
                    mode, f = NORMAL_MODE_POSITION, 0.0
        elif p == OperatorPhase.CUTTING:
            tau = st.tau0 + (t - st.t0)
            s, sd = self._sv_at(st, t)
            pos = seam.point(s, 0.0, self._z_cut(tau))
            v = seam.to_world((sd, 0.0, self._dz_cut(tau)))
        else:  # backing off, returning; paused, stopped, resuming, done: hold (once at rest)
            s, sd = self._sv_at(st, t)
            pos = seam.point(s, 0.0, st.z0)
            if sd != 0.0:
                u = seam.u_W
                v = (sd * u[0], sd * u[1], sd * u[2])
        out = [0.0] * CMD_SIZE
        out[CMD_P] = pos
        out[CMD_V] = v
        out[CMD_NORMAL_MODE] = mode
        out[CMD_F_N] = f
        out[CMD_RESUME] = float(st.resume)
        return out
