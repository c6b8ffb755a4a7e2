#!/usr/bin/env python3
"""Independent randomized force-trace generator for robotic cutting of MLI tape.

Usage:  python3 gen.py --seeds A B --out DIR      (writes seeds A .. B-1)

Every trace is drawn from numpy.random.default_rng(seed) only (no global state), so a
seed always gives the same trace.  Per seed two files are written:
  <seed>.csv         t,f_t,f_n,speed,in_contact,s     (100 Hz)
  <seed>.labels.csv  kind,start,end                    (kind: bunching|tearing|sliding)

Units inside the simulator are mm, mm/s, N, s; the CSV uses m and m/s for s and speed.
Sign conventions: f_t is the force along the fixed cut axis, positive when it opposes
FORWARD cutting motion (so friction while backing off appears negative); f_n is positive
in compression (blade pushed into the tape), negative in tension.

MODEL (every choice and its range; U(a,b) = uniform, LU = log-uniform)
--------------------------------------------------------------------------------------
Trace structure (operator plan, teleoperated):
  * out of contact at rest for U(0.5,2) s; the blade is h0 = U(1,4) mm above the tape.
  * descent at v_app = U(2,8) mm/s; touchdown; the blade then rests in contact for
    U(0.4,1.5) s while the normal force settles (controller transient, see below).
  * cutting segments of U(2,10) s at a per-segment speed v_nom*U(0.8,1.2); v_nom is
    U(2,8) mm/s, or (20 % of traces) a slow cut U(0.8,1.5) mm/s.  The operator's hand
    adds a slow speed wobble of +-U(3,15) % (smooth noise, 0.3-1.5 s correlation).
    Accelerations are first-order with tau U(0.08,0.25) s.
  * between segments: pause U(0.5,3) s (45 %), back-off (15 %), or just a new speed.
    Back-off: short stop U(0.2,0.6) s, reverse U(1,4) mm at U(1.5,4) mm/s, rest
    U(0.3,1.5) s, resume.  On resume the blade re-travels its own slot.
  * final stop, U(0.3,1) s later lift-off; U(0.5,1.5) s out of contact at the end.
  * total length 15-60 s.
Normal direction (simulated at 1 kHz, 10 sub-steps per output sample):
  * contact: the tape on its MLI blanket is a soft spring k_c = U(2,8) N/mm with
    damping c_c = U(0.01,0.05) N/(mm/s); the surface has a waviness of amplitude
    U(0.01,0.08) mm (wavelengths 15-60 mm) and the blade sinks by the tape thickness
    h_tape = U(0.03,0.15) mm as it penetrates (abruptly at the puncture if there is one).
  * strategy: compression (75 %, f_n > 0) or tension (25 %, hooked blade, f_n < 0; same
    magnitude dynamics mirrored).
  * force control (65 % of traces; set-point 3 N): velocity-resolved force controller
    v = sat(Kp (F_ref - F) + Ki int(F_ref - F), +-v_app) with closed-loop bandwidth
    Kp*k_c = U(6,20) rad/s, Ki/Kp = U(0,1.5) 1/s, robot velocity lag tau_r = U(0.02,0.06)
    s, and a depth clamp (virtual fixture) at the depth that would give U(0.5,2) N more
    than the largest set-point.  This
    gives a touchdown impact, overshoot and settling over ~0.2-1.5 s, dips at puncture and
    a windup-limited transient after tearing.  Half of the force-controlled traces have
    "nearly constant" F_n (set-point ripple +-U(0.02,0.1) N), half "usable variation"
    (set-point modulated +-U(0.5,1.5) N, 0.3-1.5 s correlation).
  * position mode (35 %): the operator commands depth for a target force of
    U(2,4.5) N +-U(0.6,1) N (smooth, 0.5-2 s correlation) assuming a flat, unsunk surface;
    the robot tracks the depth with a 2nd-order servo (omega U(15,30) rad/s,
    zeta U(0.6,0.9)).  F_n = k_c * penetration (+ damping), never negative.
  * lift-off: force mode ramps the set-point to 0 over U(0.2,0.5) s then retracts at
    U(2,6) mm/s; position mode retracts at the same speed.
Along-cut force (100 Hz):
  * F_t = mu(s)|F_n| + F_c(s) g(x) + c_v v      while cutting fresh tape, where mu(s) and
    F_c(s) drift along the seam: mu0 = U(0.25,0.9) +-U(0.03,0.1), F_c0 = U(2,6) N
    +-U(0.3,0.7) N (sum of 4 sinusoids, wavelengths 20-80 mm), plus wrinkle texture on
    F_c: std U(0.03,0.15) N, correlation length U(1,3) mm.  c_v = U(0,0.04) N/(mm/s) is a
    mild viscous term (not in the paper's model).
  * engagement at the start of a cut: g(x) = 1 - exp(-x/d_e), x = fresh distance cut,
    d_e = U(0.5,2) mm (95 % reached after 1.5-6 mm).  With probability 0.6 a puncture
    peak P*F_c*(x/x_p)exp(1-x/x_p) with P = U(0.1,0.4), x_p = U(0.2,0.8) mm, during
    which the blade sinks through the tape thickness.
  * in the already-cut slot (after back-off): F_t = k_slot*mu|F_n| + c_slot*F_c with
    k_slot = U(0.7,1), c_slot = U(0.03,0.15); on reaching the cut front again the full
    cutting force returns over U(0.1,0.5) mm starting from U(0.5,0.9) of it.
  * reverse motion: F_t = -(k_slot mu|F_n| + c_slot F_c)   (friction opposes motion).
  * rest: when the blade stops the along-cut force relaxes to U(0.1,0.5) of its moving
    value with tau U(0.15,0.5) s (elastic pre-load of the tape); it vanishes with F_n.
    Before the first motion there is a small pre-load U(-0.1,0.3)*|F_n|/3 N.
    Stick->slip transition over a pre-sliding distance U(0.03,0.15) mm after each start
    (the tangential load builds elastically), slip->stick blend below 0.1 mm/s.
  * static-friction breakaway at every start from rest in contact (forward or reverse,
    including the first start): extra B = U(0.5,2.5) N (per-trace base, x U(0.7,1.3) per
    restart, clipped to 0.5-2.5 N; x U(0.3,0.8) for reverse starts); it builds with the
    pre-sliding displacement (peak after 3 presl) and then decays as exp(-tau/t_b),
    t_b = U(0.035,0.085) s, i.e. gone within ~0.1-0.25 s.
Anomalies (0-3 per trace, P = 0.15/0.4/0.3/0.15; start >= 1 s after first contact, except
in ~6 % of traces where the first one starts 0.5-0.95 s after touchdown (>= 0.2 s after
the first motion), i.e. during engagement; never inside the re-travelled slot; kinds by probability):
  * sudden bunching (33 %): excess LU(1.5,8) N, smoothstep rise U(0.1,0.8) s, held
    U(0.5,3) s; clears spontaneously (45 %, fall U(0.1,0.5) s) or the operator stops
    (fall U(0.3,0.8) s) and pauses or backs off.  Speed reduced by up to U(0,40) %.
  * gradual pile-up (12 %): excess U(2,8) N rising as ((t-t0)/rise)^p over U(7,10) s,
    p = U(1,2); held U(0.2,1.5) s, then operator stop + back-off (70 %) or pause.
  * hard obstruction (12 %, labelled bunching): the blade stalls (creep U(0,0.15) mm/s)
    while the command runs on; excess = cap*tanh(K_rob*lag/cap), K_rob = U(1,5) N/mm,
    cap = U(4,15) N (lag limited to 2 cap/K); operator stops after U(0.6,2.5) s: the servo
    re-synchronises to the stalled blade (lag relaxes, tau U(0.15,0.4) s), and the
    back-off that always follows frees the blade.
  * bunching/obstruction excess also loads the normal axis by kappa*excess,
    kappa = U(-0.15,0.25) (inclined blade face).
  * tearing (22 %): along-cut force falls to r = U(0,0.25) of the model within
    U(0.05,0.3) s; F_n is pulled towards U(-1.5,0.5) N (compression strategy) or towards
    small U(-0.3,0.5) N magnitude (tension strategy); lasts U(0.8,5) s; ends by
    re-engagement (50 %, U(0.2,1) s) or operator stop.
  * sliding (21 %): F_t falls to r = U(0,0.3) of the model within U(0.1,0.5) s, F_n keeps
    its sign (normal disturbance U(-0.5,0.8) N, rejected by force control); same ends.
  * label span: start = onset of the anomaly, end = last sample where its effect on the
    forces is >= 5 % of its peak.
Sensor and robot signals:
  * force sensor: mechanical ringing of the arm/tool (f = U(8,20) Hz, zeta U(0.05,0.2),
    excited by force steps with gain U(0.03,0.15)); first-order anti-alias filter at
    U(15,40) Hz; frame misalignment U(-3,3) deg and cross-talk +-2 %, gain error +-2 %;
    bias +-U(0.02,0.15) N per axis plus thermal drift up to +-0.1 N over the trace;
    white noise sigma = U(0.05,0.2) N (f_n: x U(0.8,1.3)) plus a correlated component
    (0.3 sigma, AR(1) 0.9); quantisation U(0.005,0.02) N; EMI spikes (30 % of traces,
    0.02/s, 0.3-1.5 N, single samples).
  * speed: encoder-differentiated, noise sigma U(0.05,0.3) mm/s; s: kinematics, noise
    0.005 mm.  Timestamps: 10 ms nominal with logging jitter sigma 0.3 ms (<= 1 ms).
  * in_contact: the robot's latched flag: set when the 10-sample average |f_n| exceeds
    U(0.5,0.8) N for 3 samples; cleared only after lift-off is commanded, once the
    average falls below U(0.25,0.4) N for 5 samples.
"""
import argparse
import os

