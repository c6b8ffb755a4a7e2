"""PlantScratch: one scratch plant Context per thread, and callers sharing it across system
Contexts and threads see exactly what they would see alone."""

from __future__ import annotations

import threading

from mlicut.systems.plant_scratch import PlantScratch
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RevoluteJoint, SpatialInertia


def _pendulum() -> MultibodyPlant:
    plant = MultibodyPlant(0.0)
    body = plant.AddRigidBody("link", SpatialInertia.SolidSphereWithMass(1.0, 0.1))
    plant.AddJoint(RevoluteJoint("pin", plant.world_frame(), body.body_frame(), [0, 1, 0]))
    plant.Finalize()
    return plant


def test_the_same_context_in_a_thread_and_another_in_each_other_thread():
    plant = _pendulum()
    scratch = PlantScratch(plant)
    mine = scratch.context()
    assert scratch.context() is mine
    theirs = []
    threads = [threading.Thread(target=lambda: theirs.append(scratch.context()))
               for _ in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert len(theirs) == 2
    assert theirs[0] is not mine and theirs[1] is not mine and theirs[0] is not theirs[1]
    # Each is a default Context of this plant.
    for c in (mine, *theirs):
        assert c.get_time() == 0.0
        assert plant.GetPositions(c).tolist() == [0.0]


def test_threads_writing_the_scratch_concurrently_read_their_own_kinematics():
    """Four threads set q and read the pose back, many times over with the interpreter
    switching threads as often as it can: a shared Context would hand one thread another's
    q (the oracle is the pose computed alone, on a Context of its own)."""
    import sys

    plant = _pendulum()
    body = plant.GetBodyByName("link")
    alone = plant.CreateDefaultContext()

    def cos_q(c, q):
        plant.SetPositions(c, [q])
        return plant.EvalBodyPoseInWorld(c, body).rotation().matrix()[0, 0]

    angles = [0.1 * (k + 1) for k in range(4)]
    expected = [cos_q(alone, q) for q in angles]
    scratch = PlantScratch(plant)
    bad = []

    def worker(k):
        for _ in range(300):
            c = scratch.context()
            plant.SetPositions(c, [angles[k]])
            if plant.EvalBodyPoseInWorld(c, body).rotation().matrix()[0, 0] != expected[k]:
                bad.append(k)

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=worker, args=(k,)) for k in range(4)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    finally:
        sys.setswitchinterval(old)
    assert bad == []
