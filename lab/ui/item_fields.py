"""The numbers of the selected item: x, y and yaw, a wall's length, an obstacle's sizes.

Typed values edit the world like a drag does (through the `WorldDoc`, one undo step each), with
the same bounds (lab/ui/bounds.py): the start and the goal keep the driving robot inside the
walls, a fixed obstacle its pose point, a moving one its whole extent. A value outside them is
refused with the field's allowed range, and nothing changes. Yaw is in degrees, for the start,
boxes and walls (a circle has none; a polygon and the goal have no yaw of their own).

**No growing through the outer wall.** A size or length that would make a fixed obstacle reach
further past the walls than it already does is refused, naming the largest value that fits
there (the world format allows it, since nothing drives outside, but an obstacle grown through
the wall is never what the user meant); shrinking is always allowed. A moving obstacle must stay
wholly inside anyway (lab.sim refuses it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import viser

from lab.sim import extent, obstacle_from_dict
from lab.ui.bounds import LARGEST_ROBOT_RADIUS, clamp_obstacle, half_sizes
from lab.ui.notify import guarded
from lab.ui.shapes import obstacle_pose
from lab.ui.world_doc import WorldDoc

SIZE_FIELDS = ("radius", "width", "height", "thickness")
LABELS = {"x": "X (m)", "y": "Y (m)", "yaw": "Yaw (°)"}
_EPS = 1e-6
_BISECT = 40
_FAR = 1e6


def overshoot(arena: dict[str, Any], ob: dict[str, Any]) -> float:
    """How far (m) obstacle ``ob`` reaches past the outer walls (0 when wholly inside)."""
    x0, y0, x1, y1 = extent(obstacle_from_dict(ob, "obstacle"))
    hw, hh = half_sizes(arena)
    return max(0.0, -hw - x0, x1 - hw, -hh - y0, y1 - hh)


def with_length(ob: dict[str, Any], length: float) -> dict[str, Any]:
    """A wall segment ``ob`` of ``length`` m about the same midpoint, in the same direction."""
    x, y, yaw = obstacle_pose(ob)
    dx, dy = math.cos(yaw) * length / 2, math.sin(yaw) * length / 2
    return ob | {"x1": x - dx, "y1": y - dy, "x2": x + dx, "y2": y + dy}


def segment_length(ob: dict[str, Any]) -> float:
    return math.hypot(ob["x2"] - ob["x1"], ob["y2"] - ob["y1"])


def largest_fit(
    arena: dict[str, Any], ob: dict[str, Any], resize: Callable[[float], dict[str, Any]], now: float
) -> float:
    """The largest size between ``now`` and growing further for which ``resize(size)`` reaches
    no further past the walls than ``ob`` does now (bisection; sizes grow the extent)."""
    allowed = overshoot(arena, ob) + _EPS
    lo, hi = now, now + max(float(arena["width"]), float(arena["height"]))
    for _ in range(_BISECT):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if overshoot(arena, resize(mid)) <= allowed else (lo, mid)
    return lo


class ItemFields:
    """The number fields of the selection; `show` fills them for an item (or hides them)."""

    def __init__(
        self,
        server: viser.ViserServer,
        doc: WorldDoc,
        robot_radius: Callable[[], float] | None = None,
    ) -> None:
        self._doc = doc
        self._robot_radius = robot_radius
        self.key: str | None = None
        self._syncing = False
        gui = server.gui
        self.pose_inputs = {
            name: gui.add_number(label, 0.0, step=1.0 if name == "yaw" else 0.01, visible=False)
            for name, label in LABELS.items()
        }
        self.length_input = gui.add_number("Length (m)", 0.8, step=0.01, visible=False)
        self.size_inputs = {
            name: gui.add_number(name.capitalize() + " (m)", 0.1, step=0.01, visible=False)
            for name in SIZE_FIELDS
        }
        for name, handle in self.pose_inputs.items():
            handle.on_update(guarded(server, LABELS[name])(self._handler(self.set_pose, name)))
        self.length_input.on_update(guarded(server, "Length (m)")(self._on_length))
        for name, handle in self.size_inputs.items():
            handle.on_update(guarded(server, f"Size: {name}")(self._handler(self.set_size, name)))

    def _handler(self, setter: Callable[[str, float], None], name: str) -> Any:
        inputs = self.pose_inputs if setter == self.set_pose else self.size_inputs

        def on_update(_: Any) -> None:
            if self._syncing or self.key is None:
                return
            try:
                setter(name, float(inputs[name].value))
            finally:
                self.show(self.key)  # on a bad value, show the value still in force

        return on_update

    def _on_length(self, _: Any) -> None:
        if self._syncing or self.key is None:
            return
        try:
            self.set_length(float(self.length_input.value))
        finally:
            self.show(self.key)

    # --- showing ---------------------------------------------------------------------------

    def show(self, key: str | None) -> None:
        """Fill the fields for item ``key`` ("obstacle:<i>", "start", "goal"); None hides them."""
        self.key = key
        item = self._doc.item(key) if key is not None else None
        obstacle = item is not None and key not in ("start", "goal")
        pose = self._pose(key, item) if item is not None else None
        has_yaw = key == "start" or (obstacle and item["kind"] in ("box", "segment"))
        self._syncing = True
        try:
            for name, handle in self.pose_inputs.items():
                handle.visible = pose is not None and (name != "yaw" or has_yaw)
                if handle.visible:
                    value = math.degrees(pose[2]) if name == "yaw" else pose["xy".index(name)]
                    handle.value = round(value, 2 if name == "yaw" else 4)
            self.length_input.visible = obstacle and item["kind"] == "segment"
            if self.length_input.visible:
                self.length_input.value = round(segment_length(item), 4)
            for name, handle in self.size_inputs.items():
                handle.visible = obstacle and name in item
                if handle.visible:
                    handle.value = round(float(item[name]), 4)
        finally:
            self._syncing = False

    @staticmethod
    def _pose(key: str | None, item: dict[str, Any]) -> tuple[float, float, float]:
        if key in ("start", "goal"):
            return float(item["x"]), float(item["y"]), float(item.get("yaw", 0.0))
        return obstacle_pose(item)

    # --- editing ---------------------------------------------------------------------------

    def _require(self) -> tuple[str, dict[str, Any]]:
        key = self.key
        item = self._doc.item(key) if key is not None else None
        if key is None or item is None:
            raise ValueError("selection: nothing selected")
        return key, item

    def set_pose(self, name: str, value: float) -> None:
        """Set the selection's ``name`` ("x", "y" in m, "yaw" in degrees) to ``value``."""
        key, item = self._require()
        if not math.isfinite(value):
            raise ValueError(f"{LABELS[name]}: must be a number, got {value}")
        x, y, yaw = self._pose(key, item)
        if name == "yaw":
            yaw = math.radians(value)
        else:
            lo, hi = self._range(key, item, name, (x, y, yaw))
            if not lo <= value <= hi:
                where = "the robot inside the walls" if key in ("start", "goal") else "inside"
                raise ValueError(
                    f"{LABELS[name]}: must be in {lo:.3f}..{hi:.3f} ({where}), got {value:g}"
                )
            x, y = (value, y) if name == "x" else (x, value)
        moving = key not in ("start", "goal") and item.get("velocity") is not None
        if moving and clamp_obstacle(self._doc.data["arena"], item, x, y, yaw) != (x, y):
            raise ValueError(f"{LABELS[name]}: {value:g} puts the moving obstacle in a wall")
        self._doc.place(key, x, y, yaw)

    def _range(
        self, key: str, item: dict[str, Any], name: str, pose: tuple[float, float, float]
    ) -> tuple[float, float]:
        """The values ``name`` may take with the rest of the pose held (bounds.py's rules)."""
        arena = self._doc.data["arena"]
        hw, hh = half_sizes(arena)
        half = hw if name == "x" else hh
        if key in ("start", "goal"):
            radius = self._robot_radius() if self._robot_radius is not None else None
            margin = LARGEST_ROBOT_RADIUS if radius is None else radius
            return -half + margin + _EPS, half - margin - _EPS
        if item.get("velocity") is None:
            return -half, half
        x, y, yaw = pose
        k = "xy".index(name)
        low = clamp_obstacle(arena, item, *((-_FAR, y) if k == 0 else (x, -_FAR)), yaw)[k]
        high = clamp_obstacle(arena, item, *((_FAR, y) if k == 0 else (x, _FAR)), yaw)[k]
        return low, high

    def set_length(self, length: float) -> None:
        """Set the selected wall segment's length (m), about its midpoint."""
        key, item = self._require()
        index = key.partition(":")[2]
        if item.get("kind") != "segment":
            raise ValueError(f"obstacles[{index}].length: only a wall has a length")
        if not length > 0:
            raise ValueError(f"obstacles[{index}].length: must be > 0, got {length:g}")
        self._check_growth(
            item,
            f"obstacles[{index}].length",
            length,
            segment_length(item),
            lambda v: with_length(item, v),
        )
        data = self._doc.data
        data["obstacles"][int(index)] = with_length(item, length)
        self._apply(data, f"obstacles[{index}].length", length)

    def set_size(self, name: str, value: float) -> None:
        """Set one size field (radius, width, height, thickness) of the selected obstacle."""
        key, item = self._require()
        field = f"obstacles[{key.partition(':')[2]}].{name}"
        if name in item and value > 0:
            self._check_growth(item, field, value, float(item[name]), lambda v: item | {name: v})
        try:
            self._doc.set_field(key, name, value)
        except ValueError as err:
            if field in str(err):
                raise
            # A whole-world rule broke (a moving obstacle must fit inside the walls):
            # say which field the user changed, and why the world refused it.
            raise ValueError(f"{field}: {value:g} is not allowed: {err}") from err

    def _check_growth(
        self,
        item: dict[str, Any],
        field: str,
        value: float,
        now: float,
        resize: Callable[[float], dict[str, Any]],
    ) -> None:
        """Refuse a fixed obstacle's new size that reaches further through the outer walls."""
        if item.get("velocity") is not None or value <= now:
            return
        arena = self._doc.data["arena"]
        if overshoot(arena, resize(value)) <= overshoot(arena, item) + _EPS:
            return
        most = largest_fit(arena, item, resize, now)
        raise ValueError(
            f"{field}: {value:g} would reach through the outer wall; at most {most:.3f} here "
            "(move it away from the wall to make it bigger)"
        )

    def _apply(self, data: dict[str, Any], field: str, value: float) -> None:
        try:
            self._doc.apply(data)
        except ValueError as err:
            if field in str(err):
                raise
            raise ValueError(f"{field}: {value:g} is not allowed: {err}") from err
