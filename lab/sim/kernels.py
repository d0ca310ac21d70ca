"""Compiled (numba, single-thread) kernels that step a whole batch of envs in one call.

The maths is the numpy test oracle's (``oracle.py``); the speed comes from skipping work:
rays are tested only against shapes whose bounding circle lies within range and inside the
beam's angular window, and arena walls are the analytic exit distance of a rectangle.

State columns per env (float64): see the ``S_*`` constants; outcome codes ``OUT_*``; shape
columns ``CIRC_*``, ``BOX_*``, ``SEG_*``, ``BODY_*``; a scene's count and arena columns
``N_*``, ``A_*``, ``GRID_*``.
The geometry kernels take one env's obstacles as a ``batch_arrays.Shapes`` and the LiDAR's
beams as a ``batch_arrays.Beams``.
"""

from __future__ import annotations

import math

import numpy as np

from lab.sim.jit import kernel

# S_DPREV: Euclidean goal distance d_{t-1}; S_DPATH: geodesic goal distance D_{t-1}
S_X, S_Y, S_YAW, S_GX, S_GY, S_DPREV, S_PATH, S_A0, S_A1, S_STEPS, S_DPATH = range(11)
STATE_COLS = 11
# params: v_min, v_max, w_max, radius, dt, range_min, range_max, goal_radius,
#         first beam angle, beam spacing, full circle (0/1), max steps (0: none),
#         goal-distance scale (m; 0: the arena's diagonal, observation version 1)
(
    P_VMIN,
    P_VMAX,
    P_WMAX,
    P_RADIUS,
    P_DT,
    P_RMIN,
    P_RMAX,
    P_GOAL,
    P_FIRST,
    P_SPACING,
    P_FULL,
    P_MAXSTEPS,
    P_GSCALE,
) = range(13)
OUT_NONE, OUT_GOAL, OUT_COLLISION, OUT_TIMEOUT = 0, 1, 2, 3
# shape rows (geometry.py): circles, oriented boxes (centre, cos/sin yaw, half extents), segments
CIRC_X, CIRC_Y, CIRC_R = range(3)
BOX_X, BOX_Y, BOX_COS, BOX_SIN, BOX_HX, BOX_HY = range(6)
SEG_X1, SEG_Y1, SEG_X2, SEG_Y2 = range(4)
# a Scene's counts [B, 4] (shapes in use per env) and arena [B, 2] (half width, half height)
N_CIRCLES, N_BOXES, N_SEGS, N_BODIES = range(4)
A_HW, A_HH = range(2)
GRID_NX, GRID_NY = range(2)  # a Scene's grid [B, 2]: the geodesic field's cells in x and y
# a moving body's row (geometry.py: BODY_COLS): centre, velocity, bounding radius, half extents
BODY_X, BODY_Y, BODY_VX, BODY_VY, BODY_R, BODY_EX, BODY_EY = range(7)
# reward terms, in rewards.TERM_NAMES order
T_GOAL, T_COLLISION, T_PROGRESS, T_PATH, T_TIME, T_PROXIMITY, T_ANGULAR, T_FORWARD = range(8)


