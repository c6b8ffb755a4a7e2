"""ContactLaw without Drake: the contact law's forces against the model's own equations."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest
from mlicut.monitor import Condition
from mlicut.systems.mli_contact_config import MECHANISM_CODES, AnomalySpec, MaterialParams
from mlicut.systems.mli_contact_law import I_PROGRESS, ContactLaw
from mlicut.systems.seam import Seam

SEAM = Seam("test", (0.0, 0.0, 0.0), (0.3, 0.0, 0.0), (0.0, 0.0, 1.0))  # seam = world x


def _pose(s: float, y: float = 0.0, z: float = 0.0) -> list[list[float]]:
    """X_WB rows of an unrotated cutter whose origin (= blade tip, p_BT = 0) is at (s, y, z)."""
    return [[1.0, 0.0, 0.0, s], [0.0, 1.0, 0.0, y], [0.0, 0.0, 1.0, z]]


def _run(law: ContactLaw, ticks: int, s: float, z: float, v: float, t0: float = 0.0):
    """Step the law `ticks` times with the blade held at (s, 0, z) moving at v along the seam."""
    internal = law.initial_state()
    out = None
    for k in range(ticks):
        out = law.step(t0 + (k + 1) * law.period, _pose(s, 0.0, z), [0, 0, 0, v, 0, 0],
                       internal)
    return out, internal


def test_steady_cutting_force_is_eq_1():
    """Sliding forward 1 mm deep: F_n = k_n·1 mm and F_t = μ_k(s)·F_n + F_c(s) (eq. 1)."""
    mat = MaterialParams()
    law = ContactLaw(seam=SEAM, material=mat, seed=3)
    (f_W, f_T, tip), internal = _run(law, 200, s=0.1, z=-1e-3, v=0.005)
    f_n = mat.normal_stiffness * 1e-3
    assert f_T[2] == pytest.approx(f_n, rel=1e-12)
    assert -f_T[0] == pytest.approx(law.mu_k(0.1) * f_n + law.F_c(0.1), rel=1e-12)
    assert f_W == f_T  # unrotated cutter: T = B = W
    assert tip == [0.1, 0.0, -1e-3, 0.005, 0.0, 0.0]
    assert internal[I_PROGRESS] == pytest.approx(0.1)


def test_above_the_surface_no_force_and_no_progress():
    law = ContactLaw(seam=SEAM)
    (f_W, f_T, _), internal = _run(law, 50, s=0.1, z=2e-3, v=0.005)
    assert f_W == [0.0, 0.0, 0.0] and f_T == [0.0, 0.0, 0.0]
    assert internal[I_PROGRESS] == 0.0


def test_progress_triggered_bunching_adds_its_magnitude_and_sets_the_truth():
    mat = MaterialParams()
    spec = AnomalySpec("bunching", at=0.05, duration=1.0, magnitude=2.5)
    law = ContactLaw(seam=SEAM, material=mat, anomalies=[spec], seed=1)
    internal = law.initial_state()
    assert law.truth(internal[4]) == [0.0, 0.0]
    for k in range(300):  # sliding at s = 0.06: the front passes 0.05, the anomaly fires
        _, f_T, _ = law.step((k + 1) * 1e-3, _pose(0.06, 0.0, -1e-3), [0, 0, 0, 0.005, 0, 0],
                             internal)
    f_n = mat.normal_stiffness * 1e-3
    assert -f_T[0] == pytest.approx(law.mu_k(0.06) * f_n + law.F_c(0.06) + 2.5, rel=1e-12)
    assert law.truth(internal[4]) == [float(Condition.BUNCHING),
                                      float(MECHANISM_CODES["bunching"])]


def test_tearing_removes_the_cutting_force():
    mat = MaterialParams()
    law = ContactLaw(seam=SEAM, material=mat, seed=2,
                     anomalies=[AnomalySpec("tearing", start=0.0, duration=10.0)])
    (_, f_T, _), internal = _run(law, 200, s=0.1, z=-1e-3, v=0.005)
    assert -f_T[0] == pytest.approx(law.mu_k(0.1) * mat.normal_stiffness * 1e-3, rel=1e-12)
    assert internal[I_PROGRESS] == 0.0  # tearing is not cutting
    assert law.truth(internal[4])[0] == float(Condition.TEARING)


def test_static_friction_holds_a_resting_blade():
    """At rest the bristle carries up to static_ratio × the kinetic limit, here none: a
    resting blade pressed in has F_t = 0 and stays stuck."""
    law = ContactLaw(seam=SEAM)
    (_, f_T, _), internal = _run(law, 100, s=0.1, z=-1e-3, v=0.0)
    assert f_T[0] == 0.0 and internal[2] == 0.0 and math.isfinite(f_T[2])


def test_the_law_and_its_config_import_no_drake():
    code = ("import sys, mlicut.systems.mli_contact_law, mlicut.systems.operator_plan, "
            "mlicut.diagrams.scenario; print(any(m.startswith('pydrake') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_a_wire_met_during_a_pile_up_is_the_truth_while_it_lasts():
    """A gradual pile-up from 50 mm and a wire at 55 mm met while it is still active (campaign
    seed 5, trial 11: the truth showed the pile-up only, and the wire vanished from the count
    of hard obstructions). While both are active the truth's mechanism is the wire's, the
    scored kind BUNCHING either way; before and after, the pile-up's."""
    pile = AnomalySpec("bunching", at=0.05, duration=10.0, magnitude=2.0, onset="gradual",
                       ramp=8.0)
    wire = AnomalySpec("hard_obstruction", at=0.055, duration=0.5)
    law = ContactLaw(seam=SEAM, anomalies=[pile, wire], seed=1)
    internal = law.initial_state()
    seen = []
    for k in range(4000):  # the blade pressed in, moving at 5 mm/s from s = 45 mm
        t = (k + 1) * 1e-3
        s = 0.045 + 0.005 * t
        law.step(t, _pose(s, 0.0, -1e-3), [0, 0, 0, 0.005, 0, 0], internal)
        seen.append((round(t, 3), law.truth(internal[4])))
    bunch = float(Condition.BUNCHING)
    hard = float(MECHANISM_CODES["hard_obstruction"])
    pile_code = float(MECHANISM_CODES["bunching"])
    by_t = dict(seen)
    assert by_t[0.9] == [0.0, 0.0]  # s = 49.5 mm: nothing yet
    assert by_t[1.5] == [bunch, pile_code]  # s = 52.5 mm: the pile-up, the wire not yet
    wire_on = [t for t, v in seen if v == [bunch, hard]]
    assert wire_on and max(wire_on) - min(wire_on) == pytest.approx(0.5, abs=2e-3)
    assert by_t[round(max(wire_on) + 0.01, 3)] == [bunch, pile_code]
