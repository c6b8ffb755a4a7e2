#!/usr/bin/env python3
"""Independent randomized force-trace generator for a tape-cutting Task Monitor.

Usage:  python3 gen.py --seeds A B --out DIR      (writes seeds A .. B-1)

Per seed it writes DIR/<seed>.csv (t,f_t,f_n,speed,in_contact,s) and
DIR/<seed>.labels.csv (kind,start,end).  Every random number comes from
numpy.random.default_rng(seed); there is no global state, so a seed always
gives the same trace.  Only numpy is used.

UNITS: time s, forces N, speed m/s (internally mm/s where noted), position m.
SIGN CONVENTIONS: f_t is the force component along the cut axis, positive when
it opposes FORWARD (cutting) motion.  The axis is fixed, so while the operator
backs off the friction points the other way and f_t is negative.  f_n > 0 is
compression.  speed < 0 while backing off.

----------------------------------------------------------------------------
MODEL (ranges are uniform unless stated; "per trace" = drawn once per seed)
----------------------------------------------------------------------------
Material (per trace)
  mu_k0 0.25-0.9, F_c0 2-6 N.  Both drift slowly along the seam:
  mu_k(s) = mu_k0 + A_mu*g1(s), A_mu 0.03-0.1;  F_c(s) = F_c0 + A_Fc*g2(s),
  A_Fc 0.3-0.7 N; g = sum of 3 sinusoids in s, wavelengths 2-8 cm, random
  phase, normalised to max |g| = 1.  mu_k is clipped at >= 0.1.
  Unlabelled "wrinkles": 0-2 Gaussian bumps in F_c(s), +0.3-1.0 N, sigma
  1.5-5 mm (mild variations that are NOT failures).
  Cutting texture on fresh tape: fine spatial ripple, wavelength 0.5-3 mm,
  amplitude 0.03-0.2 N.  Slow-speed stick-slip (40 % of traces): sawtooth in
  s, period 0.3-1 mm, amplitude 0.1-0.4 N, only below 1.6 mm/s.
Along-cut resistance (in contact, c = contact factor 0..1)
  fresh tape, moving forward:  F_t = m*(mu_k(s)|F_n| + c*(F_c(s)+texture))
  (m = 1 normally, m < 1 during tearing/sliding).
  re-travel in the already-cut slot (s < cut front): little cutting
  resistance: F_t = r_mu*mu_k|F_n| + c*F_slot, r_mu 0.3-0.8, F_slot 0-0.3 N;
  the cutting force comes back smoothly over the last d_eng 0.5-2 mm before
  the front.
  backing off: F_t = -(r_mu*mu_k|F_n| + c*F_slot).
  at rest in contact: the force held when motion stopped relaxes to a
  fraction r_rest 0.2-0.6 with time constant 0.15-0.6 s (tape viscoelasticity;
  the servo holds position).
  out of contact: 0.
Static-friction breakaway at EVERY restart from rest in contact (rest
  >= 0.15 s, forward or backward): the blade sticks for 0.03-0.12 s while the
  servo winds up (speed ~0, force ramps from the rest value to kinetic + A),
  then slips: A 0.5-2.5 N (trace centre, +-30 % per restart, clipped to
  0.5-2.5, scaled 0.6-1 for short rests), decaying exponentially so that it is
  gone within 0.1-0.25 s (tau = T_decay/3); the wound-up position error is
  released as a small speed surge.
Normal force (per trace mode; sign = +1 compression strategy 75 %,
  -1 tension strategy 25 %; the model uses |F_n|)
  force control, nearly constant (35 %): |F_n| = 3 N + dev, dev = OU noise,
      amplitude 0.02-0.1 N (std = amp/2), tau 0.05-0.3 s.
  force control, usable variation (30 %): 3 N + dev, amplitude 0.5-1.5 N,
      either a deliberate dither 0.15-0.8 Hz or a slow OU (tau 0.5-2 s).
  position mode (35 %): |F_n| base 2-4.5 N, varying +-0.6-1.0 N from the
      operator's hand drift (OU, tau 1-4 s) plus surface waviness along s
      (wavelength 1-5 cm); clipped at >= 0.4 N.
  touchdown: force control = 2nd-order step (zeta 0.4-0.8, wn 8-20 rad/s,
  overshoot); position mode = smooth ramp 0.2-0.6 s.  Lift-off: ramp to 0
  in 0.15-0.5 s.  Imperfect hybrid decoupling: tangential excess force leaks
  into F_n with gain 0-0.15 (increasing |F_n|).
Robot and sensor
  speed servo: first-order lag 0.03-0.1 s on the commanded speed; the robot
  tracks a commanded position, so when the blade is blocked (stick or
  obstruction) a position error builds up and is released afterwards with
  time constant 0.05-0.1 s (capped at 25 mm/s).
  force noise sigma 0.05-0.2 N (f_n: x0.7-1.3), 85 % white + 15 % AR(1)
  coloured; bias +-0-0.25 N per channel with a slow drift +-0.05 N over the
  trace.  Speed noise 0.02-0.1 mm/s; position noise 2 um.
  in_contact: the robot's own contact state machine: set when the filtered
  (5-sample mean) |f_n| first exceeds 0.5 N after touchdown starts, cleared
  when, after lift-off is commanded, it falls below 0.3 N.  Transient F_n
  losses (tearing) do NOT clear it.
Operator under teleoperation delay (per trace)
  round-trip video/command delay D 1.5-5 s, human reaction 0.3-1.0 s.
  Trace: rest out of contact 0.5-3 s -> touchdown -> settle 0.3-1.5 s ->
  strokes -> lift-off -> 0.5-2 s out of contact.  Planned length 15-55 s,
  extended (max ~58 s) while planned anomalies have not happened yet.
  stroke: duration 1.5-8 s; speed = preferred speed (2-8 mm/s) x lognormal
  (sigma 0.3) clipped to 2-8 mm/s, or a slow stroke 0.8-1.5 mm/s with
  probability p_slow (25 % of traces are "slow style" with p_slow 0.7, else
  0-0.2); ramp-up 0.2-1.5 s from rest (0.1-1 s for a speed change);
  ramp-down 0.1-0.8 s; multiplicative hand wander OU, 3-12 %, tau 0.5-2 s.
  after a stroke: stop with probability p_stop 0.4-0.9 (else change speed
  without stopping); after a stop: planned back-off with p_back 0.05-0.25,
  else pause 0.5-3 s.  Back-off: reverse 1-4 mm at 1-4 mm/s, hold 0.3-1.5 s,
  resume forward (re-travelling the slot).
  Reaction to an anomaly (noticed with prob 0.85; a stalled blade 0.98):
  at cue + D + reaction (cue: bunch at 40 % of Epk, pile-up 60 %, stall
  +0.3 s, tear +0-0.5 s, slide +0.3-1.5 s after the force drop) the
  operator stops (0.15-0.5 s ramp), pauses 0.5-2.5 s, backs off (prob 0.9
  bunching/obstruction, 0.6 tearing/sliding, 0.3 if the anomaly has already
  ended by itself), holds 0.3-1.5 s and resumes, cautiously slow (50 %).
  If the blade is still loaded against an obstruction after the back-off,
  the operator backs off again (up to 4 times).
Anomalies (0-3 per trace with P = .15/.38/.30/.17; only one at a time; they
  start during forward cutting of fresh tape after a gap of 1-10 s of
  fresh-cutting time, 1.5-10 s after the previous one ended (10 % of
  traces: the first one after only 0.05-0.3 s, with a short 0.2-0.4 s
  settle after touchdown, i.e. < ~1 s after first contact); labels
  span the time the anomaly is present in the forces)
  bunching, sudden (22 %): excess E grows while the blade pushes forward
      (> 0.3 mm/s), E = Epk*(1-(1-u)^2), u = t_push/t_rise, t_rise 0.1-0.8 s,
      Epk log-uniform 1.5-8 N; plateau with 1-3 Hz jitter (5-20 % of E) for
      0.3-4 s of pushing; blade slows by 10-60 % x E/Epk; position mode: F_n
      +0.2-1.0 N x E/Epk.  Ends by release (drop in 0.05-0.4 s), or when the
      operator backs off 0.5-1.5 mm (bunch unloaded).  At rest E relaxes to
      30-70 % (tau 0.3-1 s) and returns when pushing resumes.
  bunching, gradual pile-up (13 %): as above with t_rise 7-10 s of pushing,
      shape u^p (p 1-2), Epk 2-7 N, plateau 0-3 s; the operator only notices
      it at 60 % of Epk.
  bunching, hard obstruction (15 %): the blade stalls (speed -> 0-0.2 mm/s
      in ~0.04 s) while the commanded position runs on; excess
      F = F_lim*tanh(k*e/F_lim), k 1500-6000 N/m (servo and obstacle in
      series), F_lim 8-20 N, e = position error (setpoint minus blade); a
      guarded move stops the setpoint at e = 1.5 F_lim/k.  Ends by break-through at F_break 4-15 N (<= 0.9 F_lim; force
      drops in 0.03-0.15 s, speed surge) or when the back-off unloads it
      (e <= 0).  Position mode: F_n changes -0.5..+1.5 N x F/F_lim.
  tearing (25 %): optional precursor (50 %: +0.3-1.0 N in 0.15-0.5 s, the
      tape stretching), then m -> 0-0.25 in 0.03-0.4 s; F_n goes to a value
      in [-1.5, +0.3] N (compression strategy) or to [-0.3, +0.4] N (tension
      strategy: the tension is lost) with a 1-3 Hz 0.1-0.3 N controller
      fight; ragged rip spikes 0.1-0.5 N; speed surge +10-40 % (tau 0.3 s).
      Lasts 0.8-6 s of forward motion, or until the operator stops; then the
      blade is re-seated: m -> 1 and F_n -> nominal in 0.2-1 s, with a
      re-engagement bump (50 %, 0.3-1.5 N, tau 0.15 s).
  sliding (25 %): m -> 0-0.3 in 0.1-1 s, the cut front does not advance;
      F_n keeps its sign: position mode x0.6-0.95, force control a dip of
      0.3-1 N (tau 0.2-0.5 s) then regulated; tension |F_n| x0.5-1.0;
      speed +0-20 %.  Lasts 1-8 s of forward motion or until the operator
      stops; re-engagement 0.1-0.6 s with optional bump as for tearing.
  Lift-off during an anomaly ends it (label end = lift start).
"""
import argparse
import os

