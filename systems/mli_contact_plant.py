"""Contact between the cutter blade and the taped MLI blanket along one seam, as a LeafSystem.

The model (the paper's eq. 1 with a compliant normal, an elasto-plastic bristle and the five
anomaly mechanisms) is `mlicut.systems.mli_contact_law.ContactLaw`, plain Python; its
configuration (`MaterialParams`, `AnomalySpec`, the mechanisms) is
`mlicut.systems.mli_contact_config`. This system wraps the law as `TaskMonitorSystem` wraps
`TaskMonitor`: everything is computed in one periodic unrestricted update per tick, written
into state and read out through state output ports, so that the MultibodyPlant reads the
applied force with no Python callback of its own (docs/drake-style.md: one callback per
tick).

Timing: the update at tick t reads the plant state at t and writes the state this system
holds from t + h on (x[n+1] = f(x[n])); the schedule is evaluated at t + h so that the truth
a logger sees at time T is the schedule at T. The plant's own step at t reads the force
written at t − h: the contact force lags the motion by one tick, which the stiffness and
damping defaults tolerate at 1 ms (checked down to ≈0.3 kg effective cutter mass).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from mlicut.systems.mli_contact_config import (
    MECHANISM_CODES,
    AnomalySpec,
    MaterialParams,
)
from mlicut.systems.mli_contact_law import I_ONSET0, I_PROGRESS, I_TRUTH, ContactLaw
from mlicut.systems.plant_scratch import PlantScratch
from mlicut.systems.seam import Seam
from pydrake.common.value import AbstractValue
from pydrake.math import RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import Context, LeafSystem, State

__all__ = ["MECHANISM_CODES", "AnomalySpec", "ContactLaw", "MaterialParams", "MliContactPlant"]


class MliContactPlant(LeafSystem):
    """Contact force of the taped MLI on the cutter blade, applied to a MultibodyPlant.

    .. pydrake_system::

        name: MliContactPlant
        input_ports:
        - plant_state
        output_ports:
        - externally_applied_forces
        - cutter_force_T
        - tip_state_S
        - cut_progress
        - anomaly_truth

    Input:

    - plant_state (num_multibody_states): [q, v] of the MultibodyPlant, connect to
      plant.get_state_output_port() (rad or m, rad/s or m/s). The cutter's pose X_WB and
      spatial velocity V_WB are computed from it by the plant's kinematics.

    Outputs (state output ports, all written by one periodic unrestricted update, so they
    hold the values computed at the last tick from the inputs at that tick):

    - externally_applied_forces: abstract list of one ExternallyAppliedSpatialForce on the
      cutter body at the blade tip T (p_BoBq_B = p_BT, F_Bq_W in W, N); connect to
      plant.get_applied_spatial_force_input_port().
    - cutter_force_T (3): force on the blade from the MLI, in the blade-tip frame T (N).
      F_t = −f_x (positive opposing motion along +x), F_n = +f_z (positive in compression,
      negative in tension).
    - tip_state_S (6): s, y, z, ṡ, ẏ, ż of the blade tip in seam coordinates (m, m/s).
    - cut_progress (1): furthest distance along the seam cut so far (m).
    - anomaly_truth (2): [scored kind (mlicut.monitor.Condition code), mechanism code
      (MECHANISM_CODES)] of the active anomaly, 0 when none.

    See the module docstring for the model. Parameters are fixed at construction; all that
    changes lives in the Context.
    """

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        cutter_body_index: BodyIndex | int,
        p_BT: Sequence[float],
        R_BT: RotationMatrix | None = None,
        seam: Seam,
        strategy: str = "compression",
        material: MaterialParams | None = None,
        anomalies: Sequence[AnomalySpec] = (),
        seed: int = 0,
        period: float = 0.001,
    ) -> None:
        super().__init__()
        if not isinstance(plant, MultibodyPlant):
            raise ValueError("plant must be a (finalized) MultibodyPlant")
        if not plant.is_finalized():
            raise ValueError("plant must be finalized")
        nb = plant.num_bodies()
        bi = int(cutter_body_index)
        if not 0 < bi < nb:
            raise ValueError(f"cutter_body_index must name a body of the plant (1..{nb - 1})")
        if R_BT is not None and not isinstance(R_BT, RotationMatrix):
            raise ValueError("R_BT must be a pydrake RotationMatrix or None")
        # R_BT as rows, or None for identity (skips a mat-vec per tick).
        rows = None
        if R_BT is not None and not np.allclose(R_BT.matrix(), np.eye(3)):
            rows = tuple(tuple(float(x) for x in row) for row in R_BT.matrix())
        self._law = law = ContactLaw(seam=seam, p_BT=p_BT, R_BT=rows, strategy=strategy,
                                     material=material, anomalies=anomalies, seed=seed,
                                     period=period)
        self._h = law.period
        p = law.p_BT

        # --- Ports and state. ---
        # Input: the plant's state, turned into the cutter pose and velocity by the plant's
        # own C++ kinematics on a scratch plant Context (mlicut.systems.plant_scratch). Measured
        # cheaper than
        # reading the plant's body_poses / body_spatial_velocities lists, which pybind copies
        # into Python whole on every Eval (≈12.6 µs vs ≈7 µs per tick for 12 bodies).
        self._plant = plant
        self._body = plant.get_body(BodyIndex(bi))
        self._plant_state_port = self.DeclareVectorInputPort(
            "plant_state", plant.num_multibody_states())
        self._scratch = PlantScratch(plant)

        # One force object reused across ticks: set_value copies it into the C++ state, so
        # mutating it afterwards cannot affect any Context (it is scratch, not state).
        self._eaf = ExternallyAppliedSpatialForce()
        self._eaf.body_index = BodyIndex(bi)
        self._eaf.p_BoBq_B = np.array(p)
        self._eaf.F_Bq_W = SpatialForce(np.zeros(6))
        self._force_state = self.DeclareAbstractState(AbstractValue.Make([self._eaf]))
        self._force_state_index = int(self._force_state)
        self._zeros3 = np.zeros(3)
        self._force_T_state = self.DeclareDiscreteState(3)
        self._tip_state = self.DeclareDiscreteState(6)
        self._progress_state = self.DeclareDiscreteState(1)
        internal0 = law.initial_state()
        self._truth_state = self.DeclareDiscreteState(np.array(law.truth(internal0[I_TRUTH])))
        self._internal_state = self.DeclareDiscreteState(np.array(internal0))
        # Plain ints for the tick.
        self._i_force_T = int(self._force_T_state)
        self._i_tip = int(self._tip_state)
        self._i_progress = int(self._progress_state)
        self._i_truth = int(self._truth_state)
        self._i_internal = int(self._internal_state)

        self._forces_port = self.DeclareStateOutputPort(
            "externally_applied_forces", self._force_state)
        self._force_T_port = self.DeclareStateOutputPort("cutter_force_T",
                                                         self._force_T_state)
        self._tip_port = self.DeclareStateOutputPort("tip_state_S", self._tip_state)
        self._progress_port = self.DeclareStateOutputPort("cut_progress", self._progress_state)
        self._truth_port = self.DeclareStateOutputPort("anomaly_truth", self._truth_state)

        self.DeclarePeriodicUnrestrictedUpdateEvent(self._h, 0.0, self._update)

    # ------------------------------------------------------------------ accessors
    def get_plant_state_input_port(self):
        return self._plant_state_port

    def get_externally_applied_forces_output_port(self):
        return self._forces_port

    def get_cutter_force_T_output_port(self):
        return self._force_T_port

    def get_tip_state_S_output_port(self):
        return self._tip_port

    def get_cut_progress_output_port(self):
        return self._progress_port

    def get_anomaly_truth_output_port(self):
        return self._truth_port

    @property
    def law(self) -> ContactLaw:
        """The Drake-free contact law this system steps."""
        return self._law

    @property
    def seam(self) -> Seam:
        return self._law.seam

    @property
    def strategy(self) -> str:
        return self._law.strategy

    @property
    def material(self) -> MaterialParams:
        return self._law.material

    @property
    def anomalies(self) -> tuple[AnomalySpec, ...]:
        return self._law.anomalies

    @property
    def period(self) -> float:
        return self._h

    def mu_k(self, s: float) -> float:
        """μ_k of the MLI at distance s along the seam (–), as the model uses it."""
        return self._law.mu_k(s)

    def F_c(self, s: float) -> float:
        """Cutting force F_c of the tape at distance s along the seam (N)."""
        return self._law.F_c(s)

    def anomaly_onset(self, context: Context, i: int) -> float:
        """Onset time of anomaly i (s), +inf while a progress-triggered one has not fired."""
        return float(context.get_discrete_state(self._i_internal).get_value()[I_ONSET0 + i])

    # ------------------------------------------------------------------ the tick
    def _update(self, context: Context, state: State) -> None:
        # Few pydrake calls (each costs ~1 µs): this runs every plant step.
        # The update at time t produces the state at t + h (x[n+1] = f(x[n])), so the
        # schedule is evaluated at t + h: a logger then sees the truth of its own time.
        t = context.get_time() + self._h
        plant, body = self._plant, self._body
        pc = self._scratch.context()  # scratch: q and v written here before every use
        plant.SetPositionsAndVelocities(pc, self._plant_state_port.Eval(context))
        X = plant.EvalBodyPoseInWorld(pc, body).GetAsMatrix34().tolist()
        V = plant.EvalBodySpatialVelocityInWorld(pc, body).get_coeffs().tolist()
        internal = context.get_discrete_state(self._i_internal).get_value().tolist()
        progress0, truth0 = internal[I_PROGRESS], internal[I_TRUTH]
        f_W, f_T, tip = self._law.step(t, X, V, internal)

        dstate = state.get_mutable_discrete_state()
        dstate.set_value(self._i_internal, internal)
        dstate.set_value(self._i_force_T, f_T)
        dstate.set_value(self._i_tip, tip)
        # The scratch State starts as a copy of the current one: rarely-changing groups are
        # written only on change.
        if internal[I_PROGRESS] != progress0:
            dstate.set_value(self._i_progress, [internal[I_PROGRESS]])
        if internal[I_TRUTH] != truth0:
            dstate.set_value(self._i_truth, self._law.truth(internal[I_TRUTH]))
        eaf = self._eaf
        eaf.F_Bq_W = SpatialForce(self._zeros3, f_W)
        state.get_mutable_abstract_state(self._force_state_index).set_value([eaf])
