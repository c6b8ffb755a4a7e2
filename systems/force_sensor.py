"""Force sensor at the cutter: samples the blade force with noise and bias, holds it.

The paper's Task Monitor runs on force-sensor samples at 100 Hz (its window of 130 samples is
1.3 s). This system samples the true force on the blade at a fixed period, adds a constant
bias and Gaussian noise, and holds the result between samples.

The noise is counter-based: sample k uses a generator seeded with (seed, k), so a run is
reproducible for a given seed, does not depend on how often outputs are evaluated, and two
Contexts of one system never share a generator (the counter lives in each Context).
Drake's RandomSource would need a Diagram (RandomSource + Adder + ZeroOrderHold) and its seed
is set per Context through SetRandomState; a single LeafSystem is simpler to test and use.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, EventStatus, LeafSystem


def _vec3(value: float | Sequence[float], name: str) -> np.ndarray:
    v = np.full(3, float(value)) if np.isscalar(value) else np.asarray(value, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be a finite number or 3 finite numbers (N)")
    return v


class ForceSensor(LeafSystem):
    """Sampled, noisy, biased measurement of the force on the cutter blade.

    .. pydrake_system::

        name: ForceSensor
        input_ports:
        - cutter_force_T
        output_ports:
        - wrench_measured

    - cutter_force_T (3): true force on the blade from the MLI, blade-tip frame T (N);
      connect to MliContactPlant's output of the same name.
    - wrench_measured (3): measured force in T (N): the input at the last sample instant
      plus bias plus N(0, σ²) noise per component, held between samples (state output port).
      Forces only; F_t = −x, F_n = +z as for cutter_force_T.

    Before the first sample (taken at t = offset) the output is the bias alone.
    """

    def __init__(
        self,
        *,
        period: float = 0.01,
        sigma: float | Sequence[float] = 0.1,
        bias: float | Sequence[float] = 0.0,
        seed: int = 0,
        offset: float = 0.0,
    ) -> None:
        super().__init__()
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError("period must be > 0 s")
        if not (math.isfinite(offset) and offset >= 0.0):
            raise ValueError("offset must be >= 0 s")
        sig = _vec3(sigma, "sigma")
        if np.any(sig < 0.0):
            raise ValueError("sigma must be >= 0 N")
        if not (isinstance(seed, int | np.integer) and seed >= 0):
            raise ValueError("seed must be a non-negative integer")
        self._period = float(period)
        self._sigma = sig
        self._bias = _vec3(bias, "bias")
        self._seed = int(seed)

        self._force_port = self.DeclareVectorInputPort("cutter_force_T", 3)
        self._sample_state = self.DeclareDiscreteState(self._bias.copy())
        self._count_state = self.DeclareDiscreteState(1)  # samples taken so far
        self._i_sample = int(self._sample_state)
        self._i_count = int(self._count_state)
        self._measured_port = self.DeclareStateOutputPort("wrench_measured",
                                                          self._sample_state)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, float(offset), self._sample)

    def get_cutter_force_T_input_port(self):
        return self._force_port

    def get_wrench_measured_output_port(self):
        return self._measured_port

    @property
    def period(self) -> float:
        return self._period

    @property
    def sigma(self) -> np.ndarray:
        return self._sigma.copy()

    @property
    def bias(self) -> np.ndarray:
        return self._bias.copy()

    def _sample(self, context: Context, discrete_state: DiscreteValues) -> EventStatus:
        k = int(context.get_discrete_state(self._i_count).get_value()[0])
        noise = np.random.default_rng((self._seed, k)).standard_normal(3)
        f = self._force_port.Eval(context)
        discrete_state.set_value(self._i_sample, f + self._bias + self._sigma * noise)
        discrete_state.set_value(self._i_count, [k + 1.0])
        return EventStatus.Succeeded()
