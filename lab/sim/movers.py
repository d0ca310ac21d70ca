"""Moving obstacles: one control period of every body of one env, inside numba.

A body is a moving obstacle's shapes (their rows in the compiled arrays carry its index) plus a
row of ``bodies``: centre x, y, velocity vx, vy, bounding radius, half extents ex, ey. Walls
reflect a body on its exact extents; other shapes are met with its bounding circle against the
exact static shapes and the other bodies' bounding circles. ``lab.sim.oracle`` implements
the same rules independently; ``tests/sim/test_oracle.py`` compares the two.
"""

from __future__ import annotations

import math

from lab.sim.jit import kernel


@kernel
def _contact(scene, i, m, px, py, rb):
    """Deepest overlap of env i's body m's bounding circle at (px, py) with any other shape:
    (overlap depth > 0 if touching, unit normal pointing towards the body)."""
    circles, circ_body, boxes, box_body = (
        scene.circles[i],
        scene.circ_body[i],
        scene.boxes[i],
        scene.box_body[i],
    )
    segs, seg_body, bodies = scene.segs[i], scene.seg_body[i], scene.bodies[i]
    nc, nb, ns, nm = scene.counts[i, 0], scene.counts[i, 1], scene.counts[i, 2], scene.counts[i, 3]
    depth, nx, ny = 0.0, 0.0, 0.0
    for j in range(nc):
        if circ_body[j] < 0:
            dx, dy = px - circles[j, 0], py - circles[j, 1]
            d = math.hypot(dx, dy)
            if rb + circles[j, 2] - d > depth and d > 0:
                depth, nx, ny = rb + circles[j, 2] - d, dx / d, dy / d
    for j in range(nb):
        if box_body[j] < 0:
            c, s = boxes[j, 2], boxes[j, 3]
            rx, ry = px - boxes[j, 0], py - boxes[j, 1]
            lx, ly = c * rx + s * ry, -s * rx + c * ry
            qx = min(max(lx, -boxes[j, 4]), boxes[j, 4])
            qy = min(max(ly, -boxes[j, 5]), boxes[j, 5])
            dx, dy = lx - qx, ly - qy
            d = math.hypot(dx, dy)
            if rb - d > depth and d > 0:
                depth, nx, ny = rb - d, (c * dx - s * dy) / d, (s * dx + c * dy) / d
    for j in range(ns):
        if seg_body[j] < 0:
            ax, ay = segs[j, 0], segs[j, 1]
            ex, ey = segs[j, 2] - ax, segs[j, 3] - ay
            t = min(
                max(((px - ax) * ex + (py - ay) * ey) / max(ex * ex + ey * ey, 1e-300), 0.0), 1.0
            )
            dx, dy = px - ax - t * ex, py - ay - t * ey
            d = math.hypot(dx, dy)
            if rb - d > depth and d > 0:
                depth, nx, ny = rb - d, dx / d, dy / d
    for k in range(nm):
        if k != m:
            dx, dy = px - bodies[k, 0], py - bodies[k, 1]
            d = math.hypot(dx, dy)
            if rb + bodies[k, 4] - d > depth and d > 0:
                depth, nx, ny = rb + bodies[k, 4] - d, dx / d, dy / d
    return depth, nx, ny


@kernel
def move_bodies(scene, i, dt):
    """Advance env i's moving obstacles (``scene``: a ``batch_arrays.Scene``) by ``dt``:
    reflect off walls (exact extents) and off other shapes (bounding circle vs exact shape);
    a blocked body stays put and bounces — reflected off the contact normal when it was
    heading into it, else turned back, so it never retries the same blocked move. A body that
    starts in contact may leave it (moves that reduce its overlap are allowed)."""
    circles, circ_body, boxes, box_body = (
        scene.circles[i],
        scene.circ_body[i],
        scene.boxes[i],
        scene.box_body[i],
    )
    segs, seg_body, bodies = scene.segs[i], scene.seg_body[i], scene.bodies[i]
    nc, nb, ns, nm = scene.counts[i, 0], scene.counts[i, 1], scene.counts[i, 2], scene.counts[i, 3]
    hw, hh = scene.arena[i, 0], scene.arena[i, 1]
    for m in range(nm):
        ox, oy, vx, vy = bodies[m, 0], bodies[m, 1], bodies[m, 2], bodies[m, 3]
        rb, ex, ey = bodies[m, 4], bodies[m, 5], bodies[m, 6]
        x, y = ox + vx * dt, oy + vy * dt
        if x + ex > hw:
            x, vx = max(2.0 * (hw - ex) - x, -hw + ex), -abs(vx)
        elif x - ex < -hw:
            x, vx = min(2.0 * (-hw + ex) - x, hw - ex), abs(vx)
        if y + ey > hh:
            y, vy = max(2.0 * (hh - ey) - y, -hh + ey), -abs(vy)
        elif y - ey < -hh:
            y, vy = min(2.0 * (-hh + ey) - y, hh - ey), abs(vy)
        depth, nx, ny = _contact(scene, i, m, x, y, rb)
        if depth > 0.0:
            # A body placed in contact (the editor allows it) may move out of it: only a
            # move that leaves it no less deep than where it was is blocked.
            before = _contact(scene, i, m, ox, oy, rb)[0]
            if depth < before:
                depth = 0.0
        if depth > 0.0:
            dot = vx * nx + vy * ny
            if dot < 0.0:  # heading into the contact: reflect off its normal
                vx, vy = vx - 2.0 * dot * nx, vy - 2.0 * dot * ny
            else:  # slid past the shape's nearest point: turn back the way it came
                vx, vy = -vx, -vy
            x, y = ox, oy
        bodies[m, 0], bodies[m, 1], bodies[m, 2], bodies[m, 3] = x, y, vx, vy
        ddx, ddy = x - ox, y - oy
        if ddx == 0.0 and ddy == 0.0:
            continue
        for j in range(nc):
            if circ_body[j] == m:
                circles[j, 0] += ddx
                circles[j, 1] += ddy
        for j in range(nb):
            if box_body[j] == m:
                boxes[j, 0] += ddx
                boxes[j, 1] += ddy
        for j in range(ns):
            if seg_body[j] == m:
                segs[j, 0] += ddx
                segs[j, 1] += ddy
                segs[j, 2] += ddx
                segs[j, 3] += ddy