import numpy as np

DT = 0.01   # output period, s (100 Hz)
NSUB = 10   # sub-steps for the normal dynamics (1 kHz)


# ----------------------------------------------------------------------------- helpers
def U(rng, a, b):
    return float(rng.uniform(a, b))


def ar1_filter(x, a):
    y = np.empty_like(x)
    acc = 0.0
    for i in range(len(x)):
        acc = a * acc + (1.0 - a) * x[i]
        y[i] = acc
    return y


def smooth_unit(rng, n, tau_samples):
    """Smooth Gaussian noise (two AR(1) passes), zero mean, max |x| = 1."""
    burn = int(5 * tau_samples) + 1
    a = np.exp(-1.0 / tau_samples)
    x = ar1_filter(ar1_filter(rng.standard_normal(n + burn), a), a)[burn:]
    x = x - x.mean()
    return x / (np.max(np.abs(x)) + 1e-12)


def smooth_std(rng, n, tau_samples):
    """Smooth Gaussian noise with unit standard deviation."""
    burn = int(5 * tau_samples) + 1
    a = np.exp(-1.0 / tau_samples)
    x = ar1_filter(rng.standard_normal(n + burn), a)[burn:]
    x = x - x.mean()
    return x / (x.std() + 1e-12)


def sines_profile(rng, grid, lam_lo, lam_hi, k=4):
    """Sum of k sinusoids over a spatial grid, normalised to max |p| = 1."""
    p = np.zeros_like(grid)
    for _ in range(k):
        lam = rng.uniform(lam_lo, lam_hi)
        p += rng.uniform(0.3, 1.0) * np.sin(2 * np.pi * grid / lam + rng.uniform(0, 2 * np.pi))
    return p / (np.max(np.abs(p)) + 1e-12)