import numpy as np

DT = 0.01                   # 100 Hz
T_HARD = 56.0               # operator is forced to finish by here
N_MAX = 6100                # > 60 s of samples
MM = 1e-3

PN_COUNTS = [0.15, 0.38, 0.30, 0.17]
KINDS = ['bunch', 'pileup', 'obstruction', 'tearing', 'sliding']
KIND_W = [0.22, 0.13, 0.15, 0.25, 0.25]
LABEL = {'bunch': 'bunching', 'pileup': 'bunching', 'obstruction': 'bunching',
         'tearing': 'tearing', 'sliding': 'sliding'}


def smoothstep(x):
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


def ou(rng, n, tau, sigma):
    """Stationary Ornstein-Uhlenbeck process sampled at DT."""
    a = np.exp(-DT / tau)
    w = rng.standard_normal(n) * sigma * np.sqrt(1.0 - a * a)
    x = np.empty(n)
    x[0] = rng.standard_normal() * sigma
    for i in range(1, n):
        x[i] = a * x[i - 1] + w[i]
    return x


class Spatial:
    """Smooth function of seam position s (m), tabulated at 0.1 mm."""
    S0, DS, SMAX = -0.05, 1e-4, 0.6

    def __init__(self, rng, lam_lo, lam_hi, n=3):
        grid = np.arange(self.S0, self.SMAX, self.DS)
        lam = rng.uniform(lam_lo, lam_hi, n)
        ph = rng.uniform(0, 2 * np.pi, n)
        w = rng.uniform(0.5, 1.0, n)
        f = sum(w[i] * np.sin(2 * np.pi * grid / lam[i] + ph[i]) for i in range(n))
        self.f = f / np.max(np.abs(f))

    def __call__(self, s):
        i = int((s - self.S0) / self.DS)
        return self.f[min(max(i, 0), len(self.f) - 1)]


