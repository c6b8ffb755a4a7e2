"""The contact law's rules that the survivors of the second mutation run left unpinned
(`.ci/mutation systems/mli_contact_law.py` on the final tests of the first round).

As in test_mutants_contact_law.py, a uniform material (μ_k = 0.5, F_c = 4 N, static ratio
1.3, bristle 1e5 N/m, MLI 3e3 N/m) makes every force a hand-computed number; every law is
built inside a test (mutmut credits a test only with the code it runs).
"""

from __future__ import annotations

import numpy as np
import pytest
from mlicut.systems.mli_contact_config import AnomalySpec
from mlicut.systems.mli_contact_law import (
    I_DELTA,
    I_PROGRESS,
    I_SLIDING,
    I_TRUTH,
    _smooth_profile,
)

from tests.test_mutants_contact_law import _law, _ticks


def test_a_flat_profile_stays_flat_instead_of_dividing_zero_by_zero():
    """A one-point profile has zero deviation from its mean: it is returned as zeros (no
    peak to scale by), not 0/0 = NaN."""
    g = _smooth_profile(np.random.default_rng(3), 1, 0.005, 0.05)
    assert g.tolist() == [0.0]


def test_a_wire_met_while_sinking_becomes_the_truth():
    """Sinking is a pile-up mechanism like bunching: a hard obstruction met while the blade
    sinks takes over the truth (index 2), so the campaign counts it as an obstruction."""
    law = _law([AnomalySpec("sinking", start=0.0, duration=10.0, magnitude=1.0),
                AnomalySpec("hard_obstruction", start=0.002, duration=10.0, magnitude=1.0e4)])
    internal = law.initial_state()
    _ticks(law, internal, 1, 0.1)
    assert internal[I_TRUTH] == 1.0  # only the sinking is active at t = 1 ms
    _ticks(law, internal, 2, 0.1, t0=0.001)
    assert internal[I_TRUTH] == 2.0


def test_friction_of_a_shallow_press_below_one_newton_resists_the_motion():
    """Pressed 0.1 mm in (F_n = 3e3 · 1e-4 = 0.3 N) and sliding forward behind the cut front
    (no F_c): the friction is −μ_k·|F_n| = −0.15 N, against the motion, for F_n < 1 N too."""
    law = _law()
    internal = law.initial_state()
    internal[I_PROGRESS] = 0.2  # the front is 0.1 m ahead: no cutting force at s = 0.1 m
    f = _ticks(law, internal, 40, 0.1, z=-1e-4, sd=0.005)[-1]
    assert f[2] == pytest.approx(0.3, rel=1e-12)
    assert f[0] == pytest.approx(-0.5 * 0.3, rel=1e-12)
    assert internal[I_SLIDING] == 1.0


def test_an_obstruction_softer_than_one_newton_per_metre_still_removes_the_static_excess():
    """k_b = 0.5 N/m, 20 mm past it: bar = 0.01 N > 0, so the forward limit is the kinetic
    one plus the barrier, 0.5·3 + 4 + 0.01 = 5.51 N, without the static ratio (1.3·5.5 =
    7.15 N): a bristle loaded to 7 N breaks away and pushes back with 5.51 N."""
    law = _law([AnomalySpec("hard_obstruction", at=0.05, duration=10.0, magnitude=0.5)])
    internal = law.initial_state()
    internal[I_PROGRESS] = 0.05
    internal[I_DELTA] = 7.0e-5  # k_st·δ = 7 N
    (f,) = _ticks(law, internal, 1, 0.07, z=-1e-3, sd=0.0)
    assert internal[I_SLIDING] == 1.0
    assert f[0] == pytest.approx(-(0.5 * 3.0 + 4.0 + 0.5 * 0.02), rel=1e-12)
