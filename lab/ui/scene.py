"""The 3D view: arena, floor grid, obstacles, start/goal markers, robot, LiDAR rays, trail, label.

`SceneView` owns every scene node the lab draws, under fixed names (``/world/...`` for what the
editor changes, ``/robot/...`` and ``/rays`` for what playback moves). It draws from world-format
dicts (see lab/ui/shapes.py), so it needs no sim objects. Obstacles, start and goal are
clickable; a click calls ``on_pick`` with the picked item's key (``"obstacle:<i>"``,
``"start"``, ``"goal"``), which the editor turns into a selection.

The LiDAR rays are one line-segments node in the world frame, not a child of the robot: a
frame drawn between two steps places the robot between their poses, and a ray fixed to it
would swing its hit point up to a metre past a wall; drawn from the robot to the points the
scan really hit (`ray_segments`) they start at the robot and end on the walls in every frame.
The robot's pose travels the way the rays' points do, as a prop: the robot is a batched mesh
of one instance (``batched_positions``/``batched_wxyzs``). A page applies a node's pose
(``position``/``wxyz``) in the frame the message arrives but a prop one painted frame later
(through React), so a robot moved by its pose was painted a frame ahead of its rays, which then
started up to ~8 cm behind it (tests/e2e/test_rays_browser.py reads the painted frames).

Nodes are updated in place where possible: moving an obstacle changes its node's pose, only a
changed shape (a new size) re-sends its mesh, and a marker or colour that stays as it was is not
re-sent at all (`_assign`): each assignment is a message every open tab must apply. The caller
batches a frame's updates with ``server.atomic()``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import trimesh
import viser

from lab.sim import DEFAULT_SPEC
from lab.ui.robot_model import SCAN_HEIGHT, robot_mesh
from lab.ui.shapes import (
    OBSTACLE_HEIGHT,
    local_mesh,
    obstacle_pose,
    triangulate,
    yaw_quaternion,
)
from lab.ui.trail import Trail

WALL_THICKNESS = 0.15  # the thesis's Gazebo enclosure
OBSTACLE_COLOR = (120, 130, 150)
SELECTED_COLOR = (255, 170, 30)
WALL_COLOR = (170, 160, 150)
GOAL_COLOR = (40, 200, 90)
START_COLOR = (60, 120, 255)
RAY_NEAR = np.array([230, 40, 40], dtype=np.float32)
RAY_FAR = np.array([40, 190, 90], dtype=np.float32)
LIDAR_HEIGHT = SCAN_HEIGHT
#: Shadows cost a lot in software WebGL (no GPU) and add little to a top-down 2-D world.
NO_SHADOWS = {"cast_shadow": False, "receive_shadow": False}

Pick = Callable[[str], None]


def ray_colors(ranges: np.ndarray, range_min: float, range_max: float) -> np.ndarray:
    """Per-vertex colours [n, 2, 3] uint8 for n beams: red when near, green at max range."""
    t = np.clip((np.asarray(ranges) - range_min) / max(range_max - range_min, 1e-6), 0.0, 1.0)
    rgb = RAY_NEAR[None, :] * (1 - t[:, None]) + RAY_FAR[None, :] * t[:, None]
    return np.repeat(rgb[:, None, :], 2, axis=1).astype(np.uint8)


def ray_segments(
    origin: tuple[float, float],
    scan_pose: tuple[float, float, float],
    ranges: np.ndarray,
    beam_angles: np.ndarray,
) -> np.ndarray:
    """Beam segments [n, 2, 3] in the world frame, from ``origin`` (where the robot is drawn)
    to each beam's hit point as measured from ``scan_pose`` (x, y, yaw: where the robot stood
    when it took the scan). A frame drawn between two steps shows the robot part of the way
    from one pose to the next, but its scan is the last step's: the hit points stay where the
    beams really hit, on the walls and obstacles, and every ray still starts at the robot."""
    x, y, yaw = scan_pose
    angles = np.asarray(beam_angles, dtype=np.float64) + yaw
    ranges = np.asarray(ranges, dtype=np.float64)
    pts = np.empty((len(ranges), 2, 3), dtype=np.float32)
    pts[:, :, 2] = LIDAR_HEIGHT
    pts[:, 0, 0], pts[:, 0, 1] = origin
    pts[:, 1, 0] = x + ranges * np.cos(angles)
    pts[:, 1, 1] = y + ranges * np.sin(angles)
    return pts


class SceneView:
    """Draws a world and a robot into a viser scene and keeps the nodes up to date."""

    def __init__(self, scene: viser.SceneApi, on_pick: Pick | None = None) -> None:
        self._scene = scene
        self._on_pick = on_pick
        self._obstacles: list[viser.MeshHandle] = []
        self._shape_keys: list[Any] = []
        self._arena: tuple[float, float] | None = None
        self._selected: str | None = None
        self.trail = Trail(scene)
        self._rays: viser.LineSegmentsHandle | None = None
        self._rays_visible = True
        self._label: viser.LabelHandle | None = None
        self._robot_radius = 0.0
        self._robot: viser.BatchedGlbHandle | None = None
        scene.set_up_direction("+z")
        self._start = self._marker("start", START_COLOR, _arrow_mesh(0.12))
        self._goal = self._marker("goal", GOAL_COLOR, _disk_mesh(0.3))

    # --- the world -------------------------------------------------------------------------

    def draw_world(self, world: dict[str, Any]) -> None:
        """Bring arena, obstacles and the fixed start/goal markers in line with ``world``."""
        arena = (float(world["arena"]["width"]), float(world["arena"]["height"]))
        if arena != self._arena:
            self._draw_arena(*arena)
        obstacles = world.get("obstacles", [])
        for i, ob in enumerate(obstacles):
            self._draw_obstacle(i, ob)
        for handle in self._obstacles[len(obstacles) :]:
            handle.remove()
        del self._obstacles[len(obstacles) :], self._shape_keys[len(obstacles) :]
        self.set_start(world.get("start"))
        self.set_goal(world.get("goal"))
        self.select(self._selected)

    def _draw_arena(self, width: float, height: float) -> None:
        self._arena = (width, height)
        self._scene.add_grid(
            "/world/floor",
            width=width + 2 * WALL_THICKNESS,
            height=height + 2 * WALL_THICKNESS,
            cell_size=0.25,
            section_size=1.0,
            section_color=(175, 175, 170),
            cell_color=(215, 215, 210),
            plane_color=(245, 245, 240),
            plane_opacity=1.0,
            shadow_opacity=0.0,
            position=(0.0, 0.0, -0.001),
        )
        t, w, h = WALL_THICKNESS, width, height
        walls = [  # (centre x, centre y, size x, size y)
            (0.0, (h + t) / 2, w + 2 * t, t),
            (0.0, -(h + t) / 2, w + 2 * t, t),
            ((w + t) / 2, 0.0, t, h),
            (-(w + t) / 2, 0.0, t, h),
        ]
        for k, (x, y, sx, sy) in enumerate(walls):
            mesh = trimesh.creation.box(extents=(sx, sy, OBSTACLE_HEIGHT))
            self._scene.add_mesh_simple(
                f"/world/walls/{k}",
                mesh.vertices,
                mesh.faces,
                color=WALL_COLOR,
                **NO_SHADOWS,
                position=(x, y, OBSTACLE_HEIGHT / 2),
            )

    def _draw_obstacle(self, i: int, ob: dict[str, Any]) -> None:
        x, y, yaw = obstacle_pose(ob)
        key = _shape_key(ob)
        if i < len(self._obstacles) and self._shape_keys[i] == key:
            handle = self._obstacles[i]
            handle.position = (x, y, 0.0)
            handle.wxyz = yaw_quaternion(yaw)
            return
        mesh = local_mesh(ob)
        handle = self._scene.add_mesh_simple(
            f"/world/obstacles/{i}",
            mesh.vertices,
            mesh.faces,
            color=OBSTACLE_COLOR,
            **NO_SHADOWS,
            position=(x, y, 0.0),
            wxyz=yaw_quaternion(yaw),
        )
        self._clickable(handle, f"obstacle:{i}")
        if i < len(self._obstacles):
            self._obstacles[i], self._shape_keys[i] = handle, key
        else:
            self._obstacles.append(handle)
            self._shape_keys.append(key)

    def move_obstacle(self, i: int, x: float, y: float, yaw: float) -> None:
        """Move obstacle ``i``'s node (moving obstacles during playback; no mesh re-send)."""
        if i < len(self._obstacles):
            self._obstacles[i].position = (x, y, 0.0)
            self._obstacles[i].wxyz = yaw_quaternion(yaw)

    def set_start(self, start: dict[str, float] | None) -> None:
        """Show the start marker at ``start`` (x, y, yaw), or hide it when there is none."""
        _assign(self._start, "visible", start is not None)
        if start is not None:
            _assign(self._start, "position", (start["x"], start["y"], 0.002))
            _assign(self._start, "wxyz", yaw_quaternion(float(start.get("yaw", 0.0))))

    def set_goal(self, goal: dict[str, float] | None, radius: float | None = None) -> None:
        """Show the goal disk at ``goal`` (its radius is the goal tolerance), or hide it."""
        _assign(self._goal, "visible", goal is not None)
        if goal is not None:
            _assign(self._goal, "position", (goal["x"], goal["y"], 0.003))
        if radius is not None:
            _assign(self._goal, "scale", radius / 0.3)

    def select(self, key: str | None) -> None:
        """Highlight the selected obstacle (``"obstacle:<i>"``) and un-highlight the rest."""
        self._selected = key
        for i, handle in enumerate(self._obstacles):
            _assign(handle, "color", SELECTED_COLOR if key == f"obstacle:{i}" else OBSTACLE_COLOR)

    # --- the robot -------------------------------------------------------------------------

    def draw_robot(
        self,
        pose: tuple[float, float, float],
        radius: float,
        ranges: np.ndarray | None = None,
        beam_angles: np.ndarray | None = None,
        range_limits: tuple[float, float] = DEFAULT_SPEC.range_limits,
        scan_pose: tuple[float, float, float] | None = None,
    ) -> None:
        """Place the robot at ``pose`` (x, y, yaw) and draw its rays from ``ranges`` (m), the
        scan taken at ``scan_pose`` (default ``pose``), as `ray_segments`: called inside the
        frame's ``server.atomic()``, robot and rays reach the page together, as props both,
        and the page paints them in the same frame (module docstring)."""
        x, y, yaw = pose
        position = np.array([[x, y, 0.0]], dtype=np.float32)
        wxyz = np.array([yaw_quaternion(yaw)], dtype=np.float32)
        if self._robot is None or radius != self._robot_radius:
            self._robot_radius = radius
            self._robot = self._scene.add_batched_meshes_trimesh(
                "/robot", robot_mesh(radius), wxyz, position, lod="off", **NO_SHADOWS
            )
        else:
            self._robot.batched_positions = position
            self._robot.batched_wxyzs = wxyz
        if ranges is not None and beam_angles is not None:
            points = ray_segments((x, y), scan_pose or pose, ranges, beam_angles)
            colors = ray_colors(ranges, *range_limits)
            if self._rays is None or len(self._rays.points) != len(points):
                self._rays = self._scene.add_line_segments(
                    "/rays",
                    points,
                    colors,
                    thickness=1.5,
                    thickness_units="screen",
                    visible=self._rays_visible,
                )
            else:
                self._rays.points = points
                self._rays.colors = colors

    def set_rays_visible(self, visible: bool) -> None:
        """Show or hide the LiDAR beams."""
        self._rays_visible = visible
        if self._rays is not None:
            self._rays.visible = visible

    @property
    def rays_visible(self) -> bool:
        """Whether the LiDAR beams are drawn."""
        return self._rays_visible

    def trail_reset(self, start: tuple[float, float] | None = None) -> None:
        """Clear the episode's trail (optionally starting it at ``start``)."""
        self.trail.reset(start)

    def trail_add(self, x: float, y: float, send: bool = True) -> None:
        """Extend the trail to (x, y) (lab/ui/trail.py; ``send`` False: only remember it)."""
        self.trail.add(x, y, send)

    def show_outcome(self, text: str | None, at: tuple[float, float] | None = None) -> None:
        """Show ``text`` (the episode's outcome) above ``at``, or remove the label."""
        if self._label is not None:
            self._label.remove()
            self._label = None
        if text is not None and at is not None:
            self._label = self._scene.add_label(
                "/world/outcome", text, position=(at[0], at[1], 0.45), anchor="bottom-center"
            )

    # --- helpers ---------------------------------------------------------------------------

    def _marker(self, key: str, color: tuple[int, int, int], mesh: trimesh.Trimesh) -> Any:
        handle = self._scene.add_mesh_simple(
            f"/world/{key}",
            mesh.vertices,
            mesh.faces,
            color=color,
            opacity=0.8,
            side="double",
            **NO_SHADOWS,
        )
        self._clickable(handle, key)
        return handle

    def _clickable(self, handle: viser.MeshHandle, key: str) -> None:
        if self._on_pick is None:
            return
        on_pick = self._on_pick

        @handle.on_click
        def _(_: viser.SceneNodePointerEvent) -> None:
            on_pick(key)