# --------------------------------------------------------------------------
# parameters
# --------------------------------------------------------------------------
def draw_params(rng):
    U = rng.uniform
    p = {}
    p['mu0'], p['Fc0'] = U(0.25, 0.9), U(2.0, 6.0)
    p['mu_amp'], p['Fc_amp'] = U(0.03, 0.1), U(0.3, 0.7)
    p['s0'] = U(0.005, 0.03)
    p['wrinkles'] = [(p['s0'] + U(0.01, 0.25), U(1.5, 5) * MM, U(0.3, 1.0))
                     for _ in range(rng.integers(0, 3))]
    p['tex_amp'] = U(0.03, 0.2)
    p['stickslip'] = rng.random() < 0.4
    p['ss_amp'], p['ss_lam'] = U(0.1, 0.4), U(0.3, 1.0) * MM
    p['r_mu'], p['F_slot'], p['d_eng'] = U(0.3, 0.8), U(0.0, 0.3), U(0.5, 2.0) * MM
    p['r_rest'], p['tau_rel'] = U(0.2, 0.6), U(0.15, 0.6)
    p['A_bk'], p['T_bk'], = U(0.5, 2.5), U(0.1, 0.25)
    p['strategy'] = 'tension' if rng.random() < 0.25 else 'compression'
    p['sign'] = -1.0 if p['strategy'] == 'tension' else 1.0
    p['mode'] = rng.choice(['fc_const', 'fc_var', 'position'], p=[0.35, 0.30, 0.35])
    if p['mode'] == 'position':
        p['Fn_base'], p['Fn_amp'] = U(2.0, 4.5), U(0.6, 1.0)
    elif p['mode'] == 'fc_var':
        p['Fn_base'], p['Fn_amp'] = 3.0, U(0.5, 1.5)
        p['dither'] = rng.random() < 0.5
        p['dither_f'] = U(0.15, 0.8)
    else:
        p['Fn_base'], p['Fn_amp'] = 3.0, U(0.02, 0.1)
    p['zeta'], p['wn'] = U(0.4, 0.8), U(8, 20)
    p['T_press'] = U(0.2, 0.6)
    p['couple'] = U(0.0, 0.15)
    p['tau_v'], p['tau_catch'] = U(0.03, 0.1), U(0.05, 0.1)
    p['sig_t'] = U(0.05, 0.2)
    p['sig_n'] = p['sig_t'] * U(0.7, 1.3)
    p['bias_t'], p['bias_n'] = U(-0.25, 0.25), U(-0.25, 0.25)
    p['bdrift_t'], p['bdrift_n'] = U(-0.05, 0.05), U(-0.05, 0.05)
    p['sig_v'] = U(0.02, 0.1) * MM
    # operator
    p['delay'], p['hreact'] = U(1.5, 5.0), U(0.3, 1.0)
    p['v_pref'] = np.exp(U(np.log(2.0), np.log(8.0)))
    p['p_slow'] = 0.7 if rng.random() < 0.25 else U(0.0, 0.2)
    p['p_stop'], p['p_back'] = U(0.4, 0.9), U(0.05, 0.25)
    p['wander'], p['tau_wander'] = U(0.03, 0.12), U(0.5, 2.0)
    p['T_target'] = U(15.0, 55.0)
    # anomalies
    n = rng.choice(4, p=PN_COUNTS)
    p['anoms'] = list(rng.choice(KINDS, size=n, p=KIND_W))
    return p


# --------------------------------------------------------------------------
# anomalies: each returns its contributions every step
# --------------------------------------------------------------------------
class Anomaly:
    def __init__(self, kind, t, rng, P, st):
        self.kind, self.rng, self.P = kind, rng, P
        self.t_start, self.t_end, self.t_cue = t, None, None
        self.done = False
        self.m = 1.0            # multiplier on the kinetic resistance
        self.excess = 0.0       # additive along-cut force
        self.spd = 1.0          # factor on the commanded speed
        self.blocked = False    # blade stalled
        self.front_moves = True
        self.stopped_by_op = False

    def fn(self, fn_nom, t):
        return fn_nom

    def finish(self, t):
        if not self.done:
            self.done, self.t_end = True, t
            self.m, self.excess, self.spd, self.blocked = 1.0, 0.0, 1.0, False