def smoothstep(u):
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


# ------------------------------------------------------------------------- parameters
def draw_params(rng):
    P = {}
    P['sgn'] = 1.0 if rng.random() < 0.75 else -1.0          # compression / tension
    r = rng.random()
    P['mode'] = 'force_const' if r < 0.325 else ('force_var' if r < 0.65 else 'position')
    P['slow'] = rng.random() < 0.2
    P['v_nom'] = U(rng, 0.8, 1.5) if P['slow'] else U(rng, 2.0, 8.0)   # mm/s
    P['mu0'] = U(rng, 0.25, 0.9)
    P['dmu'] = U(rng, 0.03, 0.1)
    P['Fc0'] = U(rng, 2.0, 6.0)
    P['dFc'] = U(rng, 0.3, 0.7)
    P['tex_sd'] = U(rng, 0.03, 0.15)
    P['tex_len'] = U(rng, 1.0, 3.0)                            # mm
    P['c_v'] = U(rng, 0.0, 0.04)                               # N per mm/s
    P['d_e'] = U(rng, 0.5, 2.0)                                # engagement length, mm
    P['punct'] = U(rng, 0.1, 0.4) if rng.random() < 0.6 else 0.0
    P['x_p'] = U(rng, 0.2, 0.8)
    P['h_tape'] = U(rng, 0.03, 0.15)
    P['k_slot'] = U(rng, 0.7, 1.0)
    P['c_slot'] = U(rng, 0.03, 0.15)
    P['rho'] = U(rng, 0.1, 0.5)
    P['tau_relax'] = U(rng, 0.15, 0.5)
    P['preload'] = U(rng, -0.1, 0.3)
    P['B0'] = U(rng, 0.5, 2.5)
    P['tb_d'] = U(rng, 0.035, 0.085)
    P['presl'] = U(rng, 0.03, 0.15)                            # pre-sliding distance, mm
    # normal direction
    P['k_c'] = U(rng, 2.0, 8.0)                                # N/mm
    P['c_c'] = U(rng, 0.01, 0.05)
    P['wav_amp'] = U(rng, 0.01, 0.08)                          # mm
    P['h0'] = U(rng, 1.0, 4.0)
    P['v_app'] = U(rng, 2.0, 8.0)
    P['omega_c'] = U(rng, 6.0, 20.0)
    P['ki_ratio'] = U(rng, 0.0, 1.5)
    P['tau_r'] = U(rng, 0.02, 0.06)
    P['clamp_extra'] = U(rng, 0.5, 2.0)         # N above the max set-point
    P['F_ref'] = 3.0
    P['ref_var'] = U(rng, 0.5, 1.5) if P['mode'] == 'force_var' else U(rng, 0.02, 0.1)
    P['ref_tau'] = U(rng, 0.3, 1.5)
    P['F_pos'] = U(rng, 2.0, 4.5)
    P['F_pos_var'] = U(rng, 0.6, 1.0)
    P['pos_tau'] = U(rng, 0.5, 2.0)
    P['omega_p'] = U(rng, 15.0, 30.0)
    P['zeta_p'] = U(rng, 0.6, 0.9)
    P['lift_ramp'] = U(rng, 0.2, 0.5)
    P['v_lift'] = U(rng, 2.0, 6.0)
    P['tau_acc'] = U(rng, 0.08, 0.25)
    P['wobble'] = U(rng, 0.03, 0.15)
    P['wobble_tau'] = U(rng, 0.3, 1.5)
    return P