def _assign(handle: Any, prop: str, value: Any) -> None:
    """Set a node's prop only when it changes: every assignment is a message to every tab,
    and a world redraw or a new episode would otherwise re-send markers that stay put."""
    current = getattr(handle, prop)
    if np.shape(current) != np.shape(value) or not np.array_equal(current, value):
        setattr(handle, prop, value)


def _shape_key(ob: dict[str, Any]) -> tuple:
    """What identifies an obstacle's mesh, pose left out (moving it needs no new mesh)."""
    if ob["kind"] == "segment":
        return (
            "segment",
            round(math.hypot(ob["x2"] - ob["x1"], ob["y2"] - ob["y1"]), 6),
            ob.get("thickness"),
        )
    if ob["kind"] == "polygon":
        pts = np.asarray(ob["points"], dtype=float)
        return ("polygon", tuple(np.round(pts - pts.mean(axis=0), 6).ravel()))
    skip = {"x", "y", "yaw", "velocity"}
    return tuple(sorted((k, v) for k, v in ob.items() if k not in skip))


def _disk_mesh(radius: float) -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=radius, height=0.004, sections=48)


def _arrow_mesh(size: float) -> trimesh.Trimesh:
    """A flat arrowhead pointing along +x (the start pose's heading)."""
    pts = np.array(
        [[size, 0.0], [-size * 0.7, size * 0.6], [-size * 0.3, 0.0], [-size * 0.7, -size * 0.6]]
    )
    return trimesh.creation.extrude_triangulation(pts, triangulate(pts), 0.01)
