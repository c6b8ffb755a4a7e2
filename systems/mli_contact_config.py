"""What the contact plant is configured with, without Drake: the anomaly mechanisms, their
mapping to the monitor's scored kinds, `AnomalySpec` and `MaterialParams`.

A scenario file's ``[material]`` and ``[[anomaly]]`` tables load straight into these classes
(`mlicut.monitor.config` reads the limits declared on their fields); the contact plant
(`mlicut.systems.mli_contact_plant`) and its pure law (`mlicut.systems.mli_contact_law`) use
them as they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from mlicut.monitor.conditions import Condition
from mlicut.monitor.config import check_fields, param

STRATEGIES = ("compression", "tension")  # blade pushed onto the MLI, or hooked under the tape
ONSETS = ("sudden", "gradual")
# The five anomaly mechanisms of the paper's Fig. 5 and Section I, with the scored kind
# (the paper's three categories, the monitor's Condition) each shows as.
SCORED_KIND: dict[str, Condition] = {
    "bunching": Condition.BUNCHING,
    "sinking": Condition.BUNCHING,
    "hard_obstruction": Condition.BUNCHING,
    "tearing": Condition.TEARING,
    "slipping": Condition.SLIDING,
}
MECHANISMS: tuple[str, ...] = tuple(SCORED_KIND)
# Mechanism codes (second entry of the plant's `anomaly_truth`, the log's truth_mechanism).
MECHANISM_CODES: dict[str, int] = {"none": 0} | {m: i for i, m in enumerate(MECHANISMS, 1)}
MECHANISM_OF_CODE: dict[int, str] = {v: k for k, v in MECHANISM_CODES.items()}
# Default magnitude of each mechanism, in its unit (see AnomalySpec).
DEFAULT_MAGNITUDE = {"bunching": 4.0, "sinking": 4.0, "hard_obstruction": 5.0e4,
                     "tearing": 0.7, "slipping": 1.0}
MAX_BARRIER_STIFFNESS = 1.0e5  # N/m; penalty contact stiffer than this diverges at 1 ms
# Upper bounds of a scenario's [material] and [[anomaly]] values: far beyond anything
# physical for taped MLI and the arm, low enough that no value within them overflows the
# model or makes a run that never ends.
MAX_MU = 3.0  # friction coefficient (-); the paper's MLI: 0.25-0.8
MAX_FORCE = 100.0  # N: cutting force, its variation, an anomaly's added resistance (paper 2-6 N)
MAX_LENGTH = 10.0  # m along the seam, as the scenario's cut start and length
MAX_TIME = 3600.0  # s, as the scenario's duration
# The material profile is tabulated every correlation_length / 10 along the seam: 1 mm
# (a blade's width) keeps the table small; 1e-12 m asked for 3e12 entries (MemoryError).
MIN_CORRELATION_LENGTH = 1.0e-3  # m


def _const(default: float, unit: str, **limits: float) -> float:
    """A model constant: checked, but not part of a scenario file's [material] table."""
    return param(default, unit=unit, file=False, **limits)


