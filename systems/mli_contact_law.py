"""The contact law between the cutter blade and the taped MLI along one seam, without Drake.

`ContactLaw.step` is one tick of the model below in plain floats (numpy on 3-vectors costs
more than the maths here); `mlicut.systems.mli_contact_plant.MliContactPlant` wraps it as a
LeafSystem, as `TaskMonitorSystem` wraps `TaskMonitor`.

The force model follows the paper's Section II (eq. 1): while the blade moves along the seam,
the resistive force is F_t = μ_k·|F_n| + F_c, with F_n the normal force (positive in
compression, negative in tension) and F_c the force that shears the tape. Here the two
parameters vary slowly along the seam (seeded smooth profiles, fixed at construction), the
normal force comes from a compliant (penalty) contact, static friction is an elasto-plastic
"bristle" spring, and the five anomaly mechanisms of the paper's Fig. 5 and Section I are
scheduled by a scenario.

Model, per tick (h = period), in seam coordinates (s, y, z) of the blade tip T:

* Normal (z). Compression strategy: the MLI surface z = 0 is a spring-damper,
  f_z = max(0, k_n·(−z) − d_n·ż) for z < 0. Tension strategy: the blade is hooked under the
  tape (hooked when it is in the tape slot at or below the surface; unhooked when it leaves
  the slot or rises above `tape_release_height`); above the surface the stretched tape pulls
  it back, f_z = min(0, −k_tape·z − d_tape·ż); below, the MLI pushes as in compression.
* Along the seam (x). An elasto-plastic bristle of stiffness k_st deflects by δ
  (δ += ṡ·h); the force on the blade is f_x = −clip(k_st·δ + d_st·ṡ, −L⁻, L⁺) with δ
  clipped to the same limits. Forward (δ > 0) the kinetic limit is
  L⁺ = μ_k(s)·|f_z| + F_c(s)·c + extra, backward L⁻ = μ_k(s)·|f_z| (the tape is sheared
  only ahead of the blade). Sticking, both limits are × `static_ratio`; when the bristle
  saturates the blade breaks away (sliding flag set, limits drop to kinetic); it sticks
  again once the bristle is unsaturated and |ṡ| < `stick_velocity`. So at rest the blade
  holds up to the breakaway force, and in steady cutting f_x = −(μ_k·|F_n| + F_c) exactly.
  F_c applies only at the cut front (fresh tape, s ≥ cut_progress − tolerance) and only on
  the tape (0 ≤ s ≤ seam length); c is the tearing/slipping loss factor.
* Lateral (y). While the blade is in contact and inside the slot (|y| < tape_width/2) the
  cut slot holds it: f_y = −k_y·y − d_y·ẏ.
* Cut progress: the furthest s reached while cutting (in contact, in the slot, moving
  forward on fresh tape, no tearing/slipping), clipped to the seam length.

Anomalies (`AnomalySpec`), with an onset envelope e(t) ∈ [0, 1] (1 at once if sudden, a linear
ramp over `ramp` seconds if gradual) and active on [onset, onset + duration):

* bunching — MLI piles up in front of the blade: L⁺ += e·magnitude (N, default 4 N).
* sinking — the blade sinks into the blanket: the MLI normal stiffness drops by
  e·`sink_softening`, so the blade goes deeper, and the blade ploughs the layers:
  L⁺ += e·magnitude·(depth / `sink_reference_depth`) (magnitude N at the reference depth,
  default 4 N).
* hard_obstruction — a wire or an edge across the seam: a one-sided barrier at s_b (`at` if
  triggered by progress, else `obstruction_gap` ahead of the blade at onset), active while the
  blade is below `obstruction_height`, resisting k_b·(s − s_b) when s > s_b. In contact it
  adds that to the bristle's forward limit L⁺ (without static excess), so the bristle alone
  is the spring of a blade held against it; out of contact it is a spring-damper,
  f_x −= max(0, k_b·(s − s_b) + d_b·ṡ). magnitude = k_b in N/m (default 5e4, at most 1e5
  for stability at 1 ms), scaled by e.
* tearing — the tape tears instead of being cut: F_c ×= (1 − e), no cut progress, and the
  tape's pull-back (tension strategy) ×= (1 − e·magnitude); magnitude = fraction of tape
  tension lost (0–1, default 0.7).
* slipping — the blade slides out of the seam: F_c ×= (1 − e·magnitude), the slot's lateral
  hold ×= (1 − e), no cut progress; friction remains; magnitude = fraction of F_c lost (0–1,
  default 1).

Ground truth (`anomaly_truth`): [scored kind (the monitor's Condition code), mechanism code per
MECHANISM_CODES], from the active anomaly that began last (equal onsets: the first in schedule
order), except that an active hard obstruction outranks an active bunching or sinking (all
three score as BUNCHING); see `_names_the_truth`.

Cut progress is the cut front: the furthest point cut. A stretch slid over during slipping or
tearing is not cut, but once cutting resumes beyond it the front jumps to the blade.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from mlicut.systems.mli_contact_config import (
    MECHANISM_CODES,
    SCORED_KIND,
    STRATEGIES,
    AnomalySpec,
    MaterialParams,
)
from mlicut.systems.seam import Seam

# Layout of the law's internal state vector (one discrete group of the plant):
# [δ (m), hooked (0/1), sliding (0/1), cut progress (m), 1 + index of the truth anomaly (0 = none),
#  onset_i (s, +inf until fired)..., barrier s_b of anomaly i (m, NaN until placed)...].
I_DELTA = 0
I_HOOKED = 1
I_SLIDING = 2
I_PROGRESS = 3
I_TRUTH = 4
I_ONSET0 = 5

Rows3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


_PILE_UPS = ("bunching", "sinking")


def _names_the_truth(kind: str, t_on: float, held: str, held_on: float) -> bool:
    """Whether an active anomaly of `kind`, begun at t_on (s), takes the ground truth from
    the active one of kind `held`, begun at held_on (s) and earlier in the schedule.

    The latest onset names the truth: it is what changed the force the monitor sees. A slip
    or a tear that begins during a long pile-up stops the cutting (F_c lost, no progress),
    and a truth that kept naming the pile-up hid it: the monitor's SLIDING or TEARING
    flags on it were scored as false alarms, and the slip itself was never labelled
    (22 of the 23 SLIDING/TEARING false alarms of evaluation seeds 6-8 and 10-15). A hard
    obstruction outranks a pile-up either way (the same scored kind, BUNCHING): a wire met
    during a pile-up would else vanish from the campaign's count of hard obstructions, and
    a pile-up that begins at a wire does not make the wire go away. Equal onsets keep the
    schedule's order."""
    if kind == "hard_obstruction" and held in _PILE_UPS:
        return True
    if held == "hard_obstruction" and kind in _PILE_UPS:
        return False
    return t_on > held_on