# ----------------------------------------------------------------------- operator plan
def build_plan(rng, P):
    """Sequence of operator speed targets and the anomaly schedule."""
    targets = []                       # (time, target speed mm/s)
    anoms = []
    t_desc = U(rng, 0.5, 2.0)
    if P['mode'] == 'position':
        v_eff = P['v_app']
    else:
        v_eff = min(P['v_app'], P['omega_c'] / P['k_c'] * P['F_ref'])
    t_contact = t_desc + P['h0'] / v_eff
    t_motion = t_contact + U(rng, 0.4, 1.5)
    lift_total = P['lift_ramp'] + 0.5 + U(rng, 0.5, 1.5)
    T_goal = U(rng, 16.0, 56.0)
    cut_end = T_goal - lift_total - 0.6
    n_left = int(rng.choice(4, p=[0.15, 0.4, 0.3, 0.15]))
    early_ok = rng.random() < 0.07     # anomaly allowed (and forced) right after the first start
    targets.append((0.0, 0.0))

    def seg_speed():
        return P['v_nom'] * U(rng, 0.8, 1.2)

    def do_pause(t):
        targets.append((t, 0.0))
        return t + U(rng, 0.5, 3.0)

    def do_backoff(t):
        targets.append((t, 0.0))
        t += U(rng, 0.2, 0.6)
        d_b, v_b = U(rng, 1.0, 4.0), U(rng, 1.5, 4.0)
        targets.append((t, -v_b))
        t += d_b / v_b
        targets.append((t, 0.0))
        t += U(rng, 0.3, 1.5)
        return t, d_b

    t = t_motion
    pending_db = 0.0
    first = True
    while t < cut_end - 1.0:
        v_seg = seg_speed()
        targets.append((t, v_seg))
        earliest = t + (pending_db / v_seg + 0.5 if pending_db > 0 else 0.3)
        if not early_ok or not first:
            earliest = max(earliest, t_contact + 1.0)
        pending_db = 0.0
        remaining = cut_end - t
        seg_len = min(U(rng, 2.0, 10.0), remaining)
        hosted = False
        force_early = first and early_ok and n_left > 0
        if force_early or (n_left > 0 and
                           rng.random() < min(1.0, 1.5 * n_left * seg_len / max(remaining, 1e-6))):
            span = max(0.0, seg_len - (earliest - t) - 1.0)
            if force_early:
                ta = max(t + 0.2, t_contact + U(rng, 0.5, 0.95))
            else:
                ta = earliest + U(rng, 0.0, span)
            a, t_next, action = design_anomaly(rng, ta, v_seg)
            if a['t_done'] < cut_end + 3.0:
                anoms.append(a)
                n_left -= 1
                hosted = True
                t = t_next
        if not hosted:
            t += seg_len
            r = rng.random()
            action = 'pause' if r < 0.45 else ('backoff' if r < 0.6 else 'continue')
        first = False
        if t >= cut_end - 1.0 and action == 'continue':
            break
        if action == 'pause':
            t = do_pause(t)
        elif action == 'backoff':
            t, pending_db = do_backoff(t)
    targets.append((t, 0.0))
    t_lift = t + U(rng, 0.3, 1.0)
    T = t_lift + lift_total
    return dict(targets=targets, anoms=anoms, t_desc=t_desc, t_contact=t_contact,
                t_motion=t_motion, t_lift=t_lift, T=T)


