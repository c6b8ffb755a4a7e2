"""Parameter estimators of the force model F_t = mu |F_n| + F_c (eqs. (1)-(2)).

State is x = [mu, F_c] with a symmetric 2x2 covariance P held as three floats
(p11, p12, p22): numpy on 2-vectors costs about a microsecond per call, the whole update in
plain floats a fraction of that. The regressor is h = [|F_n|, 1].

Two update laws, selected by ``MonitorParams.estimator``:

- ``paper``: recursive least squares with vector forgetting, exactly eqs. (3)-(5):
  K = P h / (h^T P h + 1), x += K (y - h^T x), P = L^-1 (I - K h^T) P L^-1, L = diag(lambda).
  Reading kept as printed: L^-1 multiplies P on both sides, so with equal factors lambda the
  information decays by lambda^2 per update (memory 1/(1 - lambda^2) updates, ~50 for 0.99)
  and the result is exactly weighted least squares with weights lambda^(2(k-i+1)).
  With unequal factors the update is not a least-squares solution of anything, and on some
  data it diverges (see tests/test_monitor_estimators.py: lambda = (0.99, 0.98) on noiseless
  y = 0.5 |F_n| + 4, F_n = 3 + sin(2 pi 0.1 t) at 100 Hz passes 10^3 after ~310 s of
  updates while P stays bounded; equal factors converge).
- ``kalman``: a Kalman filter with a random-walk parameter model, which cannot diverge:
  P- = P + Q, K = P- h / (h^T P- h + R), x += K (y - h^T x),
  P = P- - K (h^T P- h + R) K^T = P- - (P- h)(P- h)^T / (h^T P- h + R).
  Q is diagonal (per-parameter rates, the role the forgetting factors play in the paper),
  derived from them by default (see ``MonitorParams.kalman_q``). Bounded covariance: the
  random walk stops inflating a diagonal entry at ``p_max`` (adding a non-negative
  diagonal keeps P- positive definite), and the measurement update only shrinks P in the
  Loewner order, so every diagonal entry stays <= max(p_max, p0) and |p12| <= sqrt(p11
  p22) up to rounding, which is small while h^T P- h / R is (see kalman_update).

Both functions return the proposed new state; the Task Monitor decides whether to accept it
(it rejects negative or non-finite estimates, keeping the old estimate AND covariance).
The classes below wrap the functions for direct use (tests, benchmarks, studies).
"""

from __future__ import annotations

import math

import numpy as np
from mlicut.monitor.params import MonitorParams

State = tuple[float, float, float, float, float]  # (mu, F_c, p11, p12, p22)


def paper_update(m: float, c: float, p11: float, p12: float, p22: float, h1: float, e: float,
                 g11: float, g12: float, g22: float) -> State:
    """One update of eqs. (3)-(5).

    Args:
        m, c: current estimates mu (-) and F_c (N).
        p11, p12, p22: current covariance entries.
        h1: |F_n| (N), the first regressor entry (the second is 1).
        e: innovation y - h^T x = F_t - (m |F_n| + c) (N).
        g11, g12, g22: 1/lambda_mu^2, 1/(lambda_mu lambda_fc), 1/lambda_fc^2 - the entries
            of L^-1 (.) L^-1 applied to a symmetric matrix.
    """
    ph1 = p11 * h1 + p12  # (P h)_1
    ph2 = p12 * h1 + p22  # (P h)_2
    s = h1 * ph1 + ph2 + 1.0
    k1 = ph1 / s
    k2 = ph2 / s
    # (I - K h^T) P is symmetric: its (1,2) entry p12 - k1 ph2 equals p12 - k2 ph1.
    return (m + k1 * e, c + k2 * e,
            (p11 - k1 * ph1) * g11, (p12 - k1 * ph2) * g12, (p22 - k2 * ph2) * g22)


def kalman_update(m: float, c: float, p11: float, p12: float, p22: float, h1: float, e: float,
                  q1: float, q2: float, r: float, p_max: float) -> State:
    """One predict + update of the random-walk Kalman filter.

    Args:
        m, c, p11, p12, p22, h1, e: as :func:`paper_update`.
        q1, q2: random-walk variances of mu and F_c per update.
        r: measurement-noise variance (N^2), > 0.
        p_max: ceiling on the diagonal of the predicted covariance.
    """
    # Predict: add Q, but never push a diagonal entry past p_max (keeps P bounded when h
    # is not exciting; a non-negative diagonal addition keeps P- positive definite).
    grown = p11 + q1
    if grown <= p_max:
        p11 = grown
    elif p11 < p_max:
        p11 = p_max
    grown = p22 + q2
    if grown <= p_max:
        p22 = grown
    elif p22 < p_max:
        p22 = p_max
    ph1 = p11 * h1 + p12
    ph2 = p12 * h1 + p22
    s = h1 * ph1 + ph2 + r
    k1 = ph1 / s
    k2 = ph2 / s
    # P- - (P- h)(P- h)^T / s, three entries: symmetric by construction (the reason the
    # Joseph form is used for full matrices). Positive definite within rounding while s/r
    # is moderate: by Cauchy-Schwarz each diagonal entry keeps at least r/s of its value and
    # the determinant becomes det(P-) r/s, so the subtraction loses about log10(s/r) of the
    # sixteen digits. With the robust detector's defaults (P <= 100, r >= model_sigma^2 =
    # 0.09 N^2) s/r < 2e6 at |F_n| = 30 N. At settings MonitorParams allows for the kalman
    # estimator (p0 1e6, kalman_r 1e-6, |F_n| near full scale: s/r ~ 1e17) neither form
    # holds: an independent review measured 45 non-positive-definite samples over 20
    # such runs with this form and 11 with the Joseph form. The Joseph form took twice
    # the arithmetic: 0.8 us of the robust detector's 5.8 us per sample (it runs two of
    # these filters), with the same flags on the 600 traces of docs/independent.
    return (m + k1 * e, c + k2 * e, p11 - k1 * ph1, p12 - k1 * ph2, p22 - k2 * ph2)