class Bunch(Anomaly):
    def __init__(self, kind, t, rng, P, st):
        super().__init__(kind, t, rng, P, st)
        U = rng.uniform
        if kind == 'bunch':
            self.Epk = np.exp(U(np.log(1.5), np.log(8.0)))
            self.t_rise = U(0.1, 0.8)
            self.shape = lambda u: 1 - (1 - u) ** 2
            self.T_plat, self.cue_frac = U(0.3, 4.0), 0.4
        else:
            self.Epk = U(2.0, 7.0)
            self.t_rise = U(7.0, 10.0)
            pw = U(1.0, 2.0)
            self.shape = lambda u: u ** pw
            self.T_plat, self.cue_frac = U(0.0, 3.0), 0.6
        self.t_relx, self.r_rest, self.tau_rest = U(0.05, 0.4), U(0.3, 0.7), U(0.3, 1.0)
        self.d_rel, self.slow = U(0.5, 1.5) * MM, U(0.1, 0.6)
        self.jit_a, self.jit_f, self.jit_ph = U(0.05, 0.2), U(1.0, 3.0), U(0, 6.3)
        self.dFn = U(0.2, 1.0) if P['mode'] == 'position' else 0.0
        self.d, self.plat, self.size, self.lf = 0.0, 0.0, 0.0, 1.0
        self.phase, self.x_max, self.t_rel0, self.size_rel = 'grow', st['x'], None, 0.0

    def update(self, t, st):
        v, x = st['v_act'], st['x']
        self.x_max = max(self.x_max, x)
        if self.phase == 'grow':
            if v > 3e-4:                 # the bunch grows while it is pushed
                self.d += DT
            u = min(1.0, self.d / self.t_rise)
            self.size = self.Epk * self.shape(u)
            if u >= 1.0:
                self.phase = 'plateau'
        elif self.phase == 'plateau':
            if v > 1e-4:
                self.plat += DT
            if self.plat >= self.T_plat:
                self.phase, self.t_rel0, self.size_rel = 'release', t, self.size
        if self.phase == 'release':
            f = 1 - (t - self.t_rel0) / self.t_relx
            self.size = self.size_rel * max(f, 0.0)
            if f <= 0:
                return self.finish(t)
        if self.t_cue is None and self.size >= self.cue_frac * self.Epk:
            self.t_cue = t
        # load factor: pushed / resting / retreating
        if v > 1e-4:
            self.lf += (1.0 - self.lf) * DT / 0.1
        elif v < -1e-4:
            self.lf = min(self.lf, max(0.0, 1 - (self.x_max - x) / self.d_rel))
            if self.lf <= 0.0:
                return self.finish(t)
        else:
            self.lf += (self.r_rest - self.lf) * DT / self.tau_rest
        jit = 1 + self.jit_a * np.sin(2 * np.pi * self.jit_f * (t - self.t_start) + self.jit_ph) \
            if self.phase == 'plateau' else 1.0
        self.excess = self.size * self.lf * jit
        self.spd = 1 - self.slow * min(1.0, self.excess / self.Epk)

    def fn(self, fn_nom, t):
        return fn_nom + self.P['sign'] * self.dFn * self.excess / self.Epk


class Obstruction(Anomaly):
    def __init__(self, kind, t, rng, P, st):
        super().__init__(kind, t, rng, P, st)
        U = rng.uniform
        self.k, self.F_lim = U(1500, 6000), U(8, 20)
        self.e_max = 1.5 * self.F_lim / self.k   # guarded move: setpoint stops
        self.F_break = min(U(4, 15), 0.9 * self.F_lim)
        self.creep = U(0.0, 0.2) * MM
        self.tau_pop = U(0.01, 0.05)
        self.dFn = U(-0.5, 1.5) if P['mode'] == 'position' else U(-0.2, 0.4)
        self.blocked, self.popped, self.F_pop, self.t_pop = True, False, 0.0, None
        self.t_cue = t + 0.3
        st['e_lag'] = 0.0

    def update(self, t, st):
        if not self.popped:
            e = st['e_lag'] = min(st['e_lag'], self.e_max)
            F = self.F_lim * np.tanh(self.k * max(e, 0.0) / self.F_lim)
            self.excess = F
            if st['v_cmd'] < 0 and e <= 0:          # backed off the obstacle
                st['e_lag'] = 0.0
                return self.finish(t)
            if F >= self.F_break:                    # blade pops over / through
                self.popped, self.F_pop, self.t_pop, self.blocked = True, F, t, False
        else:
            self.excess = self.F_pop * np.exp(-(t - self.t_pop) / self.tau_pop)
            if self.excess < 0.03 * self.F_pop:
                return self.finish(t)

    def fn(self, fn_nom, t):
        return fn_nom + self.P['sign'] * self.dFn * self.excess / self.F_lim