@dataclass(frozen=True)
class MaterialParams:
    """Material of the taped MLI and of its contact with the blade. SI units.

    Attributes:
        mu_k_mean: mean kinetic friction coefficient μ_k (–, 0–3); the paper reports
            0.25–0.8.
        mu_k_amplitude: largest deviation of μ_k from its mean along the seam (–, 0–3).
        F_c_mean: mean cutting force F_c (N, 0–100); the paper reports 2–6 N.
        F_c_amplitude: largest deviation of F_c from its mean along the seam (N, 0–100).
        correlation_length: length over which μ_k and F_c vary along the seam (m,
            1 mm–10 m).
        static_ratio: breakaway force / kinetic force at rest (–, ≥ 1).
        stick_velocity: a sliding blade sticks again once its bristle is no longer
            saturated and it moves slower than this (m/s).
        stick_stiffness: bristle (pre-sliding) stiffness along the seam (N/m). Stuck, the
            blade creeps at (dF/dt)/stick_stiffness while the push on it changes: at the
            ≈ 10–30 N/s at which the controller builds up force at a cutting start that is
            0.1–0.3 mm/s, and it moves breakaway/stick_stiffness ≈ 0.07 mm before it breaks
            away, well below a 1 mm/s motion threshold (a 2e4 N/m bristle crept 0.36 mm at
            over 1 mm/s, which reads as cutting motion with F_t far below μ_k|F_n| + F_c).
            1e5 N/m is the stiffest the one-tick force lag allows at 1 ms.
        stick_damping: bristle damping (N·s/m). The contact force lags the motion by one
            tick, so this damping acts on a past velocity: stable only while
            stick_damping·h/m stays well below 1, m the blade's mass along the seam (the
            arm's own damping, the controller's kd_plane, adds to it). At 150 N·s/m the
            blade chattered at ±25 mm/s wherever the WAM's mass along the seam is below
            ≈ 0.15 kg (the right seam: every campaign trial there read as false SLIDING or
            TEARING from the first millimetre). At 80 the WAM still chattered at 250 Hz
            along the right seam (apparent mass 0.20 kg along the cut, against 0.24–0.55 kg
            on the left seam and 0.37 kg on the top one), ṡ swinging ±40 mm/s every 2 ms,
            in 19 of 22 right-seam trials (none elsewhere) of
            evaluation seeds 9, 12 and 13, so that the monitor aborted every resume of two
            of them. 20 keeps stick_damping·h/m at 0.1 there; the arm's own damping and
            the controller's kd_plane keep the stuck bristle from ringing.
        normal_stiffness: MLI normal stiffness (N/m); soft: 3 N presses ≈ 1 mm.
        normal_damping: MLI normal damping (N·s/m).
        tape_stiffness: pull-back stiffness of the tape over the hooked blade, tension
            strategy (N/m).
        tape_damping: damping of that pull-back (N·s/m).
        tape_release_height: height above the surface where the hooked blade slips off the
            tape, tension strategy (m).
        lateral_stiffness: stiffness of the cut slot holding the blade laterally (N/m).
        lateral_damping: damping of the slot (N·s/m).
        surface_margin: extent of the MLI surface before the seam start and past its end (m).
        surface_half_width: half-width of the MLI surface across the seam (m).
        cut_front_tolerance: F_c acts within this distance behind the cut front (m).
        obstruction_height: height of a hard obstruction above the surface (m).
        obstruction_gap: distance ahead of the blade where a time-triggered obstruction
            appears (m).
        obstruction_damping: damping of the obstruction barrier (N·s/m).
        sink_softening: fraction of the normal stiffness lost at full sinking (0–1).
        sink_reference_depth: depth at which sinking adds its magnitude (m).
    """

    mu_k_mean: float = param(0.5, key="mu", unit="-", gt=0.0, hi=MAX_MU)
    F_c_mean: float = param(4.0, key="fc", unit="N", lo=0.0, hi=MAX_FORCE)
    mu_k_amplitude: float = param(0.15, key="mu_variation", unit="-", lo=0.0, hi=MAX_MU)
    F_c_amplitude: float = param(1.0, key="fc_variation", unit="N", lo=0.0, hi=MAX_FORCE)
    correlation_length: float = param(0.05, unit="m", lo=MIN_CORRELATION_LENGTH,
                                      hi=MAX_LENGTH)
    static_ratio: float = _const(1.3, "-", lo=1.0)
    stick_velocity: float = _const(1.0e-3, "m/s", gt=0.0)
    stick_stiffness: float = _const(1.0e5, "N/m", gt=0.0, hi=MAX_BARRIER_STIFFNESS)
    stick_damping: float = _const(20.0, "N*s/m", lo=0.0)
    normal_stiffness: float = _const(3.0e3, "N/m", gt=0.0, hi=MAX_BARRIER_STIFFNESS)
    normal_damping: float = _const(30.0, "N*s/m", lo=0.0)
    tape_stiffness: float = _const(1.5e3, "N/m", gt=0.0, hi=MAX_BARRIER_STIFFNESS)
    tape_damping: float = _const(20.0, "N*s/m", lo=0.0)
    tape_release_height: float = _const(0.015, "m", gt=0.0)
    lateral_stiffness: float = _const(2.0e3, "N/m", lo=0.0, hi=MAX_BARRIER_STIFFNESS)
    lateral_damping: float = _const(20.0, "N*s/m", lo=0.0)
    surface_margin: float = _const(0.03, "m", lo=0.0)
    surface_half_width: float = _const(0.05, "m", gt=0.0)
    cut_front_tolerance: float = _const(5.0e-4, "m", lo=0.0)
    obstruction_height: float = _const(0.005, "m", gt=0.0)
    obstruction_gap: float = _const(5.0e-4, "m", lo=0.0)
    obstruction_damping: float = _const(100.0, "N*s/m", lo=0.0)
    sink_softening: float = _const(0.5, "-", lo=0.0, lt=1.0)
    sink_reference_depth: float = _const(1.0e-3, "m", gt=0.0)

    def __post_init__(self) -> None:
        check_fields(self)
        if not self.mu_k_mean - self.mu_k_amplitude > 0.0:
            raise ValueError("MaterialParams.mu_k_amplitude must be < mu_k_mean (μ_k > 0)")
        if self.F_c_mean - self.F_c_amplitude < 0.0:
            raise ValueError("MaterialParams.F_c_amplitude must be <= F_c_mean (F_c >= 0)")


