"""A scratch MultibodyPlant Context for kinematics inside a LeafSystem's callback.

The contact plant, the controller and the ghost turn joint positions and velocities into
poses and Jacobians with the plant's own C++ kinematics. That needs a plant Context to write
q and v into. The Context is pure scratch: every caller writes the whole of what it reads
(q, v) before each use and keeps nothing in it after the call, so it carries no state from
one call to the next, nor from one system Context to another. Only two callbacks running at
once could interfere (two Simulators in two threads: a Python callback can be pre-empted
between bytecodes), so there is one scratch Context per thread.

Why not a cache entry (Drake's usual home for scratch): evaluating a cache entry from Python
costs 1.5 µs on a quiet cache and 7–8 µs measured inside the full teleoperated cut, where the
contact plant asks for it every 1 ms step; a thread-local attribute costs ≈0.1 µs.
"""

from __future__ import annotations

import threading

from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context

__all__ = ["PlantScratch"]


class PlantScratch:
    """One default Context of `plant` per thread, made on first use.

    The plant's parameters in it are the plant's defaults; callers write q and v (all of
    them, or all of one model instance whose neighbours they never read) before use.
    """

    def __init__(self, plant: MultibodyPlant) -> None:
        self._plant = plant
        self._local = threading.local()

    def context(self) -> Context:
        """This thread's scratch Context of the plant."""
        try:
            return self._local.context
        except AttributeError:
            self._local.context = self._plant.CreateDefaultContext()
            return self._local.context