class LowForce(Anomaly):
    """Tearing and sliding: the along-cut force drops to a fraction."""

    def __init__(self, kind, t, rng, P, st):
        super().__init__(kind, t, rng, P, st)
        U = rng.uniform
        sgn, mode = P['sign'], P['mode']
        self.fn0 = st['fn_nom']
        if kind == 'tearing':
            self.frac = U(0.0, 0.25)
            self.t_pre = U(0.15, 0.5) if rng.random() < 0.5 else 0.0
            self.P_pre = U(0.3, 1.0)
            self.t_drop = U(0.03, 0.4)
            self.t_fn = self.t_drop * U(1.0, 2.0)
            self.fn_target = U(-1.5, 0.3) if sgn > 0 else U(-0.3, 0.4)
            self.fight_a, self.fight_f = U(0.1, 0.3), U(1.0, 3.0)
            self.rag = U(0.1, 0.5)
            self.T_self = U(0.8, 6.0)
            self.t_rec = U(0.2, 1.0)
            self.surge0 = U(0.1, 0.4)
            self.front_moves = True
        else:
            self.frac = U(0.0, 0.3)
            self.t_pre, self.P_pre = 0.0, 0.0
            self.t_drop = U(0.1, 1.0)
            self.t_fn = self.t_drop
            if sgn < 0:
                self.fn_fac, self.dip = U(0.5, 1.0), 0.0
            elif mode == 'position':
                self.fn_fac, self.dip = U(0.6, 0.95), 0.0
            else:
                self.fn_fac, self.dip = U(0.9, 1.0), U(0.3, 1.0)
            self.tau_dip = U(0.2, 0.5)
            self.rag = 0.0
            self.T_self = U(1.0, 8.0)
            self.t_rec = U(0.1, 0.6)
            self.surge0 = U(0.0, 0.2)
            self.front_moves = False
        self.bump = U(0.3, 1.5) if rng.random() < 0.5 else 0.0
        self.phase, self.t_ph, self.hold = ('pre' if self.t_pre > 0 else 'drop'), t, 0.0
        self.w = 0.0
        self.rag_v = 0.0
        if self.phase == 'drop':
            self.t_cue = t + (U(0, 0.5) if kind == 'tearing' else U(0.3, 1.5))

    def update(self, t, st):
        tau = t - self.t_ph
        U = self.rng.uniform
        self.excess = 0.0
        if self.phase == 'pre':
            self.excess = self.P_pre * smoothstep(tau / self.t_pre)
            if tau >= self.t_pre:
                self.phase, self.t_ph, tau = 'drop', t, 0.0
                self.t_cue = t + (U(0, 0.5) if self.kind == 'tearing' else U(0.3, 1.5))
        if self.phase == 'drop':
            a = smoothstep(tau / self.t_drop)
            self.m = 1 - (1 - self.frac) * a
            self.excess += self.P_pre * (1 - a)
            self.w = smoothstep(tau / self.t_fn)
            if tau >= max(self.t_drop, self.t_fn):
                self.phase, self.t_ph = 'hold', t
        elif self.phase == 'hold':
            if st['v_act'] > 1e-4:
                self.hold += DT
            if self.hold >= self.T_self or (self.stopped_by_op and abs(st['v_act']) < 2e-4):
                self.phase, self.t_ph = 'rec', t
        elif self.phase == 'rec':
            a = smoothstep(tau / self.t_rec)
            self.m = self.frac + (1 - self.frac) * a
            self.w = 1 - a
            if tau >= self.t_rec:
                return self.finish(t)
        # ragged rip spikes while torn
        if self.rag > 0 and self.phase in ('drop', 'hold') and st['v_act'] > 1e-4:
            if self.rng.random() < 0.08:
                self.rag_v = self.rag * U(0.3, 1.0)
            self.rag_v *= 0.8
            self.excess += self.rag_v
        self.spd = 1 + self.surge0 * np.exp(-(t - self.t_start) / 0.3)

    def fn(self, fn_nom, t):
        if self.kind == 'tearing':
            tgt = self.fn_target + self.fight_a * np.sin(2 * np.pi * self.fight_f * t)
            return (1 - self.w) * fn_nom + self.w * tgt
        dip = -self.P['sign'] * self.dip * np.exp(-(t - self.t_start) / self.tau_dip)
        return fn_nom * (1 - self.w * (1 - self.fn_fac)) + dip * (self.w > 0)

    def finish(self, t):
        if not self.done and self.bump > 0:
            self.P['_bump'] = (t, self.bump)      # re-engagement bump (unlabelled)
        super().finish(t)


def make_anomaly(kind, t, rng, P, st):
    if kind in ('bunch', 'pileup'):
        return Bunch(kind, t, rng, P, st)
    if kind == 'obstruction':
        return Obstruction(kind, t, rng, P, st)
    return LowForce(kind, t, rng, P, st)


