"""The world editor: select, drag, add, delete, resize, undo; presets, files, random start/goal.

Click an obstacle (or the start arrow, or the goal disk) to select it: a gizmo appears on it that
moves it on the floor plane (x/y arrows, the xy square) and turns it about the vertical axis (the
ring) — nothing else, since the sim is 2-D. Each gizmo update is applied to the `WorldDoc` at
once, so the playing robot sees the obstacle move while you drag; the whole drag is one undo step.
Every update poses the item as it was when the drag began, turned by the gizmo's yaw and moved to
its position: a polygon, which has no yaw of its own, turns by exactly the ring's angle however
many updates a drag sends. A drag stops at the arena's walls (what stays inside:
lab/ui/bounds.py; the start and the goal keep the robot that drives now inside); an update the
world refuses (the start dragged where that robot would touch an obstacle) is skipped, and
reported if the drag ends there; on release the gizmo snaps to where the item really is.
"Add circle / box / wall" arms a placement: the next click on the floor inside the walls puts
one there (a click outside is refused, and the next click tries again); a click on an obstacle
selects it instead of placing one inside it, and "Cancel add" (or Esc) disarms. The number
fields (lab/ui/item_fields.py: x, y, yaw, a wall's length, sizes) edit the selection; a value
that would make the world invalid (a negative radius, a fixed obstacle grown through the outer
wall) is reported naming the field and changes nothing, and so does one that leaves the driving
robot no room at a fixed start or goal: the world checks every edit (lab/ui/world_doc.py).
"Preset" names the preset the world is until it is edited or replaced by a file; then it reads
"custom", and choosing a preset brings that preset back. Files: "Save to file" and
"Load from file" take a name in the lab's worlds folder, nothing else (lab/ui/world_files.py),
and Save replaces a file only with "Overwrite" ticked; "Download JSON" is a browser download
named as "Preset" reads (a file's world keeps its name); "Upload JSON" takes at most 1 MB, and
a refused upload changes nothing and shows only its error.

Selection and the gizmo are shared by all tabs, like the world itself (lab/ui/app.py)."""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import viser

from lab.sim import World
from lab.ui.bounds import clamp_obstacle, clamp_robot, half_sizes, inside
from lab.ui.item_fields import ItemFields
from lab.ui.keys import bind_keys
from lab.ui.notify import guarded, notify
from lab.ui.picking import obstacle_hit
from lab.ui.scene import SceneView
from lab.ui.shapes import floor_point, obstacle_pose, quaternion_yaw, yaw_quaternion
from lab.ui.uploads import UploadToasts
from lab.ui.world_doc import CUSTOM, WorldDoc, preset_of
from lab.ui.world_files import NAME, parse_world, save_world
from lab.ui.world_files import load_world as load_world_file

log = logging.getLogger(__name__)

ADD_KINDS = {"Add circle": "circle", "Add box": "box", "Add wall": "segment"}


