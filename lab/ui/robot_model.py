"""A TurtleBot3-like robot model (trimesh), sized to the robot's radius.

A burger seen from above: a round stack of dark plates on two side wheels and a front caster,
the LiDAR head on top (a grey turret with a dark window, where the rays start), and a white
arrow on the top plate pointing where the robot heads (+x). The parts are one mesh with
per-face colours, so the scene draws the robot as one node that only its pose moves. The
footprint is exactly the robot's collision disc (its radius): what you see is what collides.
"""

from __future__ import annotations

import numpy as np
import trimesh

from lab.ui.shapes import triangulate

PLATE = (45, 45, 52)
WHEEL = (20, 20, 22)
LIDAR = (150, 150, 158)
WINDOW = (30, 30, 34)
ARROW = (250, 250, 250)
#: Heights of the parts (m): a burger is about 0.19 m tall, LiDAR on top.
PLATE_Z = (0.035, 0.075, 0.115)
LIDAR_Z = 0.125
HEAD_HEIGHT = 0.035
TOP = LIDAR_Z + HEAD_HEIGHT
SCAN_HEIGHT = LIDAR_Z + HEAD_HEIGHT * 0.8  # where the rays leave the head: its window


def _colored(mesh: trimesh.Trimesh, rgb: tuple[int, int, int]) -> trimesh.Trimesh:
    # Vertex colours, not face colours: exporting face colours to GLB (what viser sends)
    # converts them through a scipy sparse matrix, and scipy is no dependency of the lab.
    mesh.visual.vertex_colors = np.tile(
        np.array([*rgb, 255], dtype=np.uint8), (len(mesh.vertices), 1)
    )
    return mesh


def _cylinder(radius: float, height: float, z: float, rgb: tuple[int, int, int]) -> trimesh.Trimesh:
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=40)
    mesh.apply_translation((0.0, 0.0, z + height / 2))
    return _colored(mesh, rgb)


def robot_mesh(radius: float) -> trimesh.Trimesh:
    """The robot model for a robot of ``radius`` (m), heading +x, standing on z = 0."""
    parts = [_cylinder(radius, 0.008, z, PLATE) for z in PLATE_Z]
    parts.append(_cylinder(radius * 0.55, PLATE_Z[-1] - 0.02, 0.02, PLATE))  # the electronics
    wheel_r, wheel_w = min(0.033, radius * 0.35), min(0.018, radius * 0.2)
    for side in (1.0, -1.0):
        wheel = trimesh.creation.cylinder(radius=wheel_r, height=wheel_w, sections=24)
        wheel.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
        wheel.apply_translation((0.0, side * (radius - wheel_w / 2), wheel_r))
        parts.append(_colored(wheel, WHEEL))
    caster = trimesh.creation.icosphere(subdivisions=1, radius=0.012)
    caster.apply_translation((radius * 0.75, 0.0, 0.012))
    parts.append(_colored(caster, WHEEL))
    head_r = min(0.036, radius * 0.4)
    parts.append(_cylinder(head_r, HEAD_HEIGHT * 0.6, LIDAR_Z, LIDAR))
    parts.append(_cylinder(head_r * 0.9, HEAD_HEIGHT * 0.4, LIDAR_Z + HEAD_HEIGHT * 0.6, WINDOW))
    parts.append(_arrow(radius))
    return trimesh.util.concatenate(parts)


def _arrow(radius: float) -> trimesh.Trimesh:
    """A flat white arrow on the top plate, from behind the LiDAR to the front edge."""
    r = radius
    outline = np.array(
        [
            [0.95 * r, 0.0],
            [0.55 * r, 0.3 * r],
            [0.55 * r, 0.12 * r],
            [0.2 * r, 0.12 * r],
            [0.2 * r, -0.12 * r],
            [0.55 * r, -0.12 * r],
            [0.55 * r, -0.3 * r],
        ]
    )
    arrow = trimesh.creation.extrude_triangulation(outline, triangulate(outline), 0.004)
    arrow.apply_translation((0.0, 0.0, PLATE_Z[-1] + 0.008))
    return _colored(arrow, ARROW)