def design_anomaly(rng, ta, v_seg):
    r = rng.random()
    kind = ('sudden' if r < 0.33 else 'pileup' if r < 0.45 else 'obstruction' if r < 0.57
            else 'tearing' if r < 0.79 else 'sliding')
    a = dict(kind=kind, t0=ta, kappa=U(rng, -0.15, 0.25))
    if kind == 'sudden':
        a.update(rise=U(rng, 0.1, 0.8), amp=float(np.exp(U(rng, np.log(1.5), np.log(8.0)))),
                 hold=U(rng, 0.5, 3.0), slow=U(rng, 0.0, 0.4))
        t1 = ta + a['rise'] + a['hold']
        if rng.random() < 0.45:
            a['fall'] = U(rng, 0.1, 0.5)
            t_next, action = t1 + a['fall'] + U(rng, 1.0, 3.0), 'continue'
        else:
            a['fall'] = U(rng, 0.3, 0.8)
            t_next, action = t1, ('backoff' if rng.random() < 0.5 else 'pause')
    elif kind == 'pileup':
        a.update(rise=U(rng, 7.0, 10.0), amp=U(rng, 2.0, 8.0), power=U(rng, 1.0, 2.0),
                 hold=U(rng, 0.2, 1.5), slow=U(rng, 0.0, 0.4), fall=U(rng, 0.3, 0.8))
        t1 = ta + a['rise'] + a['hold']
        t_next, action = t1, ('backoff' if rng.random() < 0.7 else 'pause')
    elif kind == 'obstruction':
        a.update(K=U(rng, 1.0, 5.0), cap=U(rng, 4.0, 15.0), creep=U(rng, 0.0, 0.15),
                 tau_rel=U(rng, 0.15, 0.4))
        t1 = ta + U(rng, 0.6, 2.5)
        a['fall'] = 1.5   # nominal, the real release comes out of the simulation
        t_next, action = t1, 'backoff'
    else:
        if kind == 'tearing':
            a.update(rise=U(rng, 0.05, 0.3), r=U(rng, 0.0, 0.25))
        else:
            a.update(rise=U(rng, 0.1, 0.5), r=U(rng, 0.0, 0.3), dn=U(rng, -0.5, 0.8))
        a['hold'] = U(rng, 0.8, 5.0)
        a['tear_c'] = U(rng, -1.5, 0.5)    # compression-strategy F_n target
        a['tear_t'] = U(rng, -0.3, 0.5)    # tension-strategy |F_n| target
        t1 = ta + a['rise'] + a['hold']
        if rng.random() < 0.5:
            a['fall'] = U(rng, 0.2, 1.0)
            t_next, action = t1 + a['fall'] + U(rng, 1.0, 3.0), 'continue'
        else:
            a['fall'] = U(rng, 0.2, 0.6)
            t_next, action = t1, ('backoff' if rng.random() < 0.4 else 'pause')
    a['t1'] = t1                        # end of the plateau / operator reaction
    a['t_done'] = t1 + a['fall']
    return a, t_next, action


def envelope(a, t):
    """Anomaly intensity 0..1 on the time grid (not used for obstruction)."""
    e = np.zeros_like(t)
    u = (t - a['t0']) / a['rise']
    if a['kind'] == 'pileup':
        up = np.clip(u, 0, 1) ** a['power']
    else:
        up = smoothstep(u)
    down = 1.0 - smoothstep((t - a['t1']) / a['fall'])
    e = np.where(t < a['t0'], 0.0, np.minimum(up, down))
    return e