@dataclass(frozen=True)
class AnomalySpec:
    """One scheduled anomaly.

    Attributes:
        kind: "bunching" | "sinking" | "hard_obstruction" | "tearing" | "slipping".
        start: onset time (s, 0-3600); exactly one of `start` and `at` is given.
        at: onset when the cut progress reaches this distance along the seam (m, 0-10).
        duration: how long it lasts from onset (s, > 0, at most 3600).
        magnitude: kind-specific, None for the kind's default:
            bunching — extra resistance at full onset (N, default 4, at most 100);
            sinking — extra resistance at `sink_reference_depth` (N, default 4, at most
            100);
            hard_obstruction — barrier stiffness (N/m, default 5e4, at most 1e5);
            tearing — fraction of the tape's tension lost (0–1, default 0.7);
            slipping — fraction of F_c lost (0–1, default 1).
        onset: "sudden" (full at once) or "gradual" (linear over `ramp`).
        ramp: rise time of a gradual onset (s, > 0 if gradual, at most 3600).
    """

    kind: str = param(choices=MECHANISMS)
    start: float | None = param(None, unit="s", lo=0.0, hi=MAX_TIME)
    at: float | None = param(None, unit="m", lo=0.0, hi=MAX_LENGTH)
    duration: float = param(3.0, unit="s", gt=0.0, hi=MAX_TIME)
    # The largest any kind allows; each kind's own bound is checked in __post_init__.
    magnitude: float | None = param(None, lo=0.0, hi=MAX_BARRIER_STIFFNESS)
    onset: str = param("sudden", choices=ONSETS)
    ramp: float = param(0.0, unit="s", lo=0.0, hi=MAX_TIME)
    magnitude_value: float = field(init=False)

    def __post_init__(self) -> None:
        check_fields(self)
        if (self.start is None) == (self.at is None):
            # Worded for a file's [[anomaly]] table, which the loader names before it.
            raise ValueError("give exactly one of start (s) or at (m along the seam)")
        if self.onset == "gradual" and not self.ramp > 0.0:
            raise ValueError("AnomalySpec.ramp must be > 0 s for a gradual onset")
        m = DEFAULT_MAGNITUDE[self.kind] if self.magnitude is None else float(self.magnitude)
        if not (math.isfinite(m) and m >= 0.0):
            raise ValueError("AnomalySpec.magnitude must be finite and >= 0")
        if self.kind in ("tearing", "slipping") and m > 1.0:
            raise ValueError(f"AnomalySpec.magnitude of {self.kind} is a fraction in [0, 1]")
        if self.kind == "hard_obstruction" and m > MAX_BARRIER_STIFFNESS:
            raise ValueError("AnomalySpec.magnitude of hard_obstruction (N/m) must be <= 1e5")
        if self.kind in ("bunching", "sinking") and m > MAX_FORCE:
            raise ValueError(f"AnomalySpec.magnitude of {self.kind} (N) must be <= "
                             f"{MAX_FORCE:g}")
        object.__setattr__(self, "magnitude_value", m)

    @property
    def scored_kind(self) -> Condition:
        """The kind the monitor should report for this anomaly."""
        return SCORED_KIND[self.kind]
