"""The kernels take named structures (lab.sim.batch_arrays) of the batch's current arrays."""

from __future__ import annotations

import inspect
import math
import re
from pathlib import Path

import numpy as np

from lab.sim import Arena, Circle, NavVecEnv, World
from lab.sim.batch_arrays import Beams, Outputs, Scene, Setup, Shapes
from lab.sim.batch_kernels import env_shapes, lidar_beams
from lab.sim.geometry import compile_world
from lab.sim.kernels import (
    CIRC_R,
    CIRC_X,
    OUT_COLLISION,
    OUT_GOAL,
    OUT_TIMEOUT,
    cast_beams,
    clearance_at,
    clearance_points,
    first_free,
)

SIM = Path(__file__).resolve().parents[2] / "lab" / "sim"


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


def test_the_geometry_kernels_take_shapes_and_beams() -> None:
    """cast_beams / clearance_at (and their callers) read one env's obstacles as a Shapes and
    the LiDAR as a Beams, not as a dozen positional arrays and counts."""
    params = {f: list(inspect.signature(f.py_func).parameters) for f in (cast_beams, clearance_at)}
    assert params[cast_beams] == ["px", "py", "yaw", "sh", "beams", "scratch"]
    assert params[clearance_at] == ["px", "py", "sh"]
    assert "sh" in inspect.signature(clearance_points.py_func).parameters
    assert "sh" in inspect.signature(first_free.py_func).parameters
    world = World(arena=Arena(4.0, 4.0), obstacles=[Circle(x=1.0, y=0.0, radius=0.25)])
    shapes = Shapes.of(compile_world(world))
    assert shapes.circles[0, CIRC_X] == 1.0 and shapes.circles[0, CIRC_R] == 0.25
    assert (shapes.nc, shapes.nb, shapes.ns, shapes.hw, shapes.hh) == (1, 0, 0, 2.0, 2.0)
    ahead = Beams(np.ones(1), np.zeros(1), 0.0, 2.0 * math.pi, True, 3.0)
    scratch = np.empty((3, 1))
    assert cast_beams(0.0, 0.0, 0.0, shapes, ahead, scratch) == scratch[2, 0] == 0.75
    assert clearance_at(0.0, 0.0, shapes) == (0.75, 0.75)
    hidden = shapes._replace(nc=0)  # rows past the count are padding: not there
    assert cast_beams(0.0, 0.0, 0.0, hidden, ahead, scratch) == 2.0  # the wall at x = 2
    assert clearance_at(0.0, 0.0, hidden)[0] == 2.0
    short = ahead._replace(rmax=0.5)
    assert cast_beams(0.0, 0.0, 0.0, hidden, short, scratch) == 0.5


def test_a_scene_row_and_the_setup_give_the_same_shapes_and_beams() -> None:
    venv = NavVecEnv(2, worlds=["empty", "cluttered"], lidar_beams=12)
    venv.reset(seed=0)
    sim = venv.sim
    row = env_shapes(sim.scene(), 1)
    compiled = Shapes.of(compile_world(World.preset("cluttered")))
    assert (row.nc, row.nb, row.ns, row.hw, row.hh) == tuple(compiled[4:])
    np.testing.assert_array_equal(row.circles[: row.nc], compiled.circles)
    np.testing.assert_array_equal(row.segs[: row.ns], compiled.segs)
    beams = lidar_beams(sim.setup())
    np.testing.assert_array_equal(beams.cos_a, sim.cos_a)
    assert beams.full and beams.rmax == venv.nav_spec.lidar_range[1]


def test_kernels_read_columns_by_name() -> None:
    """No bare column index into a shape, state, count or arena array in the kernels."""
    bare = re.compile(r"\b(circles|boxes|segs|counts|arena|state|bodies|grid)\[[^]]*, \d\]")
    for name in ("kernels.py", "batch_kernels.py", "movers.py"):
        found = bare.findall((SIM / name).read_text())
        assert not found, (name, found)