# -------------------------------------------------------------------------- simulation
def simulate(rng, P, plan):
    T = plan['T']
    n = int(round(T / DT)) + 1
    t = np.arange(n) * DT

    # operator speed command (piecewise targets, first-order accel, hand wobble)
    tgt = np.zeros(n)
    for (ts, v) in plan['targets']:
        tgt[t >= ts] = v
    wob = 1.0 + P['wobble'] * smooth_unit(rng, n, P['wobble_tau'] / DT)
    tgt_raw = tgt.copy()
    tgt = np.where(tgt > 0, tgt * wob, tgt)
    a_acc = np.exp(-DT / P['tau_acc'])
    v_op = np.empty(n)
    acc = 0.0
    for i in range(n):
        acc = a_acc * acc + (1 - a_acc) * tgt[i]
        v_op[i] = acc if abs(acc) > 0.02 else 0.0

    # seam properties on a spatial grid (mm)
    ds = 0.1
    s_max = P['v_nom'] * 1.3 * T + 20.0
    grid = np.arange(-10.0, s_max, ds)
    mu_s = P['mu0'] + P['dmu'] * sines_profile(rng, grid, 20, 80)
    Fc_s = (P['Fc0'] + P['dFc'] * sines_profile(rng, grid, 20, 80)
            + P['tex_sd'] * smooth_std(rng, len(grid), P['tex_len'] / ds))
    Fc_s = np.maximum(Fc_s, 0.5)
    wav_s = P['wav_amp'] * sines_profile(rng, grid, 15, 60, k=3)

    # anomaly arrays
    excess = np.zeros(n)      # along-cut excess from bunching (N)
    spd = np.ones(n)          # speed factor
    kin = np.ones(n)          # factor on the kinetic force (tearing/sliding)
    tear_w = np.zeros(n)      # weight of the tearing normal-force target
    tear_tgt = np.zeros(n)    # |F_n| target in strategy coordinates
    dn = np.zeros(n)          # normal disturbance (N, strategy coordinates)
    obst = []
    for a in plan['anoms']:
        if a['kind'] == 'obstruction':
            obst.append(a)
            continue
        e = envelope(a, t)
        a['env'] = e
        if a['kind'] in ('sudden', 'pileup'):
            excess += a['amp'] * e
            spd *= 1.0 - a['slow'] * e
            dn += a['kappa'] * a['amp'] * e
        else:
            kin *= 1.0 - (1.0 - a['r']) * e
            if a['kind'] == 'tearing':
                tear_w = np.maximum(tear_w, e)
                tgt_mag = a['tear_c'] if P['sgn'] > 0 else a['tear_t']
                tear_tgt = np.where(e > 0, tgt_mag, tear_tgt)
            else:
                dn += a['dn'] * e
    obst_exc = np.zeros(n)

    # normal-direction setup
    force_mode = P['mode'] != 'position'
    k_c, c_c = P['k_c'], P['c_c']
    Kp = P['omega_c'] / k_c
    Ki = Kp * P['ki_ratio']
    F_ref_t = P['F_ref'] + P['ref_var'] * smooth_unit(rng, n, P['ref_tau'] / DT)
    F_pos_t = np.maximum(P['F_pos'] + P['F_pos_var'] * smooth_unit(rng, n, P['pos_tau'] / DT), 0.8)
    pen_max = (P['F_ref'] + P['ref_var'] + P['clamp_extra']) / k_c
    i_desc = int(plan['t_desc'] / DT)
    i_lift = int(plan['t_lift'] / DT)
    dtf = DT / NSUB
    z = -P['h0']
    vz = 0.0
    integ = 0.0
    pen_prev = z
    zc = -P['h0']             # position-mode depth command
    latched = False


    # tangential state
    s = 0.0
    front = 0.0
    x_eng = 0.0
    g0, d_eng = 0.0, P['d_e']
    punct_on = True
    sink = 0.0
    rest_time = 10.0
    B_cur = 0.0
    F_hold, F_hold_tgt, Fn_at_stop = 0.0, 0.0, 1.0
    moved_once = False
    d_move = 10.0
    t_slip = -10.0
    ob_i = 0
    ob_active, ob_lag, ob_released = False, 0.0, False

    out_Ft = np.zeros(n)
    out_Fn = np.zeros(n)
    out_v = np.zeros(n)
    out_s = np.zeros(n)
    out_c = np.zeros(n)       # true contact (for diagnostics)

    for k in range(n):
        tk = t[k]
        # ---------------- tangential kinematics
        vc = v_op[k]
        if ob_i < len(obst) and not ob_active and tk >= obst[ob_i]['t0']:
            ob_active, ob_lag = True, 0.0
        if ob_active:
            a = obst[ob_i]
            if tgt_raw[k] > 0 and not ob_released:
                v = min(a['creep'], vc)
                ob_lag = min(ob_lag + (vc - v) * DT, 2.0 * a['cap'] / a['K'])
            else:
                # operator stopped: the servo re-synchronises its set-point to the stalled
                # blade (lag relaxes with tau_rel) and any reversal unloads it directly
                ob_released = True
                ob_lag = ob_lag * np.exp(-DT / a['tau_rel']) + min(vc, 0.0) * DT
                v = 0.0
                if ob_lag <= 0.02:
                    a['t_release'] = tk
                    ob_active, ob_released = False, False
                    ob_i += 1
                    v = vc
            if ob_active:
                obst_exc[k] = a['cap'] * np.tanh(a['K'] * max(ob_lag, 0.0) / a['cap'])
        else:
            v = vc * spd[k]
        s_prev = s
        s += v * DT
        gi = int((s - grid[0]) / ds)
        gi = min(max(gi, 0), len(grid) - 1)

        # ---------------- engagement / slot bookkeeping
        if v > 0 and s > front:
            if s_prev < front - 1e-9:           # re-reached the cut front from the slot
                x_eng, g0, d_eng, punct_on = 0.0, U(rng, 0.5, 0.9), U(rng, 0.1, 0.5), False
            x_eng += s - max(front, s_prev)
            front = s
            fresh = True
        else:
            fresh = False
        if punct_on and P['punct'] > 0:
            sink = P['h_tape'] * float(smoothstep((x_eng - 0.5 * P['x_p']) / P['x_p']))
        else:
            sink = max(sink, P['h_tape'] * (1 - np.exp(-x_eng / P['d_e'])))

        # ---------------- normal dynamics (1 kHz)
        z_s = wav_s[gi] + sink       # puncture: the supporting surface moves away
        Fd = dn[k] + (obst[ob_i]['kappa'] * obst_exc[k] if ob_active else 0.0)
        tw = tear_w[k]
        for _ in range(NSUB):
            pen = z - z_s
            if pen > 0:
                Fcon = max(k_c * pen + c_c * (pen - pen_prev) / dtf, 0.0)
            else:
                Fcon = 0.0
            pen_prev = pen
            Fmag = (1 - tw) * (Fcon + (Fd if Fcon > 0 else 0.0)) + tw * tear_tgt[k]
            if force_mode:
                if k < i_desc:
                    vcmd = 0.0
                elif k < i_lift:
                    err = F_ref_t[k] - Fmag
                    if Fcon > 0:
                        integ = min(max(integ + err * dtf, -2.0), 2.0)
                    vcmd = min(max(Kp * err + Ki * integ, -P['v_app']), P['v_app'])
                else:
                    fr = F_ref_t[k] * max(0.0, 1 - (tk - plan['t_lift']) / P['lift_ramp'])
                    if fr > 0:
                        vcmd = min(max(Kp * (fr - Fmag), -P['v_lift']), P['v_app'])
                    else:
                        vcmd = -P['v_lift']
                vz += (vcmd - vz) * dtf / P['tau_r']
                z += vz * dtf
                if z > z_s + pen_max:
                    z = z_s + pen_max
                    vz = min(vz, 0.0)
            else:
                if k < i_desc:
                    zc = -P['h0']
                elif k < i_lift:
                    target = F_pos_t[k] / k_c
                    if not latched:
                        zc = zc + P['v_app'] * dtf
                        if zc >= target:
                            latched = True
                    else:
                        zc = target
                else:
                    zc = zc - P['v_lift'] * dtf
                az = P['omega_p'] ** 2 * (zc - z) - 2 * P['zeta_p'] * P['omega_p'] * vz
                vz += az * dtf
                z += vz * dtf
        Fn_mag = Fmag
        in_c = Fcon > 0
        out_c[k] = 1.0 if in_c else 0.0

        # ---------------- along-cut force
        absFn = abs(Fn_mag)
        mu = mu_s[gi]
        Fc = Fc_s[gi]
        if v > 0 and fresh:
            g = 1.0 - (1.0 - g0) * np.exp(-x_eng / d_eng)
            bump = 0.0
            if punct_on and P['punct'] > 0:
                xr = x_eng / P['x_p']
                bump = P['punct'] * Fc * xr * np.exp(1.0 - xr)
            Fkin = mu * absFn + Fc * g + bump + P['c_v'] * v
        elif v > 0:
            Fkin = P['k_slot'] * mu * absFn + P['c_slot'] * Fc
        elif v < 0:
            Fkin = -(P['k_slot'] * mu * absFn + P['c_slot'] * Fc)
        else:
            Fkin = 0.0
        Fkin *= kin[k]
        if not in_c:
            Fkin = 0.0
        av = abs(v)
        # start from rest -> new static-friction breakaway
        if av < 0.05:
            rest_time += DT
        else:
            if rest_time >= 0.15 and in_c:
                B = min(max(P['B0'] * U(rng, 0.7, 1.3), 0.5), 2.5)
                if v < 0:
                    B = -B * U(rng, 0.3, 0.8)
                B_cur, d_move, t_slip = B, 0.0, None
            rest_time = 0.0
            d_move += av * DT
            if in_c:
                moved_once = True
        # stick -> slip over the pre-sliding distance, slip -> stick as the speed vanishes
        w = (1.0 - np.exp(-d_move / P['presl'])) * min(1.0, av / 0.1)
        # static hold / relaxation
        if not moved_once:
            F_hold = P['preload'] * absFn / 3.0
        elif av >= 0.1 and d_move > 3 * P['presl']:
            F_hold, F_hold_tgt, Fn_at_stop = Fkin, P['rho'] * Fkin, max(absFn, 0.1)
        else:
            F_hold += (F_hold_tgt - F_hold) * DT / P['tau_relax']
        hold = F_hold * min(1.0, absFn / Fn_at_stop) if moved_once else F_hold
        if not in_c:
            hold = 0.0
        # breakaway: the static excess builds during pre-sliding (to 3 presl), then decays
        if t_slip is None:
            brk = B_cur * (1.0 - np.exp(-d_move / P['presl'])) / (1.0 - np.exp(-3.0))
            if d_move >= 3 * P["presl"]:
                t_slip = tk
        else:
            brk = B_cur * np.exp(-(tk - t_slip) / P['tb_d']) if tk - t_slip < 1.0 else 0.0
        if not in_c:
            brk = 0.0
        Ft = w * Fkin + (1 - w) * hold + brk + (excess[k] + obst_exc[k] if in_c else 0.0)

        out_Ft[k] = Ft
        out_Fn[k] = P['sgn'] * Fn_mag
        out_v[k] = v
        out_s[k] = s

    return dict(t=t, Ft=out_Ft, Fn=out_Fn, v=out_v, s=out_s, contact=out_c,
                obst_exc=obst_exc, n=n)