@kernel
def wrap(a):
    """Angle wrapped into [−π, π)."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@kernel
def clearance_at(px, py, sh):
    """(clearance to obstacles and walls, clearance to obstacles only) at (px, py) among the
    shapes ``sh`` (a ``Shapes``); negative inside a solid."""
    circles, boxes, segs, seg_poly, ns = sh.circles, sh.boxes, sh.segs, sh.seg_poly, sh.ns
    best = np.inf
    for j in range(sh.nc):
        d = math.hypot(px - circles[j, CIRC_X], py - circles[j, CIRC_Y]) - circles[j, CIRC_R]
        best = min(best, d)
    for j in range(sh.nb):
        rx, ry = px - boxes[j, BOX_X], py - boxes[j, BOX_Y]
        c, s = boxes[j, BOX_COS], boxes[j, BOX_SIN]
        lx = abs(c * rx + s * ry) - boxes[j, BOX_HX]
        ly = abs(-s * rx + c * ry) - boxes[j, BOX_HY]
        d = math.hypot(max(lx, 0.0), max(ly, 0.0)) + min(max(lx, ly), 0.0)
        best = min(best, d)
    cur, parity, dpoly = -2, 0, np.inf
    for j in range(ns + 1):
        pid = seg_poly[j] if j < ns else -3
        if pid != cur:
            if cur >= 0:
                best = min(best, -dpoly if parity else dpoly)
            cur, parity, dpoly = pid, 0, np.inf
        if j == ns:
            break
        ax, ay, bx, by = segs[j, SEG_X1], segs[j, SEG_Y1], segs[j, SEG_X2], segs[j, SEG_Y2]
        ex, ey = bx - ax, by - ay
        wx, wy = px - ax, py - ay
        s = min(max((wx * ex + wy * ey) / max(ex * ex + ey * ey, 1e-300), 0.0), 1.0)
        d = math.hypot(wx - s * ex, wy - s * ey)
        if pid < 0:
            best = min(best, d)
        else:
            dpoly = min(dpoly, d)
            if (ay > py) != (by > py) and px < ax + (py - ay) * ex / (by - ay):
                parity ^= 1
    walls = min(sh.hw - abs(px), sh.hh - abs(py))
    return min(best, walls), best


@kernel
def _bearing(px, py, cos_yaw, sin_yaw, cx, cy, rb, rmax):
    """Where a bounding circle (cx, cy, rb) lies as seen from the robot: (visibility, bearing,
    half-width) with visibility 0 = beyond range, 1 = robot inside it (every beam), 2 = within
    bearing ± half-width. The half-width tan(asin(rb/d)) >= asin(rb/d) is conservative."""
    dx, dy = cx - px, cy - py
    dist = math.hypot(dx, dy)
    if dist - rb > rmax:
        return 0, 0.0, 0.0
    x = rb / dist
    if x >= 0.999:
        return 1, 0.0, 0.0
    phi = math.atan2(-sin_yaw * dx + cos_yaw * dy, cos_yaw * dx + sin_yaw * dy)
    return 2, phi, x / math.sqrt(1.0 - x * x)


@kernel
def _window(visible, phi, alpha, shift, first, spacing, n, full):
    """Beam indices [lo, hi] (unwrapped when full) within bearing ± half-width (+ shift)."""
    if visible == 0:
        return 0, -1
    if visible == 1:
        return 0, n - 1
    lo = math.floor((phi + shift - alpha - first) / spacing)
    hi = math.ceil((phi + shift + alpha - first) / spacing)
    if full:
        if hi - lo + 1 >= n:
            return 0, n - 1
        return lo, hi
    return max(lo, 0), min(hi, n - 1)


@kernel
def cast_beams(px, py, yaw, sh, beams, scratch):
    """First-hit distance along every beam of ``beams`` (a ``Beams``, capped at its range)
    from (px, py, yaw) among the shapes ``sh`` into ``scratch[2]`` (``scratch`` [3, n]: rows 0
    and 1 take the beams' world directions); returns the minimum over beams."""
    circles, boxes, segs, nc, nb, ns = sh.circles, sh.boxes, sh.segs, sh.nc, sh.nb, sh.ns
    hw, hh = sh.hw, sh.hh
    cos_a, sin_a, first, spacing = beams.cos_a, beams.sin_a, beams.first, beams.spacing
    full, rmax = beams.full, beams.rmax
    dxs, dys, out = scratch[0], scratch[1], scratch[2]
    n = cos_a.shape[0]
    cyaw, syaw = math.cos(yaw), math.sin(yaw)
    for k in range(n):
        dx = cyaw * cos_a[k] - syaw * sin_a[k]
        dy = syaw * cos_a[k] + cyaw * sin_a[k]
        dxs[k], dys[k] = dx, dy
        t = rmax
        if dx > 0:
            t = min(t, (hw - px) / dx)
        elif dx < 0:
            t = min(t, (-hw - px) / dx)
        if dy > 0:
            t = min(t, (hh - py) / dy)
        elif dy < 0:
            t = min(t, (-hh - py) / dy)
        out[k] = max(t, 0.0)
    nshift = 1 if full else 3
    for j in range(nc):
        ccx, ccy, r = circles[j, CIRC_X], circles[j, CIRC_Y], circles[j, CIRC_R]
        mx, my = px - ccx, py - ccy
        c = mx * mx + my * my - r * r
        vis, phi, alpha = _bearing(px, py, cyaw, syaw, ccx, ccy, r, rmax)
        if vis == 0:
            continue
        for sh in range(nshift):
            shift = 0.0 if full else (sh - 1) * 2.0 * math.pi
            lo, hi = _window(vis, phi, alpha, shift, first, spacing, n, full)
            for kk in range(lo, hi + 1):
                k = kk + n if kk < 0 else (kk - n if kk >= n else kk)
                b = dxs[k] * mx + dys[k] * my
                if c <= 0.0:
                    out[k] = 0.0
                elif b <= 0.0:
                    disc = b * b - c
                    if disc >= 0.0:
                        out[k] = min(out[k], -b - math.sqrt(disc))
    for j in range(nb):
        bcx, bcy, c, s, hx, hy = (
            boxes[j, BOX_X],
            boxes[j, BOX_Y],
            boxes[j, BOX_COS],
            boxes[j, BOX_SIN],
            boxes[j, BOX_HX],
            boxes[j, BOX_HY],
        )
        rx, ry = px - bcx, py - bcy
        ox, oy = c * rx + s * ry, -s * rx + c * ry
        vis, phi, alpha = _bearing(px, py, cyaw, syaw, bcx, bcy, math.hypot(hx, hy), rmax)
        if vis == 0:
            continue
        for sh in range(nshift):
            shift = 0.0 if full else (sh - 1) * 2.0 * math.pi
            lo, hi = _window(vis, phi, alpha, shift, first, spacing, n, full)
            for kk in range(lo, hi + 1):
                k = kk + n if kk < 0 else (kk - n if kk >= n else kk)
                ux = c * dxs[k] + s * dys[k]
                uy = -s * dxs[k] + c * dys[k]
                tmin, tmax = -np.inf, np.inf
                if abs(ux) < 1e-15:
                    if abs(ox) > hx:
                        continue
                else:
                    inv = 1.0 / ux
                    t1, t2 = (-hx - ox) * inv, (hx - ox) * inv
                    tmin, tmax = max(tmin, min(t1, t2)), min(tmax, max(t1, t2))
                if abs(uy) < 1e-15:
                    if abs(oy) > hy:
                        continue
                else:
                    inv = 1.0 / uy
                    t1, t2 = (-hy - oy) * inv, (hy - oy) * inv
                    tmin, tmax = max(tmin, min(t1, t2)), min(tmax, max(t1, t2))
                if tmax >= tmin and tmax >= 0.0:
                    out[k] = min(out[k], max(tmin, 0.0))
    for j in range(ns):
        ax, ay = segs[j, SEG_X1], segs[j, SEG_Y1]
        ex, ey = segs[j, SEG_X2] - ax, segs[j, SEG_Y2] - ay
        wx, wy = ax - px, ay - py
        vis, phi, alpha = _bearing(
            px, py, cyaw, syaw, ax + 0.5 * ex, ay + 0.5 * ey, 0.5 * math.hypot(ex, ey), rmax
        )
        if vis == 0:
            continue
        for sh in range(nshift):
            shift = 0.0 if full else (sh - 1) * 2.0 * math.pi
            lo, hi = _window(vis, phi, alpha, shift, first, spacing, n, full)
            for kk in range(lo, hi + 1):
                k = kk + n if kk < 0 else (kk - n if kk >= n else kk)
                denom = dxs[k] * ey - dys[k] * ex
                if abs(denom) <= 1e-15:
                    continue
                inv = 1.0 / denom
                t = (wx * ey - wy * ex) * inv
                s = (wx * dys[k] - wy * dxs[k]) * inv
                if t >= 0.0 and -1e-12 <= s <= 1.0 + 1e-12:
                    out[k] = min(out[k], t)
    tmin_all = np.inf
    for k in range(n):
        tmin_all = min(tmin_all, out[k])
    return tmin_all


@kernel
def clearance_points(points, sh, out):
    """Clearance (to obstacles and walls) among the shapes ``sh`` at each of ``points`` [K, 2]
    into ``out`` [K]."""
    for k in range(points.shape[0]):
        out[k], _ = clearance_at(points[k, 0], points[k, 1], sh)


@kernel
def first_free(u, mx, my, sh, need, nx, ny, min_d):
    """Index of the first candidate (x, y) = ((2u−1)·mx, (2u−1)·my) with clearance >= need
    among the shapes ``sh`` and at least min_d from (nx, ny); −1 if none. Candidates come
    from ``u`` [K, 2] in [0, 1)."""
    for k in range(u.shape[0]):
        x, y = (2.0 * u[k, 0] - 1.0) * mx, (2.0 * u[k, 1] - 1.0) * my
        if min_d > 0.0 and math.hypot(x - nx, y - ny) < min_d:
            continue
        if clearance_at(x, y, sh)[0] >= need:
            return k
    return -1
