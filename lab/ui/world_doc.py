"""The world being edited: one validated world, its undo history and who to tell when it changes.

The lab has exactly one edited world, shared by every browser tab; the editor panel, the gizmo and
the playback all go through `WorldDoc`. Every edit builds a new world-format dict and validates it
with ``lab.sim.World.from_dict`` before anything changes, so a bad value (a negative radius, a
goal outside the arena) raises ``lab.sim.WorldError`` naming the field and leaves the world and
the undo history as they were. Then ``check`` has its say (the app passes the playback's
`Player.check_world`: a fixed start or goal the driving robot does not fit at is refused the
same way, since lab.sim could not start an episode there). Listeners (the scene, the playback
env) are called after each successful edit with the new `World` and its dict.

A drag is one undoable edit however many pose updates it sends: `begin_drag` records the world
once, and the updates that follow apply with ``record=False``. Each update poses the obstacle as
it was when the drag began (`place`'s ``base``), not as the last update left it: a polygon has
no yaw of its own (lab/ui/shapes.py), so only that keeps a drag's turns from piling up.
"""

from __future__ import annotations

import copy
import functools
import logging
import threading
from collections.abc import Callable
from typing import Any

from lab.sim import World
from lab.ui.shapes import new_obstacle, placed

log = logging.getLogger(__name__)

Listener = Callable[[World, dict[str, Any]], None]
UNDO_DEPTH = 100
#: The thesis's fixed pair, used when random start/goal is switched off on a world without one.
THESIS_START = {"x": -1.0, "y": 0.0, "yaw": 0.0}
THESIS_GOAL = {"x": 1.0, "y": 1.0}


class WorldDoc:
    """The edited world (validated), with undo and change listeners; safe to use from threads."""

    def __init__(self, world: World, check: Callable[[World], None] | None = None) -> None:
        self._lock = threading.RLock()
        self._check = check
        self._world = world
        self._data = world.to_dict()
        self._undo: list[dict[str, Any]] = []
        self._listeners: list[Listener] = []
        self._stash: dict[str, Any] = {}

    @property
    def world(self) -> World:
        """The current world."""
        return self._world

    @property
    def data(self) -> dict[str, Any]:
        """A copy of the current world as a world-format dict."""
        with self._lock:
            return copy.deepcopy(self._data)

    @property
    def can_undo(self) -> bool:
        """Whether there is an edit to undo."""
        return bool(self._undo)

    def subscribe(self, listener: Listener) -> None:
        """Call ``listener(world, data)`` after every change."""
        self._listeners.append(listener)

    def apply(self, data: dict[str, Any], *, record: bool = True) -> World:
        """Replace the world with ``data`` if it validates; ``record`` makes it undoable."""
        world = World.from_dict(data)  # raises WorldError naming the field; nothing changed yet
        if self._check is not None:
            self._check(world)  # raises too, still before anything changed
        with self._lock:
            if record:
                self._undo.append(self._data)
                del self._undo[:-UNDO_DEPTH]
            self._world, self._data = world, world.to_dict()
            data_now = copy.deepcopy(self._data)
        for listener in self._listeners:
            listener(world, data_now)
        return world

    def undo(self) -> bool:
        """Go back to the world before the last recorded edit; False when there is none. A
        refused undo (that world no longer fits the robot) raises and keeps the step."""
        with self._lock:
            if not self._undo:
                return False
            previous = self._undo[-1]
            self.apply(previous, record=False)
            self._undo.pop()
        return True

    def load(self, world: World) -> None:
        """Replace the whole world (a preset or a file), undoably."""
        self.apply(world.to_dict())

    # --- edits by selection key ("obstacle:<i>", "start", "goal") -------------------------

    def item(self, key: str) -> dict[str, Any] | None:
        """The dict of the selected item, or None when it no longer exists."""
        data = self._data
        if key in ("start", "goal"):
            return copy.deepcopy(data.get(key))
        index = _obstacle_index(key)
        if index is not None and index < len(data["obstacles"]):
            return copy.deepcopy(data["obstacles"][index])
        return None

    def begin_drag(self) -> None:
        """Record the world once before a drag, so undo reverts the whole drag."""
        with self._lock:
            self._undo.append(copy.deepcopy(self._data))
            del self._undo[:-UNDO_DEPTH]

    def place(
        self,
        key: str,
        x: float,
        y: float,
        yaw: float,
        *,
        record: bool = True,
        base: dict[str, Any] | None = None,
    ) -> World:
        """Move the item ``key`` to pose (x, y, yaw); a goal ignores yaw. An obstacle is posed
        from ``base`` (its dict as a drag began) when given, else from its dict now."""
        data = self.data
        if key == "start":
            data["start"] = {"x": x, "y": y, "yaw": yaw}
        elif key == "goal":
            data["goal"] = {"x": x, "y": y}
        else:
            index = self._require_obstacle(key)
            ob = data["obstacles"][index] if base is None else base
            data["obstacles"][index] = placed(ob, x, y, yaw)
        return self.apply(data, record=record)

    def add(self, kind: str, x: float, y: float) -> str:
        """Add a default-sized circle, box or wall segment at (x, y); returns its key."""
        data = self.data
        data["obstacles"].append(new_obstacle(kind, x, y))
        self.apply(data)
        return f"obstacle:{len(data['obstacles']) - 1}"

    def delete(self, key: str) -> None:
        """Delete the obstacle ``key`` (start and goal cannot be deleted: use random start/goal)."""
        index = self._require_obstacle(key)
        data = self.data
        del data["obstacles"][index]
        self.apply(data)

    def set_field(self, key: str, field: str, value: float) -> World:
        """Set one size field (radius, width, height, thickness) of obstacle ``key``."""
        index = self._require_obstacle(key)
        data = self.data
        ob = data["obstacles"][index]
        if field not in ob:
            raise ValueError(f"obstacles[{index}].{field}: a {ob['kind']} has no such field")
        ob[field] = value
        return self.apply(data)

    def set_random_start_goal(self, random: bool) -> None:
        """Sample start and goal every episode (True) or go back to the fixed pair (False)."""
        data = self.data
        if random:
            if data.get("start") is None and data.get("goal") is None:
                return
            self._stash = {"start": data.get("start"), "goal": data.get("goal")}
            data["start"] = data["goal"] = None
        else:
            if data.get("start") is not None and data.get("goal") is not None:
                return
            data["start"] = self._stash.get("start") or THESIS_START
            data["goal"] = self._stash.get("goal") or THESIS_GOAL
        self.apply(data)

    def _require_obstacle(self, key: str) -> int:
        index = _obstacle_index(key)
        if index is None or index >= len(self._data["obstacles"]):
            raise ValueError(f"selection: {key!r} is not an obstacle of this world")
        return index


def _obstacle_index(key: str) -> int | None:
    kind, _, rest = key.partition(":")
    return int(rest) if kind == "obstacle" and rest.isdigit() else None


#: What the Preset dropdown shows while the world is none of the presets (a file, an edit).
CUSTOM = "custom"


@functools.cache
def _preset_data(name: str) -> dict[str, Any]:
    """Preset ``name`` as a world dict (read once; compared against, never changed)."""
    return World.preset(name).to_dict()


def preset_of(data: dict[str, Any]) -> str:
    """The preset that world ``data`` is, unedited, or `CUSTOM` (a file world, an edited one)."""
    name = data.get("name")
    return name if name in World.presets() and data == _preset_data(name) else CUSTOM