# ------------------------------------------------------------------------------ sensor
def biquad_ring(x, f, zeta, gain):
    """Damped resonance driven by the sample-to-sample change of x."""
    wd = 2 * np.pi * f * np.sqrt(1 - zeta ** 2)
    r = np.exp(-zeta * 2 * np.pi * f * DT)
    a1, a2 = 2 * r * np.cos(wd * DT), -r * r
    dx = np.diff(x, prepend=x[0])
    y = np.zeros_like(x)
    y1 = y2 = 0.0
    for i in range(len(x)):
        y0 = a1 * y1 + a2 * y2 + gain * dx[i]
        y[i] = y0
        y2, y1 = y1, y0
    return y


def sensor(rng, P, sim, t_lift):
    n = sim['n']
    Ft, Fn = sim['Ft'].copy(), sim['Fn'].copy()
    f_r, z_r = U(rng, 8, 20), U(rng, 0.05, 0.2)
    Ft = Ft + biquad_ring(Ft, f_r, z_r, U(rng, 0.03, 0.15))
    Fn = Fn + biquad_ring(Fn, f_r, z_r, U(rng, 0.03, 0.15))
    a = np.exp(-2 * np.pi * U(rng, 15, 40) * DT)
    Ft, Fn = ar1_filter(Ft, a), ar1_filter(Fn, a)
    th = np.deg2rad(U(rng, -3, 3))
    c1, c2 = U(rng, -0.02, 0.02), U(rng, -0.02, 0.02)
    gt, gn = 1 + U(rng, -0.02, 0.02), 1 + U(rng, -0.02, 0.02)
    ft = gt * np.cos(th) * Ft + (np.sin(th) + c1) * Fn
    fn = (-np.sin(th) + c2) * Ft + gn * np.cos(th) * Fn
    ramp = np.linspace(0, 1, n)
    for arr_name in ('t', 'n'):
        bias = rng.choice([-1, 1]) * U(rng, 0.02, 0.15)
        drift = U(rng, -0.1, 0.1) * ramp + 0.02 * smooth_unit(rng, n, 500)
        sig = U(rng, 0.05, 0.2) * (1.0 if arr_name == 't' else U(rng, 0.8, 1.3))
        noise = sig * rng.standard_normal(n)
        noise += 0.3 * sig * smooth_std(rng, n, 10.0)   # AR(1) 0.9 colour
        q = U(rng, 0.005, 0.02)
        if arr_name == 't':
            ft = np.round((ft + bias + drift + noise) / q) * q
        else:
            fn = np.round((fn + bias + drift + noise) / q) * q
    if rng.random() < 0.3:
        m = rng.poisson(0.02 * n * DT)
        for _ in range(m):
            i = int(rng.integers(0, n))
            ft[i] += rng.choice([-1, 1]) * U(rng, 0.3, 1.5)
            fn[i] += rng.choice([-1, 1]) * U(rng, 0.3, 1.5)
    speed = (sim['v'] + U(rng, 0.05, 0.3) * rng.standard_normal(n)) * 1e-3
    s = (sim['s'] + 0.005 * rng.standard_normal(n)) * 1e-3
    tj = sim['t'] + np.clip(0.0003 * rng.standard_normal(n), -0.001, 0.001)
    tj[0] = 0.0
    # robot's latched contact flag
    avg = np.convolve(np.abs(fn), np.ones(10) / 10, mode='full')[:n]
    on_thr, off_thr = U(rng, 0.5, 0.8), U(rng, 0.25, 0.4)
    i_lift = int(t_lift / DT)
    flag = np.zeros(n, dtype=int)
    state, cnt = 0, 0
    for i in range(n):
        if state == 0:
            cnt = cnt + 1 if (avg[i] > on_thr and i < i_lift) else 0
            if cnt >= 3:
                state, cnt = 1, 0
        else:
            cnt = cnt + 1 if (avg[i] < off_thr and i >= i_lift) else 0
            if cnt >= 5:
                state, cnt = 0, 0
        flag[i] = state
    return dict(t=tj, f_t=ft, f_n=fn, speed=speed, in_contact=flag, s=s)