class Editor:
    """The editor panel and the gizmo, bound to one `WorldDoc` and one `SceneView`.

    ``robot_radius`` returns the radius of the robot that drives now (asked whenever the start
    or the goal is dragged, since loading a checkpoint can change the robot); without it they
    keep the largest robot preset inside the walls.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        doc: WorldDoc,
        view: SceneView,
        worlds_dir: Path,
        robot_radius: Callable[[], float] | None = None,
    ) -> None:
        self._server = server
        self._doc = doc
        self._view = view
        self._worlds_dir = worlds_dir
        self._robot_radius = robot_radius
        self.selected: str | None = None
        self.armed: str | None = None  # obstacle kind the next floor click adds
        self._gizmo: viser.TransformControlsHandle | None = None
        self._dragging = False
        self._drag_from: dict[str, Any] | None = None  # the dragged item as the drag began
        self._drag_error: ValueError | None = None
        self._syncing = False
        self._build_gui()
        server.scene.on_click()(guarded(server, "Add obstacle")(self._on_scene_click))
        doc.subscribe(self._on_world_changed)
        self._sync_random_checkbox(self._doc.data)
        self._sync_preset(self._doc.data)

    # --- the panel -------------------------------------------------------------------------

    def _build_gui(self) -> None:
        gui, server = self._server.gui, self._server
        with gui.add_folder("World"):
            self.preset = gui.add_dropdown("Preset", World.presets())
            self.random_start_goal = gui.add_checkbox("Random start/goal", False)
            self.file = gui.add_text(
                "File", "my_world.json", hint=f"a world name in {self._worlds_dir}/"
            )
            with gui.add_folder("File actions", expand_by_default=False):
                self.save_button = gui.add_button("Save to file", icon=viser.Icon.DEVICE_FLOPPY)
                self.overwrite = gui.add_checkbox(
                    "Overwrite", False, hint="let Save replace a file of that name"
                )
                self.load_button = gui.add_button("Load from file", icon=viser.Icon.FOLDER_OPEN)
                self.download_button = gui.add_button("Download JSON", icon=viser.Icon.DOWNLOAD)
                self.upload_button = gui.add_upload_button(
                    "Upload JSON", icon=viser.Icon.UPLOAD, mime_type="application/json"
                )
                self._upload_toasts = UploadToasts(server, self.upload_button)
        with gui.add_folder("Edit"):
            self.add_buttons = gui.add_button_group("Add at click", tuple(ADD_KINDS))
            self.cancel_add_button = gui.add_button("Cancel add", visible=False)
            self.selection_md = gui.add_markdown("Nothing selected: click an obstacle.")
            self.fields = ItemFields(server, self._doc, self._robot_radius)
            self.size_inputs = self.fields.size_inputs
            self.delete_button = gui.add_button("Delete selected", color="red", disabled=True)
            self.undo_button = gui.add_button("Undo", icon=viser.Icon.ARROW_BACK_UP)
            bind_keys(gui, {"Escape": "Cancel add"})

        self.preset.on_update(guarded(server, "Preset")(self._on_preset))
        self.random_start_goal.on_update(guarded(server, "Random start/goal")(self._on_random))
        self.save_button.on_click(guarded(server, "Save world")(self._on_save))
        self.load_button.on_click(guarded(server, "Load world")(self._on_load))
        self.download_button.on_click(guarded(server, "Download world")(self._on_download))
        self.upload_button.on_upload(guarded(server, "Upload world")(self._on_upload))
        self.add_buttons.on_click(guarded(server, "Add obstacle")(self._on_add))
        self.cancel_add_button.on_click(lambda _: self.cancel_add())
        self.delete_button.on_click(guarded(server, "Delete")(self._on_delete))
        self.undo_button.on_click(guarded(server, "Undo")(self._on_undo))

    def _on_preset(self, _: Any) -> None:
        if self._syncing or self.preset.value == CUSTOM:
            return
        self.select(None)
        self._doc.load(World.preset(self.preset.value))

    def _on_random(self, _: Any) -> None:
        if self._syncing:
            return
        try:
            self._doc.set_random_start_goal(self.random_start_goal.value)
        except ValueError:  # refused (the driving robot does not fit): show what holds
            self._sync_random_checkbox(self._doc.data)
            raise

    def _on_save(self, event: Any) -> None:
        """Save under a name in the worlds folder (lab/ui/world_files.py), replacing a file
        only with "Overwrite" ticked (unticked again after each save that used it)."""
        path = save_world(
            self._worlds_dir, self.file.value, self._doc.world, overwrite=self.overwrite.value
        )
        self.overwrite.value = False
        notify(self._server, "World saved", str(path), client=event.client)

    def _on_load(self, _: Any) -> None:
        world = load_world_file(self._worlds_dir, self.file.value)
        self._doc.load(world)
        self.select(None)

    def _on_download(self, event: Any) -> None:
        """A real browser download (no toast link) of the world on screen, named after the
        preset it is, or "custom" once edited (the name the Preset box shows)."""
        target = event.client if event.client is not None else self._server
        data = self._doc.data
        stem = preset_of(data)
        own = str(data.get("name") or "")
        if stem == CUSTOM and own not in World.presets() and NAME.match(f"{own}.json"):
            stem = own  # a world from a file keeps its own name
        world = World.from_dict({**data, "name": stem})
        target.send_file_download(f"{stem}.json", world.to_json().encode(), save_immediately=True)

    def _on_upload(self, event: Any) -> None:
        """Load the uploaded world; a refused one changes nothing (the selection stays) and
        shows only its error (UploadToasts takes the browser's own "uploaded" toast away)."""
        upload = self.upload_button.value
        try:
            self._doc.load(parse_world(upload.content, upload.name))
        except ValueError:
            self._upload_toasts.hide(getattr(event, "client", None))
            raise
        self.select(None)

    def _on_add(self, _: Any) -> None:
        self.armed = ADD_KINDS[self.add_buttons.value]
        self.cancel_add_button.visible = True
        self.selection_md.content = f"Click the floor to place a {self.armed} (Esc cancels)."

    def cancel_add(self) -> None:
        """Disarm a pending "Add" (the "Cancel add" button, Esc): the next click selects."""
        self.armed = None
        self.cancel_add_button.visible = False
        self._refresh_selection()

    def _on_delete(self, _: Any) -> None:
        if self.selected is not None and self.selected.startswith("obstacle:"):
            key = self.selected
            self.select(None)
            self._doc.delete(key)

    def _on_undo(self, _: Any) -> None:
        if not self._doc.undo():
            raise ValueError("Undo: nothing to undo")
        if self.selected is not None and self._doc.item(self.selected) is None:
            self.select(None)

    def _sync_random_checkbox(self, data: dict[str, Any]) -> None:
        """Tick "Random start/goal" exactly when world ``data`` has neither start nor goal
        (after any change: a toggle, a load, an undo)."""
        random = data["start"] is None and data["goal"] is None
        if self.random_start_goal.value == random:
            return
        self._syncing = True
        try:
            self.random_start_goal.value = random
        finally:
            self._syncing = False

    def _sync_preset(self, data: dict[str, Any]) -> None:
        """Show in "Preset" which preset world ``data`` is, or `CUSTOM` when it is none (a
        file, an edit): then choosing a preset again brings that preset back. `CUSTOM` is an
        option only while it is what the dropdown shows."""
        name = preset_of(data)
        options = World.presets() if name != CUSTOM else (*World.presets(), CUSTOM)
        self._syncing = True
        try:
            if name != CUSTOM and self.preset.value != name:
                self.preset.value = name  # an option of both lists: drop CUSTOM after it
            if tuple(self.preset.options) != tuple(options):
                self.preset.options = options
            if self.preset.value != name:
                self.preset.value = name
        finally:
            self._syncing = False

    # --- selection and the gizmo -----------------------------------------------------------

    @property
    def gizmo(self) -> viser.TransformControlsHandle | None:
        """The drag gizmo on the selected item (None when nothing is selected)."""
        return self._gizmo

    def pick(self, key: str) -> None:
        """A scene item was clicked: select it (the scene's ``on_pick``), also while an "Add"
        is armed (it is cancelled: the click meant the item, not the floor inside it)."""
        if self.armed is not None:
            self.cancel_add()
        self.select(key)

    def select(self, key: str | None) -> None:
        """Select ``key`` ("obstacle:<i>", "start", "goal") or nothing, and move the gizmo."""
        if key is not None and self._doc.item(key) is None:
            key = None
        if key != self.selected:
            self._drag_from = None  # it is the shape of the item that was grabbed
        self.selected = key
        self._view.select(key)
        if self._gizmo is not None:
            self._gizmo.remove()
            self._gizmo = None
        if key is not None:
            self._gizmo = self._make_gizmo(key)
        self._refresh_selection()

    def _make_gizmo(self, key: str) -> viser.TransformControlsHandle:
        x, y, yaw = self._pose_of(key)
        gizmo = self._server.scene.add_transform_controls(
            "/gizmo",
            scale=0.45,
            active_axes=(True, True, False),  # x/y arrows, the xy square, the ring about z
            disable_rotations=key == "goal",
            depth_test=False,
            position=(x, y, 0.26),
            wxyz=yaw_quaternion(yaw),
        )
        on_event = guarded(self._server, "Drag")(lambda e: self._on_gizmo(key, e))

        @gizmo.on_update
        async def _(event: viser.TransformControlsEvent) -> None:
            on_event(event)  # async: viser then keeps start / update / end in order

        return gizmo

    def _on_gizmo(self, key: str, event: viser.TransformControlsEvent) -> None:
        """One gizmo event. A pose past the walls is clamped (`drag_to`); one the world still
        refuses (a moving obstacle bigger than the arena) is skipped and reported once, at
        release. On release the gizmo snaps to where the item is, so view and world agree."""
        if key != self.selected:
            return
        if event.phase == "start":
            self.begin_drag()
            self._drag_error = None
        x, y, _ = event.target.position
        try:
            self.drag_to(float(x), float(y), quaternion_yaw(event.target.wxyz))
            self._drag_error = None
        except ValueError as err:
            self._drag_error = err
        if event.phase == "end":
            self.end_drag()
            error, self._drag_error = self._drag_error, None
            if error is not None:
                raise error

    def begin_drag(self) -> None:
        """A gizmo drag starts: the edits until `end_drag` are one undo step, and each poses the
        selected item as it is now."""
        key = self.selected
        self._dragging = True
        self._drag_from = self._doc.item(key) if key is not None else None
        self._doc.begin_drag()

    def drag_to(self, x: float, y: float, yaw: float) -> None:
        """Put the selected item at pose (x, y, yaw) now (each gizmo update lands here); a
        position past the walls is clamped to the nearest allowed one (lab/ui/bounds.py). In a
        drag an obstacle is posed from its shape as the drag began, so (x, y, yaw) is where the
        gizmo is, not a step from the last update."""
        key = self.selected
        if key is None:
            raise ValueError("Drag: nothing selected")
        arena = self._doc.data["arena"]
        base = None
        if key in ("start", "goal"):
            radius = self._robot_radius() if self._robot_radius is not None else None
            x, y = clamp_robot(arena, x, y, radius)
        else:
            base = self._drag_from if self._drag_from is not None else self._doc.item(key)
            if base is None:
                raise ValueError(f"selection: {key!r} no longer exists")
            x, y = clamp_obstacle(arena, base, x, y, yaw)
        self._doc.place(key, x, y, yaw, record=not self._dragging, base=base)

    def end_drag(self) -> None:
        """The gizmo was released."""
        self._dragging, self._drag_from = False, None
        self._refresh_selection()

    def _pose_of(self, key: str) -> tuple[float, float, float]:
        item = self._doc.item(key)
        if item is None:
            raise ValueError(f"selection: {key!r} no longer exists")
        if key in ("start", "goal"):
            return float(item["x"]), float(item["y"]), float(item.get("yaw", 0.0))
        return obstacle_pose(item)

    def _refresh_selection(self) -> None:
        key = self.selected
        item = self._doc.item(key) if key is not None else None
        self.fields.show(key if item is not None else None)
        self.delete_button.disabled = item is None or key in ("start", "goal")
        if item is None:
            self.selection_md.content = "Nothing selected: click an obstacle."
        elif key in ("start", "goal"):
            self.selection_md.content = f"Selected: the **{key}**. Drag the gizmo to move it."
        else:
            index = key.partition(":")[2]
            self.selection_md.content = f"Selected: **{item['kind']} #{index}**."
        if self._gizmo is not None and item is not None and not self._dragging:
            x, y, yaw = self._pose_of(key)
            self._gizmo.position = (x, y, 0.26)
            self._gizmo.wxyz = yaw_quaternion(yaw)

    def _on_world_changed(self, world: World, data: dict[str, Any]) -> None:
        self._sync_random_checkbox(data)
        self._sync_preset(data)
        if self.selected is not None and self._doc.item(self.selected) is None:
            self.select(None)
        elif not self._dragging:
            self._refresh_selection()

    # --- adding at a clicked point ---------------------------------------------------------

    def _on_scene_click(self, event: viser.SceneClickEvent) -> None:
        if self.armed is None:
            return
        origin, direction = np.asarray(event.ray_origin), np.asarray(event.ray_direction)
        on = obstacle_hit(self._doc.data, origin, direction)
        if on is not None:  # it meant that obstacle, not the floor inside it
            self.pick(f"obstacle:{on}")
            return
        hit = floor_point(origin, direction)
        if hit is None:
            return
        self.add_at(self.armed, *hit)  # outside the walls it raises: the next click tries again
        self.cancel_add()

    def add_at(self, kind: str, x: float, y: float) -> str:
        """Add an obstacle of ``kind`` at (x, y) and select it (what a floor click does); a
        point outside the arena is refused with a ValueError saying where the walls are."""
        arena = self._doc.data["arena"]
        if not inside(arena, x, y):
            hw, hh = half_sizes(arena)
            raise ValueError(
                f"Add {kind}: ({x:.2f}, {y:.2f}) is outside the arena "
                f"(|x| <= {hw:g}, |y| <= {hh:g}); click the floor inside the walls"
            )
        key = self._doc.add(kind, x, y)
        self.select(key)
        return key
