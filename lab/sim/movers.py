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
from lab.sim.kernels import (
    A_HH,
    A_HW,
    BODY_EX,
    BODY_EY,
    BODY_R,
    BODY_VX,
    BODY_VY,
    BODY_X,
    BODY_Y,
    BOX_COS,
    BOX_HX,
    BOX_HY,
    BOX_SIN,
    BOX_X,
    BOX_Y,
    CIRC_R,
    CIRC_X,
    CIRC_Y,
    N_BODIES,
    N_BOXES,
    N_CIRCLES,
    N_SEGS,
    SEG_X1,
    SEG_X2,
    SEG_Y1,
    SEG_Y2,
)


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
    counts = scene.counts[i]
    nc, nb, ns, nm = counts[N_CIRCLES], counts[N_BOXES], counts[N_SEGS], counts[N_BODIES]
    depth, nx, ny = 0.0, 0.0, 0.0
    for j in range(nc):
        if circ_body[j] < 0:
            dx, dy = px - circles[j, CIRC_X], py - circles[j, CIRC_Y]
            d = math.hypot(dx, dy)
            if rb + circles[j, CIRC_R] - d > depth and d > 0:
                depth, nx, ny = rb + circles[j, CIRC_R] - d, dx / d, dy / d
    for j in range(nb):
        if box_body[j] < 0:
            c, s = boxes[j, BOX_COS], boxes[j, BOX_SIN]
            rx, ry = px - boxes[j, BOX_X], py - boxes[j, BOX_Y]
            lx, ly = c * rx + s * ry, -s * rx + c * ry
            qx = min(max(lx, -boxes[j, BOX_HX]), boxes[j, BOX_HX])
            qy = min(max(ly, -boxes[j, BOX_HY]), boxes[j, BOX_HY])
            dx, dy = lx - qx, ly - qy
            d = math.hypot(dx, dy)
            if rb - d > depth and d > 0:
                depth, nx, ny = rb - d, (c * dx - s * dy) / d, (s * dx + c * dy) / d
    for j in range(ns):
        if seg_body[j] < 0:
            ax, ay = segs[j, SEG_X1], segs[j, SEG_Y1]
            ex, ey = segs[j, SEG_X2] - ax, segs[j, SEG_Y2] - ay
            t = min(
                max(((px - ax) * ex + (py - ay) * ey) / max(ex * ex + ey * ey, 1e-300), 0.0), 1.0
            )
            dx, dy = px - ax - t * ex, py - ay - t * ey
            d = math.hypot(dx, dy)
            if rb - d > depth and d > 0:
                depth, nx, ny = rb - d, dx / d, dy / d
    for k in range(nm):
        if k != m:
            dx, dy = px - bodies[k, BODY_X], py - bodies[k, BODY_Y]
            d = math.hypot(dx, dy)
            if rb + bodies[k, BODY_R] - d > depth and d > 0:
                depth, nx, ny = rb + bodies[k, BODY_R] - d, dx / d, dy / d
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
    counts = scene.counts[i]
    nc, nb, ns, nm = counts[N_CIRCLES], counts[N_BOXES], counts[N_SEGS], counts[N_BODIES]
    hw, hh = scene.arena[i, A_HW], scene.arena[i, A_HH]
    for m in range(nm):
        ox, oy, vx, vy = (
            bodies[m, BODY_X],
            bodies[m, BODY_Y],
            bodies[m, BODY_VX],
            bodies[m, BODY_VY],
        )
        rb, ex, ey = bodies[m, BODY_R], bodies[m, BODY_EX], bodies[m, BODY_EY]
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
        bodies[m, BODY_X], bodies[m, BODY_Y] = x, y
        bodies[m, BODY_VX], bodies[m, BODY_VY] = vx, vy
        ddx, ddy = x - ox, y - oy
        if ddx == 0.0 and ddy == 0.0:
            continue
        for j in range(nc):
            if circ_body[j] == m:
                circles[j, CIRC_X] += ddx
                circles[j, CIRC_Y] += ddy
        for j in range(nb):
            if box_body[j] == m:
                boxes[j, BOX_X] += ddx
                boxes[j, BOX_Y] += ddy
        for j in range(ns):
            if seg_body[j] == m:
                segs[j, SEG_X1] += ddx
                segs[j, SEG_Y1] += ddy
                segs[j, SEG_X2] += ddx
                segs[j, SEG_Y2] += ddy