# ------------------------------------------------------------------------------ labels
def make_labels(plan, sim):
    t = sim['t']
    rows = []
    for a in plan['anoms']:
        kind = 'bunching' if a['kind'] in ('sudden', 'pileup', 'obstruction') else a['kind']
        if a['kind'] == 'obstruction':
            e = sim['obst_exc']
            m = (t >= a['t0']) & (t <= a.get('t_release', t[-1]))
            idx = np.nonzero(m & (e > 0))[0]
            if len(idx) == 0:
                continue
            pk = e[idx].max()
            on = idx[e[idx] >= 0.05 * pk]
            start, end = a['t0'], t[on[-1]]
        else:
            e = a['env']
            on = np.nonzero(e >= 0.05)[0]
            if len(on) == 0:
                continue
            start, end = a['t0'], t[on[-1]]
        rows.append((kind, round(float(start), 3), round(float(max(end, start)), 3)))
    return rows


def gen_one(seed):
    rng = np.random.default_rng(seed)
    P = draw_params(rng)
    plan = build_plan(rng, P)
    sim = simulate(rng, P, plan)
    meas = sensor(rng, P, sim, plan['t_lift'])
    labels = make_labels(plan, sim)
    return P, plan, sim, meas, labels


def write(out, seed, meas, labels):
    data = np.column_stack([meas['t'], meas['f_t'], meas['f_n'], meas['speed'],
                            meas['in_contact'], meas['s']])
    np.savetxt(os.path.join(out, f'{seed}.csv'), data, delimiter=',',
               header='t,f_t,f_n,speed,in_contact,s', comments='',
               fmt=['%.4f', '%.4f', '%.4f', '%.6f', '%d', '%.6f'])
    with open(os.path.join(out, f'{seed}.labels.csv'), 'w') as fh:
        fh.write('kind,start,end\n')
        for k, a, b in labels:
            fh.write(f'{k},{a:.3f},{b:.3f}\n')


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seeds', nargs=2, type=int, required=True, metavar=('A', 'B'))
    ap.add_argument('--out', required=True)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    for seed in range(args.seeds[0], args.seeds[1]):
        _, _, _, meas, labels = gen_one(seed)
        write(args.out, seed, meas, labels)


if __name__ == '__main__':
    main()