def _smooth_profile(rng: np.random.Generator, n: int, ds: float, corr: float) -> np.ndarray:
    """A smooth random profile on a grid, scaled to max |value| = 1.

    White noise filtered by a Gaussian kernel of standard deviation corr/2, so the profile
    varies over about `corr`.
    """
    sigma = 0.5 * corr / ds
    half = int(math.ceil(4.0 * sigma))
    pad = rng.standard_normal(n + 2 * half)
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
    g = np.convolve(pad, k / k.sum(), mode="valid")[:n]
    g = g - g.mean()
    peak = float(np.max(np.abs(g)))
    return g / peak if peak > 0.0 else g


class ContactLaw:
    """The contact model of the module docstring, one tick at a time, in plain floats.

    Args:
        seam: the seam the blade cuts.
        p_BT: blade tip T in the cutter body frame B (m).
        R_BT: rotation of T in B as rows, or None for identity.
        strategy: "compression" or "tension".
        material: the MLI (None: MaterialParams()).
        anomalies: the schedule.
        seed: seed of the μ_k(s), F_c(s) profiles (fixed at construction).
        period: the tick h (s).
    """

    def __init__(self, *, seam: Seam, p_BT: Sequence[float] = (0.0, 0.0, 0.0),
                 R_BT: Rows3 | None = None, strategy: str = "compression",
                 material: MaterialParams | None = None,
                 anomalies: Sequence[AnomalySpec] = (), seed: int = 0,
                 period: float = 0.001) -> None:
        material = MaterialParams() if material is None else material
        if not isinstance(seam, Seam):
            raise ValueError("seam must be a mlicut.systems.seam.Seam")
        p = [float(x) for x in p_BT]
        if len(p) != 3 or not all(math.isfinite(x) for x in p):
            raise ValueError("p_BT must be 3 finite numbers (m)")
        if strategy not in STRATEGIES:
            raise ValueError("strategy must be 'compression' or 'tension'")
        if not isinstance(material, MaterialParams):
            raise ValueError("material must be a MaterialParams")
        anomalies = tuple(anomalies)
        for a in anomalies:
            if not isinstance(a, AnomalySpec):
                raise ValueError("anomalies must be AnomalySpec instances")
        if not (isinstance(seed, int | np.integer) and seed >= 0):
            raise ValueError("seed must be a non-negative integer")
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError("period must be > 0 s")
        self.seam = seam
        self.strategy = strategy
        self.material = material
        self.anomalies = anomalies
        self.period = self._h = float(period)
        self._length = seam.length
        self._half_tape = 0.5 * seam.tape_width
        self._tension = strategy == "tension"
        self.p_BT = self._p_BT = tuple(p)  # m, in B
        self._R_BT = R_BT
        # Seam geometry as plain floats for the tick.
        self._o = seam.p_WStart
        self._u, self._w, self._n = seam.u_W, seam.w_W, seam.n_W

        # Precomputed μ_k(s), F_c(s) profiles on a grid covering the MLI surface, linearly
        # interpolated per tick (plain lists: indexing a list is cheaper than numpy).
        m = material
        self._s_lo = -m.surface_margin
        self._s_hi = seam.length + m.surface_margin
        ds = min(m.correlation_length / 10.0, 0.005)
        n = int(math.ceil((self._s_hi - self._s_lo) / ds)) + 2
        rng = np.random.default_rng(int(seed))
        mu = m.mu_k_mean + m.mu_k_amplitude * _smooth_profile(rng, n, ds, m.correlation_length)
        fc = m.F_c_mean + m.F_c_amplitude * _smooth_profile(rng, n, ds, m.correlation_length)
        self._inv_ds = 1.0 / ds
        self._n_grid = n
        self._mu_grid = mu.tolist()
        self._fc_grid = fc.tolist()

        # Anomaly schedule as plain tuples for the tick.
        self._n_anom = len(anomalies)
        self._anom = tuple(
            (a.kind, a.duration, a.magnitude_value, a.onset == "gradual",
             a.ramp if a.onset == "gradual" else 0.0, a.at)
            for a in anomalies
        )

    # ------------------------------------------------------------------ the model's values
    def mu_k(self, s: float) -> float:
        """μ_k of the MLI at distance s along the seam (–), as the model uses it."""
        return self._interp(self._mu_grid, s)

    def F_c(self, s: float) -> float:
        """Cutting force F_c of the tape at distance s along the seam (N)."""
        return self._interp(self._fc_grid, s)

    def _interp(self, grid: list[float], s: float) -> float:
        x = (s - self._s_lo) * self._inv_ds
        if x <= 0.0:
            return grid[0]
        i = int(x)
        if i >= self._n_grid - 1:
            return grid[-1]
        a = x - i
        return grid[i] + a * (grid[i + 1] - grid[i])

    def initial_state(self) -> list[float]:
        """The internal state at t = 0 (layout I_*): an anomaly scheduled at t = 0 shows in
        the initial truth already."""
        first = next((i for i, a in enumerate(self.anomalies) if a.start == 0.0), -1)
        internal = [0.0, 0.0, 0.0, 0.0, first + 1.0]
        internal += [a.start if a.start is not None else math.inf for a in self.anomalies]
        internal += [math.nan] * self._n_anom
        return internal

    def truth(self, code: float) -> list[float]:
        """[scored kind (Condition code), mechanism code] of truth code `code` (I_TRUTH:
        1 + index of the anomaly, 0 = none)."""
        if code == 0.0:
            return [0.0, 0.0]
        kind = self._anom[int(code) - 1][0]
        return [float(SCORED_KIND[kind]), float(MECHANISM_CODES[kind])]

    # ------------------------------------------------------------------ the tick
    def step(self, t: float, X: list[list[float]], V: list[float],
             internal: list[float]) -> tuple[list[float], list[float], list[float]]:
        """One tick: the state at time `t` from the cutter's pose and velocity.

        Args:
            t: the time the new state holds from (s).
            X: the cutter body pose X_WB as the rows of its 3×4 matrix [R_WB | p_WB] (m).
            V: its spatial velocity V_WB in W, [ω, v] (rad/s, m/s).
            internal: the internal state (layout I_*), updated in place.
        Returns:
            (f_W, f_T, tip): the force on the blade in W and in T (N), and the blade tip's
            [s, y, z, ṡ, ẏ, ż] in seam coordinates (m, m/s).
        """
        m = self.material
        progress = internal[I_PROGRESS]
        s, y, z, sd, yd, zd = tip = self.tip_state(X, V)
        (bunch, sink_res, sink_soft, tear, tear_tension, slip_fc, slip_slot, k_bar, s_bar,
         truth_i) = self._envelopes(t, s, progress, internal)

        # --- Where the blade is relative to the MLI. ---
        on_surface = self._s_lo <= s <= self._s_hi and -m.surface_half_width <= y <= (
            m.surface_half_width)
        in_slot = on_surface and -self._half_tape < y < self._half_tape
        fz, contact = self._normal_force(z, zd, on_surface, in_slot, sink_soft, tear_tension,
                                         internal)

        # --- Along the seam: bristle friction + cutting, and the lateral slot hold. ---
        fx = 0.0
        fy = 0.0
        delta = 0.0
        if contact:
            fx, delta, progress = self._along_seam(s, z, sd, fz, in_slot, progress, bunch,
                                                   sink_res, tear, slip_fc, slip_slot, k_bar,
                                                   s_bar, internal)
            if in_slot:
                fy = -(1.0 - slip_slot) * (m.lateral_stiffness * y + m.lateral_damping * yd)
        else:
            internal[I_SLIDING] = 0.0
            # Out of contact (above the surface, below the obstruction's top): a spring.
            if k_bar > 0.0 and s > s_bar and z < m.obstruction_height and on_surface:
                fb = k_bar * (s - s_bar) + m.obstruction_damping * sd
                if fb > 0.0:
                    fx -= fb  # the barrier pushes back, never pulls

        internal[I_DELTA] = delta
        internal[I_PROGRESS] = progress
        internal[I_TRUTH] = truth_i + 1.0
        f_W, f_T = self._forces_W_T(X, fx, fy, fz)
        return f_W, f_T, list(tip)

    def tip_state(self, X: list[list[float]], V: list[float]) -> tuple[float, ...]:
        """Blade-tip [s, y, z, ṡ, ẏ, ż] in seam coordinates from the cutter's X_WB, V_WB:
        p_WT = p_WB + R_WB·p_BT, v_WT = v_WB + ω×r."""
        r0, r1, r2 = X
        px, py, pz = self._p_BT
        rx = r0[0] * px + r0[1] * py + r0[2] * pz
        ry = r1[0] * px + r1[1] * py + r1[2] * pz
        rz = r2[0] * px + r2[1] * py + r2[2] * pz
        wx, wy, wz, vx, vy, vz = V
        vx += wy * rz - wz * ry
        vy += wz * rx - wx * rz
        vz += wx * ry - wy * rx
        o, u, w, nn = self._o, self._u, self._w, self._n
        dx = r0[3] + rx - o[0]
        dy = r1[3] + ry - o[1]
        dz = r2[3] + rz - o[2]
        return (dx * u[0] + dy * u[1] + dz * u[2],
                dx * w[0] + dy * w[1] + dz * w[2],
                dx * nn[0] + dy * nn[1] + dz * nn[2],
                vx * u[0] + vy * u[1] + vz * u[2],
                vx * w[0] + vy * w[1] + vz * w[2],
                vx * nn[0] + vy * nn[1] + vz * nn[2])

    def _envelopes(self, t: float, s: float, progress: float,
                   internal: list[float]) -> tuple:
        """The anomalies' effects at time t (fires progress-triggered onsets and places
        barriers in `internal`): (bunching N, sinking N at the reference depth, stiffness
        loss, tearing envelope, tape tension lost, F_c lost to slipping, slot hold lost,
        barrier stiffness N/m, barrier position m, index of the truth anomaly or -1)."""
        bunch = 0.0  # extra forward resistance, N
        sink_res = 0.0  # extra forward resistance at the reference depth, N
        sink_soft = 0.0  # envelope of the stiffness loss
        tear = 0.0  # envelope of tearing (F_c loss)
        tear_tension = 0.0  # fraction of tape tension lost
        slip_fc = 0.0  # fraction of F_c lost to slipping
        slip_slot = 0.0  # envelope of slipping (slot hold loss)
        k_bar = 0.0
        s_bar = 0.0
        truth_i = -1
        truth_on = -math.inf
        n_a = self._n_anom
        for i in range(n_a):
            kind, dur, mag, gradual, ramp, at = self._anom[i]
            t_on = internal[I_ONSET0 + i]
            if t_on == math.inf:
                if at is None or progress < at:
                    continue
                t_on = internal[I_ONSET0 + i] = t  # progress-triggered: fires now
            if not t_on <= t < t_on + dur:
                continue
            e = min(1.0, (t - t_on) / ramp) if gradual else 1.0
            if truth_i < 0 or _names_the_truth(kind, t_on, self._anom[truth_i][0], truth_on):
                truth_i, truth_on = i, t_on
            if kind == "bunching":
                bunch += e * mag
            elif kind == "sinking":
                sink_res += e * mag
                sink_soft = max(sink_soft, e)
            elif kind == "hard_obstruction":
                j = I_ONSET0 + n_a + i
                b = internal[j]
                if b != b:  # NaN: the barrier appears now, just ahead of the blade
                    b = internal[j] = at if at is not None else s + self.material.obstruction_gap
                if e * mag > k_bar:
                    k_bar, s_bar = e * mag, b
            elif kind == "tearing":
                tear = max(tear, e)
                tear_tension = max(tear_tension, e * mag)
            else:  # slipping
                slip_fc = max(slip_fc, e * mag)
                slip_slot = max(slip_slot, e)
        return (bunch, sink_res, sink_soft, tear, tear_tension, slip_fc, slip_slot, k_bar,
                s_bar, truth_i)

    def _normal_force(self, z: float, zd: float, on_surface: bool, in_slot: bool,
                      sink_soft: float, tear_tension: float,
                      internal: list[float]) -> tuple[float, bool]:
        """(f_z on the blade, + outward = compression (N); in contact). Updates hooked."""
        m = self.material
        fz = 0.0
        contact = False
        if on_surface and z < 0.0:
            k_n = m.normal_stiffness * (1.0 - m.sink_softening * sink_soft)
            fz = -k_n * z - m.normal_damping * zd
            if fz < 0.0:
                fz = 0.0  # the MLI pushes, never pulls
            contact = True
        if self._tension:
            # Hooked once the blade slips under the tape (in the slot, at or below the
            # surface); it stays hooked until it leaves the slot or lifts off the tape.
            z_hook = m.tape_release_height if internal[I_HOOKED] > 0.5 else 0.0
            hooked = in_slot and z <= z_hook
            internal[I_HOOKED] = 1.0 if hooked else 0.0
            if hooked:
                contact = True
                if z > 0.0:
                    keep = 1.0 - tear_tension
                    fz = -keep * (m.tape_stiffness * z + m.tape_damping * zd)
                    if fz > 0.0:
                        fz = 0.0  # the tape pulls, never pushes
        return fz, contact

    def _along_seam(self, s: float, z: float, sd: float, fz: float, in_slot: bool,
                    progress: float, bunch: float, sink_res: float, tear: float,
                    slip_fc: float, slip_slot: float, k_bar: float, s_bar: float,
                    internal: list[float]) -> tuple[float, float, float]:
        """In contact: (f_x on the blade (N), bristle deflection δ (m), cut progress (m)).
        Updates the sliding flag."""
        m = self.material
        fn = -fz if fz < 0.0 else fz
        fric = self._interp(self._mu_grid, s) * fn
        fwd = fric + bunch
        if sink_res > 0.0 and z < 0.0:
            fwd += sink_res * (-z) / m.sink_reference_depth
        fresh = in_slot and 0.0 <= s <= self._length and s >= progress - m.cut_front_tolerance
        if fresh:
            fwd += self._interp(self._fc_grid, s) * (1.0 - tear) * (1.0 - slip_fc)
        # Elasto-plastic bristle with a stick/slip flag: sticking, it holds up to the
        # static limit (static_ratio × kinetic); when it saturates it breaks away and
        # the limit drops to the kinetic one; it sticks again once unsaturated and slow.
        # A hard obstruction in contact resists like a steep extra forward limit that grows
        # with the penetration (not friction: no static excess), so a blade pressed
        # against it is held by the bristle alone: a barrier spring in parallel with the
        # stuck bristle (1.5e5 N/m) chattered at ±5 mm/s on the 0.3 kg seam at 1 ms.
        bar = 0.0
        if k_bar > 0.0 and s > s_bar and z < m.obstruction_height:
            bar = k_bar * (s - s_bar)
        sliding = internal[I_SLIDING] > 0.5
        # Pressed into the wire the blade is held by the wire, not stuck on the tape: no
        # static excess there (its drop at each breakaway would make the blade jump
        # deeper into the wire in stick-slip steps as the push grows).
        scale = 1.0 if sliding or bar > 0.0 else m.static_ratio
        lim_p = scale * fwd + bar
        lim_m = scale * fric
        kst = m.stick_stiffness
        delta = internal[I_DELTA] + sd * self._h
        if kst * delta > lim_p:
            if not sliding:
                sliding = True
                lim_p, lim_m = fwd + bar, fric
            delta = lim_p / kst
        elif kst * delta < -lim_m:
            if not sliding:
                sliding = True
                lim_p, lim_m = fwd + bar, fric
            delta = -lim_m / kst
        elif sliding and -m.stick_velocity < sd < m.stick_velocity:
            sliding = False
        internal[I_SLIDING] = 1.0 if sliding else 0.0
        ft = kst * delta + m.stick_damping * sd
        if ft > lim_p:
            ft = lim_p
        elif ft < -lim_m:
            ft = -lim_m
        if (fresh and sd > 0.0 and s > progress and tear == 0.0 and slip_slot == 0.0):
            progress = s if s < self._length else self._length
        return -ft, delta, progress

    def _forces_W_T(self, X: list[list[float]], fx: float, fy: float,
                    fz: float) -> tuple[list[float], list[float]]:
        """The force (fx, fy, fz) in seam coordinates, in W and in the blade-tip frame T."""
        u, w, nn = self._u, self._w, self._n
        r0, r1, r2 = X
        fWx = fx * u[0] + fy * w[0] + fz * nn[0]
        fWy = fx * u[1] + fy * w[1] + fz * nn[1]
        fWz = fx * u[2] + fy * w[2] + fz * nn[2]
        # f_B = R_WBᵀ f_W, then f_T = R_BTᵀ f_B.
        fBx = r0[0] * fWx + r1[0] * fWy + r2[0] * fWz
        fBy = r0[1] * fWx + r1[1] * fWy + r2[1] * fWz
        fBz = r0[2] * fWx + r1[2] * fWy + r2[2] * fWz
        R = self._R_BT
        if R is None:
            return [fWx, fWy, fWz], [fBx, fBy, fBz]
        return [fWx, fWy, fWz], [
            R[0][0] * fBx + R[1][0] * fBy + R[2][0] * fBz,
            R[0][1] * fBx + R[1][1] * fBy + R[2][1] * fBz,
            R[0][2] * fBx + R[1][2] * fBy + R[2][2] * fBz,
        ]
