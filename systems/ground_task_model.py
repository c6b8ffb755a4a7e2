"""The operator's local task model on the ground: a kinematic copy of the arm (the "ghost")."""

from __future__ import annotations

import numpy as np
from mlicut.systems.plant_scratch import PlantScratch
from mlicut.systems.signals import CMD_P
from pydrake.math import RotationMatrix
from pydrake.multibody.tree import Frame, JacobianWrtVariable
from pydrake.systems.framework import LeafSystem


class GroundTaskModel(LeafSystem):
    """Applies the operator's commands to a kinematic copy of the arm, as in model-based
    telemanipulation: the ghost shows where the real arm will be one uplink delay later.

    .. pydrake_system::

        name: GroundTaskModel
        input_ports:
        - command
        output_ports:
        - ghost_positions

    - command: CMD_SIZE, the operator's command before the uplink (p_WT_des in W, m).
    - ghost_positions: nq of `plant`, joint positions of the ghost arm (rad).

    Each period one damped-least-squares step of differential inverse kinematics moves the
    ghost's blade tip toward the commanded position while holding the orientation R_WT_des.
    `plant` is a finalized MultibodyPlant holding only the arm and tool (not simulated: its
    Context, a PlantScratch, is scratch for the kinematics).
    """

    def __init__(self, plant, tip_frame: Frame, *, q0: np.ndarray, R_WT_des: RotationMatrix,
                 period: float = 0.01, gain: float = 0.5, damping: float = 1e-3) -> None:
        super().__init__()
        self._plant = plant
        self._tip_frame = tip_frame
        self._R_WT_des = R_WT_des
        self._gain = float(gain)
        self._damping = float(damping)
        nq = plant.num_positions()
        self._lower = plant.GetPositionLowerLimits()
        self._upper = plant.GetPositionUpperLimits()
        self._command_port = self.DeclareVectorInputPort("command", 9)
        self._q_index = self.DeclareDiscreteState(np.asarray(q0, dtype=float).reshape(nq))
        self._scratch = PlantScratch(plant)  # written before every use
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._step)
        self._q_port = self.DeclareStateOutputPort("ghost_positions", self._q_index)

    def get_command_input_port(self):
        return self._command_port

    def get_ghost_positions_output_port(self):
        return self._q_port

    def _step(self, context, discrete_state) -> None:
        plant = self._plant
        plant_context = self._scratch.context()
        q = context.get_discrete_state(self._q_index).get_value().copy()
        plant.SetPositions(plant_context, q)
        world = plant.world_frame()
        X_WT = self._tip_frame.CalcPoseInWorld(plant_context)
        p_des = self._command_port.Eval(context)[CMD_P]
        e_p = p_des - X_WT.translation()
        # Orientation error as a rotation vector, in W.
        e_R = (self._R_WT_des @ X_WT.rotation().inverse()).ToAngleAxis()
        e = np.concatenate((e_R.axis() * e_R.angle(), e_p))
        J = plant.CalcJacobianSpatialVelocity(plant_context, JacobianWrtVariable.kQDot,
                                              self._tip_frame, np.zeros(3), world, world)
        JJt = J @ J.T + self._damping * np.eye(6)
        dq = J.T @ np.linalg.solve(JJt, self._gain * e)
        discrete_state.get_mutable_vector(self._q_index).set_value(
            np.clip(q + dq, self._lower, self._upper))
