"""The kernels take named structures (lab.sim.batch_arrays) of the batch's current arrays."""

from __future__ import annotations

import numpy as np

from lab.sim import NavVecEnv, World
from lab.sim.batch_arrays import Outputs, Scene, Setup
from lab.sim.kernels import OUT_COLLISION, OUT_GOAL, OUT_TIMEOUT


def test_the_tuples_hold_the_arrays_the_batch_owns_after_they_grow() -> None:
    venv = NavVecEnv(2, worlds="empty", reward="geodesic")
    venv.reset(seed=0)
    sim = venv.sim
    small = sim.scene().circles.shape
    venv.set_world(1, World.preset("cluttered"))  # more shapes: the padded arrays grow
    scene = sim.scene()
    assert scene.circles.shape[1] > small[1] or scene.boxes.shape[1] > 0
    for name in Scene._fields:
        assert getattr(scene, name) is getattr(sim, name), name
    for name in Setup._fields:
        assert getattr(sim.setup(), name) is getattr(sim, name), name
    assert Outputs._fields == ("ranges", "obs", "terms", "rewards", "outcomes")


def test_outcome_codes_drive_terminated_and_truncated() -> None:
    venv = NavVecEnv(1, worlds="empty", max_episode_steps=1)
    venv.reset(seed=0)
    _, _, terminated, truncated, infos = venv.step(np.zeros((1, 2), np.float32))
    code = int(venv.sim.outcomes[0])
    assert bool(terminated[0]) == (code in (OUT_GOAL, OUT_COLLISION))
    assert bool(truncated[0]) == (code == OUT_TIMEOUT) and infos["outcome"][0] == "timeout"
