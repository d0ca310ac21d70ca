"""The robot model: a TurtleBot3-like burger whose footprint is the robot's collision disc,
with its LiDAR head on top and an arrow that says where it heads."""

from __future__ import annotations

import numpy as np
import pytest

from lab.ui.robot_model import ARROW, LIDAR, SCAN_HEIGHT, TOP, WHEEL, robot_mesh


def faces_of(mesh, rgb: tuple[int, int, int]) -> np.ndarray:
    """The vertices of the faces drawn in colour ``rgb``."""
    colors = mesh.visual.face_colors[:, :3]
    return mesh.vertices[mesh.faces[(colors == rgb).all(axis=1)]].reshape(-1, 3)


@pytest.mark.parametrize("radius", [0.105, 0.19])  # burger, waffle_pi
def test_the_model_is_the_robots_size_with_head_wheels_and_heading(radius: float) -> None:
    mesh = robot_mesh(radius)
    lo, hi = mesh.bounds
    assert hi[:2] - lo[:2] == pytest.approx([2 * radius] * 2, rel=0.01)  # the collision disc
    assert lo[2] == pytest.approx(0.0, abs=1e-6) and hi[2] == pytest.approx(TOP)
    head = faces_of(mesh, LIDAR)
    assert len(head) and np.abs(head[:, :2]).max() < radius / 2  # centred on top
    assert head[:, 2].min() < SCAN_HEIGHT < TOP
    wheels = faces_of(mesh, WHEEL)
    assert wheels[:, 1].max() > 0.8 * radius and wheels[:, 1].min() < -0.8 * radius
    arrow = faces_of(mesh, ARROW)
    tip = arrow[arrow[:, 0].argmax()]
    assert tip[0] > 0.9 * radius and abs(tip[1]) < 1e-9  # points along +x, the heading


def test_the_robot_mesh_exports_to_glb_without_scipy() -> None:
    """viser sends trimesh meshes as GLB; face colours would go through scipy there, which an
    installed lab does not have (the wheel check's `lab serve` crashed on it)."""
    import subprocess
    import sys

    code = (
        "import io, sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] == 'scipy':\n"
        "            raise ImportError('scipy is not installed')\n"
        "sys.meta_path.insert(0, Block())\n"
        "from lab.ui.robot_model import robot_mesh\n"
        "buf = io.BytesIO()\n"
        "robot_mesh(0.105).export(buf, file_type='glb')\n"
        "assert len(buf.getvalue()) > 1000\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