# --------------------------------------------------------------------------
# one trace
# --------------------------------------------------------------------------
def simulate(seed):
    rng = np.random.default_rng(seed)
    P = draw_params(rng)
    U = rng.uniform
    sgn = P['sign']

    # slow spatial drifts and textures
    g_mu, g_fc = Spatial(rng, 0.02, 0.08), Spatial(rng, 0.02, 0.08)
    g_tex = Spatial(rng, 0.5 * MM, 3 * MM)
    g_wave = Spatial(rng, 0.01, 0.05)

    def mu_k(s):
        return max(0.1, P['mu0'] + P['mu_amp'] * g_mu(s))

    def F_c(s):
        f = P['Fc0'] + P['Fc_amp'] * g_fc(s)
        for (sc, w, a) in P['wrinkles']:
            f += a * np.exp(-0.5 * ((s - sc) / w) ** 2)
        return f

    # time processes
    n = N_MAX
    if P['mode'] == 'fc_const':
        dev = ou(rng, n, U(0.05, 0.3), P['Fn_amp'] / 2)
    elif P['mode'] == 'fc_var' and P['dither']:
        tt = np.arange(n) * DT
        fw = P['dither_f'] * (1 + 0.1 * ou(rng, n, 3.0, 1.0))
        dev = P['Fn_amp'] * np.sin(2 * np.pi * np.cumsum(fw) * DT + U(0, 6.3))
    elif P['mode'] == 'fc_var':
        dev = np.clip(ou(rng, n, U(0.5, 2.0), P['Fn_amp'] / 2), -1.3 * P['Fn_amp'], 1.3 * P['Fn_amp'])
    else:
        dev = ou(rng, n, U(1.0, 4.0), 0.6 * P['Fn_amp'] / 2)
    wander = ou(rng, n, P['tau_wander'], P['wander'])
    noise_t = P['sig_t'] * (0.85 * rng.standard_normal(n) + 0.15 * ou(rng, n, 0.05, 1.0) / 0.5)
    noise_n = P['sig_n'] * (0.85 * rng.standard_normal(n) + 0.15 * ou(rng, n, 0.05, 1.0) / 0.5)

    # anomaly schedule: gaps of fresh-cutting time
    anoms = P['anoms']
    gaps = []
    early = rng.random() < 0.10          # a minority start < ~1 s after touchdown
    for i in range(len(anoms)):
        if i == 0:
            gaps.append(U(0.05, 0.3) if early else U(1.0, 10.0))
        else:
            gaps.append(U(1.5, 10.0))
    early = early and len(anoms) > 0

    # ---------------- state ----------------
    st = dict(v_act=0.0, x=P['s0'], e_lag=0.0, v_cmd=0.0, fn_nom=0.0)
    v_base = 0.0
    front = P['s0']
    c, c_lift0 = 0.0, 1.0
    t_touch, t_lift = None, None
    rest_time, F_stop, c_stop, t_rest0 = 1.0, 0.0, 1.0, 0.0
    F_prev_base = 0.0
    stick_until, stick_t0, bk_A, bk_t1, bk_tau = -1.0, 0.0, 0.0, -1.0, 0.1
    F_rest_at_stick = 0.0
    fresh_time = 0.0
    anom, done_anoms, next_anom = None, [], 0
    reactions = []                     # (time, anomaly)
    queue = []
    lift_k = None
    P['_bump'] = None
    bump = None

    out = np.zeros((n, 6))
    contact_true = np.zeros(n)

    def draw_speed():
        if rng.random() < P['p_slow']:
            return U(0.8, 1.5) * MM
        return float(np.clip(P['v_pref'] * np.exp(rng.normal(0, 0.3)), 2.0, 8.0)) * MM

    def cut_action(t, v0, from_rest, v1=None):
        T = U(1.5, 8.0)
        stop = rng.random() < P['p_stop']
        if t + T >= P['T_target'] and next_anom >= len(anoms):
            stop = True
        return dict(kind='cut', t0=t, T=T, v0=v0, v1=v1 if v1 else draw_speed(),
                    t_up=U(0.2, 1.5) if from_rest else U(0.1, 1.0), t_dn=U(0.1, 0.8), stop=stop)

    def still(kind, t, T):
        return dict(kind=kind, t0=t, T=T, v0=0.0, v1=0.0, t_up=0.0, t_dn=1.0, stop=True)

    def back_action(t):
        d, vb, tr = U(1.0, 4.0) * MM, U(1.0, 4.0) * MM, U(0.15, 0.4)
        return dict(kind='back', t0=t, T=d / vb + tr, v0=0.0, v1=-vb, t_up=tr, t_dn=tr, stop=True)

    def stop_action(t, v_now):
        T = U(0.15, 0.5)
        return dict(kind='stop', t0=t, T=T, v0=v_now, v1=v_now, t_up=0.0, t_dn=T, stop=True)

    def resume(t, slow, tries):
        if anom is not None and not anom.done and anom.kind == 'obstruction' and tries < 4:
            queue[:0] = [lambda tt: still('pause', tt, U(0.3, 1.5)),
                         lambda tt: resume(tt, slow, tries + 1)]
            return back_action(t)
        return cut_action(t, 0.0, True, v1=max(0.8 * MM, 0.5 * draw_speed()) if slow else None)

    def want_to_finish(t):
        if t >= T_HARD:
            return True
        return t >= P['T_target'] and (next_anom >= len(anoms) or t >= T_HARD - 6)

    def next_action(a, t):
        nonlocal t_touch, t_lift
        k = a['kind']
        if k == 'out':
            t_touch = t
            return still('touch', t, U(0.3, 0.8))
        if k == 'touch':
            return still('pause', t, U(0.2, 0.4) if early else U(0.3, 1.5))
        if k == 'lift':
            return still('end', t, U(0.5, 2.0))
        if k == 'end':
            return None
        busy = anom is not None and not anom.done
        if queue and t < T_HARD:
            return queue.pop(0)(t)
        if k in ('pause', 'stop') or (k == 'cut' and a['stop']):
            if want_to_finish(t) and (not busy or t >= T_HARD):
                t_lift = t
                return still('lift', t, U(0.15, 0.5))
            if k == 'cut' and rng.random() < P['p_back']:
                queue.extend([back_action, lambda tt: still('pause', tt, U(0.3, 1.5)),
                              lambda tt: cut_action(tt, 0.0, True)])
                return still('pause', t, U(0.2, 0.6))
            if k == 'cut':
                return still('pause', t, U(0.5, 3.0))
            return cut_action(t, 0.0, True)
        if k == 'back':
            return still('pause', t, U(0.3, 1.5))
        # cut without stop: change speed on the fly
        return cut_action(t, a['v1'], False)

    def v_profile(a, tau, k):
        if a['kind'] in ('cut', 'back', 'stop'):
            if tau < a['t_up']:
                v = a['v0'] + (a['v1'] - a['v0']) * smoothstep(tau / a['t_up'])
            else:
                v = a['v1']
            if a['stop']:
                v *= smoothstep((a['T'] - tau) / a['t_dn'])
            if a['kind'] == 'cut':
                v *= 1 + wander[k]
            return v
        return 0.0

    def touch_c(tau):
        if P['mode'] == 'position':
            return smoothstep(tau / P['T_press'])
        z, w = P['zeta'], P['wn']
        wd = w * np.sqrt(1 - z * z)
        return 1 - np.exp(-z * w * tau) * (np.cos(wd * tau) + z / np.sqrt(1 - z * z) * np.sin(wd * tau))

    action = still('out', 0.0, U(0.5, 3.0))
    k = 0
    while k < n:
        t = k * DT
        # ---------- operator ----------
        while t - action['t0'] >= action['T']:
            action = next_action(action, action['t0'] + action['T'])
            if action is None:
                break
        if action is None:
            break
        # reactions to anomalies (seen on delayed video)
        if reactions and t >= reactions[0][0] and t < T_HARD:
            _, an = reactions.pop(0)
            if action['kind'] in ('cut', 'pause', 'back', 'stop'):
                ended = an.done
                p_b = 0.3 if ended else (0.9 if an.kind in ('bunch', 'pileup', 'obstruction') else 0.6)
                queue.clear()
                queue.append(lambda tt: still('pause', tt, U(0.5, 2.5)))
                if rng.random() < p_b:
                    queue.extend([back_action, lambda tt: still('pause', tt, U(0.3, 1.5))])
                slow = rng.random() < 0.5
                queue.append(lambda tt: resume(tt, slow, 0))
                if not an.done:
                    an.stopped_by_op = True
                if action['kind'] in ('cut', 'back') and abs(st['v_cmd']) > 1e-5:
                    action = stop_action(t, st['v_cmd'])
                else:
                    action = queue.pop(0)(t)
        if t >= T_HARD and action['kind'] in ('cut', 'back', 'pause'):
            queue.clear()
            if abs(st['v_cmd']) > 1e-5:
                action = stop_action(t, st['v_cmd'])
            else:
                t_lift = t
                action = still('lift', t, U(0.15, 0.5))
        tau = t - action['t0']
        v_cmd = v_profile(action, tau, k)
        st['v_cmd'] = v_cmd

        # contact factor
        kind = action['kind']
        if kind == 'out' or t_touch is None:
            c = 0.0
        elif kind == 'lift':
            if lift_k is None:
                lift_k, c_lift0 = k, c
                if anom is not None and not anom.done:
                    anom.finish(t)
            c = c_lift0 * (1 - smoothstep(tau / action['T']))
        elif kind == 'end':
            c = 0.0
        else:
            c = touch_c(t - t_touch)
        in_contact = c > 0.9

        # ---------- robot motion ----------
        spd = anom.spd if (anom is not None and not anom.done) else 1.0
        v_base += (v_cmd * spd - v_base) * DT / P['tau_v']
        stick = t < stick_until
        blocked = stick or (anom is not None and not anom.done and anom.blocked)
        if blocked:
            v_blk = anom.creep if (not stick and anom is not None) else 0.0
            v_act = v_blk + (st['v_act'] - v_blk) * np.exp(-DT / 0.04)
            st['e_lag'] += (v_base - v_act) * DT
        else:
            extra = float(np.clip(st['e_lag'] / P['tau_catch'], -25 * MM, 25 * MM))
            st['e_lag'] -= extra * DT
            v_act = v_base + extra
        st['v_act'] = v_act
        st['x'] += v_act * DT
        x = st['x']

        # rest / restart detection -> static-friction breakaway
        moving = abs(v_act) >= 1e-4 or stick
        if not moving:
            if rest_time == 0.0:
                F_stop, c_stop, t_rest0 = F_prev_base, max(c, 1e-3), t
            rest_time += DT
        if (not moving and not blocked and in_contact and rest_time >= 0.15
                and abs(v_cmd) > 2e-5):
            A = float(np.clip(P['A_bk'] * U(0.7, 1.3), 0.5, 2.5))
            A *= 0.6 + 0.4 * min(1.0, rest_time / 1.0)
            bk_A = A * np.sign(v_cmd)
            stick_t0 = t
            stick_until = t + U(0.03, 0.12)
            bk_t1, bk_tau = stick_until, P['T_bk'] * U(0.8, 1.2) / 3.0
            F_rest_at_stick = F_prev_base
            stick = moving = True
        if moving:
            rest_time = 0.0

        # ---------- anomalies ----------
        fresh = in_contact and v_act > 3e-4 and x >= front - 1e-5 and not stick
        if anom is None or anom.done:
            if anom is not None and anom.done:
                done_anoms.append(anom)
                anom = None
                fresh_time = 0.0
            if fresh and next_anom < len(anoms) and kind == 'cut':
                fresh_time += DT
                if fresh_time >= gaps[next_anom]:
                    st['fn_nom'] = st.get('fn_nom', 0.0)
                    anom = make_anomaly(anoms[next_anom], t, rng, P, st)
                    next_anom += 1
        if anom is not None and not anom.done:
            anom.update(t, st)
            if anom.t_cue is not None and not getattr(anom, '_sched', False):
                anom._sched = True
                if rng.random() < (0.98 if anom.kind == 'obstruction' else 0.85):
                    reactions.append((anom.t_cue + P['delay'] + P['hreact'] * U(0.8, 1.2), anom))
        active = anom is not None and not anom.done
        if P['_bump'] is not None:
            bump, P['_bump'] = P['_bump'], None

        # ---------- normal force ----------
        if P['mode'] == 'position':
            mag = P['Fn_base'] + dev[k] + 0.4 * P['Fn_amp'] * g_wave(x)
            mag = max(mag, 0.4)
        else:
            mag = P['Fn_base'] + dev[k]
        fn_nom = sgn * (c * P['Fn_base'] + min(c, 1.0) * (mag - P['Fn_base']))
        st['fn_nom'] = fn_nom
        fn = anom.fn(fn_nom, t) if active else fn_nom

        # ---------- along-cut force ----------
        cc = min(c, 1.0)
        mu = mu_k(x)
        m = anom.m if active else 1.0
        afn = abs(fn_nom)
        if cc <= 0.0:
            F_kin = 0.0
        elif v_act > 0 or (stick and bk_A > 0):
            if x >= front - 1e-5:
                F_kin = mu * afn + cc * (F_c(x) + P['tex_amp'] * g_tex(x))
                if P['stickslip'] and v_act < 1.6 * MM:
                    F_kin += P['ss_amp'] * 2 * ((x / P['ss_lam']) % 1.0 - 0.5)
            else:
                w = min(max(1 - (front - x) / P['d_eng'], 0.0), 1.0)
                F_kin = P['r_mu'] * mu * afn + cc * (P['F_slot'] + w * (F_c(x) - P['F_slot']))
            F_kin *= m
        else:
            F_kin = -(P['r_mu'] * mu * afn + cc * P['F_slot'])
        if stick:
            a = (t - stick_t0) / max(stick_until - stick_t0, 1e-3)
            F_base = (1 - a) * F_rest_at_stick + a * (F_kin + bk_A)
        elif moving:
            F_base = F_kin
            if t >= bk_t1 and bk_A != 0.0:
                F_base += bk_A * np.exp(-(t - bk_t1) / bk_tau)
        else:
            r = P['r_rest']
            F_base = F_stop * (r + (1 - r) * np.exp(-(t - t_rest0) / P['tau_rel'])) * (c / c_stop)
        F_prev_base = F_base
        F_t = F_base
        exc = 0.0
        if active:
            exc = anom.excess * cc
            F_t += exc
        if bump is not None:
            F_t += bump[1] * np.exp(-(t - bump[0]) / 0.15) * cc
            if t - bump[0] > 1.0:
                bump = None
        fn += sgn * P['couple'] * max(exc, 0.0)

        # cut front
        if in_contact and v_act > 0 and x >= front and (not active or anom.front_moves):
            front = x

        out[k] = (t, F_t, fn, v_act, 0.0, x)
        contact_true[k] = c
        k += 1

    nk = k
    out = out[:nk]
    tt = out[:, 0]
    frac_t = tt / max(tt[-1], 1.0)
    f_t = out[:, 1] + P['bias_t'] + P['bdrift_t'] * frac_t + noise_t[:nk]
    f_n = out[:, 2] + P['bias_n'] + P['bdrift_n'] * frac_t + noise_n[:nk]
    speed = out[:, 3] + P['sig_v'] * rng.standard_normal(nk)
    s_meas = out[:, 5] + 2e-6 * rng.standard_normal(nk)
    # robot's contact state machine
    filt = np.convolve(np.abs(f_n), np.ones(5) / 5, mode='full')[:nk]
    flag = np.zeros(nk)
    k_on = int(round(t_touch / DT)) if t_touch is not None else nk
    on_idx = np.nonzero(filt[k_on:] > 0.5)[0]
    if len(on_idx):
        k1 = k_on + on_idx[0]
        k_off = nk
        if lift_k is not None:
            off_idx = np.nonzero(filt[lift_k:] < 0.3)[0]
            k_off = lift_k + off_idx[0] if len(off_idx) else nk
        flag[k1:k_off] = 1
    data = np.column_stack([tt, f_t, f_n, speed, flag, s_meas])

    if anom is not None and not anom.done:
        anom.finish(tt[-1])
    if anom is not None:
        done_anoms.append(anom)
    labels = []
    for a in done_anoms:
        t_end = min(a.t_end if a.t_end is not None else tt[-1], tt[-1])
        labels.append((LABEL[a.kind], round(a.t_start, 2), round(max(t_end, a.t_start), 2), a.kind))
    meta = dict(seed=seed, strategy=P['strategy'], mode=str(P['mode']), mu0=P['mu0'], Fc0=P['Fc0'],
                delay=P['delay'], t_touch=t_touch, duration=float(tt[-1]),
                planned=[str(a) for a in anoms], labels=labels)
    return data, labels, meta


def write_trace(seed, out_dir):
    data, labels, meta = simulate(seed)
    np.savetxt(os.path.join(out_dir, f'{seed}.csv'), data, delimiter=',',
               header='t,f_t,f_n,speed,in_contact,s', comments='',
               fmt=['%.2f', '%.4f', '%.4f', '%.6f', '%d', '%.6f'])
    with open(os.path.join(out_dir, f'{seed}.labels.csv'), 'w') as f:
        f.write('kind,start,end\n')
        for kind, a, b, _ in labels:
            f.write(f'{kind},{a:.2f},{b:.2f}\n')
    return meta


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seeds', nargs=2, type=int, required=True, metavar=('A', 'B'))
    ap.add_argument('--out', required=True)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    for seed in range(args.seeds[0], args.seeds[1]):
        write_trace(seed, args.out)


if __name__ == '__main__':
    main()