def kalman_update_holding_mu(m: float, c: float, p11: float, p12: float, p22: float,
                             h1: float, e: float, q1: float, q2: float, r: float,
                             p_max: float) -> State:
    """kalman_update with mu held: a Schmidt-Kalman ("consider") update, in which F_c
    alone learns while mu keeps its value and its uncertainty still enters the gain (same
    arguments as kalman_update).

    With mu's gain set to 0, F_c, P12 and P22 come out exactly as in the full update (the
    cross term P12 - k2 (P h)_1 equals the full update's P12 - k1 (P h)_2, both being
    P12 - (P h)_1 (P h)_2 / s); mu is unchanged and P11 is only predicted, not reduced.
    """
    _, c_new, _, p12_new, p22_new = kalman_update(m, c, p11, p12, p22, h1, e, q1, q2, r,
                                                  p_max)
    grown = p11 + q1  # the prediction step of kalman_update, for P11 alone
    if grown <= p_max:
        p11 = grown
    elif p11 < p_max:
        p11 = p_max
    return (m, c_new, p11, p12_new, p22_new)


class _Estimator:
    """Common state handling of the two estimator wrappers (no throttling, no rejection)."""

    def __init__(self, mu0: float, fc0: float, p0: float) -> None:
        self.m, self.c = float(mu0), float(fc0)
        self.p11, self.p12, self.p22 = float(p0), 0.0, float(p0)

    @property
    def x(self) -> np.ndarray:
        """The estimate [mu, F_c] (-, N)."""
        return np.array([self.m, self.c])

    @property
    def P(self) -> np.ndarray:
        """The 2x2 covariance."""
        return np.array([[self.p11, self.p12], [self.p12, self.p22]])

    def predict(self, f_n: float) -> float:
        """F̂_t = mu |F_n| + F_c (N)."""
        return self.m * abs(f_n) + self.c

    def _apply(self, s: State) -> None:
        self.m, self.c, self.p11, self.p12, self.p22 = s


class PaperRLS(_Estimator):
    """Eqs. (3)-(5) alone: RLS with vector forgetting, every sample accepted."""

    def __init__(self, lambda_mu: float = 0.99, lambda_fc: float = 0.98, mu0: float = 0.56,
                 fc0: float = 4.0, p0: float = 1.0) -> None:
        super().__init__(mu0, fc0, p0)
        self.g = (1.0 / (lambda_mu * lambda_mu), 1.0 / (lambda_mu * lambda_fc),
                  1.0 / (lambda_fc * lambda_fc))

    def update(self, f_n: float, f_t: float) -> None:
        """Update with one measurement (F_n, F_t) in N."""
        h1 = abs(f_n)
        self._apply(paper_update(self.m, self.c, self.p11, self.p12, self.p22, h1,
                                 f_t - (self.m * h1 + self.c), *self.g))


class KalmanEstimator(_Estimator):
    """The bounded random-walk Kalman filter alone, every sample accepted."""

    def __init__(self, q_mu: float, q_fc: float, r: float = 1.0, p_max: float = 100.0,
                 mu0: float = 0.56, fc0: float = 4.0, p0: float = 1.0) -> None:
        super().__init__(mu0, fc0, p0)
        self.q = (float(q_mu), float(q_fc))
        self.r = float(r)
        self.p_max = float(p_max)

    @classmethod
    def from_params(cls, params: MonitorParams) -> KalmanEstimator:
        """The filter with the tuning of ``params`` (kalman_q, kalman_r, kalman_p_max, ...)."""
        q_mu, q_fc = params.kalman_q
        return cls(q_mu, q_fc, params.kalman_r, params.kalman_p_max, params.mu0, params.fc0,
                   params.p0)

    def update(self, f_n: float, f_t: float) -> None:
        """Update with one measurement (F_n, F_t) in N."""
        h1 = abs(f_n)
        self._apply(kalman_update(self.m, self.c, self.p11, self.p12, self.p22, h1,
                                  f_t - (self.m * h1 + self.c), self.q[0], self.q[1], self.r,
                                  self.p_max))


def is_valid_estimate(m: float, c: float) -> bool:
    """The Task Monitor's acceptance test: both estimates finite and non-negative."""
    return m >= 0.0 and c >= 0.0 and math.isfinite(m) and math.isfinite(c)
