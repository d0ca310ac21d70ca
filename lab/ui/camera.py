"""Where each tab's camera looks: the lab's angled opening view, and a top-down view that
fits the whole arena beside the control panel.

A camera straight above its target is a degenerate orbit (the up direction, +z, is the
viewing direction), so the top-down view sits a hair south of the zenith: the picture is
the plan, +y up, and dragging still orbits.
"""

from __future__ import annotations

import math

import viser

ANGLED = {"position": (0.5, -2.9, 3.9), "look_at": (0.5, -0.15, 0.0)}  # x: clear of the panel
PANEL_PX = 330  # what the control panel covers on the right of the page
MARGIN_M = 1.0  # room round the arena in the top-down view (its walls lean out in perspective)


def top_down(
    width: float, height: float, fov: float, image_w: int, image_h: int
) -> dict[str, tuple[float, float, float]]:
    """Camera position and target that show an arena of ``width`` x ``height`` (m) whole,
    from above, centred in the part of an ``image_w`` x ``image_h`` view the panel leaves
    free (``fov``: the vertical field of view, radians)."""
    focal = image_h / 2 / math.tan(fov / 2)
    free_w = max(image_w - PANEL_PX, image_w / 2)
    h = focal * max((width + MARGIN_M) / free_w, (height + MARGIN_M) / image_h)
    shift = (image_w - free_w) / 2 * h / focal  # the arena's centre in the free part
    return {"position": (shift, -h * 1e-3, h), "look_at": (shift, 0.0, 0.0)}


def look(client: viser.ClientHandle, view: dict[str, tuple[float, float, float]]) -> None:
    """Point ``client``'s camera as ``view`` says."""
    with client.atomic():
        client.camera.up_direction = (0.0, 0.0, 1.0)
        client.camera.position = view["position"]
        client.camera.look_at = view["look_at"]


def look_from_above(client: viser.ClientHandle, width: float, height: float) -> None:
    """Show ``client`` the arena from above (`top_down`, with its own view's size)."""
    cam = client.camera
    look(client, top_down(width, height, cam.fov, cam.image_width, cam.image_height))
